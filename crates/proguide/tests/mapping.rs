//! Tests of the GP mapping (paper §4, Eqs. 6–9; docs/math.md, docs/formats.md, docs/choices.md).

// The dense reference solver is written with indices on purpose.
#![allow(clippy::needless_range_loop)]

// Everything lives in `mod mapping` so `cargo test mapping` selects it.
mod mapping {
    use proguide::mapping::{GpConfig, Mapping, MappingModel, PrompShape};
    use proguide::{Basis, Error};
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::path::{Path, PathBuf};

    /// A random environment in the particle task's ranges (docs/tasks.md).
    fn particle_env(rng: &mut ChaCha8Rng) -> Vec<f64> {
        let xc = rng.random_range(2.0..8.0);
        let yc = rng.random_range(1.0..9.0);
        let xg = rng.random_range(xc + 1.5..10.0);
        let yg = rng.random_range(0.0..10.0);
        vec![xc, yc, xg, yg]
    }

    struct Data {
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
    }

    /// `m` particle environments, `w` weights with smooth means plus noise and
    /// per-weight, per-environment variances in `[1e-4, 1e-2)`.
    fn data(seed: u64, m: usize, w: usize) -> Data {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let envs: Vec<Vec<f64>> = (0..m).map(|_| particle_env(&mut rng)).collect();
        let means = envs
            .iter()
            .map(|e| {
                (0..w)
                    .map(|n| {
                        let s: f64 = e
                            .iter()
                            .enumerate()
                            .map(|(i, x)| x * ((n + i) as f64 * 0.37).sin())
                            .sum();
                        0.1 * s + rng.random_range(-0.5..0.5)
                    })
                    .collect()
            })
            .collect();
        let vars = (0..m)
            .map(|_| (0..w).map(|_| rng.random_range(1e-4..1e-2)).collect())
            .collect();
        Data { envs, means, vars }
    }

    fn fit(cfg: GpConfig, d: &Data) -> Mapping {
        Mapping::fit(cfg, d.envs.clone(), d.means.clone(), d.vars.clone()).unwrap()
    }

