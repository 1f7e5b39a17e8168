//! Tasks declared in a file with point obstacles passed on either side
//! (docs/tasks.md "Modes"): the side rule's labels, going through an
//! obstacle, bending a start into a mode, one GP per mode against the single
//! GP, and the example datasets.

use proguide::demonstrator::Demonstrator;
use proguide::mapping::{GpConfig, Mapping, ModalMapping, Mode};
use proguide::modes::bend_into_mode;
use proguide::promp::{environment_statistics, Demo};
use proguide::selfimprove::{run_loop, LoopConfig, ModeSetting, NoLoopObserver};
use proguide::task::Task;
use proguide::tasks::declared::DeclaredTask;
use std::path::{Path, PathBuf};

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/tasks")
        .join(name)
}

fn task(name: &str) -> DeclaredTask {
    DeclaredTask::read(&example(name)).unwrap()
}

/// A polyline through `pts`, `steps` samples spaced evenly along its length
/// (`T x 2` row-major).
fn polyline(pts: &[[f64; 2]], steps: usize) -> Vec<f64> {
    let seg: Vec<f64> = pts
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .collect();
    let total: f64 = seg.iter().sum();
    let mut out = Vec::with_capacity(2 * steps);
    for t in 0..steps {
        let mut s = total * t as f64 / (steps - 1) as f64;
        let mut k = 0;
        while k + 1 < seg.len() && s > seg[k] {
            s -= seg[k];
            k += 1;
        }
        let u = if seg[k] > 0.0 {
            (s / seg[k]).min(1.0)
        } else {
            0.0
        };
        out.push(pts[k][0] + u * (pts[k + 1][0] - pts[k][0]));
        out.push(pts[k][1] + u * (pts[k + 1][1] - pts[k][1]));
    }
    out
}

/// The smallest distance of a `T x 2` trajectory to `p`.
fn min_dist(traj: &[f64], p: [f64; 2]) -> f64 {
    traj.chunks_exact(2)
        .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
        .fold(f64::INFINITY, f64::min)
}

const START: [f64; 2] = [0.5, 5.0];

#[test]
fn one_obstacle_straight_and_detour_paths_are_labelled_by_their_side() {
    let t = task("one_obstacle.toml");
    assert_eq!(t.obstacles(), ["obstacle"]);
    assert_eq!(t.obstacle_clearances(), [1.0]);
    let env = [5.0, 5.0, 9.0, 5.0];
    let obs = t.point_obstacles(&env);
    assert_eq!(obs.len(), 1);
    assert_eq!(obs[0].0.dofs, [0, 1]);
    assert_eq!(obs[0].0.point, [5.0, 5.0]);
    assert_eq!(obs[0].1, 1.0);
    let goal = [9.0, 5.0];
    // Travelling in +x, "left" is +y.
    let above = polyline(&[START, [5.0, 6.3], goal], 200);
    let below = polyline(&[START, [5.0, 3.7], goal], 200);
    assert_eq!(t.mode(&env, &above), Mode(1));
    assert_eq!(t.mode(&env, &below), Mode(0));
    assert!(!t.through_obstacle(&env, &above));
    assert!(!t.through_obstacle(&env, &below));
    // Both detours pass the success test (start, clearance 1.3 >= 1.0, end).
    for traj in [&above, &below] {
        assert!(t.solved(&t.metrics(&env, traj)));
    }
    // The straight path goes through it, and so does a detour 0.9 away
    // (closer than the clearance of 1.0); 1.0 exactly is just clear.
    let straight = polyline(&[START, goal], 200);
    assert!(t.through_obstacle(&env, &straight));
    assert!(!t.solved(&t.metrics(&env, &straight)));
    let near = polyline(&[START, [5.0, 5.9], goal], 200);
    assert!(t.through_obstacle(&env, &near));
    assert_eq!(t.mode(&env, &near), Mode(1), "through, but still on a side");
    let edge = [START[0], START[1], 5.0, 4.0, goal[0], goal[1]];
    assert_eq!(min_dist(&edge, [5.0, 5.0]), 1.0);
    assert!(!t.through_obstacle(&env, &edge));
    let inside = [START[0], START[1], 5.0, 4.0 + 1e-9, goal[0], goal[1]];
    assert!(t.through_obstacle(&env, &inside));
    // Reversing the path flips the side (the rule is relative to travel).
    let back: Vec<f64> = above
        .chunks_exact(2)
        .rev()
        .flat_map(|p| p.to_vec())
        .collect();
    assert_eq!(t.mode(&env, &back), Mode(0));
    // A goal below the start: the same path above the point is now on the
    // traveller's left still when it bulges to the left of the direction.
    let env2 = [5.0, 4.0, 9.0, 3.0];
    let d = [9.0 - START[0], 3.0 - START[1]];
    let l = d[0].hypot(d[1]);
    let left = [5.0 - 1.5 * d[1] / l, 4.0 + 1.5 * d[0] / l];
    let right = [5.0 + 1.5 * d[1] / l, 4.0 - 1.5 * d[0] / l];
    assert_eq!(
        t.mode(&env2, &polyline(&[START, left, [9.0, 3.0]], 200)),
        Mode(1)
    );
    assert_eq!(
        t.mode(&env2, &polyline(&[START, right, [9.0, 3.0]], 200)),
        Mode(0)
    );
}

