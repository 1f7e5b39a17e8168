//! Self-improvement loop (docs/math.md) and the particle experiment (docs/tasks.md):
//! small runs only (the dev profile runs these).

use proguide::promp::Demo;
use proguide::selfimprove::{
    run_loop, running_mean, EnvRecord, LoopConfig, Metrics, NoLoopObserver, Task,
};
use proguide::tasks::particle::{
    particle_initial_dataset, particle_metrics, ParticleEnv, ParticleTask, StartLayout, START,
};
use proguide::trainer::particle::{
    dataset_statistics, loop_config, run_config, run_with_dataset, ParticleSummary,
};
use proguide::trainer::UserData;

/// A dataset as a user brings it (no merges, no variance floor).
fn user_data<'a>(set: &'a [(Vec<f64>, Vec<Demo>)], source: &'a str) -> UserData<'a> {
    UserData {
        set,
        source,
        merged_entries: 0,
        init_var: None,
    }
}

fn small(seed: u64, iterations: usize) -> LoopConfig {
    LoopConfig {
        held_out: 20,
        ..loop_config(seed, iterations)
    }
}

/// Summary without the timing fields (not deterministic).
fn untimed(s: &ParticleSummary) -> ParticleSummary {
    let mut s = s.clone();
    s.seconds = 0.0;
    s.timing = Default::default();
    s
}

#[test]
fn smoke_run_summary_structure_and_dataset_growth() {
    let task = ParticleTask::default();
    let (envs, _, _, _) = particle_initial_dataset(3, &task.fit_config()).unwrap();
    let mut seen = Vec::new();
    let mut obs = |rec: &EnvRecord, done: usize, total: usize| {
        assert_eq!(total, 20);
        assert_eq!(rec.index + 1, done);
        seen.push(rec.clone());
    };
    let out = run_config(task, &small(3, 20), &mut obs).unwrap();
    let s = &out.summary;
    assert_eq!(s.iterations, 20);
    assert_eq!(s.solved + s.unsolved, 20);
    assert_eq!(s.held_out, 20);
    assert_eq!(s.objective, "walls");
    let r = &out.result;
    assert_eq!(r.records.len(), 20);
    assert_eq!(seen, r.records);
    assert_eq!(r.solved, r.records.iter().filter(|x| x.solved).count());
    // The dataset grows by exactly the solved environments, in order.
    assert_eq!(r.mapping.len(), envs.len() + s.solved);
    assert_eq!(s.dataset_size, r.mapping.len());
    let mut size = envs.len();
    let mut added = Vec::new();
    for rec in &r.records {
        size += rec.solved as usize;
        assert_eq!(rec.dataset_size, size);
        assert!(rec.pro_iterations >= 1 && rec.pro_iterations <= 200);
        if rec.solved {
            added.push(rec.env.clone());
            assert!(task_solved(&rec.optimized));
        }
    }
    assert_eq!(
        &r.mapping.as_single().unwrap().envs()[envs.len()..],
        &added[..]
    );
    // PRO solves most environments even this early.
    assert!(s.solved >= 15, "solved {}", s.solved);
    assert!((0.3..=0.7).contains(&s.demo_clip_fraction));
    assert_eq!(out.demos.len(), 30);

    // The summary.json keys.
    let v = serde_json::to_value(s).unwrap();
    for k in [
        "iterations",
        "seconds",
        "solved",
        "unsolved",
        "gpr_pro",
        "gpr_only",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    for m in ["gpr_pro", "gpr_only"] {
        let block = v[m].as_object().unwrap();
        let mut keys: Vec<&str> = block.keys().map(|k| k.as_str()).collect();
        keys.sort();
        assert_eq!(
            keys,
            [
                "clearance_mean",
                "clearance_min",
                "collision_rate",
                "end_error",
                "start_error",
                "success_rate"
            ]
        );
        for (k, x) in block {
            assert!(x.as_f64().unwrap().is_finite(), "{m}.{k}");
        }
    }
    assert!(v["seed"].is_u64() && v["jitter_events"].is_u64());
}

fn task_solved(m: &Metrics) -> bool {
    ParticleTask::default().solved(m)
}

#[test]
fn same_seed_same_result_with_one_and_two_threads() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                run_config(ParticleTask::default(), &small(5, 12), &mut NoLoopObserver).unwrap()
            })
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(untimed(&a.summary), untimed(&b.summary));
    let (ra, rb) = (&a.result, &b.result);
    assert_eq!(
        ra.mapping.as_single().unwrap().envs(),
        rb.mapping.as_single().unwrap().envs()
    );
    assert_eq!(
        ra.mapping.as_single().unwrap().means(),
        rb.mapping.as_single().unwrap().means()
    );
    assert_eq!(
        ra.mapping.as_single().unwrap().vars(),
        rb.mapping.as_single().unwrap().vars()
    );
    // Records (NaN-safe comparison through JSON) and held-out metrics.
    assert_eq!(
        serde_json::to_string(&ra.records).unwrap(),
        serde_json::to_string(&rb.records).unwrap()
    );
    assert_eq!(ra.held_out_gpr_pro, rb.held_out_gpr_pro);
    assert_eq!(ra.held_out_gpr_only, rb.held_out_gpr_only);
    assert_eq!(ra.held_out_envs, rb.held_out_envs);
}

