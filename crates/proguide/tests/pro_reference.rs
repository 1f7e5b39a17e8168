//! PRO against an independent re-computation of one iteration (relevance by
//! Pearson correlation, Eq. 1; sampling, Eq. 2; Eq. 4 with the old mean; Eq. 5)
//! on the same random draws.

use proguide::objective::{CostModel, Kind, Objective, TrajectoryCost};
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::relevance::RelevanceConfig;
use proguide::{Basis, Covariance, Gaussian};

/// Textbook Pearson correlation, written independently of the library.
fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let cov: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / n;
    let sx = (x.iter().map(|a| (a - mx).powi(2)).sum::<f64>() / n).sqrt();
    let sy = (y.iter().map(|b| (b - my).powi(2)).sum::<f64>() / n).sqrt();
    cov / (sx * sy)
}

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
    let var0: Vec<f64> = (0..dim).map(|i| 0.01 + 0.002 * i as f64).collect();
    let init = Gaussian::new(mean0.clone(), Covariance::Diag(var0.clone())).unwrap();
    let (s_rel, s, beta, sigma2) = (50usize, 30usize, 25.0, 1e-4);
    let cfg = OptimConfig {
        beta,
        samples: s,
        relevance: RelevanceConfig {
            samples: s_rel,
            sigma2,
            z_rel,
        },
        max_iterations: 1,
        ..OptimConfig::default()
    };
    let mut rng = proguide::rng::stream(42, "reference", 0);
    let result = optimize(&cost, &init, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap();

    // Independent re-computation with the same stream and draw order:
    // S_rel x dim normals for Algorithm 1, then S x dim normals for PRO's samples.
    let mut rng = proguide::rng::stream(42, "reference", 0);
    let mut z = vec![0.0; s_rel * dim];
    proguide::rng::fill_normal(&mut rng, &mut z);
    let rel_w: Vec<Vec<f64>> = z
        .chunks(dim)
        .map(|zr| {
            zr.iter()
                .zip(&mean0)
                .map(|(zi, m)| m + sigma2.sqrt() * zi)
                .collect()
        })
        .collect();
    let rel_o: Vec<f64> = rel_w.iter().map(|w| via_value(&basis, steps, w)).collect();
    let mut f: Vec<f64> = (0..dim)
        .map(|n| {
            let col: Vec<f64> = rel_w.iter().map(|w| w[n]).collect();
            let r = pearson(&col, &rel_o).abs();
            if r < z_rel / (s_rel as f64).sqrt() {
                0.0
            } else {
                r
            }
        })
        .collect();
    let fmax = f.iter().cloned().fold(0.0, f64::max);
    assert!(fmax > 0.0);
    if z_rel > 0.0 {
        assert!(
            f.contains(&0.0),
            "the threshold case must zero some relevance: {f:?}"
        );
    }
    f.iter_mut().for_each(|v| *v /= fmax);
    // PRO's samples: one block of S x dim normals, row by row.
    let mut zs = vec![0.0; s * dim];
    proguide::rng::fill_normal(&mut rng, &mut zs);
    let mut ws = Vec::new();
    for zi in zs.chunks(dim) {
        ws.push(
            (0..dim)
                .map(|n| mean0[n] + (var0[n] * f[n]).sqrt() * zi[n])
                .collect::<Vec<f64>>(),
        );
    }
    let o: Vec<f64> = ws.iter().map(|w| via_value(&basis, steps, w)).collect();
    let omin = o.iter().cloned().fold(f64::INFINITY, f64::min);
    let r: Vec<f64> = o.iter().map(|v| (-beta * (v - omin)).exp()).collect();
    let rs: f64 = r.iter().sum();
    let got_mean = &result.distribution.mean;
    let got_var = result.distribution.variances();
    for n in 0..dim {
        let (m_ref, v_ref) = if f[n] == 0.0 {
            (mean0[n], var0[n])
        } else {
            let m: f64 = ws.iter().zip(&r).map(|(w, ri)| ri * w[n]).sum::<f64>() / rs;
            let c: f64 = ws
                .iter()
                .zip(&r)
                .map(|(w, ri)| ri * (w[n] - mean0[n]).powi(2))
                .sum::<f64>()
                / rs;
            (m, ((1.0 - f[n]) * var0[n] + f[n] * c).max(1e-10))
        };
        assert!(
            (got_mean[n] - m_ref).abs() < 1e-10,
            "mean {n}: {} vs {m_ref}",
            got_mean[n]
        );
        assert!(
            (got_var[n] - v_ref).abs() < 1e-10 * v_ref.max(1.0),
            "var {n}: {} vs {v_ref}",
            got_var[n]
        );
    }
    // The relevance the optimizer reports equals the reference.
    let rep = result.last_relevance[0].as_ref().unwrap();
    for n in 0..dim {
        assert!(
            (rep[n] - f[n]).abs() < 1e-10,
            "relevance {n}: {} vs {}",
            rep[n],
            f[n]
        );
    }
}

#[test]
fn one_pro_iteration_matches_independent_computation() {
    check_one_iteration(0.0);
}

#[test]
fn one_pro_iteration_with_threshold_matches_independent_computation() {
    // z_rel = 2: some weights fall below 2/sqrt(50) and must be copied unchanged.
    check_one_iteration(2.0);
}