#[test]
fn two_obstacles_give_four_modes() {
    let t = task("two_obstacles.toml");
    assert_eq!(t.obstacles(), ["first", "second"]);
    assert_eq!(t.obstacle_clearances(), [0.7, 0.7]);
    let env = [3.0, 5.0, 6.5, 5.0, 9.0, 5.0];
    let goal = [9.0, 5.0];
    let mut seen = Vec::new();
    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let traj = polyline(&[START, [3.0, 5.0 + a], [6.5, 5.0 + b], goal], 200);
        let m = t.mode(&env, &traj);
        let want = Mode(u32::from(a > 0.0) | (u32::from(b > 0.0) << 1));
        assert_eq!(m, want, "sides {a} {b}");
        assert!(!t.through_obstacle(&env, &traj), "sides {a} {b}");
        assert!(t.solved(&t.metrics(&env, &traj)), "sides {a} {b}");
        seen.push(m);
    }
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), 4);
    assert_eq!(Mode(2).name(&t.obstacles()), "first:right,second:left");
    // Past the first, through the second.
    let half = polyline(&[START, [3.0, 6.0], [6.5, 5.3], goal], 200);
    assert!(t.through_obstacle(&env, &half));
    assert_eq!(t.point_obstacles(&env)[1].0.point, [6.5, 5.0]);
}

const ONE: &str = r#"
dofs = 2
steps = 100
basis = 8
beta = 20.0
alpha = 1e-3
[environment]
names = ["xo", "yo", "xg", "yg"]
low = [3.5, 3.5, 8.5, 2.5]
high = [6.5, 6.5, 9.5, 7.5]
[[objective]]
kind = "start"
point = [0.5, 5.0]
success_max = 0.1
[[objective]]
kind = "clearance"
point = ["xo", "yo"]
clip = 1.2
success_max = -1.0
[[objective]]
kind = "end"
point = ["xg", "yg"]
success_max = 0.1
"#;