#[test]
fn gpr_only_baseline_keeps_the_demonstrations() {
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(1, &task.fit_config()).unwrap();
    let cfg = small(1, 6);
    let r = run_loop(
        &task,
        (envs.clone(), means.clone(), vars.clone()),
        &cfg,
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(r.baseline.as_single().unwrap().envs(), &envs[..]);
    assert_eq!(r.baseline.as_single().unwrap().means(), &means[..]);
    let floored: Vec<Vec<f64>> = vars
        .iter()
        .map(|v| v.iter().map(|x| x.max(cfg.gp.var_floor)).collect())
        .collect();
    assert_eq!(r.baseline.as_single().unwrap().vars(), &floored[..]);
    // Its per-environment metrics are those of its own mean inference.
    let shape = task.shape();
    let phi = shape.basis.design(shape.steps);
    for rec in &r.records {
        let w = r
            .baseline
            .as_single()
            .unwrap()
            .query_mean(&rec.env)
            .unwrap();
        let traj = proguide::promp::trajectory_from_design(&phi, shape.steps, 10, 2, &w);
        assert_eq!(rec.gpr_only, task.metrics(&rec.env, &traj));
    }
    // The held-out set is shared and comes from the fixed held-out seed.
    assert_eq!(r.held_out_envs.len(), 20);
    let first = task.sample_env(&mut proguide::rng::stream(12345, "held-out", 0));
    assert_eq!(r.held_out_envs[0], first);
    // A second run with another loop seed sees the same held-out set.
    let r2 = run_loop(
        &task,
        (envs, means, vars),
        &small(2, 1),
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(r.held_out_envs, r2.held_out_envs);
    assert_eq!(r.held_out_gpr_only, r2.held_out_gpr_only);
}

#[test]
fn metrics_by_hand() {
    // Wall x in [4, 6], hole y in (4, 6), goal (8, 2).
    let env = ParticleEnv::fixed(5.0, 5.0, 8.0, 2.0);
    let traj = [START[0], START[1], 5.0, 5.0, 8.0, 2.0];
    let m = particle_metrics(&env, &traj);
    assert_eq!(m.start_error, 0.0);
    assert_eq!(m.end_error, 0.0);
    // sd: start (0.5, 5) -> corner (4, 4): sqrt(3.5^2 + 1); hole center: 1;
    // goal (8, 2): right of the wall, below the hole: 8 - 6 = 2.
    assert_eq!(m.clearance, 1.0);
    let task = ParticleTask::default();
    assert_eq!(task.metrics(&env.to_vec(), &traj), m);
    assert!(task.solved(&m));
    // Off by (0.3, 0.4) at the start, (0, -0.05) at the end, through the wall.
    let traj = [0.8, 5.4, 5.0, 7.5, 8.0, 1.95];
    let m = task.metrics(&env.to_vec(), &traj);
    assert!((m.start_error - 0.5).abs() < 1e-12);
    assert!((m.end_error - 0.05).abs() < 1e-12);
    assert!((m.clearance + 1.5).abs() < 1e-12);
    assert!(!task.solved(&m));
    assert!(task.solved(&Metrics {
        start_error: 0.1,
        end_error: 0.1,
        clearance: 0.0,
        ..Metrics::default()
    }));
    assert!(!task.solved(&Metrics {
        start_error: 0.05,
        end_error: 0.1000001,
        clearance: 1.0,
        ..Metrics::default()
    }));
    assert!(!task.solved(&Metrics {
        start_error: f64::NAN,
        end_error: 0.0,
        clearance: 1.0,
        ..Metrics::default()
    }));
    // Objectives: start, walls, end (or via(hole center)).
    let names: Vec<String> = task
        .objectives(&env.to_vec())
        .unwrap()
        .into_iter()
        .map(|o| o.name)
        .collect();
    assert_eq!(names, ["start", "walls", "end"]);
    let hc = ParticleTask {
        objective: proguide::tasks::particle::ParticleObjective::HoleCenter,
        ..ParticleTask::default()
    };
    let names: Vec<String> = hc
        .objectives(&env.to_vec())
        .unwrap()
        .into_iter()
        .map(|o| o.name)
        .collect();
    assert_eq!(names, ["start", "via", "end"]);
    assert_eq!(running_mean(&[2.0, 4.0, 6.0], 2), vec![2.0, 3.0, 5.0]);
}

fn user_set() -> Vec<(Vec<f64>, Vec<Demo>)> {
    let set = proguide::tasks::particle::particle_demonstrations(
        &mut proguide::rng::stream(9, "user", 0),
        4,
        2,
    );
    set.iter()
        .map(|(e, ds)| {
            (
                e.to_vec(),
                ds.iter().map(|d| Demo::from_points2(d)).collect(),
            )
        })
        .collect()
}

#[test]
fn user_dataset_with_wrong_environment_length_is_a_clear_error() {
    let fit = ParticleTask::default().fit_config();
    let mut set = user_set();
    let (envs, means, vars) = dataset_statistics(&set, &fit, StartLayout::Fixed).unwrap();
    assert_eq!((envs.len(), means[0].len(), vars[0].len()), (4, 20, 20));
    set[2].0.pop();
    let e = dataset_statistics(&set, &fit, StartLayout::Fixed)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("environments[2].env") && e.contains("4 values") && e.contains("got 3"),
        "{e}"
    );
    let e = run_with_dataset(
        ParticleTask::default(),
        user_data(&set, "user.json"),
        &small(0, 1),
        &mut NoLoopObserver,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("environments[2].env"), "{e}");
    // A 3-DoF demonstration.
    let mut set = user_set();
    set[1].1[0] = Demo::from_rows(&[vec![0.0; 3], vec![1.0; 3]]).unwrap();
    let e = dataset_statistics(&set, &fit, StartLayout::Fixed)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("environments[1].demos[0]") && e.contains("2 DoFs"),
        "{e}"
    );
    // run_loop itself checks the initial dataset against the task.
    let (mut envs, means, vars) =
        dataset_statistics(&user_set(), &fit, StartLayout::Fixed).unwrap();
    envs[0].push(1.0);
    let e = run_loop(
        &ParticleTask::default(),
        (envs, means, vars),
        &small(0, 1),
        &mut NoLoopObserver,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("init.envs[0]") && e.contains("5 values"), "{e}");
}

