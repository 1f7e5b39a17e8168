//! Tests of the kernel selection by leave-one-out (docs/math.md, "Choosing
//! alpha"; crates/proguide/src/mapping/select/).

// The dense reference code is written with indices on purpose.
#![allow(clippy::needless_range_loop)]

// Everything lives in `mod kernel_select` so `cargo test kernel_select` selects it.
mod kernel_select {
    use proguide::mapping::select::{loo_predictions, refine_alpha, AlphaRule};
    use proguide::mapping::{
        loo_log_likelihood, select_alpha, AlphaGrid, AlphaSetting, GpConfig, KernelSelection,
        KernelTracker, Mapping, ModalMapping, Mode,
    };
    use proguide::Error;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    type Table = Vec<Vec<f64>>;

    /// `m` environments in `[0, 10]^e`, `w` weights with smooth means plus
    /// noise, variances in `[1e-3, 3e-2)`.
    fn smooth(seed: u64, m: usize, e: usize, w: usize) -> (Table, Table, Table) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let envs: Table = (0..m)
            .map(|_| (0..e).map(|_| rng.random_range(0.0..10.0)).collect())
            .collect();
        let means = envs
            .iter()
            .map(|x| {
                (0..w)
                    .map(|n| {
                        let s: f64 = x
                            .iter()
                            .enumerate()
                            .map(|(i, v)| (0.3 * v + (n + i) as f64).sin())
                            .sum();
                        2.0 + s + rng.random_range(-0.05..0.05)
                    })
                    .collect()
            })
            .collect();
        let vars = (0..m)
            .map(|_| (0..w).map(|_| rng.random_range(1e-3..3e-2)).collect())
            .collect();
        (envs, means, vars)
    }

    /// The brute-force LOO: refit on the other `M - 1` entries (prior mean
    /// and variance recomputed by the fit), query the left-out environment.
    /// The query's variance is `1 + prior_var - k^T A^-1 k`; the LOO density
    /// of the stored mean has the left-out entry's own noise instead of the
    /// prior variance.
    fn brute_force(
        envs: &Table,
        means: &Table,
        vars: &Table,
        alpha: f64,
        floor: f64,
    ) -> (Table, Table, f64) {
        let m = envs.len();
        let w = means[0].len();
        let (mut mu, mut var) = (vec![vec![0.0; w]; m], vec![vec![0.0; w]; m]);
        for i in 0..m {
            let keep = |t: &Table| -> Table {
                t.iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, r)| r.clone())
                    .collect()
            };
            let map = Mapping::fit(
                GpConfig {
                    alpha,
                    var_floor: floor,
                },
                keep(envs),
                keep(means),
                keep(vars),
            )
            .unwrap();
            assert_eq!(map.jitter(), 0.0);
            let (qm, qv) = map.query(&envs[i]).unwrap();
            for n in 0..w {
                let s = vars[i][n].max(floor);
                mu[i][n] = qm[n];
                var[i][n] = qv[n] - map.prior_var()[n] + s;
            }
        }
        // The log-likelihood of N(mu, s^2 var) summed over the entries,
        // maximized over s^2 by a golden-section search (an independent
        // check of the closed form), summed over the weights.
        let mut ll = 0.0;
        for n in 0..w {
            let at = |s2: f64| -> f64 {
                (0..m)
                    .map(|i| {
                        let v = s2 * var[i][n];
                        let r = means[i][n] - mu[i][n];
                        -0.5 * (2.0 * std::f64::consts::PI * v).ln() - 0.5 * r * r / v
                    })
                    .sum()
            };
            let (mut a, mut b) = (-40.0f64, 40.0f64);
            let g = (5f64.sqrt() - 1.0) / 2.0;
            for _ in 0..200 {
                let c = b - g * (b - a);
                let d = a + g * (b - a);
                if at(c.exp()) > at(d.exp()) {
                    b = d;
                } else {
                    a = c;
                }
            }
            ll += at(((a + b) / 2.0).exp());
        }
        (mu, var, ll)
    }

    #[test]
    fn loo_equals_brute_force_refits() {
        for (seed, m, e, alpha) in [(1, 14, 2, 0.05), (2, 9, 4, 0.01), (3, 20, 1, 0.5)] {
            let (envs, means, vars) = smooth(seed, m, e, 3);
            let floor = 1e-10;
            let loo = loo_predictions(&envs, &means, &vars, alpha, floor).unwrap();
            assert_eq!(loo.jitter, 0.0);
            let (mu, var, ll) = brute_force(&envs, &means, &vars, alpha, floor);
            let mut worst = (0.0f64, 0.0f64);
            for i in 0..m {
                for n in 0..3 {
                    let dm = (loo.mean[i][n] - mu[i][n]).abs() / mu[i][n].abs().max(1.0);
                    let dv = (loo.var[i][n] - var[i][n]).abs() / var[i][n];
                    worst = (worst.0.max(dm), worst.1.max(dv));
                }
            }
            assert!(
                worst.0 < 1e-10 && worst.1 < 1e-10,
                "seed {seed}: mean {:e}, var {:e}",
                worst.0,
                worst.1
            );
            assert!(
                ((loo.log_likelihood - ll) / ll).abs() < 1e-10,
                "{} vs {ll}",
                loo.log_likelihood
            );
            let sum = loo_log_likelihood(&envs, &means, &vars, alpha, floor).unwrap();
            assert_eq!(sum, loo.log_likelihood);
        }
    }

    #[test]
    fn the_variance_floor_is_applied_first() {
        // Variances of 0 floored at 1e-3 give the same LOO as variances of 1e-3.
        let (envs, means, _) = smooth(4, 12, 2, 2);
        let zeros = vec![vec![0.0; 2]; 12];
        let floored = vec![vec![1e-3; 2]; 12];
        let a = loo_log_likelihood(&envs, &means, &zeros, 0.1, 1e-3).unwrap();
        let b = loo_log_likelihood(&envs, &means, &floored, 0.1, 0.0).unwrap();
        assert_eq!(a, b);
    }

    /// `m` environments uniform in `[0, 10]^e` and `w` weights drawn from
    /// the GP prior with kernel `exp(-alpha |e - e'|^2)`, mean 3, plus
    /// noise of variance `noise` (the stored variances).
    fn gp_sample(
        seed: u64,
        m: usize,
        e: usize,
        w: usize,
        alpha: f64,
        noise: f64,
    ) -> (Table, Table, Table) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let envs: Table = (0..m)
            .map(|_| (0..e).map(|_| rng.random_range(0.0..10.0)).collect())
            .collect();
        // Dense Cholesky of K + noise I (reference code, row-major).
        let mut l = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..=i {
                let d2: f64 = envs[i]
                    .iter()
                    .zip(&envs[j])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                let mut a = (-alpha * d2).exp() + if i == j { noise } else { 0.0 };
                for k in 0..j {
                    a -= l[i * m + k] * l[j * m + k];
                }
                l[i * m + j] = if i == j { a.sqrt() } else { a / l[j * m + j] };
            }
        }
        let normal = |rng: &mut ChaCha8Rng| -> f64 {
            // Box-Muller.
            let u1: f64 = rng.random_range(f64::EPSILON..1.0);
            let u2: f64 = rng.random_range(0.0..1.0);
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let mut means = vec![vec![0.0; w]; m];
        for n in 0..w {
            let z: Vec<f64> = (0..m).map(|_| normal(&mut rng)).collect();
            for i in 0..m {
                let s: f64 = (0..=i).map(|k| l[i * m + k] * z[k]).sum();
                means[i][n] = 3.0 + s;
            }
        }
        let vars = vec![vec![noise; w]; m];
        (envs, means, vars)
    }

    /// The search returning the LOO peak itself.
    fn best_rule() -> AlphaGrid {
        AlphaGrid {
            rule: AlphaRule::Best,
            ..AlphaGrid::default()
        }
    }

    #[test]
    fn auto_recovers_the_alpha_of_gp_samples() {
        for (seed, e, alpha) in [(10, 2, 0.05), (11, 2, 0.5), (12, 4, 0.02), (13, 1, 2.0)] {
            let (envs, means, vars) = gp_sample(seed, 150, e, 6, alpha, 1e-4);
            // The default: the smoothest within one standard error of the peak.
            let auto = select_alpha(&envs, &means, &vars, 1e-10, &AlphaGrid::default()).unwrap();
            let ratio = auto.alpha / alpha;
            assert!(
                (0.5..=2.0).contains(&ratio),
                "true alpha {alpha}, chosen {} (peak {}, tried {:?})",
                auto.alpha,
                auto.peak_alpha,
                auto.tried
            );
            let sel = select_alpha(&envs, &means, &vars, 1e-10, &best_rule()).unwrap();
            assert_eq!(sel.alpha, sel.peak_alpha);
            assert_eq!(auto.peak_alpha, sel.alpha);
            assert!(auto.alpha <= sel.alpha);
            let ratio = sel.alpha / alpha;
            assert!(
                (0.5..=2.0).contains(&ratio),
                "true alpha {alpha}, chosen {} (tried {:?})",
                sel.alpha,
                sel.tried
            );
            // The choice is the best of everything tried, and its
            // neighbours on the finest lattice were tried and are worse.
            let best = sel
                .tried
                .iter()
                .map(|t| t.1)
                .fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(best, sel.loo_log_likelihood);
            for f in [10f64.powf(1.0 / 16.0), 10f64.powf(-1.0 / 16.0)] {
                let nb = sel
                    .tried
                    .iter()
                    .find(|t| ((t.0 / (sel.alpha * f)) - 1.0).abs() < 1e-9)
                    .expect("neighbour tried");
                assert!(nb.1 < sel.loo_log_likelihood);
            }
            // Refining from a value 3x off lands on the same lattice point.
            for (grid, want) in [(best_rule(), &sel), (AlphaGrid::default(), &auto)] {
                let r = refine_alpha(&envs, &means, &vars, 1e-10, &grid, 3.0 * alpha).unwrap();
                assert!(
                    (r.alpha / want.alpha - 1.0).abs() < 1e-12,
                    "{} vs {}",
                    r.alpha,
                    want.alpha
                );
                assert!(r.tried.len() < want.tried.len());
            }
        }
    }

    #[test]
    fn the_one_standard_error_rule_takes_the_smoothest_candidate_within_it() {
        for (seed, e, alpha) in [(40, 2, 0.05), (41, 3, 0.2)] {
            let (envs, means, vars) = gp_sample(seed, 60, e, 4, alpha, 1e-3);
            let sel = select_alpha(&envs, &means, &vars, 1e-10, &AlphaGrid::default()).unwrap();
            // The standard error, recomputed from the public predictions:
            // each entry's term of the profiled LOO log-likelihood, summed
            // over the weights (module docs), and sqrt(M) times their
            // sample standard deviation.
            let p = loo_predictions(&envs, &means, &vars, sel.peak_alpha, 1e-10).unwrap();
            let m = envs.len();
            let terms: Vec<f64> = (0..m)
                .map(|i| {
                    (0..4)
                        .map(|n| {
                            let (r, v, s2) = (means[i][n] - p.mean[i][n], p.var[i][n], p.scale[n]);
                            -0.5 * (2.0 * std::f64::consts::PI * s2 * v).ln()
                                - r * r / (2.0 * s2 * v)
                        })
                        .sum()
                })
                .collect();
            let total: f64 = terms.iter().sum();
            assert!((total - sel.peak_log_likelihood).abs() < 1e-8 * total.abs().max(1.0));
            let mean = total / m as f64;
            let sd = (terms.iter().map(|t| (t - mean) * (t - mean)).sum::<f64>()
                / (m as f64 - 1.0))
                .sqrt();
            let se = (m as f64).sqrt() * sd;
            assert!(
                (se - sel.std_error).abs() < 1e-8 * se,
                "{se} vs {}",
                sel.std_error
            );
            // The choice is within one standard error of the peak, and the
            // next lattice point below it is not.
            assert!(sel.alpha < sel.peak_alpha, "{sel:?}");
            assert!(sel.loo_log_likelihood >= sel.peak_log_likelihood - sel.std_error);
            let below = sel.alpha * 10f64.powf(-1.0 / 16.0);
            let lb = loo_log_likelihood(&envs, &means, &vars, below, 1e-10).unwrap();
            assert!(lb < sel.peak_log_likelihood - sel.std_error, "{lb}");
        }
    }

    #[test]
    fn auto_recovers_alpha_whatever_the_amplitude_of_the_means() {
        // The kernel has amplitude 1; means 30 times larger than a unit GP
        // sample with tiny stored variances (as the loop stores them) make
        // every predictive variance far too small. The profiled score does
        // not care: the same alpha within a factor 2.
        for (seed, e, alpha) in [(30, 2, 0.05), (31, 4, 0.02)] {
            let (envs, means, _) = gp_sample(seed, 150, e, 6, alpha, 1e-4);
            let big: Table = means
                .iter()
                .map(|r| r.iter().map(|v| 30.0 * (v - 3.0)).collect())
                .collect();
            let vars = vec![vec![1e-6; 6]; 150];
            // The score's peak (the rule after it is tested above).
            let sel = select_alpha(&envs, &big, &vars, 1e-10, &best_rule()).unwrap();
            let ratio = sel.alpha / alpha;
            assert!(
                (0.5..=2.0).contains(&ratio),
                "true alpha {alpha}, chosen {} (tried {:?})",
                sel.alpha,
                sel.tried
            );
            let p = loo_predictions(&envs, &big, &vars, sel.alpha, 1e-10).unwrap();
            // The profiled scale is far above 1 (the variances were far too
            // small) and the same for the unscaled data is about 1.
            for s2 in &p.scale {
                assert!(*s2 > 100.0, "{s2}");
            }
            let (_, unit, unit_vars) = gp_sample(seed, 150, e, 6, alpha, 1e-4);
            let q = loo_predictions(&envs, &unit, &unit_vars, alpha, 1e-10).unwrap();
            for s2 in &q.scale {
                assert!((0.5..2.0).contains(s2), "{s2}");
            }
        }
    }

    #[test]
    fn a_subsampled_coarse_scan_is_refined_on_all_entries() {
        let (envs, means, vars) = gp_sample(20, 240, 2, 4, 0.2, 1e-4);
        let full = select_alpha(&envs, &means, &vars, 1e-10, &AlphaGrid::default()).unwrap();
        let grid = AlphaGrid {
            coarse_max_entries: 60,
            ..AlphaGrid::default()
        };
        let sub = select_alpha(&envs, &means, &vars, 1e-10, &grid).unwrap();
        assert_eq!(full.coarse_entries, 240);
        assert!(full.coarse.is_empty());
        assert_eq!(sub.coarse_entries, 60);
        assert!(!sub.coarse.is_empty());
        assert_eq!(sub.alpha, full.alpha);
        assert_eq!(sub.loo_log_likelihood, full.loo_log_likelihood);
        let r = sub.alpha / 0.2;
        assert!((0.5..=2.0).contains(&r), "{}", sub.alpha);
    }

    #[test]
    fn the_choice_does_not_depend_on_the_thread_count() {
        let (envs, means, vars) = gp_sample(30, 120, 3, 8, 0.1, 1e-3);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| select_alpha(&envs, &means, &vars, 1e-10, &AlphaGrid::default()))
                .unwrap()
        };
        let (a, b) = (run(1), run(3));
        assert_eq!(a, b);
    }

    #[test]
    fn bad_input_is_an_error_naming_the_field() {
        let (envs, means, vars) = smooth(5, 10, 2, 2);
        let g = AlphaGrid::default();
        let field = |e: Error| match e {
            Error::Invalid { field, .. } => field,
            other => panic!("expected an Invalid error, got {other}"),
        };
        let e = select_alpha(&envs[..1], &means[..1], &vars[..1], 1e-10, &g).unwrap_err();
        assert!(e.to_string().contains("at least 2"), "{e}");
        assert_eq!(field(e), "envs");
        assert_eq!(
            field(select_alpha(&envs, &means[..9], &vars, 1e-10, &g).unwrap_err()),
            "means"
        );
        let mut neg = vars.clone();
        neg[3][1] = -1.0;
        assert_eq!(
            field(select_alpha(&envs, &means, &neg, 1e-10, &g).unwrap_err()),
            "vars"
        );
        let mut nan = means.clone();
        nan[2][0] = f64::NAN;
        assert_eq!(
            field(select_alpha(&envs, &nan, &vars, 1e-10, &g).unwrap_err()),
            "means"
        );
        assert_eq!(
            field(select_alpha(&envs, &means, &vars, -1.0, &g).unwrap_err()),
            "var_floor"
        );
        assert_eq!(
            field(loo_log_likelihood(&envs, &means, &vars, 0.0, 1e-10).unwrap_err()),
            "alpha"
        );
        let bad = AlphaGrid {
            decades: Some([2, -2]),
            ..AlphaGrid::default()
        };
        assert_eq!(
            field(select_alpha(&envs, &means, &vars, 1e-10, &bad).unwrap_err()),
            "grid.decades"
        );
        let bad = AlphaGrid {
            refine_levels: 3,
            ..AlphaGrid::default()
        };
        assert_eq!(
            field(select_alpha(&envs, &means, &vars, 1e-10, &bad).unwrap_err()),
            "grid.refine_levels"
        );
        let bad = KernelSelection {
            min_entries: 1,
            ..KernelSelection::default()
        };
        assert_eq!(field(bad.validate().unwrap_err()), "min_entries");
    }

    #[test]
    fn alpha_settings_parse_and_serialize() {
        assert_eq!(AlphaSetting::parse("auto").unwrap(), AlphaSetting::Auto);
        assert_eq!(
            AlphaSetting::parse(" 1e-3 ").unwrap(),
            AlphaSetting::Fixed(1e-3)
        );
        for bad in ["0", "-1", "nan", "inf", "automatic", ""] {
            let e = AlphaSetting::parse(bad).unwrap_err();
            assert!(
                matches!(&e, Error::Invalid { field, .. } if field == "alpha"),
                "{bad}: {e}"
            );
        }
        assert_eq!(
            serde_json::to_string(&AlphaSetting::Auto).unwrap(),
            "\"auto\""
        );
        assert_eq!(
            serde_json::to_string(&AlphaSetting::Fixed(0.5)).unwrap(),
            "0.5"
        );
        let a: AlphaSetting = serde_json::from_str("2").unwrap();
        assert_eq!(a, AlphaSetting::Fixed(2.0));
        let a: AlphaSetting = serde_json::from_str("\"auto\"").unwrap();
        assert_eq!(a, AlphaSetting::Auto);
        let e = serde_json::from_str::<AlphaSetting>("\"fast\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("auto") && e.contains("fast"), "{e}");
        let e = serde_json::from_str::<AlphaSetting>("-3")
            .unwrap_err()
            .to_string();
        assert!(e.contains("positive"), "{e}");
        assert_eq!(AlphaSetting::Auto.split(1.0).0, 1.0);
        assert!(AlphaSetting::Auto.split(1.0).1.is_some());
        assert_eq!(AlphaSetting::Fixed(0.1).split(1.0), (0.1, None));
    }

    #[test]
    fn the_tracker_chooses_per_mode_and_refits_every_k_additions() {
        // Two modes with different length scales: mode 1's means vary 10x
        // faster (in environment units) than mode 0's.
        let (e0, m0, v0) = gp_sample(40, 80, 2, 3, 0.02, 1e-4);
        let (e1, m1, v1) = gp_sample(41, 80, 2, 3, 2.0, 1e-4);
        let mut envs = e0.clone();
        envs.extend(e1.iter().cloned());
        let mut means = m0.clone();
        means.extend(m1.iter().cloned());
        let mut vars = v0.clone();
        vars.extend(v1.iter().cloned());
        let modes: Vec<Mode> = (0..160).map(|i| Mode((i >= 80) as u32)).collect();
        // The LOO peak itself: the re-choice below then moves alpha, so the
        // mode is refitted (the smoothest-within-one-error choice of 70
        // entries stays put on 75, and the mode then keeps its incremental
        // factors).
        let settings = KernelSelection {
            every: 5,
            grid: best_rule(),
            ..KernelSelection::default()
        };
        let cfg = GpConfig::default();
        let obstacles = vec!["o".to_string()];
        let (mut map, mut tracker) = KernelTracker::fit(
            &settings,
            cfg,
            obstacles.clone(),
            envs[..150].to_vec(),
            means[..150].to_vec(),
            vars[..150].to_vec(),
            modes[..150].to_vec(),
        )
        .unwrap();
        let a0 = map.get(Mode(0)).unwrap().config().alpha;
        let a1 = map.get(Mode(1)).unwrap().config().alpha;
        assert!((0.01..=0.04).contains(&a0), "{a0}");
        assert!((1.0..=4.0).contains(&a1), "{a1}");
        assert_eq!(tracker.history().len(), 2);
        // Each mode's choice equals select_alpha on its entries alone.
        let s1 =
            select_alpha(&e1[..70], &m1[..70], &v1[..70], cfg.var_floor, &best_rule()).unwrap();
        assert_eq!(s1.alpha, a1);
        // Inference made before a refit ...
        let env = vec![4.0, 5.0];
        let mut stale = map.infer(&env).unwrap();
        // Five additions to mode 1 trigger its re-choice (and no other).
        for i in 150..155 {
            map.add(modes[i], envs[i].clone(), means[i].clone(), vars[i].clone())
                .unwrap();
            tracker.changed(&mut map, modes[i], i).unwrap();
        }
        assert_eq!(tracker.history().len(), 3);
        let rec = &tracker.history()[2];
        assert_eq!(
            (rec.mode.as_str(), rec.iteration, rec.entries),
            ("o:left", Some(154), 75)
        );
        assert_eq!(rec.previous, Some(a1));
        let now = map.get(Mode(1)).unwrap().config().alpha;
        assert_eq!(now, rec.alpha);
        // The refitted mode equals a fresh fit with the new alpha.
        let fresh = Mapping::fit(
            GpConfig { alpha: now, ..cfg },
            e1[..75].to_vec(),
            m1[..75].to_vec(),
            v1[..75].to_vec(),
        )
        .unwrap();
        let g = map.get(Mode(1)).unwrap();
        assert_eq!(g.envs(), fresh.envs());
        assert_eq!(g.query(&env).unwrap(), fresh.query(&env).unwrap());
        // ... is brought up to date: bit-identical to a fresh inference.
        map.update_inference(&mut stale).unwrap();
        let new = map.infer(&env).unwrap();
        for ((ma, a), (mb, b)) in stale.modes.iter().zip(&new.modes) {
            assert_eq!(ma, mb);
            assert_eq!(a.mean, b.mean);
            assert_eq!(a.var, b.var);
        }
        let rep = tracker.report(&map);
        assert_eq!(rep.alpha_chosen.len(), 2);
        // Bit 0 set: obstacle 0 passed on the left.
        assert_eq!(rep.alpha_chosen["o:left"], now);
        assert_eq!(rep.alpha_chosen["o:right"], a0);
        // The report round-trips through JSON.
        let j = serde_json::to_string(&rep).unwrap();
        let back: proguide::mapping::KernelReport = serde_json::from_str(&j).unwrap();
        assert_eq!(back, rep);
    }

    #[test]
    fn small_modes_start_from_the_largest_modes_alpha() {
        let (envs, means, vars) = gp_sample(50, 40, 2, 2, 0.3, 1e-4);
        let mut modes = vec![Mode(0); 40];
        for m in modes.iter_mut().take(4) {
            *m = Mode(1);
        }
        let cfg = GpConfig {
            alpha: 123.0,
            var_floor: 1e-10,
        };
        let (map, tracker) = KernelTracker::fit(
            &KernelSelection::default(),
            cfg,
            vec!["o".into()],
            envs,
            means,
            vars,
            modes,
        )
        .unwrap();
        let big = map.get(Mode(0)).unwrap().config().alpha;
        assert_ne!(big, 123.0);
        assert_eq!(map.get(Mode(1)).unwrap().config().alpha, big);
        assert_eq!(map.config().alpha, big);
        assert_eq!(tracker.history().len(), 1);
        // Without any mode large enough the configured alpha stays.
        let (envs, means, vars) = gp_sample(51, 5, 2, 2, 0.3, 1e-4);
        let (map, tracker) = KernelTracker::fit(
            &KernelSelection::default(),
            cfg,
            Vec::new(),
            envs,
            means,
            vars,
            vec![Mode::SINGLE; 5],
        )
        .unwrap();
        assert_eq!(map.as_single().unwrap().config().alpha, 123.0);
        assert!(tracker.history().is_empty());
        let _: &ModalMapping = &map;
    }

    mod in_the_loop {
        use super::*;
        use proguide::selfimprove::{
            run_loop, run_refine_loop, LoopConfig, LoopResult, NoLoopObserver, Task,
        };
        use proguide::tasks::particle::{particle_initial_dataset, ParticleTask};
        use proguide::trainer::particle::loop_config;

        fn auto(every: usize, iterations: usize) -> LoopConfig {
            LoopConfig {
                held_out: 10,
                auto_alpha: Some(KernelSelection {
                    every,
                    ..KernelSelection::default()
                }),
                ..loop_config(2, iterations)
            }
        }

        /// The final mapping answers like a fresh fit of its own entries
        /// with its own alpha: every add after a refit used factor rows of
        /// the refitted factors (a stale inference reused as a factor row
        /// would break this).
        fn consistent(r: &LoopResult) {
            let g = r.mapping.as_single().unwrap();
            let fresh = Mapping::fit(
                *g.config(),
                g.envs().to_vec(),
                g.means().to_vec(),
                g.vars().to_vec(),
            )
            .unwrap();
            for e in r.held_out_envs.iter().take(5) {
                let (m1, v1) = g.query(e).unwrap();
                let (m2, v2) = fresh.query(e).unwrap();
                for (a, b) in m1.iter().zip(&m2).chain(v1.iter().zip(&v2)) {
                    assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
                }
            }
        }

        /// Without the wall-clock fields.
        fn untimed(r: &LoopResult) -> String {
            let mut k = r.kernel.clone().unwrap();
            k.alpha_selection_seconds = 0.0;
            for h in &mut k.alpha_history {
                h.seconds = 0.0;
            }
            format!(
                "{}{}",
                serde_json::to_string(&k).unwrap(),
                serde_json::to_string(&r.records).unwrap()
            )
        }

        #[test]
        fn the_loop_chooses_at_the_start_and_every_k_additions() {
            let task = ParticleTask::default();
            let (envs, means, vars, _) = particle_initial_dataset(2, &task.fit_config()).unwrap();
            let cfg = auto(10, 40);
            let r = run_loop(
                &task,
                (envs.clone(), means.clone(), vars.clone()),
                &cfg,
                &mut NoLoopObserver,
            )
            .unwrap();
            let k = r.kernel.clone().unwrap();
            // At the start: select_alpha on the initial entries.
            let first = select_alpha(
                &envs,
                &means,
                &vars,
                cfg.gp.var_floor,
                &AlphaGrid::default(),
            )
            .unwrap();
            assert_eq!(k.alpha_history[0].iteration, None);
            assert_eq!(k.alpha_history[0].entries, envs.len());
            assert_eq!(k.alpha_history[0].alpha, first.alpha);
            assert_eq!(r.baseline.as_single().unwrap().config().alpha, first.alpha);
            // Then after the 10th, 20th, ... solved environment.
            let solved: Vec<usize> = r
                .records
                .iter()
                .filter(|x| x.solved)
                .map(|x| x.index)
                .collect();
            let due: Vec<Option<usize>> = solved
                .iter()
                .skip(9)
                .step_by(10)
                .map(|&i| Some(i))
                .collect();
            assert!(due.len() >= 3, "{} solved", solved.len());
            let at: Vec<Option<usize>> = k.alpha_history[1..].iter().map(|h| h.iteration).collect();
            assert_eq!(at, due);
            for (j, h) in k.alpha_history[1..].iter().enumerate() {
                assert_eq!(h.entries, envs.len() + 10 * (j + 1));
                assert_eq!(h.previous, Some(k.alpha_history[j].alpha));
            }
            let last = k.alpha_history.last().unwrap().alpha;
            assert_eq!(k.alpha_chosen["single"], last);
            assert_eq!(r.mapping.as_single().unwrap().config().alpha, last);
            consistent(&r);
            // Same result with one thread, and with a batch of 4 still consistent.
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap()
                .install(|| {
                    run_loop(
                        &task,
                        (envs.clone(), means.clone(), vars.clone()),
                        &cfg,
                        &mut NoLoopObserver,
                    )
                })
                .unwrap();
            assert_eq!(untimed(&one), untimed(&r));
            let batched = LoopConfig {
                batch: 4,
                ..cfg.clone()
            };
            let b = run_loop(&task, (envs, means, vars), &batched, &mut NoLoopObserver).unwrap();
            assert!(b.kernel.as_ref().unwrap().alpha_history.len() >= 3);
            consistent(&b);
        }

        #[test]
        fn the_refine_loop_rechooses_after_k_replacements() {
            let task = ParticleTask::default();
            let (envs, means, vars, _) = particle_initial_dataset(0, &task.fit_config()).unwrap();
            let r = run_refine_loop(
                &task,
                (envs, means, vars),
                &auto(8, 30),
                &mut NoLoopObserver,
            )
            .unwrap();
            let k = r.kernel.clone().unwrap();
            let solved: Vec<Option<usize>> = r
                .records
                .iter()
                .filter(|x| x.solved)
                .map(|x| Some(x.index))
                .skip(7)
                .step_by(8)
                .collect();
            assert!(!solved.is_empty());
            let at: Vec<Option<usize>> = k.alpha_history[1..].iter().map(|h| h.iteration).collect();
            assert_eq!(at, solved);
            assert!(k.alpha_history.iter().all(|h| h.entries == 30));
            consistent(&r);
            let _ = task.name();
        }

        #[test]
        fn a_fixed_alpha_reports_nothing() {
            let task = ParticleTask::default();
            let (envs, means, vars, _) = particle_initial_dataset(2, &task.fit_config()).unwrap();
            let cfg = LoopConfig {
                held_out: 5,
                ..loop_config(2, 3)
            };
            let r = run_loop(&task, (envs, means, vars), &cfg, &mut NoLoopObserver).unwrap();
            assert!(r.kernel.is_none());
            assert_eq!(r.mapping.as_single().unwrap().config().alpha, 1e-3);
            // A bad setting is an error naming the field.
            let bad = LoopConfig {
                auto_alpha: Some(KernelSelection {
                    min_entries: 0,
                    ..KernelSelection::default()
                }),
                ..cfg
            };
            let (envs, means, vars, _) = particle_initial_dataset(2, &task.fit_config()).unwrap();
            let e = run_loop(&task, (envs, means, vars), &bad, &mut NoLoopObserver).unwrap_err();
            assert!(
                matches!(&e, Error::Invalid { field, .. } if field == "min_entries"),
                "{e}"
            );
        }
    }
}
