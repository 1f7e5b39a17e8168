//! Inference at a stored environment and replacement of its entry without
//! refactorizing, against a mapping refitted from scratch on the changed data.

use proguide::mapping::{GpConfig, Mapping};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `m` arm-like environments (metres) and `w` weights.
fn data(seed: u64, m: usize, w: usize) -> proguide::mapping::Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let envs: Vec<Vec<f64>> = (0..m)
        .map(|_| {
            vec![
                rng.random_range(0.4..0.7),
                rng.random_range(-0.35..0.35),
                rng.random_range(0.4..0.7),
                rng.random_range(-0.35..0.35),
            ]
        })
        .collect();
    let means = envs
        .iter()
        .map(|e| {
            (0..w)
                .map(|n| e[n % 4] * (1.0 + 0.1 * n as f64) + rng.random_range(-0.01..0.01))
                .collect()
        })
        .collect();
    let vars = (0..m)
        .map(|_| (0..w).map(|_| rng.random_range(1e-5..1e-3)).collect())
        .collect();
    (envs, means, vars)
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let scale = x.abs().max(y.abs()).max(1e-3);
        assert!((x - y).abs() <= tol * scale, "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn inference_at_a_stored_environment_matches_query() {
    let (envs, means, vars) = data(1, 120, 6);
    for alpha in [1.0, 30.0] {
        let cfg = GpConfig {
            alpha,
            var_floor: 1e-10,
        };
        let map = Mapping::fit(cfg, envs.clone(), means.clone(), vars.clone()).unwrap();
        for q in [0, 7, 60, 119] {
            let s = map.infer_stored(q).unwrap();
            let (m, v) = map.query(&envs[q]).unwrap();
            close(&s.mean, &m, 1e-8, "mean");
            close(&s.var, &v, 1e-6, "var");
            assert_eq!(s.index, q);
        }
    }
    let map = Mapping::fit(GpConfig::default(), envs, means, vars).unwrap();
    let e = map.infer_stored(120).unwrap_err().to_string();
    assert!(e.starts_with("index") && e.contains("holds 120"), "{e}");
}

#[test]
fn replacements_equal_a_refit_from_scratch() {
    let (envs, mut means, mut vars) = data(2, 150, 5);
    let cfg = GpConfig {
        alpha: 1.0,
        var_floor: 1e-10,
    };
    let mut map = Mapping::fit(cfg, envs.clone(), means.clone(), vars.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // Updates (larger variances), downdates (much smaller ones, the usual
    // case after PRO), mean-only changes, at the first, last and inner rows.
    let plan: Vec<(usize, f64)> = vec![
        (0, 1e-6),
        (149, 5e-3),
        (75, 1e-8),
        (75, 1e-3),
        (10, 1.0),
        (3, 1e-9),
    ];
    for (step, (q, scale)) in plan.into_iter().enumerate() {
        let new_mean: Vec<f64> = means[q]
            .iter()
            .map(|x| x + rng.random_range(-0.05..0.05))
            .collect();
        let new_var: Vec<f64> = if step == 3 {
            vars[q].clone()
        } else {
            (0..5).map(|_| scale * rng.random_range(0.5..1.5)).collect()
        };
        let inf = map.infer_stored(q).unwrap();
        map.replace_inferred(inf, new_mean.clone(), new_var.clone())
            .unwrap();
        means[q] = new_mean;
        vars[q] = new_var;
        let fresh = Mapping::fit(cfg, envs.clone(), means.clone(), vars.clone()).unwrap();
        assert_eq!(map.means(), fresh.means());
        assert_eq!(map.vars(), fresh.vars());
        assert_eq!(map.prior_mean(), fresh.prior_mean());
        // Every kind of query agrees with the refit.
        for probe in [0usize, 40, 149] {
            let a = map.infer_stored(probe).unwrap();
            let b = fresh.infer_stored(probe).unwrap();
            close(&a.mean, &b.mean, 1e-7, "stored mean");
            close(&a.var, &b.var, 1e-5, "stored var");
        }
        let probe = [0.55, 0.0, 0.6, 0.2];
        let (am, av) = map.query(&probe).unwrap();
        let (bm, bv) = fresh.query(&probe).unwrap();
        close(&am, &bm, 1e-7, "query mean");
        close(&av, &bv, 1e-5, "query var");
        close(&map.query_mean(&probe).unwrap(), &bm, 1e-7, "query_mean");
    }
}

#[test]
fn a_stale_inference_is_recomputed_and_bad_input_refused() {
    let (envs, means, vars) = data(3, 40, 3);
    let cfg = GpConfig {
        alpha: 1.0,
        var_floor: 1e-10,
    };
    let mut a = Mapping::fit(cfg, envs.clone(), means.clone(), vars.clone()).unwrap();
    let mut b = a.clone();
    let stale = a.infer_stored(5).unwrap();
    a.replace(20, vec![0.1; 3], vec![1e-6; 3]).unwrap();
    b.replace(20, vec![0.1; 3], vec![1e-6; 3]).unwrap();
    // `stale` was made before the first replacement: it must not be reused.
    a.replace_inferred(stale, vec![0.2; 3], vec![1e-7; 3])
        .unwrap();
    b.replace(5, vec![0.2; 3], vec![1e-7; 3]).unwrap();
    let p = [0.5, 0.1, 0.6, -0.1];
    assert_eq!(a.query(&p).unwrap(), b.query(&p).unwrap());
    let before = a.query(&p).unwrap();
    assert!(a.replace(40, vec![0.0; 3], vec![1e-6; 3]).is_err());
    let e = a
        .replace(1, vec![0.0; 2], vec![1e-6; 3])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("mean"), "{e}");
    let e = a
        .replace(1, vec![0.0; 3], vec![-1.0; 3])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("var") && e.contains("negative"), "{e}");
    let e = a
        .replace(1, vec![f64::NAN; 3], vec![1e-6; 3])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("mean") && e.contains("not finite"), "{e}");
    assert_eq!(
        a.query(&p).unwrap(),
        before,
        "a refused replacement changed the mapping"
    );
}