#[test]
fn bad_task_settings_are_clear_errors() {
    let bad = |t: ParticleTask| {
        run_config(t, &small(0, 1), &mut NoLoopObserver)
            .unwrap_err()
            .to_string()
    };
    let d = ParticleTask::default;
    let with = |f: fn(&mut ParticleTask)| {
        let mut t = d();
        f(&mut t);
        t
    };
    assert!(bad(with(|t| t.fit.steps = 1)).starts_with("steps"));
    assert!(bad(with(|t| t.fit.basis = 1)).starts_with("basis.n"));
    assert!(bad(with(|t| t.pro.beta = -1.0)).starts_with("beta"));
    assert!(bad(with(|t| t.pro.samples = 0)).starts_with("samples"));
    assert!(bad(ParticleTask {
        tolerance: f64::NAN,
        ..d()
    })
    .starts_with("tolerance"));
    let e = run_config(
        d(),
        &LoopConfig {
            held_out: 0,
            ..small(0, 1)
        },
        &mut NoLoopObserver,
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("held_out"), "{e}");
}

#[test]
fn user_dataset_runs() {
    let out = run_with_dataset(
        ParticleTask::default(),
        user_data(&user_set(), "user.json"),
        &small(0, 3),
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(out.summary.solved + out.summary.unsolved, 3);
    assert_eq!(out.result.baseline.len(), 4);
    assert_eq!(out.demos.len(), 4);
    assert_eq!(out.summary.data.source, "user.json");
    assert_eq!(out.summary.data.environments, 4);
    assert_eq!(out.summary.data.demonstrations, 8);
}

/// A free-start user dataset: the same demonstrations with the start
/// prepended to each environment vector.
fn user_set_free() -> Vec<(Vec<f64>, Vec<Demo>)> {
    user_set()
        .into_iter()
        .map(|(e, ds)| {
            let mut v = START.to_vec();
            v.extend(e);
            (v, ds)
        })
        .collect()
}

#[test]
fn free_start_datasets_have_six_values_and_fixed_ones_four() {
    let fixed = ParticleTask::default();
    let free = ParticleTask {
        start: StartLayout::Free,
        ..ParticleTask::default()
    };
    let fit = fixed.fit_config();
    // Six values with a free start: accepted, and the mapping has E = 6.
    let out = run_with_dataset(
        free.clone(),
        user_data(&user_set_free(), "free.json"),
        &small(0, 2),
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(out.result.baseline.env_dim(), 6);
    assert_eq!(out.summary.start, "free");
    assert_eq!(out.summary.env_names, ["xs", "ys", "xc", "yc", "xg", "yg"]);
    assert!(out.result.held_out_envs.iter().all(|e| e.len() == 6));
    // Six values with the fixed layout: an error that names the other layout.
    let e = dataset_statistics(&user_set_free(), &fit, StartLayout::Fixed)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("environments[0].env") && e.contains("got 6") && e.contains("free start"),
        "{e}"
    );
    // Four values with a free start: an error listing the six names.
    let e = dataset_statistics(&user_set(), &fit, StartLayout::Free)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("xs, ys, xc, yc, xg, yg") && e.contains("got 4"),
        "{e}"
    );
}

