//! Property tests for the invariants of docs/choices.md that concern ProMPs and PRO:
//! basis rows sum to 1; conditioning never increases the variance at the
//! conditioned phase; covariances stay symmetric positive semi-definite; PRO
//! never changes the mean or variance of a weight whose relevance is 0; the
//! full-covariance PRO update keeps covariances positive semi-definite and
//! reduces to the diagonal update along a single weight.

use proguide::objective::CostModel;
use proguide::optimizer::{
    directional_update, optimize, weighted_update, Algo, NoObserver, OptimConfig,
};
use proguide::relevance::RelevanceConfig;
use proguide::{Basis, Covariance, Demo, FitConfig, Gaussian, ProMp};
use proptest::prelude::*;

fn min_eigenvalue(a: &[f64], n: usize) -> f64 {
    let (vals, _) = proguide::linalg::sym_eigen(a, n).unwrap();
    vals[0]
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
            let a = q.basis.activations(z);
            let n = q.basis.n;
            let cov = q.weights.full_cov();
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
        let cov = c.weights.full_cov();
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
        let cov = p.weights.full_cov();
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
    fn full_covariance_update_stays_symmetric_psd(
        dim in 1usize..9,
        rank in 1usize..9,
        factors in prop::collection::vec(-2.0f64..2.0, 81),
        scale in prop::collection::vec(-6.0f64..2.0, 9),
        dir in prop::collection::vec(-1.0f64..1.0, 9),
        draws in prop::collection::vec(-3.0f64..3.0, 2..40),
        costs in prop::collection::vec(0.0f64..5.0, 40),
        beta in 0.1f64..200.0,
    ) {
        // Sigma = A A^T with A dim x rank (rank-deficient when rank < dim),
        // rows scaled over eight orders of magnitude.
        let rank = rank.min(dim);
        let a: Vec<f64> = (0..dim * rank)
            .map(|k| factors[k] * 10f64.powf(scale[k / rank]))
            .collect();
        let mut cov: Vec<f64> = (0..dim * dim)
            .map(|k| (0..rank).map(|m| a[(k / dim) * rank + m] * a[(k % dim) * rank + m]).sum())
            .collect();
        proguide::linalg::symmetrize(&mut cov, dim);
        let trace: f64 = (0..dim).map(|i| cov[i * dim + i]).sum();
        let (l, active) = proguide::linalg::psd_cholesky(&cov, dim, "cov").unwrap();
        // A unit whitened direction on the active coordinates, b = L d.
        let mut d: Vec<f64> = (0..dim).map(|i| if active[i] { dir[i] } else { 0.0 }).collect();
        let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assume!(norm > 1e-3);
        d.iter_mut().for_each(|x| *x /= norm);
        let mut b = vec![0.0; dim];
        proguide::linalg::lower_mat_vec(&l, dim, &d, &mut b);
        let s = draws.len();
        let mut r = vec![0.0; s];
        let rsum = proguide::optimizer::reward_weights(&costs[..s], beta, &mut r, "o").unwrap();
        let mut mean = vec![0.5; dim];
        directional_update(&b, &draws, &r, rsum, &mut mean, &mut cov, 1e-10);
        for i in 0..dim {
            for j in 0..dim {
                prop_assert_eq!(cov[i * dim + j].to_bits(), cov[j * dim + i].to_bits());
            }
        }
        let lmin = min_eigenvalue(&cov, dim);
        prop_assert!(lmin >= -1e-12 * trace.max(1e-300), "min eigenvalue {} (trace {})", lmin, trace);
        prop_assert!(mean.iter().all(|m| m.is_finite()));
        // And the result factors again (what the next iteration does).
        prop_assert!(proguide::linalg::psd_cholesky(&cov, dim, "cov").is_ok());
    }

    #[test]
    fn full_covariance_update_along_one_weight_is_the_diagonal_update(
        var in prop::collection::vec(1e-6f64..10.0, 1..8),
        pick in 0usize..8,
        mu in prop::collection::vec(-5.0f64..5.0, 8),
        draws in prop::collection::vec(-3.0f64..3.0, 2..30),
        costs in prop::collection::vec(0.0f64..5.0, 30),
        beta in 0.1f64..100.0,
        floor_exp in -12.0f64..-2.0,
    ) {
        // Diagonal covariance, relevance on weight n only: full-covariance PRO
        // samples w = mu + s sigma_n e_n (Eq. 2 with f = e_n) and must update
        // as Eqs. 4 and 5 do, up to rounding; everything else bit for bit.
        let dim = var.len();
        let n = pick % dim;
        let floor = 10f64.powf(floor_exp);
        let mean: Vec<f64> = mu[..dim].to_vec();
        let sd = var[n].sqrt();
        let mut b = vec![0.0; dim];
        b[n] = sd;
        let s = draws.len();
        let mut r = vec![0.0; s];
        let rsum = proguide::optimizer::reward_weights(&costs[..s], beta, &mut r, "o").unwrap();
        let w: Vec<f64> = draws
            .iter()
            .flat_map(|si| (0..dim).map(|m| if m == n { mean[m] + sd * si } else { mean[m] }).collect::<Vec<_>>())
            .collect();
        let mut f = vec![0.0; dim];
        f[n] = 1.0;
        let (mut m_diag, mut v_diag) = (mean.clone(), var.clone());
        weighted_update(&w, &r, rsum, &f, &mut m_diag, &mut v_diag, floor);
        let mut m_full = mean.clone();
        let mut cov: Vec<f64> = (0..dim * dim).map(|k| if k / dim == k % dim { var[k / dim] } else { 0.0 }).collect();
        directional_update(&b, &draws, &r, rsum, &mut m_full, &mut cov, floor);
        let tol = 1e-12 * (1.0 + mean[n].abs() + sd * 3.0);
        prop_assert!((m_full[n] - m_diag[n]).abs() <= tol, "mean {} vs {}", m_full[n], m_diag[n]);
        prop_assert!((cov[n * dim + n] - v_diag[n]).abs() <= 1e-12 * (var[n] + v_diag[n]),
            "variance {} vs {}", cov[n * dim + n], v_diag[n]);
        for m in 0..dim {
            if m != n {
                prop_assert_eq!(m_full[m].to_bits(), mean[m].to_bits());
                prop_assert_eq!(cov[m * dim + m].to_bits(), var[m].to_bits());
            }
            for k in 0..dim {
                if k != m {
                    prop_assert_eq!(cov[m * dim + k], 0.0);
                }
            }
        }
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
        proguide::linalg::symmetrize(&mut cov, dim);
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