#[test]
fn the_clearance_comes_from_a_negative_success_max_only() {
    let parse = |text: &str| DeclaredTask::parse(text, Path::new("t.toml"));
    let env = [5.0, 5.0, 9.0, 5.0];
    let straight = polyline(&[START, [9.0, 5.0]], 100);
    let above = polyline(&[START, [5.0, 5.5], [9.0, 5.0]], 100);
    // No success_max on the clearance objective: side rule only.
    let free = parse(&ONE.replacen("success_max = -1.0\n", "", 1)).unwrap();
    assert_eq!(free.obstacles(), ["clearance"]);
    assert_eq!(free.obstacle_clearances(), [0.0]);
    assert_eq!(free.point_obstacles(&env)[0].1, 0.0);
    assert!(!free.through_obstacle(&env, &straight));
    assert_eq!(free.mode(&env, &above), Mode(1));
    // A success_max of 0 (or above) asks for no distance either.
    let zero = parse(&ONE.replacen("success_max = -1.0", "success_max = 0.0", 1)).unwrap();
    assert_eq!(zero.obstacle_clearances(), [0.0]);
    // With an additive term the success_max is on the sum: no clearance.
    let sum = parse(&ONE.replacen(
        "success_max = -1.0",
        "success_max = -1.0\nadd = [{ kind = \"length\", weight = 0.01 }]",
        1,
    ))
    .unwrap();
    assert_eq!(sum.obstacle_clearances(), [0.0]);
    // A success_max below -clip can never be met: refused, naming it.
    let e = parse(&ONE.replacen("success_max = -1.0", "success_max = -1.5", 1))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("objective[1].success_max") && e.contains("clip"),
        "{e}"
    );
    // -clip exactly is allowed (at least clip from the point).
    let at = parse(&ONE.replacen("success_max = -1.0", "success_max = -1.2", 1)).unwrap();
    assert_eq!(at.obstacle_clearances(), [1.2]);
    // A clearance objective over one DoF is not an obstacle.
    let one_dof = parse(
        &ONE.replacen(
            "point = [\"xo\", \"yo\"]",
            "point = [\"xo\"]\ndofs = [0]",
            1,
        )
        .replacen("success_max = -1.0", "success_max = -0.5", 1),
    )
    .unwrap();
    assert!(one_dof.obstacles().is_empty());
    assert!(one_dof.point_obstacles(&env).is_empty());
    assert!(!one_dof.through_obstacle(&env, &straight));
}

/// Demonstrations in `env` through one waypoint `r` beside the obstacle on
/// the left or the right of the start-to-goal direction.
fn demos_beside(env: &[f64; 4], left: bool, n: usize, seed: u64) -> Vec<Demo> {
    let (o, g) = ([env[0], env[1]], [env[2], env[3]]);
    let d = [g[0] - START[0], g[1] - START[1]];
    let l = d[0].hypot(d[1]);
    let s = if left { 1.7 } else { -1.7 };
    let w = [o[0] - s * d[1] / l, o[1] + s * d[0] / l];
    let dem = Demonstrator {
        waypoint_sd: 0.2,
        ..Demonstrator::particle()
    };
    let mut rng = proguide::rng::stream(seed, "test-demos", 0);
    (0..n)
        .map(|_| Demo {
            dofs: 2,
            points: dem
                .demonstrate(&[START, w, g], &mut rng)
                .into_iter()
                .flatten()
                .collect(),
            times: None,
        })
        .collect()
}