    /// Solve `a x = b` by Gaussian elimination with partial pivoting (dense, in
    /// the test, independent of the library).
    fn gauss_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
        let n = b.len();
        for c in 0..n {
            let p = (c..n)
                .max_by(|&i, &j| a[i][c].abs().partial_cmp(&a[j][c].abs()).unwrap())
                .unwrap();
            a.swap(c, p);
            b.swap(c, p);
            for r in c + 1..n {
                let f = a[r][c] / a[c][c];
                for k in c..n {
                    a[r][k] -= f * a[c][k];
                }
                b[r] -= f * b[c];
            }
        }
        let mut x = vec![0.0; n];
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| a[i][k] * x[k]).sum();
            x[i] = (b[i] - s) / a[i][i];
        }
        x
    }

    fn k(alpha: f64, a: &[f64], b: &[f64]) -> f64 {
        (-alpha * a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>()).exp()
    }

    /// Eqs. 6–7 written out densely.
    fn reference(alpha: f64, d: &Data, env: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let m = d.envs.len();
        let w = d.means[0].len();
        let ks: Vec<f64> = d.envs.iter().map(|e| k(alpha, e, env)).collect();
        let mut mean = vec![0.0; w];
        let mut var = vec![0.0; w];
        for n in 0..w {
            let mu = d.means.iter().map(|r| r[n]).sum::<f64>() / m as f64;
            let s2 = d.vars.iter().map(|r| r[n]).sum::<f64>() / m as f64;
            let a: Vec<Vec<f64>> = (0..m)
                .map(|i| {
                    (0..m)
                        .map(|j| {
                            k(alpha, &d.envs[i], &d.envs[j])
                                + if i == j { d.vars[i][n] } else { 0.0 }
                        })
                        .collect()
                })
                .collect();
            let resid: Vec<f64> = d.means.iter().map(|r| r[n] - mu).collect();
            let x = gauss_solve(a.clone(), resid);
            let z = gauss_solve(a, ks.clone());
            mean[n] = mu + ks.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>();
            var[n] = k(alpha, env, env) + s2 - ks.iter().zip(&z).map(|(p, q)| p * q).sum::<f64>();
        }
        (mean, var)
    }

    fn assert_rel(a: &[f64], b: &[f64], tol: f64, what: &str) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            let rel = (x - y).abs() / y.abs().max(1e-300);
            assert!(
                rel <= tol,
                "{what}[{i}]: {x} vs {y} (relative error {rel:e})"
            );
        }
    }

    #[test]
    fn matches_dense_reference_eqs_6_7() {
        for (seed, alpha) in [(1, 1e-3), (2, 0.3)] {
            let d = data(seed, 30, 6);
            let cfg = GpConfig {
                alpha,
                var_floor: 1e-10,
            };
            let map = fit(cfg, &d);
            assert_eq!((map.len(), map.env_dim(), map.weights()), (30, 4, 6));
            assert_eq!(map.jitter(), 0.0);
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let mut queries: Vec<Vec<f64>> = (0..8).map(|_| particle_env(&mut rng)).collect();
            queries.push(d.envs[3].clone());
            for q in &queries {
                let (rm, rv) = reference(alpha, &d, q);
                let (mean, var) = map.query(q).unwrap();
                assert_rel(&mean, &rm, 1e-9, "mean");
                assert_rel(&var, &rv, 1e-9, "var");
                assert_eq!(map.query_mean(q).unwrap(), mean);
                assert!(var.iter().all(|v| *v > 0.0));
            }
        }
    }

    #[test]
    fn incremental_add_matches_fresh_fit() {
        let d = data(7, 30, 6);
        let cfg = GpConfig::default();
        let first = Data {
            envs: d.envs[..22].to_vec(),
            means: d.means[..22].to_vec(),
            vars: d.vars[..22].to_vec(),
        };
        let mut inc = fit(cfg, &first);
        for i in 22..30 {
            inc.add(d.envs[i].clone(), d.means[i].clone(), d.vars[i].clone())
                .unwrap();
        }
        let fresh = fit(cfg, &d);
        assert_eq!(inc.len(), 30);
        assert_eq!(inc.envs(), fresh.envs());
        assert_rel(inc.prior_mean(), fresh.prior_mean(), 1e-12, "prior mean");
        assert_rel(inc.prior_var(), fresh.prior_var(), 1e-12, "prior var");
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..10 {
            let q = particle_env(&mut rng);
            let (m1, v1) = inc.query(&q).unwrap();
            let (m2, v2) = fresh.query(&q).unwrap();
            assert_rel(&m1, &m2, 1e-9, "mean");
            assert_rel(&v1, &v2, 1e-9, "var");
        }
    }

    #[test]
    fn truncate_undoes_add() {
        let d = data(9, 25, 4);
        let base = fit(GpConfig::default(), &d);
        let mut m = base.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for _ in 0..3 {
            m.add(particle_env(&mut rng), vec![0.3; 4], vec![1e-3; 4])
                .unwrap();
        }
        m.truncate(25);
        assert_eq!(m.len(), 25);
        let q = particle_env(&mut rng);
        let (m1, v1) = m.query(&q).unwrap();
        let (m2, v2) = base.query(&q).unwrap();
        assert_rel(&m1, &m2, 1e-12, "mean");
        assert_rel(&v1, &v2, 1e-12, "var");
    }

    /// Well-separated environments on a grid (spacing 3, alpha = 1: off-diagonal
    /// kernel values <= exp(-9)).
    fn separated(m: usize) -> Vec<Vec<f64>> {
        (0..m)
            .map(|i| vec![3.0 * (i % 4) as f64, 3.0 * (i / 4) as f64, 0.0])
            .collect()
    }

    #[test]
    fn reproduces_training_point_with_tiny_noise() {
        let envs = separated(10);
        let means: Vec<Vec<f64>> = (0..10)
            .map(|i| vec![i as f64 - 4.0, (i as f64).sin() * 3.0])
            .collect();
        let vars = vec![vec![1e-12; 2]; 10];
        let cfg = GpConfig {
            alpha: 1.0,
            var_floor: 1e-14,
        };
        let map = Mapping::fit(cfg, envs.clone(), means.clone(), vars).unwrap();
        for (e, y) in envs.iter().zip(&means) {
            let (mean, var) = map.query(e).unwrap();
            for n in 0..2 {
                assert!(
                    (mean[n] - y[n]).abs() < 1e-6,
                    "mean {} vs {}",
                    mean[n],
                    y[n]
                );
                assert!(var[n] < 1e-9, "var {}", var[n]);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn prop_reproduces_training_point(
            m in 1usize..9,
            ys in proptest::collection::vec(-10.0f64..10.0, 8),
            shift in proptest::collection::vec(-0.5f64..0.5, 3),
        ) {
            let envs: Vec<Vec<f64>> = separated(m)
                .into_iter()
                .map(|e| e.iter().zip(&shift).map(|(a, b)| a + b).collect())
                .collect();
            let means: Vec<Vec<f64>> = (0..m).map(|i| vec![ys[i]]).collect();
            let cfg = GpConfig { alpha: 1.0, var_floor: 1e-14 };
            let map = Mapping::fit(cfg, envs.clone(), means.clone(), vec![vec![1e-12]; m]).unwrap();
            for (e, y) in envs.iter().zip(&means) {
                let (mean, var) = map.query(e).unwrap();
                prop_assert!((mean[0] - y[0]).abs() < 1e-6);
                prop_assert!(var[0] < 1e-9);
            }
        }
    }

    #[test]
    fn duplicated_environments_with_zero_variance_force_jitter() {
        let cfg = GpConfig {
            alpha: 1e-3,
            var_floor: 0.0,
        };
        let d = data(11, 12, 3);
        let mut envs = d.envs.clone();
        envs.extend(d.envs[..4].iter().cloned());
        let mut means = d.means.clone();
        means.extend(d.means[..4].iter().cloned());
        let vars = vec![vec![0.0; 3]; 16];
        let map = Mapping::fit(cfg, envs, means, vars).unwrap();
        assert!(
            map.jitter() > 0.0 && map.jitter() <= 1e-4,
            "jitter {}",
            map.jitter()
        );
        let (mean, var) = map.query(&[5.0, 5.0, 8.0, 5.0]).unwrap();
        assert!(mean.iter().chain(&var).all(|v| v.is_finite()));
        // At a duplicated training point the mean is close to the stored mean
        // (alpha = 1e-3 makes the GP very smooth, so only roughly).
        let (m0, _) = map.query(&d.envs[0]).unwrap();
        assert!(m0.iter().all(|v| v.is_finite()));

        // An add that duplicates an environment with zero variance on a
        // jitter-free mapping triggers a refactorization with jitter.
        let mut m2 = Mapping::fit(
            cfg,
            d.envs.clone(),
            d.means.clone(),
            vec![vec![1e-3; 3]; 12],
        )
        .unwrap();
        assert_eq!(m2.jitter(), 0.0);
        let before = m2.query(&d.envs[1]).unwrap();
        m2.add(d.envs[1].clone(), d.means[1].clone(), vec![0.0; 3])
            .unwrap();
        m2.add(d.envs[1].clone(), d.means[1].clone(), vec![0.0; 3])
            .unwrap();
        assert!(m2.jitter() > 0.0, "jitter {}", m2.jitter());
        assert_eq!(m2.len(), 14);
        let after = m2.query(&d.envs[1]).unwrap();
        assert!(after.0.iter().chain(&after.1).all(|v| v.is_finite()));
        // Two exact observations of env 1 pin the mean to its stored value.
        for n in 0..3 {
            assert!(
                (after.0[n] - d.means[1][n]).abs() < (before.0[n] - d.means[1][n]).abs() + 1e-6
            );
        }
        // The Error::Numerical case (failure even with 1e-4 jitter) cannot be
        // produced with valid input (K is PSD, so K + 1e-4 I always factors);
        // the unit test `impossible_factorization_is_a_numerical_error` covers it.
    }

    #[test]
    fn rejects_invalid_input() {
        let cfg = GpConfig::default();
        let ok = |e: Vec<Vec<f64>>, m: Vec<Vec<f64>>, v: Vec<Vec<f64>>| Mapping::fit(cfg, e, m, v);
        let field_of = |r: proguide::Result<Mapping>| match r {
            Err(Error::Invalid { field, message }) => format!("{field}: {message}"),
            other => panic!("expected an Invalid error, got {other:?}"),
        };
        assert!(field_of(ok(vec![], vec![], vec![])).starts_with("envs"));
        assert!(field_of(ok(
            vec![vec![1.0], vec![1.0, 2.0]],
            vec![vec![0.0]; 2],
            vec![vec![0.0]; 2]
        ))
        .starts_with("envs: row 1"));
        assert!(
            field_of(ok(vec![vec![f64::NAN]], vec![vec![0.0]], vec![vec![0.0]]))
                .starts_with("envs")
        );
        assert!(field_of(ok(
            vec![vec![1.0]],
            vec![vec![f64::INFINITY]],
            vec![vec![0.0]]
        ))
        .starts_with("means"));
        assert!(
            field_of(ok(vec![vec![1.0]], vec![vec![0.0]], vec![vec![-1.0]])).starts_with("vars")
        );
        assert!(
            field_of(ok(vec![vec![1.0]], vec![vec![0.0]], vec![vec![0.0, 1.0]]))
                .starts_with("vars")
        );
        assert!(field_of(Mapping::fit(
            GpConfig { alpha: -1.0, ..cfg },
            vec![vec![1.0]],
            vec![vec![0.0]],
            vec![vec![0.0]]
        ))
        .starts_with("alpha"));

        let d = data(12, 5, 2);
        let mut map = fit(cfg, &d);
        assert!(map.query(&[1.0, 2.0]).is_err());
        assert!(map.query_mean(&[1.0, 2.0, f64::NAN, 0.0]).is_err());
        assert!(map.add(vec![1.0; 3], vec![0.0; 2], vec![0.0; 2]).is_err());
        assert!(map.add(vec![1.0; 4], vec![0.0; 3], vec![0.0; 2]).is_err());
        assert!(map
            .add(vec![1.0; 4], vec![0.0; 2], vec![-1.0, 0.0])
            .is_err());
        assert_eq!(map.len(), 5);
        // Variances are floored at var_floor.
        let m = Mapping::fit(
            GpConfig {
                alpha: 1.0,
                var_floor: 1e-3,
            },
            d.envs.clone(),
            d.means.clone(),
            vec![vec![0.0; 2]; 5],
        )
        .unwrap();
        assert!(m.vars().iter().flatten().all(|v| *v == 1e-3));
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let d = data(13, 60, 8);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let mut map = fit(GpConfig::default(), &d);
                    let mut rng = ChaCha8Rng::seed_from_u64(14);
                    map.add(particle_env(&mut rng), vec![0.1; 8], vec![1e-3; 8])
                        .unwrap();
                    let fast = map.fast_path(1e-10).unwrap();
                    let q = particle_env(&mut rng);
                    let (m, v) = map.query(&q).unwrap();
                    let (fm, fv) = fast.query(&q).unwrap();
                    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    (bits(&m), bits(&v), bits(&fm), bits(&fv), fast.rank())
                })
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn fast_path_variance_close_to_exact() {
        let d = data(15, 300, 5);
        let map = fit(GpConfig::default(), &d);
        let fast = map.fast_path(1e-8).unwrap();
        assert!(
            fast.rank() < 300 && fast.rank() >= 5,
            "rank {}",
            fast.rank()
        );
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        let mut worst: f64 = 0.0;
        let mut signs = (0, 0);
        for i in 0..40 {
            let q = if i < 30 {
                particle_env(&mut rng)
            } else {
                d.envs[i].clone()
            };
            let (m, v) = map.query(&q).unwrap();
            let (fm, fv) = fast.query(&q).unwrap();
            assert_eq!(m, fm, "the fast path's mean is the exact mean");
            for (a, b) in fv.iter().zip(&v) {
                worst = worst.max((a - b).abs() / b);
                if a > b {
                    signs.0 += 1
                } else {
                    signs.1 += 1
                }
            }
        }
        eprintln!(
            "fast path rank {} worst relative variance error {worst:e}, above/below exact {signs:?}",
            fast.rank()
        );
        assert!(worst < 1e-4, "worst relative variance error {worst:e}");
        // With a tolerance of 0 the approximation is (numerically) exact.
        let full = map.fast_path(0.0).unwrap();
        let q = particle_env(&mut rng);
        let (_, v) = map.query(&q).unwrap();
        let (_, fv) = full.query(&q).unwrap();
        assert_rel(&fv, &v, 1e-4, "full-rank fast variance");
    }

    fn shape(w: usize) -> PrompShape {
        PrompShape {
            dofs: 2,
            dof_names: vec!["x".into(), "y".into()],
            basis: Basis::new(w / 2, None).unwrap(),
            steps: 200,
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("proguide-mapping-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn model_file_round_trips_exactly() {
        let d = data(17, 20, 6);
        let model = MappingModel {
            shape: shape(6),
            mapping: proguide::mapping::ModalMapping::single(fit(
                GpConfig {
                    alpha: 1e-3,
                    var_floor: 1e-6,
                },
                &d,
            )),
            task: Some(proguide::mapping::TaskInfo {
                name: "particle".into(),
                layout: Some("fixed".into()),
                env_names: ["xc", "yc", "xg", "yg"].map(String::from).to_vec(),
                env_ranges: vec![[2.0, 8.0], [1.0, 9.0], [3.5, 10.0], [0.0, 10.0]],
                source: None,
            }),
        };
        assert!(MappingModel::new(shape(4), model.mapping.clone()).is_err());
        assert!(MappingModel::new(shape(6), model.mapping.clone()).is_ok());
        let p1 = tmp("m1.json");
        let p2 = tmp("m2.json");
        model.save(&p1).unwrap();
        let loaded = MappingModel::load(&p1).unwrap();
        loaded.save(&p2).unwrap();
        let b1 = std::fs::read(&p1).unwrap();
        assert_eq!(b1, std::fs::read(&p2).unwrap());
        assert_eq!(loaded.shape, model.shape);
        assert_eq!(loaded.task, model.task);
        assert_eq!(
            loaded.mapping.as_single().unwrap().config(),
            model.mapping.as_single().unwrap().config()
        );
        assert_eq!(
            loaded.mapping.as_single().unwrap().envs(),
            model.mapping.as_single().unwrap().envs()
        );
        assert_eq!(
            loaded.mapping.as_single().unwrap().vars(),
            model.mapping.as_single().unwrap().vars()
        );
        let q = [4.0, 3.0, 7.5, 2.0];
        assert_eq!(
            loaded.mapping.as_single().unwrap().query(&q).unwrap(),
            model.mapping.as_single().unwrap().query(&q).unwrap()
        );
        let v: serde_json::Value = serde_json::from_slice(&b1).unwrap();
        assert_eq!(v["format"], "proguide.mapping.v1");
        assert_eq!(v["promp"]["basis"]["n"], 3);
        assert_eq!(v["envs"].as_array().unwrap().len(), 20);

        let pz = tmp("m.npz");
        model.save_npz(&pz).unwrap();
        let mut npz = npyz::npz::NpzArchive::open(&pz).unwrap();
        let envs = npz.by_name("envs").unwrap().unwrap();
        assert_eq!(envs.shape(), &[20, 4]);
        let flat: Vec<f64> = envs.into_vec().unwrap();
        assert_eq!(flat, d.envs.concat());
        let vars: Vec<f64> = npz.by_name("vars").unwrap().unwrap().into_vec().unwrap();
        assert_eq!(vars, model.mapping.as_single().unwrap().vars().concat());
        let means = npz.by_name("means").unwrap().unwrap();
        assert_eq!(means.shape(), &[20, 6]);
        // Every member's ZIP time stamp (local header and central directory)
        // is 1980-01-01 00:00 (DOS time 0, date 0x0021), not the time of
        // writing: the same model gives the same file.
        let bytes = std::fs::read(&pz).unwrap();
        let le16 = |at: usize| u16::from_le_bytes([bytes[at], bytes[at + 1]]);
        let mut stamps = Vec::new();
        for i in 0..bytes.len().saturating_sub(16) {
            match &bytes[i..i + 4] {
                [0x50, 0x4b, 0x03, 0x04] => stamps.push((le16(i + 10), le16(i + 12))),
                [0x50, 0x4b, 0x01, 0x02] => stamps.push((le16(i + 12), le16(i + 14))),
                _ => {}
            }
        }
        assert_eq!(stamps, vec![(0, 0x21); 6], "3 members, 2 headers each");
        let again = tmp("m2.npz");
        model.save_npz(&again).unwrap();
        assert_eq!(std::fs::read(&again).unwrap(), bytes);
    }

    /// A two-mode model: the v2 file round-trips byte for byte, keeps each
    /// mode's entries, order and kernel, and queries equal the modes' own
    /// GPs; a v1 file still reads (one mode); bad v2 fields are named.
    #[test]
    fn modal_model_files_round_trip_and_v1_still_reads() {
        use proguide::mapping::{ModalMapping, Mode};
        let d = data(23, 30, 6);
        let modes: Vec<Mode> = (0..30).map(|i| Mode((i % 3 == 0) as u32)).collect();
        let cfg = GpConfig {
            alpha: 1e-3,
            var_floor: 1e-6,
        };
        let alpha_of = |m: Mode| GpConfig {
            alpha: if m.0 == 1 { 2e-3 } else { 1e-3 },
            ..cfg
        };
        let map = ModalMapping::fit_per_mode(
            alpha_of,
            cfg,
            vec!["post".into()],
            d.envs.clone(),
            d.means.clone(),
            d.vars.clone(),
            modes.clone(),
        )
        .unwrap();
        assert_eq!(map.modes().len(), 2);
        assert_eq!(map.len(), 30);
        assert_eq!(map.mode_name(Mode(1)), "post:left");
        let model = MappingModel::new(shape(6), map).unwrap();
        assert!(!model.is_single());
        let (p1, p2) = (tmp("v2a.json"), tmp("v2b.json"));
        model.save(&p1).unwrap();
        let loaded = MappingModel::load(&p1).unwrap();
        loaded.save(&p2).unwrap();
        let b1 = std::fs::read(&p1).unwrap();
        assert_eq!(b1, std::fs::read(&p2).unwrap());
        let v: serde_json::Value = serde_json::from_slice(&b1).unwrap();
        assert_eq!(v["format"], "proguide.mapping.v2");
        assert_eq!(v["obstacles"], serde_json::json!(["post"]));
        assert_eq!(v["modes"][1]["name"], "post:left");
        assert_eq!(v["modes"][1]["alpha"], 2e-3);
        assert_eq!(v["modes"][1]["envs"].as_array().unwrap().len(), 10);
        for (m, g) in loaded.mapping.modes() {
            let want: Vec<Vec<f64>> = d
                .envs
                .iter()
                .zip(&modes)
                .filter(|(_, x)| *x == m)
                .map(|(e, _)| e.clone())
                .collect();
            assert_eq!(g.envs(), &want[..], "mode {}", m.0);
            assert_eq!(g.config().alpha, alpha_of(*m).alpha);
            let q = [4.0, 3.0, 7.5, 2.0];
            let own = model.mapping.get(*m).unwrap().query(&q).unwrap();
            assert_eq!(g.query(&q).unwrap(), own);
        }
        // The npz export flattens the modes and labels each entry.
        let pz = tmp("v2.npz");
        model.save_npz(&pz).unwrap();
        let mut npz = npyz::npz::NpzArchive::open(&pz).unwrap();
        let labels: Vec<i64> = npz.by_name("modes").unwrap().unwrap().into_vec().unwrap();
        assert_eq!(labels.iter().filter(|&&l| l == 1).count(), 10);

        // A v1 file (a single GP) still reads, as one mode without obstacles.
        let single = MappingModel::single(shape(6), fit(cfg, &d)).unwrap();
        let text = single.to_json();
        assert!(text.contains("\"proguide.mapping.v1\""));
        let back = MappingModel::from_json(&text, Path::new("v1.json")).unwrap();
        assert!(back.is_single() && back.mapping.obstacles().is_empty());
        assert_eq!(back.mapping.len(), 30);

        // Bad v2 fields name themselves.
        let with = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut x = v.clone();
            f(&mut x);
            load_err(&x.to_string())
        };
        let e = with(&|x| x["modes"][0]["mode"] = 2.into());
        assert!(
            e.contains("modes[0].mode") && e.contains("does not exist"),
            "{e}"
        );
        let e = with(&|x| x["modes"][1]["mode"] = 0.into());
        assert!(e.contains("appears twice"), "{e}");
        let e = with(&|x| x["modes"][1]["means"][0] = serde_json::json!([1.0]));
        assert!(e.contains("modes[1].means") && e.contains("row 0"), "{e}");
        let e = with(&|x| {
            x.as_object_mut().unwrap().remove("obstacles");
        });
        assert!(e.contains("obstacles") && e.contains("missing"), "{e}");
        let e = with(&|x| x["modes"] = serde_json::json!([]));
        assert!(e.contains("no modes"), "{e}");
    }

    fn load_err(text: &str) -> String {
        let p = Path::new("bad/model.json");
        match MappingModel::from_json(text, p) {
            Err(e @ Error::Parse { .. }) => e.to_string(),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn malformed_models_name_the_field() {
        let d = data(18, 3, 4);
        let good = MappingModel {
            shape: shape(4),
            mapping: proguide::mapping::ModalMapping::single(fit(GpConfig::default(), &d)),
            task: None,
        }
        .to_json();
        let v: serde_json::Value = serde_json::from_str(&good).unwrap();
        let with = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut x = v.clone();
            f(&mut x);
            x.to_string()
        };
        let cases: Vec<(String, &str, &str)> = vec![
            (
                with(&|x| x["format"] = "proguide.promp.v1".into()),
                "field \"format\"",
                "proguide.mapping.v1",
            ),
            (
                with(&|x| {
                    x.as_object_mut().unwrap().remove("format");
                }),
                "field \"format\"",
                "missing",
            ),
            (
                with(&|x| x["means"][1] = serde_json::json!([1.0, 2.0, 3.0])),
                "field \"means\"",
                "row 1 has 3 values",
            ),
            (
                with(&|x| x["vars"][0] = serde_json::json!([1.0, 2.0, 3.0, 4.0, 5.0])),
                "field \"vars\"",
                "row 0",
            ),
            (
                with(&|x| x["envs"][2] = serde_json::json!([1.0, 2.0])),
                "field \"envs\"",
                "row 2 has 2 values",
            ),
            (
                with(&|x| x["envs"][0][1] = serde_json::Value::Null),
                "field \"envs\"",
                "found null",
            ),
            (
                with(&|x| x["means"][0][0] = "abc".into()),
                "field \"means\"",
                "found string \"abc\"",
            ),
            (
                with(&|x| x["envs"] = serde_json::json!([])),
                "field \"envs\"",
                "no environments",
            ),
            (
                with(&|x| {
                    x["envs"] = serde_json::json!([]);
                    x["means"] = serde_json::json!([]);
                    x["vars"] = serde_json::json!([]);
                }),
                "field \"envs\"",
                "no environments",
            ),
            (
                with(&|x| x["vars"][1][2] = (-0.5).into()),
                "field \"vars\"",
                "negative",
            ),
            (
                with(&|x| x["alpha"] = 0.0.into()),
                "field \"alpha\"",
                "positive",
            ),
            (
                with(&|x| x["alpha"] = "big".into()),
                "field \"alpha\"",
                "expected a number",
            ),
            (
                with(&|x| x["promp"]["basis"]["n"] = 1.into()),
                "field \"promp.basis.n\"",
                "at least 2",
            ),
            (
                with(&|x| {
                    x["promp"].as_object_mut().unwrap().remove("steps");
                }),
                "field \"promp\"",
                "steps",
            ),
            (
                with(&|x| x["envs"] = 5.into()),
                "field \"envs\"",
                "expected an array",
            ),
            ("{\"format\": ".to_string(), "line 1", "EOF"),
        ];
        for (text, loc, msg) in cases {
            let e = load_err(&text);
            assert!(e.starts_with("bad/model.json: "), "{e}");
            assert!(e.contains(loc), "expected {loc:?} in {e}");
            assert!(e.contains(msg), "expected {msg:?} in {e}");
        }
        // Overflowing numbers (JSON cannot hold inf) are rejected by the parser.
        let e = load_err(&good.replacen("\"envs\":[[", "\"envs\":[[1e999,", 1));
        assert!(e.contains("line 1"), "{e}");
        // Missing alpha/var_floor fall back to the defaults.
        let m = MappingModel::from_json(
            &with(&|x| {
                x.as_object_mut().unwrap().remove("var_floor");
            }),
            Path::new("m.json"),
        )
        .unwrap();
        assert_eq!(m.mapping.as_single().unwrap().config().var_floor, 1e-10);
        // A missing file is an I/O error naming the path.
        let e = MappingModel::load(Path::new("/nonexistent/model.json")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }) && e.to_string().contains("/nonexistent/model.json"));
    }

    /// `infer` (the self-improvement loop's query) against `query`, and
    /// batched / partial / updated inferences against fresh ones.
    #[test]
    fn infer_matches_query_and_batches_are_bit_identical() {
        let d = data(21, 40, 6);
        let map = fit(GpConfig::default(), &d);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let qs: Vec<Vec<f64>> = (0..5).map(|_| particle_env(&mut rng)).collect();
        let many = map.infer_many(&qs).unwrap();
        for (q, inf) in qs.iter().zip(&many) {
            let (m, v) = map.query(q).unwrap();
            assert_rel(&inf.mean, &m, 1e-9, "mean");
            assert_eq!(inf.var, v, "variance: same arithmetic as query");
            let one = map.infer(q).unwrap();
            assert_eq!((&one.mean, &one.var), (&inf.mean, &inf.var));
            assert_eq!(inf.env(), &q[..]);
            assert_eq!(inf.len(), 40);
        }
        // Started, advanced in pieces, then completed: the same bits.
        let mut part = map.start_inferences(&qs).unwrap();
        map.advance_inferences(&mut part, 7);
        map.advance_inferences(&mut part, 11);
        for (p, f) in part.iter_mut().zip(&many) {
            assert_eq!(p.len(), 18);
            map.update_inference(p).unwrap();
            assert_eq!((&p.mean, &p.var), (&f.mean, &f.var));
        }
    }

    #[test]
    fn update_and_add_inferred_match_fresh_inference_and_add() {
        let d = data(23, 30, 5);
        let base = fit(GpConfig::default(), &d);
        let mut rng = ChaCha8Rng::seed_from_u64(24);
        let extra: Vec<Vec<f64>> = (0..4).map(|_| particle_env(&mut rng)).collect();
        let q = particle_env(&mut rng);
        let mut a = base.clone();
        let mut b = base.clone();
        // An inference made before three adds, partially advanced.
        let mut early = b.start_inferences(std::slice::from_ref(&q)).unwrap();
        b.advance_inferences(&mut early, 10);
        let mut early = early.pop().unwrap();
        for (i, e) in extra.iter().take(3).enumerate() {
            let v = vec![1e-3 * (i + 1) as f64; 5];
            a.add(e.clone(), vec![0.1 * i as f64; 5], v.clone())
                .unwrap();
            let inf = b.infer(e).unwrap();
            b.add_inferred(inf, vec![0.1 * i as f64; 5], v).unwrap();
        }
        b.update_inference(&mut early).unwrap();
        let fresh = b.infer(&q).unwrap();
        assert_eq!((&early.mean, &early.var), (&fresh.mean, &fresh.var));
        assert_eq!(early.len(), 33);
        // add_inferred with the updated inference == add.
        a.add(q.clone(), vec![0.5; 5], vec![2e-3; 5]).unwrap();
        b.add_inferred(early, vec![0.5; 5], vec![2e-3; 5]).unwrap();
        assert_eq!(a.envs(), b.envs());
        assert_eq!(a.vars(), b.vars());
        let probe = extra[3].clone();
        assert_eq!(a.query(&probe).unwrap(), b.query(&probe).unwrap());
        assert_eq!(a.query_mean(&probe).unwrap(), b.query(&probe).unwrap().0);
        // An inference from a clone that diverged is detected as stale.
        let mut c = base.clone();
        let stale = c.infer(&probe).unwrap();
        c.add(extra[0].clone(), vec![9.0; 5], vec![1e-3; 5])
            .unwrap();
        let mut d2 = base.clone();
        d2.add(extra[1].clone(), vec![-9.0; 5], vec![1e-3; 5])
            .unwrap();
        let mut e2 = d2.clone();
        let mut s2 = stale.clone();
        c.update_inference(&mut s2).unwrap();
        assert_eq!(s2.mean, c.infer(&probe).unwrap().mean);
        // d2 never saw `stale`'s rows after row 29 diverge: its stamp matches
        // row 29, so it is extended (correctly) for d2 too.
        let mut s3 = stale;
        d2.update_inference(&mut s3).unwrap();
        assert_eq!(s3.mean, d2.infer(&probe).unwrap().mean);
        d2.add_inferred(s3, vec![1.0; 5], vec![1e-3; 5]).unwrap();
        e2.add(probe.clone(), vec![1.0; 5], vec![1e-3; 5]).unwrap();
        assert_eq!(d2.query(&q).unwrap(), e2.query(&q).unwrap());
        // Truncation below an inference's rows: it is recomputed.
        let mut t = b.clone();
        let mut inf = t.infer(&q).unwrap();
        t.truncate(31);
        t.add(extra[3].clone(), vec![0.0; 5], vec![1e-3; 5])
            .unwrap();
        t.update_inference(&mut inf).unwrap();
        assert_eq!(inf.mean, t.infer(&q).unwrap().mean);
        assert_eq!(inf.len(), 32);
    }

    #[test]
    fn add_inferred_through_a_jitter_refactorization() {
        let cfg = GpConfig {
            alpha: 1e-3,
            var_floor: 0.0,
        };
        let d = data(11, 12, 3);
        let mut map = fit(cfg, &d);
        assert_eq!(map.jitter(), 0.0);
        let env = d.envs[0].clone();
        let other = vec![3.0, 2.0, 6.0, 1.0];
        let pending = map.infer(&other).unwrap();
        // Duplicates with zero variance force the jitter path.
        for _ in 0..3 {
            let inf = map.infer(&env).unwrap();
            map.add_inferred(inf, vec![1.0; 3], vec![0.0; 3]).unwrap();
        }
        assert!(map.jitter() > 0.0, "jitter {}", map.jitter());
        assert_eq!(map.len(), 15);
        let mut p = pending;
        map.update_inference(&mut p).unwrap();
        let fresh = map.infer(&other).unwrap();
        assert_eq!((&p.mean, &p.var), (&fresh.mean, &fresh.var));
        for v in &p.mean {
            assert!(v.is_finite());
        }
    }
}
