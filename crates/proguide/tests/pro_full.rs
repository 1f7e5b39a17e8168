//! Full-covariance PRO (docs/math.md, "Full-covariance PRO"): one iteration
//! against an independent re-computation on the same random draws (Cholesky
//! and least squares done here with nalgebra), weights that no objective
//! sees kept bit for bit, and the line problems of Fig. 3 in more weights.

use nalgebra::{DMatrix, DVector};
use proguide::objective::{CostModel, Kind, Objective, TrajectoryCost};
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::relevance::RelevanceConfig;
use proguide::{Basis, Covariance, Gaussian};

/// The objective `via` at (0.5, 0.2) computed directly from a weight vector.
fn via_value(basis: &Basis, steps: usize, w: &[f64]) -> f64 {
    let n = basis.n();
    (0..steps)
        .map(|t| {
            let a = basis.activations(t as f64 / (steps - 1) as f64);
            let x: f64 = (0..n).map(|i| a[i] * w[i]).sum();
            let y: f64 = (0..n).map(|i| a[i] * w[n + i]).sum();
            ((x - 0.5).powi(2) + (y - 0.2).powi(2)).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

fn check_one_iteration(z_rel: f64) {
    let basis = Basis::new(5, None).unwrap();
    let steps = 40;
    let dim = 10;
    let cost = TrajectoryCost::new(
        &basis,
        steps,
        2,
        vec![Objective::new(Kind::Via {
            point: vec![0.5, 0.2],
            dofs: None,
        })],
    )
    .unwrap();
    assert_eq!(cost.dim(), dim);
    let mean0: Vec<f64> = (0..dim).map(|i| 0.1 * i as f64).collect();
    // A full, correlated initial covariance: 0.01 I + a a^T / 50.
    let a: Vec<f64> = (0..dim).map(|i| ((i * 7 % 5) as f64 - 2.0) * 0.1).collect();
    let cov0: Vec<f64> = (0..dim * dim)
        .map(|k| {
            let (i, j) = (k / dim, k % dim);
            a[i] * a[j] / 50.0 + if i == j { 0.01 + 0.002 * i as f64 } else { 0.0 }
        })
        .collect();
    let init = Gaussian::new(mean0.clone(), Covariance::Full(cov0.clone())).unwrap();
    let (s_rel, s, beta, sigma2) = (60usize, 30usize, 25.0, 1e-4);
    let cfg = OptimConfig {
        beta,
        samples: s,
        relevance: RelevanceConfig {
            samples: s_rel,
            sigma2,
            z_rel,
        },
        max_iterations: 1,
        full_covariance: true,
        ..OptimConfig::default()
    };
    let mut rng = proguide::rng::stream(42, "reference", 0);
    let result = optimize(&cost, &init, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap();

    // Independent re-computation with the same stream and draw order:
    // S_rel x dim normals for the relevance, then S normals for the samples.
    let sigma = DMatrix::from_row_slice(dim, dim, &cov0);
    let l = sigma.clone().cholesky().expect("positive definite").l();
    let trace: f64 = (0..dim).map(|i| cov0[i * dim + i]).sum();
    let eps = (sigma2 * dim as f64 / trace).sqrt();
    let mut rng = proguide::rng::stream(42, "reference", 0);
    let mut xi = vec![0.0; s_rel * dim];
    proguide::rng::fill_normal(&mut rng, &mut xi);
    let mu = DVector::from_column_slice(&mean0);
    let rel_o: Vec<f64> = xi
        .chunks(dim)
        .map(|x| {
            let w = &mu + eps * (&l * DVector::from_column_slice(x));
            via_value(&basis, steps, w.as_slice())
        })
        .collect();
    // Least squares o ~ beta0 + xi . beta by SVD on [1, xi].
    let design = DMatrix::from_fn(s_rel, dim + 1, |r, c| {
        if c == 0 {
            1.0
        } else {
            xi[r * dim + c - 1]
        }
    });
    let o = DVector::from_column_slice(&rel_o);
    let coef = design.clone().svd(true, true).solve(&o, 1e-14).unwrap();
    let mut beta_w: Vec<f64> = coef.as_slice()[1..].to_vec();
    if z_rel > 0.0 {
        let resid = &o - &design * &coef;
        // The library floors the residual sum of squares at 1e-12 times the
        // objective's (it never binds for this objective).
        let mo = o.mean();
        let oo: f64 = o.iter().map(|v| (v - mo).powi(2)).sum();
        let rss = resid.norm_squared();
        assert!(rss > 1e-12 * oo);
        let sigma_hat2 = rss / (s_rel - dim - 1) as f64;
        let xtx_inv = (design.transpose() * &design).try_inverse().unwrap();
        let mut zeroed = 0;
        for n in 0..dim {
            let t = beta_w[n] / (sigma_hat2 * xtx_inv[(n + 1, n + 1)]).sqrt();
            if t.abs() < z_rel {
                beta_w[n] = 0.0;
                zeroed += 1;
            }
        }
        assert!(
            zeroed > 0 && zeroed < dim,
            "the threshold case must zero some coefficients: {beta_w:?}"
        );
    }
    let norm = beta_w.iter().map(|v| v * v).sum::<f64>().sqrt();
    let d = DVector::from_iterator(dim, beta_w.iter().map(|v| v / norm));
    let b = &l * &d;
    let mut sn = vec![0.0; s];
    proguide::rng::fill_normal(&mut rng, &mut sn);
    let ws: Vec<DVector<f64>> = sn.iter().map(|si| &mu + *si * &b).collect();
    let vals: Vec<f64> = ws
        .iter()
        .map(|w| via_value(&basis, steps, w.as_slice()))
        .collect();
    let omin = vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let r: Vec<f64> = vals.iter().map(|v| (-beta * (v - omin)).exp()).collect();
    let rs: f64 = r.iter().sum();
    // Eq. 4's mean, and the variance along d: the reward-weighted second
    // moment about the old mean in whitened units.
    let mean_ref = ws
        .iter()
        .zip(&r)
        .fold(DVector::zeros(dim), |acc, (w, ri)| acc + *ri * w)
        / rs;
    let c: f64 = sn.iter().zip(&r).map(|(x, ri)| ri * x * x).sum::<f64>() / rs;
    let cov_ref = &sigma + (c - 1.0) * &b * b.transpose();
    let got = &result.distribution;
    let got_cov = got.full_cov();
    for n in 0..dim {
        assert!(
            (got.mean[n] - mean_ref[n]).abs() < 1e-10,
            "mean {n}: {} vs {}",
            got.mean[n],
            mean_ref[n]
        );
        for m in 0..dim {
            assert!(
                (got_cov[n * dim + m] - cov_ref[(n, m)]).abs() < 1e-10,
                "cov ({n}, {m}): {} vs {}",
                got_cov[n * dim + m],
                cov_ref[(n, m)]
            );
        }
    }
    // The variance of every whitened direction orthogonal to d is kept:
    // u^T L^-1 Sigma' L^-T u = 1 for u orthogonal to d.
    let l_inv = l.clone().try_inverse().unwrap();
    let sw = &l_inv * DMatrix::from_row_slice(dim, dim, &got_cov) * l_inv.transpose();
    let mut u = DVector::from_fn(dim, |i, _| (i as f64 * 1.3).sin());
    u -= u.dot(&d) * &d;
    u /= u.norm();
    assert!(((u.transpose() * &sw * &u)[(0, 0)] - 1.0).abs() < 1e-9);
    assert!(((d.transpose() * &sw * &d)[(0, 0)] - c).abs() < 1e-9);
}

#[test]
fn one_iteration_matches_an_independent_recomputation() {
    check_one_iteration(0.0);
}

#[test]
fn one_iteration_with_threshold_matches_an_independent_recomputation() {
    check_one_iteration(1.5);
}

/// `|w_0 + w_1 - 2| / sqrt 2` on `R^dim`: only the first two weights matter,
/// and only through their sum.
struct RotatedLine(usize);

impl CostModel for RotatedLine {
    fn dim(&self) -> usize {
        self.0
    }
    fn objective_names(&self) -> Vec<String> {
        vec!["rotated_line".into()]
    }
    fn evaluate(&self, _k: usize, s: &[f64], out: &mut [f64], _: &mut Vec<f64>) {
        for (o, w) in out.iter_mut().zip(s.chunks_exact(self.0)) {
            *o = (w[0] + w[1] - 2.0).abs() / std::f64::consts::SQRT_2;
        }
    }
}

fn line_config(z_rel: f64) -> OptimConfig {
    OptimConfig {
        beta: 10.0,
        samples: 20,
        relevance: RelevanceConfig {
            samples: 100,
            sigma2: 1e-5,
            z_rel,
        },
        max_iterations: 50,
        epsilon: f64::MIN_POSITIVE,
        full_covariance: true,
        ..OptimConfig::default()
    }
}

#[test]
fn weights_no_objective_sees_keep_mean_and_covariance_bit_for_bit() {
    // Five weights: the line constrains w_0 + w_1; w_2..w_4 (with their own
    // variances) are irrelevant. With z_rel = 5 their whitened coefficients
    // are cut every iteration, and their mean entries, variances and zero
    // covariances must come out exactly as they went in.
    let dim = 5;
    let mean0 = vec![0.0, 0.0, 0.7, -1.3, 2.9];
    let var0 = vec![1.0, 1.0, 0.3, 2.0, 1e-3];
    let init = Gaussian::new(mean0.clone(), Covariance::Diag(var0.clone())).unwrap();
    for seed in 0..5 {
        let mut rng = proguide::rng::stream(seed, "bit-exact", 0);
        let mut seen_relevance = Vec::new();
        let mut obs = |r: &proguide::optimizer::IterationRecord<'_>| {
            if let Some(f) = &r.objectives[0].relevance {
                seen_relevance.push(f.clone());
            }
        };
        let r = optimize(
            &RotatedLine(dim),
            &init,
            Algo::Pro,
            &line_config(5.0),
            &mut rng,
            &mut obs,
        )
        .unwrap();
        let g = &r.distribution;
        let c = g.full_cov();
        for n in 2..dim {
            assert_eq!(
                g.mean[n].to_bits(),
                mean0[n].to_bits(),
                "seed {seed}: mean {n}"
            );
            for m in 0..dim {
                let want = if m == n { var0[n] } else { 0.0 };
                assert_eq!(
                    c[n * dim + m].to_bits(),
                    want.to_bits(),
                    "seed {seed}: ({n}, {m})"
                );
                assert_eq!(
                    c[m * dim + n].to_bits(),
                    want.to_bits(),
                    "seed {seed}: ({m}, {n})"
                );
            }
        }
        // The relevant pair was updated: on the line, variance along it kept.
        assert!((g.mean[0] + g.mean[1] - 2.0).abs() < 0.05, "{:?}", g.mean);
        let along = (c[0] - 2.0 * c[1] + c[dim + 1]) / 2.0;
        let across = (c[0] + 2.0 * c[1] + c[dim + 1]) / 2.0;
        assert!(
            along > 0.9 && across < 1e-2,
            "along {along}, across {across}"
        );
        // The reported relevance (each weight's share in the updated
        // direction) names the pair only. Once w_0 and w_1 are correlated the
        // whitened coordinate of w_1 given w_0 can carry the whole update.
        assert!(!seen_relevance.is_empty());
        for f in &seen_relevance {
            assert!(f[2..].iter().all(|&x| x == 0.0), "{f:?}");
            assert!(f[0].max(f[1]) == 1.0, "{f:?}");
        }
    }
}

#[test]
fn rotated_line_keeps_the_variance_along_it_where_diagonal_pro_and_rwr_lose_it() {
    // Fig. 3's rotated line in R^2, ten seeds: full-covariance PRO keeps
    // the variance along the line (median of 1 measured), diagonal PRO and
    // full-covariance RWR collapse it.
    let init = Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![1.0, 1.0])).unwrap();
    let along = |g: &Gaussian| {
        let c = g.full_cov();
        (c[0] - 2.0 * c[1] + c[3]) / 2.0
    };
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2 - 1] + v[v.len() / 2]) / 2.0
    };
    let run = |algo: Algo, full: bool, z_rel: f64| -> (f64, f64) {
        let mut a = Vec::new();
        let mut dist = Vec::new();
        for seed in 0..10 {
            let mut rng = proguide::rng::stream(seed, "rotated", 0);
            let cfg = OptimConfig {
                full_covariance: full,
                ..line_config(z_rel)
            };
            let r = optimize(
                &RotatedLine(2),
                &init,
                algo,
                &cfg,
                &mut rng,
                &mut NoObserver,
            )
            .unwrap();
            a.push(along(&r.distribution));
            let m = &r.distribution.mean;
            dist.push((m[0] + m[1] - 2.0).abs() / std::f64::consts::SQRT_2);
        }
        (median(a), median(dist))
    };
    let (full3, d_full3) = run(Algo::Pro, true, 3.0);
    let (full0, d_full0) = run(Algo::Pro, true, 0.0);
    let (diag3, d_diag3) = run(Algo::Pro, false, 3.0);
    let (rwr_full, _) = run(Algo::Rwr, true, 0.0);
    assert!(full3 >= 0.9, "full, z_rel = 3: {full3}");
    assert!(full0 >= 0.9, "full, z_rel = 0: {full0}");
    assert!(diag3 < 0.01, "diagonal PRO: {diag3}");
    assert!(rwr_full < 0.1, "full RWR: {rwr_full}");
    // The line is reached: within 0.01 like diagonal PRO.
    for (name, d) in [
        ("full 3", d_full3),
        ("full 0", d_full0),
        ("diag 3", d_diag3),
    ] {
        assert!(d < 0.01, "{name}: distance {d}");
    }
}