#[test]
fn per_mode_means_clear_the_obstacle_where_the_single_gp_goes_through_it() {
    // Obstacles and goals in a small range: the demonstrations of each side
    // suit every environment.
    let narrow = ONE.replacen(
        "low = [3.5, 3.5, 8.5, 2.5]\nhigh = [6.5, 6.5, 9.5, 7.5]",
        "low = [4.8, 4.8, 8.8, 4.8]\nhigh = [5.2, 5.2, 9.2, 5.2]",
        1,
    );
    assert_ne!(narrow, ONE);
    let t = DeclaredTask::parse(&narrow, Path::new("one.toml")).unwrap();
    let shape = t.shape();
    // 12 environments, sides alternating: half the data on each side.
    let mut set = Vec::new();
    for k in 0..12u64 {
        let e = t.sample_env(&mut proguide::rng::stream(3, "train", k));
        let env = [e[0], e[1], e[2], e[3]];
        set.push((e, demos_beside(&env, k % 2 == 0, 3, k)));
    }
    let stats = environment_statistics(&set, &t.fit_config()).unwrap();
    let traj_of = |w: &[f64]| {
        shape
            .promp(w.to_vec(), vec![0.0; w.len()])
            .unwrap()
            .mean_trajectory()
    };
    let (mut envs, mut means, mut vars, mut modes) = (vec![], vec![], vec![], vec![]);
    for (e, m, v) in stats {
        let tr = traj_of(&m);
        assert!(
            !t.through_obstacle(&e, &tr),
            "a demonstrated mean goes through"
        );
        modes.push(t.mode(&e, &tr));
        envs.push(e);
        means.push(m);
        vars.push(v);
    }
    assert_eq!(modes.iter().filter(|m| **m == Mode(1)).count(), 6);
    let gp = GpConfig {
        alpha: 1e-3,
        ..GpConfig::default()
    };
    let single = Mapping::fit(gp, envs.clone(), means.clone(), vars.clone()).unwrap();
    let modal = ModalMapping::fit(gp, t.obstacles(), envs, means, vars, modes).unwrap();
    assert_eq!(modal.modes().len(), 2);
    let mut single_through = 0;
    let queries = 20;
    for k in 0..queries {
        let e = t.sample_env(&mut proguide::rng::stream(4, "query", k));
        let p = [e[0], e[1]];
        let one = traj_of(&single.query_mean(&e).unwrap());
        single_through += usize::from(t.through_obstacle(&e, &one));
        for (mode, mean) in modal.query_mean(&e).unwrap() {
            let tr = traj_of(&mean);
            assert!(
                min_dist(&tr, p) >= 1.0,
                "mode {mode:?} at {e:?}: {} from the obstacle",
                min_dist(&tr, p)
            );
            assert_eq!(t.mode(&e, &tr), mode, "at {e:?}");
        }
    }
    // The single GP averages the two sides into a path through the obstacle.
    assert!(
        single_through == queries as usize,
        "the single GP's mean went through at {single_through} of {queries}"
    );
}

#[test]
fn a_start_through_the_obstacle_is_bent_into_either_mode() {
    let t = DeclaredTask::parse(ONE, Path::new("one.toml")).unwrap();
    let shape = t.shape();
    let env = [5.0, 5.2, 9.0, 5.0];
    // A straight start (demonstrations along the line, no detour).
    let dem = Demonstrator::particle();
    let mut rng = proguide::rng::stream(0, "straight", 0);
    let demos: Vec<Demo> = (0..5)
        .map(|_| Demo {
            dofs: 2,
            points: dem
                .demonstrate(&[START, [9.0, 5.0]], &mut rng)
                .into_iter()
                .flatten()
                .collect(),
            times: None,
        })
        .collect();
    let p = proguide::ProMp::fit(&demos, None, &t.fit_config()).unwrap();
    let mean = p.weights().mean.clone();
    // A broad start, as the GP's prior is far from its data (the bend is a
    // conditioning: a narrow distribution barely moves).
    let var = vec![1.0; mean.len()];
    let tr = p.mean_trajectory();
    assert!(t.through_obstacle(&env, &tr));
    for mode in [Mode(0), Mode(1)] {
        let bent = bend_into_mode(&t, &shape, &env, mode, &mean, &var, 1.3).unwrap();
        let bt = shape.promp(bent, var.clone()).unwrap().mean_trajectory();
        assert_eq!(t.mode(&env, &bt), mode);
        let d = min_dist(&bt, [5.0, 5.2]);
        assert!(
            (1.0..=1.5).contains(&d),
            "bent into {mode:?}: {d} from the point"
        );
    }
    // Without a clearance there is nothing to bend around.
    let free = DeclaredTask::parse(
        &ONE.replacen("success_max = -1.0\n", "", 1),
        Path::new("f.toml"),
    )
    .unwrap();
    assert!(bend_into_mode(&free, &shape, &env, Mode(0), &mean, &var, 1.3).is_none());
}