#[test]
fn free_start_environments_follow_the_authors_ranges() {
    let task = ParticleTask {
        start: StartLayout::Free,
        ..ParticleTask::default()
    };
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for i in 0..5000 {
        let e = task.sample_env(&mut proguide::rng::stream(3, "env", i));
        assert_eq!(e.len(), 6);
        let (xs, ys, xc, yc, xg, yg) = (e[0], e[1], e[2], e[3], e[4], e[5]);
        assert!((0.0..=xc - 1.5).contains(&xs), "{e:?}");
        assert!((0.0..=10.0).contains(&ys), "{e:?}");
        assert!(
            (2.0..=8.0).contains(&xc) && (1.0..=9.0).contains(&yc),
            "{e:?}"
        );
        assert!(
            xg >= xc + 1.5 && xg <= 10.0 && (0.0..=10.0).contains(&yg),
            "{e:?}"
        );
        // xs is uniform on [0, xc - 1.5]: its relative position spans (0, 1).
        let u = xs / (xc - 1.5);
        lo[0] = lo[0].min(u);
        hi[0] = hi[0].max(u);
        lo[1] = lo[1].min(ys);
        hi[1] = hi[1].max(ys);
    }
    assert!(lo[0] < 0.01 && hi[0] > 0.99 && lo[1] < 0.01 && hi[1] > 9.99);
    // The start objective and the success test use the environment's start.
    let env = [1.0, 8.0, 5.0, 5.0, 8.0, 2.0];
    let objs = task.objectives(&env).unwrap();
    assert_eq!(
        objs[0].kind,
        proguide::objective::Kind::Start {
            point: vec![1.0, 8.0]
        }
    );
    let traj = [1.0, 8.0, 5.0, 5.0, 8.0, 2.0];
    let m = task.metrics(&env, &traj);
    assert_eq!(m.start_error, 0.0);
    let traj = [0.5, 5.0, 5.0, 5.0, 8.0, 2.0];
    let m = task.metrics(&env, &traj);
    assert!((m.start_error - 0.5f64.hypot(3.0)).abs() < 1e-12);
    assert!(!task.solved(&m));
}