#[test]
fn duplicated_environments_with_vanishing_noise_take_the_jitter_path() {
    // Two copies of one environment: replacing both variances by ~0 makes
    // K + Sigma singular; the mapping must refactor with jitter, not fail.
    let (mut envs, mut means, mut vars) = data(4, 30, 2);
    envs[1] = envs[0].clone();
    means[1] = means[0].clone();
    vars[1] = vars[0].clone();
    let cfg = GpConfig {
        alpha: 1.0,
        var_floor: 0.0,
    };
    let mut map = Mapping::fit(cfg, envs.clone(), means.clone(), vars.clone()).unwrap();
    assert_eq!(map.jitter(), 0.0);
    map.replace(0, means[0].clone(), vec![0.0; 2]).unwrap();
    map.replace(1, means[0].clone(), vec![0.0; 2]).unwrap();
    assert!(map.jitter() > 0.0, "expected jitter, got {}", map.jitter());
    let (m, v) = map.query(&envs[0]).unwrap();
    assert!(m.iter().chain(&v).all(|x| x.is_finite()));
}

#[test]
fn removals_equal_a_refit_from_scratch() {
    let (mut envs, mut means, mut vars) = data(4, 90, 5);
    for alpha in [1.0, 30.0] {
        let cfg = GpConfig {
            alpha,
            var_floor: 1e-10,
        };
        let mut map = Mapping::fit(cfg, envs.clone(), means.clone(), vars.clone()).unwrap();
        let (mut e2, mut m2, mut v2) = (envs.clone(), means.clone(), vars.clone());
        // The first, one in the middle, the last, and a later add and query.
        for q in [0usize, 40, 87, 10] {
            map.remove(q).unwrap();
            e2.remove(q);
            m2.remove(q);
            v2.remove(q);
            let fresh = Mapping::fit(cfg, e2.clone(), m2.clone(), v2.clone()).unwrap();
            for probe in [&envs[3], &envs[50], &[0.55, 0.0, 0.6, 0.2][..]] {
                let (a, va) = map.query(probe).unwrap();
                let (b, vb) = fresh.query(probe).unwrap();
                close(&a, &b, 1e-9, "mean");
                close(&va, &vb, 1e-8, "var");
                let inf = map.infer(probe).unwrap();
                close(&inf.mean, &b, 1e-9, "inferred mean");
            }
            // A stored inference after the removal is still exact.
            let s = map.infer_stored(5).unwrap();
            let (b, vb) = fresh.query(&e2[5]).unwrap();
            close(&s.mean, &b, 1e-8, "stored mean");
            close(&s.var, &vb, 1e-6, "stored var");
        }
        map.add(envs[0].clone(), means[0].clone(), vars[0].clone())
            .unwrap();
        e2.push(envs[0].clone());
        m2.push(means[0].clone());
        v2.push(vars[0].clone());
        let fresh = Mapping::fit(cfg, e2.clone(), m2.clone(), v2.clone()).unwrap();
        let (a, _) = map.query(&envs[1]).unwrap();
        let (b, _) = fresh.query(&envs[1]).unwrap();
        close(&a, &b, 1e-9, "mean after add");
    }
    // The only entry cannot go, nor one that does not exist.
    envs.truncate(1);
    means.truncate(1);
    vars.truncate(1);
    let mut one = Mapping::fit(GpConfig::default(), envs, means, vars).unwrap();
    assert!(one
        .remove(0)
        .unwrap_err()
        .to_string()
        .contains("only environment"));
    assert!(one
        .remove(3)
        .unwrap_err()
        .to_string()
        .contains("does not exist"));
}