#[test]
fn a_few_dozen_iterations_give_both_modes_data_and_means_that_clear_the_obstacle() {
    let t = task("one_obstacle.toml");
    let set = proguide::io::read_env_dataset(&example("one_obstacle.json")).unwrap();
    let init =
        proguide::trainer::task_dataset(&set.envs, &t.fit_config(), None, t.env_dim(), 2, &|n| {
            format!("{n}")
        })
        .unwrap();
    let cfg = |modes| LoopConfig {
        iterations: 30,
        held_out: 40,
        modes,
        gp: t.gp,
        ..LoopConfig::default()
    };
    let modal = run_loop(
        &t,
        init.clone(),
        &cfg(ModeSetting::Task),
        &mut NoLoopObserver,
    )
    .unwrap();
    let single = run_loop(&t, init, &cfg(ModeSetting::Single), &mut NoLoopObserver).unwrap();
    // Both modes have data, from the demonstrations and from PRO.
    assert_eq!(modal.mapping.modes().len(), 2);
    for (m, gp) in modal.mapping.modes() {
        let before = modal.baseline.get(*m).map_or(0, |g| g.len());
        assert!(
            before >= 3 && gp.len() > before,
            "{m:?}: {before} -> {}",
            gp.len()
        );
    }
    assert!(single.mapping.as_single().is_some());
    // The chosen mode's mean clears the obstacle on most held-out
    // environments; the single GP's goes through it more often than not.
    let through = |ms: &[proguide::task::Metrics]| {
        ms.iter()
            .filter(|m| m.clearance < t.obstacle_clearances()[0])
            .count()
    };
    let (a, b) = (
        through(&modal.held_out_gpr_pro),
        through(&single.held_out_gpr_pro),
    );
    assert!(
        a * 4 <= modal.held_out_gpr_pro.len() && b > 2 * a,
        "held-out means through the obstacle: modes {a}, single GP {b}"
    );
    assert!(modal.gpr_pro.success_rate > single.gpr_pro.success_rate);
    // Every held-out mode is one with data.
    for m in &modal.held_out_modes {
        assert!(modal.mapping.get(*m).is_some());
    }
}

/// The demonstrator of the committed example datasets
/// (`crates/proguide/examples/obstacle_demos.rs`).
fn example_demonstrator() -> Demonstrator {
    Demonstrator {
        min_samples: 40,
        max_samples: 80,
        ..Demonstrator::particle()
    }
}

#[test]
fn the_example_datasets_are_the_generators_and_go_both_ways() {
    for (toml, json) in [
        ("one_obstacle.toml", "one_obstacle.json"),
        ("two_obstacles.toml", "two_obstacles.json"),
    ] {
        let t = task(toml);
        let file = proguide::io::read_env_dataset(&example(json)).unwrap();
        let made = t
            .demonstrations_past_obstacles(&example_demonstrator(), 15, 3, 0.7, 0)
            .unwrap();
        assert_eq!(file.envs, made, "{json} is not the generator's output");
        assert_eq!(file.merged, 0);
        // Each obstacle is passed on both sides by the environments' means
        // (none of which goes through an obstacle).
        let stats = environment_statistics(&file.envs, &t.fit_config()).unwrap();
        let shape = t.shape();
        let modes: Vec<Mode> = stats
            .iter()
            .map(|(e, m, v)| {
                let tr = shape.promp(m.clone(), v.clone()).unwrap().mean_trajectory();
                assert!(!t.through_obstacle(e, &tr), "{json}: {e:?}");
                t.mode(e, &tr)
            })
            .collect();
        for i in 0..t.obstacles().len() {
            let left = modes.iter().filter(|m| m.left_of(i)).count();
            assert!(
                left >= 3 && modes.len() - left >= 3,
                "{json}: obstacle {i} passed on the left by {left} of {}",
                modes.len()
            );
        }
    }
}