#[test]
fn free_start_demonstrations_start_at_the_environments_start_and_clip() {
    let set = proguide::tasks::particle::particle_demonstrations_layout(
        &mut proguide::rng::stream(0, "particle-demos", 0),
        30,
        3,
        StartLayout::Free,
    );
    let mut clipped = 0;
    for (env, ds) in &set {
        for d in ds {
            let s = d[0];
            assert!(
                (s[0] - env.start[0]).hypot(s[1] - env.start[1]) < 0.5,
                "{s:?} {env:?}"
            );
            clipped += (env.wall().min_signed_distance_points(d) < 0.0) as usize;
        }
    }
    let f = clipped as f64 / 90.0;
    assert!((0.3..=0.8).contains(&f), "clip fraction {f}");
}

/// An iteration of the loop whose PRO result inflated some variance, replayed
/// by hand: the stored variances of the solved environment are PRO's final
/// variances capped at the GP's inferred ones (and, with
/// `StoredVariance::Pro`, PRO's own).
#[test]
fn stored_variances_are_capped_at_the_inferred_ones() {
    use proguide::gaussian::{Covariance, Gaussian};
    use proguide::objective::TrajectoryCost;
    use proguide::optimizer::{optimize, Algo, NoObserver};
    use proguide::selfimprove::StoredVariance;
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(0, &task.fit_config()).unwrap();
    let init = || (envs.clone(), means.clone(), vars.clone());
    let run = |iterations: usize, mode: StoredVariance| {
        let cfg = LoopConfig {
            stored_variance: mode,
            ..small(0, iterations)
        };
        run_loop(&task, init(), &cfg, &mut NoLoopObserver).unwrap()
    };
    let full = run(60, StoredVariance::CapAtInferred);
    let rec = full
        .records
        .iter()
        .find(|r| r.capped_weights > 0)
        .expect("some environment of the first 60 has an inflated variance");
    let i = rec.index;
    // The mapping as it was before iteration i, and the iteration replayed.
    let before = run(i, StoredVariance::CapAtInferred);
    let inf = before.mapping.as_single().unwrap().infer(&rec.env).unwrap();
    let shape = task.shape();
    let cost = TrajectoryCost::new(
        &shape.basis,
        shape.steps,
        shape.dofs,
        task.objectives(&rec.env).unwrap(),
    )
    .unwrap();
    let start = Gaussian::new(inf.mean.clone(), Covariance::Diag(inf.var.clone())).unwrap();
    let mut optim = task.optim_config();
    optim.trace_mean = false;
    let res = optimize(
        &cost,
        &start,
        Algo::Pro,
        &optim,
        &mut proguide::rng::stream(0, "pro", i as u64),
        &mut NoObserver,
    )
    .unwrap();
    let pro_var = res.distribution.variances();
    let floor = small(0, 1).gp.var_floor;
    let inflated = pro_var.iter().zip(&inf.var).filter(|(p, v)| p > v).count();
    assert_eq!(inflated, rec.capped_weights);
    let row = before.mapping.len();
    assert_eq!(
        full.mapping.as_single().unwrap().means()[row],
        res.distribution.mean
    );
    let want: Vec<f64> = pro_var
        .iter()
        .zip(&inf.var)
        .map(|(p, v)| p.min(*v).max(floor))
        .collect();
    assert_eq!(full.mapping.as_single().unwrap().vars()[row], want);
    // Without the cap the inflated variance is stored as it is.
    let raw = run(i + 1, StoredVariance::Pro);
    let want: Vec<f64> = pro_var.iter().map(|p| p.max(floor)).collect();
    assert_eq!(raw.mapping.as_single().unwrap().vars()[row], want);
    assert!(raw.mapping.as_single().unwrap().vars()[row]
        .iter()
        .zip(&inf.var)
        .any(|(s, v)| s > v));
}

