//! Property tests for the invariants of docs/choices.md that concern ProMPs and PRO:
//! basis rows sum to 1; conditioning never increases the variance at the
//! conditioned phase; covariances stay symmetric positive semi-definite; PRO
//! never changes the mean or variance of a weight whose relevance is 0; the
//! full-covariance PRO keeps covariances positive semi-definite (the update's own properties
//! are unit tests in `src/optimizer/update.rs`).

use proguide::objective::CostModel;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::relevance::RelevanceConfig;
use proguide::{Basis, Covariance, Demo, FitConfig, Gaussian, ProMp};
use proptest::prelude::*;

/// The smallest eigenvalue of a symmetric `n x n` row-major matrix (nalgebra's, independent of
/// the library's own eigen solver).
fn min_eigenvalue(a: &[f64], n: usize) -> f64 {
    let m = nalgebra::DMatrix::from_row_slice(n, n, a);
    m.symmetric_eigen().eigenvalues.min()
}

/// `(A + A^T) / 2` in place.
fn symmetrize(a: &mut [f64], n: usize) {
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (a[i * n + j] + a[j * n + i]);
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
}

fn demos_from(params: &[(f64, f64, f64)], len: usize) -> Vec<Demo> {
    params
        .iter()
        .map(|&(a, b, c)| {
            let rows: Vec<Vec<f64>> = (0..len)
                .map(|i| {
                    let s = i as f64 / (len - 1) as f64;
                    vec![a * s + b * (3.0 * s).sin(), c * s * s - b * s]
                })
                .collect();
            Demo::from_rows(&rows).unwrap()
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn basis_rows_sum_to_one(n in 2usize..40, width in 0.005f64..2.0, z in 0.0f64..=1.0) {
        let b = Basis::new(n, Some(width)).unwrap();
        let a = b.activations(z);
        prop_assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert!(a.iter().all(|v| *v >= 0.0 && v.is_finite()));
    }

    #[test]
    fn conditioning_never_increases_variance_at_the_phase(
        params in prop::collection::vec((-2.0f64..2.0, -1.0f64..1.0, -2.0f64..2.0), 2..8),
        z in 0.0f64..=1.0,
        y in prop::collection::vec(-3.0f64..3.0, 2),
        obs_var in 1e-8f64..1.0,
    ) {
        let demos = demos_from(&params, 60);
        let cfg = FitConfig { basis: 8, steps: 50, ..FitConfig::default() };
        let p = ProMp::fit(&demos, None, &cfg).unwrap();
        let sy = [obs_var, 0.0, 0.0, obs_var];
        let c = p.condition(z, &y, Some(&sy)).unwrap();
        let var_at = |q: &ProMp| -> Vec<f64> {
            let a = q.basis().activations(z);
            let n = q.basis().n();
            let cov = q.weights().full_cov();
            let w = q.num_weights();
            (0..2).map(|d| {
                let mut v = 0.0;
                for i in 0..n { for j in 0..n { v += a[i] * cov[(d * n + i) * w + d * n + j] * a[j]; } }
                v
            }).collect()
        };
        let before = var_at(&p);
        let after = var_at(&c);
        for d in 0..2 {
            prop_assert!(after[d] <= before[d] + 1e-12 * (1.0 + before[d]), "dof {}: {} -> {}", d, before[d], after[d]);
        }
        // The conditioned covariance stays symmetric PSD (within rounding).
        let cov = c.weights().full_cov();
        let w = c.num_weights();
        for i in 0..w { for j in 0..w { prop_assert!((cov[i * w + j] - cov[j * w + i]).abs() < 1e-12); } }
        let tr: f64 = (0..w).map(|i| cov[i * w + i]).sum();
        prop_assert!(min_eigenvalue(&cov, w) >= -1e-9 * tr.max(1e-12));
    }

    #[test]
    fn fitted_covariance_is_symmetric_psd(
        params in prop::collection::vec((-2.0f64..2.0, -1.0f64..1.0, -2.0f64..2.0), 1..12),
    ) {
        let demos = demos_from(&params, 40);
        let p = ProMp::fit(&demos, None, &FitConfig::default()).unwrap();
        let cov = p.weights().full_cov();
        let w = p.num_weights();
        for i in 0..w { for j in 0..w { prop_assert_eq!(cov[i * w + j], cov[j * w + i]); } }
        let tr: f64 = (0..w).map(|i| cov[i * w + i]).sum();
        prop_assert!(min_eigenvalue(&cov, w) >= -1e-12 * tr.max(1e-300) - 1e-300);
        // And it can be sampled (rank-deficient is fine).
        let mut rng = proguide::rng::stream(0, "prop", 0);
        prop_assert!(p.sample_weights(3, &mut rng).is_ok());
    }

    #[test]
    fn pro_leaves_zero_relevance_weights_untouched(seed in 0u64..1000, k in 1usize..4) {
        // Objective depends on the first weight only; with z_rel = 4 the others
        // get relevance exactly 0 (chance correlations of 200 samples stay below 4/sqrt(200) = 0.28
        // with overwhelming probability) -- and whenever the reported relevance of a weight is 0
        // in an iteration, that iteration must not change it.
        struct FirstOnly(usize);
        impl CostModel for FirstOnly {
            fn dim(&self) -> usize { self.0 }
            fn objective_names(&self) -> Vec<String> { vec!["first".into()] }
            fn evaluate(&self, _k: usize, s: &[f64], out: &mut [f64], _: &mut Vec<f64>) {
                for (o, w) in out.iter_mut().zip(s.chunks_exact(self.0)) { *o = (w[0] - 1.0).powi(2); }
            }
        }
        let dim = k + 1;
        let init = Gaussian::new(vec![0.3; dim], Covariance::Diag(vec![0.5; dim])).unwrap();
        let cfg = OptimConfig {
            beta: 5.0, samples: 20, max_iterations: 1,
            relevance: RelevanceConfig { samples: 200, sigma2: 1e-4, z_rel: 4.0 },
            ..OptimConfig::default()
        };
        let mut rng = proguide::rng::stream(seed, "prop-pro", 0);
        let r = optimize(&FirstOnly(dim), &init, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap();
        let rel = r.last_relevance[0].clone().unwrap();
        let var = r.distribution.variances();
        for n in 0..dim {
            if rel[n] == 0.0 {
                prop_assert_eq!(r.distribution.mean[n], 0.3);
                prop_assert_eq!(var[n], 0.5);
            }
        }
        prop_assert_eq!(rel[0], 1.0);
        prop_assert!(rel[1..].contains(&0.0), "the property needs a zero-relevance weight: {:?}", rel);
    }

    #[test]
    fn full_covariance_pro_keeps_random_starts_psd(
        seed in 0u64..1000,
        dim in 2usize..6,
        factors in prop::collection::vec(-1.0f64..1.0, 36),
        jitter in 0.0f64..0.1,
    ) {
        // Whole runs from random correlated (possibly singular) starts: the
        // result is symmetric positive semi-definite every time.
        struct Quad(usize);
        impl CostModel for Quad {
            fn dim(&self) -> usize { self.0 }
            fn objective_names(&self) -> Vec<String> { vec!["a".into(), "b".into()] }
            fn evaluate(&self, k: usize, s: &[f64], out: &mut [f64], _: &mut Vec<f64>) {
                for (o, w) in out.iter_mut().zip(s.chunks_exact(self.0)) {
                    *o = if k == 0 { (w[0] - 2.0 * w[1] - 1.0).abs() } else { (w[self.0 - 1] - 0.5).powi(2) };
                }
            }
        }
        let mut cov: Vec<f64> = (0..dim * dim)
            .map(|k| {
                let (i, j) = (k / dim, k % dim);
                (0..dim).map(|m| factors[i * 6 + m] * factors[j * 6 + m]).sum::<f64>()
                    + if i == j { jitter } else { 0.0 }
            })
            .collect();
        symmetrize(&mut cov, dim);
        let init = Gaussian::new(vec![0.0; dim], Covariance::Full(cov)).unwrap();
        let cfg = OptimConfig {
            beta: 20.0, samples: 20, max_iterations: 15, full_covariance: true,
            relevance: RelevanceConfig { samples: 40, sigma2: 1e-4, z_rel: 0.0 },
            ..OptimConfig::default()
        };
        let mut rng = proguide::rng::stream(seed, "prop-full", 0);
        let r = optimize(&Quad(dim), &init, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap();
        let c = r.distribution.full_cov();
        let trace: f64 = (0..dim).map(|i| c[i * dim + i]).sum();
        prop_assert!(min_eigenvalue(&c, dim) >= -1e-12 * trace);
        for i in 0..dim {
            for j in 0..dim {
                prop_assert_eq!(c[i * dim + j].to_bits(), c[j * dim + i].to_bits());
            }
        }
    }
}
