//! Self-improvement loop (SPEC §5) and the particle experiment (SPEC §8.3):
//! small runs only (the dev profile runs these).

use proguide::experiments::particle::{
    dataset_statistics, loop_config, run_config, run_with_dataset, ParticleSummary,
};
use proguide::promp::Demo;
use proguide::selfimprove::{
    run_loop, running_mean, EnvRecord, LoopConfig, Metrics, NoLoopObserver, Task,
};
use proguide::tasks::particle::{
    particle_initial_dataset, particle_metrics, ParticleEnv, ParticleTask, START,
};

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
    assert_eq!(&r.mapping.envs()[envs.len()..], &added[..]);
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
    assert_eq!(ra.mapping.envs(), rb.mapping.envs());
    assert_eq!(ra.mapping.means(), rb.mapping.means());
    assert_eq!(ra.mapping.vars(), rb.mapping.vars());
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
    assert_eq!(r.baseline.envs(), &envs[..]);
    assert_eq!(r.baseline.means(), &means[..]);
    let floored: Vec<Vec<f64>> = vars
        .iter()
        .map(|v| v.iter().map(|x| x.max(cfg.gp.var_floor)).collect())
        .collect();
    assert_eq!(r.baseline.vars(), &floored[..]);
    // Its per-environment metrics are those of its own mean inference.
    let shape = task.shape();
    let phi = shape.basis.design(shape.steps);
    for rec in &r.records {
        let w = r.baseline.query_mean(&rec.env).unwrap();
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
    let env = ParticleEnv {
        xc: 5.0,
        yc: 5.0,
        xg: 8.0,
        yg: 2.0,
    };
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
        clearance: 0.0
    }));
    assert!(!task.solved(&Metrics {
        start_error: 0.05,
        end_error: 0.1000001,
        clearance: 1.0
    }));
    assert!(!task.solved(&Metrics {
        start_error: f64::NAN,
        end_error: 0.0,
        clearance: 1.0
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
    let (envs, means, vars) = dataset_statistics(&set, &fit).unwrap();
    assert_eq!((envs.len(), means[0].len(), vars[0].len()), (4, 20, 20));
    set[2].0.pop();
    let e = dataset_statistics(&set, &fit).unwrap_err().to_string();
    assert!(
        e.contains("environments[2].env") && e.contains("4 values") && e.contains("got 3"),
        "{e}"
    );
    let e = run_with_dataset(
        ParticleTask::default(),
        &set,
        &small(0, 1),
        &mut NoLoopObserver,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("environments[2].env"), "{e}");
    // A 3-DoF demonstration.
    let mut set = user_set();
    set[1].1[0] = Demo::from_rows(&[vec![0.0; 3], vec![1.0; 3]]).unwrap();
    let e = dataset_statistics(&set, &fit).unwrap_err().to_string();
    assert!(
        e.contains("environments[1].demos[0]") && e.contains("2 DoFs"),
        "{e}"
    );
    // run_loop itself checks the initial dataset against the task.
    let (mut envs, means, vars) = dataset_statistics(&user_set(), &fit).unwrap();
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
    assert!(bad(ParticleTask { steps: 1, ..d() }).starts_with("steps"));
    assert!(bad(ParticleTask { basis: 1, ..d() }).starts_with("basis.n"));
    assert!(bad(ParticleTask { beta: -1.0, ..d() }).starts_with("beta"));
    assert!(bad(ParticleTask { samples: 0, ..d() }).starts_with("samples"));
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
        &user_set(),
        &small(0, 3),
        &mut NoLoopObserver,
    )
    .unwrap();
    assert_eq!(out.summary.solved + out.summary.unsolved, 3);
    assert_eq!(out.result.baseline.len(), 4);
    assert_eq!(out.demos.len(), 4);
}