/// The refinement loop (the arm's, paper §5.3) on the particle task's
/// initial dataset: one inference per stored environment in a seeded order,
/// solved results replace their entries, the dataset size never changes, and
/// the first step replayed by hand gives the stored entry.
#[test]
fn refine_loop_replaces_entries_in_a_seeded_order() {
    use proguide::gaussian::{Covariance, Gaussian};
    use proguide::objective::TrajectoryCost;
    use proguide::optimizer::{optimize, Algo, NoObserver};
    use proguide::selfimprove::run_refine_loop;
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(0, &task.fit_config()).unwrap();
    let cfg = small(0, 30);
    let out = run_refine_loop(
        &task,
        (envs.clone(), means.clone(), vars.clone()),
        &cfg,
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(out.records.len(), 30);
    assert!(out.records.iter().all(|r| r.dataset_size == 30));
    // One pass visits every stored environment once.
    let mut seen: Vec<usize> = out
        .records
        .iter()
        .map(|r| envs.iter().position(|e| e == &r.env).unwrap())
        .collect();
    let first = seen[0];
    seen.sort_unstable();
    assert_eq!(seen, (0..30).collect::<Vec<_>>());
    assert!(out.solved > 0 && out.solved + out.unsolved == 30);
    // Unsolved entries keep their data; solved ones changed.
    for r in &out.records {
        let j = envs.iter().position(|e| e == &r.env).unwrap();
        if r.solved {
            assert_ne!(out.mapping.as_single().unwrap().means()[j], means[j]);
        } else {
            assert_eq!(out.mapping.as_single().unwrap().means()[j], means[j]);
            assert_eq!(out.mapping.as_single().unwrap().vars()[j], vars[j]);
        }
    }
    // Step 0 by hand: inference on the initial mapping, PRO, capped variances.
    let r0 = &out.records[0];
    let inf = out
        .baseline
        .as_single()
        .unwrap()
        .infer_stored(first)
        .unwrap();
    let shape = task.shape();
    let cost = TrajectoryCost::new(
        &shape.basis,
        shape.steps,
        shape.dofs,
        task.objectives(&r0.env).unwrap(),
    )
    .unwrap();
    let start = Gaussian::new(inf.mean.clone(), Covariance::Diag(inf.var.clone())).unwrap();
    let mut optim = task.optim_config();
    optim.trace_mean = false;
    let res = optimize(
        &cost,
        &start,
        Algo::Pro,
        &optim,
        &mut proguide::rng::stream(0, "pro", 0),
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(res.iterations, r0.pro_iterations);
    if r0.solved {
        // Later steps replace other entries; this one was written at step 0.
        assert_eq!(
            out.mapping.as_single().unwrap().means()[first],
            res.distribution.mean
        );
        let want: Vec<f64> = res
            .distribution
            .variances()
            .iter()
            .zip(&inf.var)
            .map(|(p, v)| p.min(*v).max(cfg.gp.var_floor))
            .collect();
        assert_eq!(out.mapping.as_single().unwrap().vars()[first], want);
    }
    // Same seed, one thread: the same result.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let again = pool
        .install(|| {
            run_refine_loop(
                &task,
                (envs.clone(), means.clone(), vars.clone()),
                &cfg,
                &mut NoLoopObserver,
            )
        })
        .unwrap();
    assert_eq!(
        again.mapping.as_single().unwrap().means(),
        out.mapping.as_single().unwrap().means()
    );
    assert_eq!(
        again.mapping.as_single().unwrap().vars(),
        out.mapping.as_single().unwrap().vars()
    );
    assert_eq!(again.held_out_gpr_pro, out.held_out_gpr_pro);
    // More iterations than environments: a second, different pass.
    let two = run_refine_loop(
        &task,
        (envs, means, vars),
        &small(0, 45),
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(two.records.len(), 45);
    assert_eq!(
        two.records[..30].iter().map(|r| &r.env).collect::<Vec<_>>(),
        out.records.iter().map(|r| &r.env).collect::<Vec<_>>()
    );
}

#[test]
fn a_loop_driven_step_by_step_hands_out_between_1_and_max_batch_jobs() {
    use proguide::selfimprove::{LoopState, MAX_BATCH};
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(1, &task.fit_config()).unwrap();
    let cfg = small(1, 3);
    let mut state = LoopState::new(&task as &dyn Task, (envs, means, vars), &cfg).unwrap();
    for n in [0, MAX_BATCH + 1] {
        let e = state.take_jobs(n).unwrap_err().to_string();
        assert!(
            e.starts_with("n: jobs per batch must be between 1 and"),
            "{e}"
        );
    }
    // Fewer at the end: three iterations left, five asked for.
    assert_eq!(state.take_jobs(5).unwrap().len(), 3);
}

#[test]
fn with_a_full_covariance_a_job_stores_the_conditional_variances() {
    use proguide::gaussian::{Covariance, Gaussian};
    use proguide::objective::TrajectoryCost;
    use proguide::optimizer::{optimize, Algo, NoObserver};
    use proguide::rng::stream;
    use proguide::selfimprove::{run_job, LoopState};
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(2, &task.fit_config()).unwrap();
    let mut state = LoopState::new(&task as &dyn Task, (envs, means, vars), &small(2, 4)).unwrap();
    let jobs = state.take_jobs(2).unwrap();
    let shape = task.shape();
    for (full, job) in [(false, &jobs[0]), (true, &jobs[1])] {
        let optim = proguide::optimizer::OptimConfig {
            full_covariance: full,
            max_iterations: 40,
            ..task.optim_config()
        };
        let out = run_job(&task, &optim, job).unwrap();
        // The same PRO run by hand, from the job's start and stream.
        let r = &job.runs[0];
        let cost = TrajectoryCost::new(
            &shape.basis,
            shape.steps,
            shape.dofs,
            task.objectives(&job.env).unwrap(),
        )
        .unwrap();
        let start = Gaussian::new(r.mean.clone(), Covariance::Diag(r.var.clone())).unwrap();
        let mut rng = stream(job.seed, &r.purpose, job.index as u64);
        let res = optimize(&cost, &start, Algo::Pro, &optim, &mut rng, &mut NoObserver).unwrap();
        assert_eq!(out.runs[0].mean, res.distribution.mean);
        let marginal = res.distribution.variances();
        if !full {
            // The paper's diagonal PRO: its variances, bit for bit.
            assert_eq!(out.runs[0].var, marginal);
            continue;
        }
        // Full covariance: Var(w_i | the other weights) = 1 / [Sigma^-1]_ii,
        // here from a dense Gauss-Jordan inverse of Sigma + floor I (not the
        // library's Cholesky path), and at most the marginal variances;
        // where PRO kept variance along directions no objective sees, the
        // conditional variances are far below the marginal ones.
        let w = r.mean.len();
        let mut a = res.distribution.full_cov();
        for i in 0..w {
            a[i * w + i] += optim.var_floor;
        }
        let mut inv = vec![0.0; w * w];
        for i in 0..w {
            inv[i * w + i] = 1.0;
        }
        for c in 0..w {
            let p = (c..w)
                .max_by(|&x, &y| a[x * w + c].abs().total_cmp(&a[y * w + c].abs()))
                .unwrap();
            for k in 0..w {
                a.swap(c * w + k, p * w + k);
                inv.swap(c * w + k, p * w + k);
            }
            let d = a[c * w + c];
            for k in 0..w {
                a[c * w + k] /= d;
                inv[c * w + k] /= d;
            }
            for r2 in 0..w {
                if r2 != c {
                    let f = a[r2 * w + c];
                    for k in 0..w {
                        a[r2 * w + k] -= f * a[c * w + k];
                        inv[r2 * w + k] -= f * inv[c * w + k];
                    }
                }
            }
        }
        let mut below = 0;
        for i in 0..w {
            let want = (1.0 / inv[i * w + i]).min(marginal[i]);
            let got = out.runs[0].var[i];
            assert!(
                (got - want).abs() <= 1e-6 * want + 1e-15,
                "weight {i}: {got} vs {want}"
            );
            assert!(got <= marginal[i]);
            if got < 0.5 * marginal[i] {
                below += 1;
            }
        }
        assert!(below > 0, "{:?} vs {marginal:?}", out.runs[0].var);
    }
}
