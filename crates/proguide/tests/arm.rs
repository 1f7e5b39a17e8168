//! The arm task (paper §5.3): the success test, the objectives, the prior
//! grid, plans and a small end-to-end refinement loop.

use proguide::selfimprove::{run_refine_loop, LoopConfig, NoLoopObserver, Task};
use proguide::tasks::arm::*;
use proguide::trainer::arm::{mean_path, plan_path, ArmConfig};

fn task() -> ArmTask {
    ArmTask::new(ArmSettings::default()).unwrap()
}

/// A path from the start to `g` through `via` (two straight pieces, `n` points).
fn polyline(pts: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    let segs = pts.len() - 1;
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64 * segs as f64;
            let k = (u.floor() as usize).min(segs - 1);
            let a = u - k as f64;
            [
                pts[k][0] + a * (pts[k + 1][0] - pts[k][0]),
                pts[k][1] + a * (pts[k + 1][1] - pts[k][1]),
            ]
        })
        .collect()
}

#[test]
fn grid_has_1990_entries_and_respects_the_exclusions() {
    let grid = prior_grid();
    assert_eq!(grid.len(), 1990);
    for e in &grid {
        assert!(e.on_table() && e.admissible(), "{e:?}");
    }
    // Pairs exactly 0.1 m apart are kept, closer ones excluded.
    let near = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9;
    assert!(grid
        .iter()
        .any(|e| near(e.obstacle, [0.4, 0.35]) && near(e.goal, [0.5, 0.35])));
    assert!(!grid.iter().any(|e| e.obstacle == [0.45, -0.35]));
}

#[test]
fn a_path_through_the_cylinder_fails_and_a_detour_passes() {
    let t = task();
    let env = ArmEnv::new(0.55, 0.0, 0.60, 0.30);
    // The direct path passes 0.02 m from the axis: the tool hits the cylinder.
    let direct = env.direct_path(100);
    let c = t.check(&env, &direct, true);
    assert!(c.axis_distance < 0.03, "{c:?}");
    assert!(!t.passes(&c));
    assert!(
        c.capsule_clearance < 0.0,
        "the tool capsule intersects: {c:?}"
    );
    let m = t.metrics_of(&c);
    assert!(m.clearance < 0.0 && arm_collision(&m) && !t.solved(&m));
    // Around the cylinder on its +x side, 0.13 m from the axis.
    let detour = polyline(&[START, [0.68, 0.0], env.goal], 100);
    let c = t.check(&env, &detour, false);
    assert!(c.kinematics_checked && c.ik_feasible, "{c:?}");
    assert!(
        c.axis_distance >= 0.10 && c.capsule_clearance > 0.0,
        "{c:?}"
    );
    assert!(t.passes(&c));
    assert!(t.solved(&t.metrics_of(&c)));
    // Tool-tip tests: a 3 cm start error fails without running the kinematics.
    let mut off = detour.clone();
    off[0] = [START[0] + 0.03, START[1]];
    let c = t.check(&env, &off, false);
    assert!(!c.kinematics_checked && !t.passes(&c));
    // A path leaving the arm's reach fails its IK at a named step.
    let far = polyline(&[START, [1.5, 0.0], env.goal], 100);
    let c = t.check(&env, &far, true);
    assert!(!c.ik_feasible && c.ik_failed_step.is_some(), "{c:?}");
    let err = plan_path(&t, &far, 3.0).unwrap_err().to_string();
    assert!(err.contains("infeasible at step"), "{err}");
}

#[test]
fn objectives_match_hand_computed_values() {
    let env = ArmEnv::new(0.55, 0.0, 0.65, 0.30);
    let obj = ArmTask::objectives_of(&env);
    assert_eq!(obj.len(), 3);
    // A straight path shifted by (0.01, 0) from the direct one: d = 0.01,
    // start error 0.01, end error 0.01.
    let direct = env.direct_path(100);
    let traj: Vec<f64> = direct.iter().flat_map(|p| [p[0] + 0.01, p[1]]).collect();
    let vals: Vec<f64> = obj.iter().map(|o| o.eval_trajectory(&traj, 2)).collect();
    assert!((vals[0] - 0.02).abs() < 1e-12, "o1 {}", vals[0]);
    assert!((vals[2] - 0.02).abs() < 1e-12, "o3 {}", vals[2]);
    // o2: the closest sample to p = (0.55, 0) on the shifted line, clipped at 0.2.
    let dmin = traj
        .chunks(2)
        .map(|p| (p[0] - 0.55).hypot(p[1]))
        .fold(f64::INFINITY, f64::min);
    assert!(dmin < 0.2);
    assert!((vals[1] - (-dmin + 0.01)).abs() < 1e-12, "o2 {}", vals[1]);
    // Far from the cylinder the clip holds o2 at -0.2 + d.
    let far = ArmEnv::new(0.70, 0.35, 0.45, -0.1);
    let o2 = &ArmTask::objectives_of(&far)[1];
    let tr: Vec<f64> = far.direct_path(100).iter().flatten().copied().collect();
    assert!((o2.eval_trajectory(&tr, 2) + 0.2).abs() < 1e-12);
}

#[test]
fn environments_sample_on_the_table_and_parse() {
    let mut rng = proguide::rng::stream(1, "test", 0);
    for _ in 0..2000 {
        let e = ArmEnv::sample(&mut rng);
        assert!(e.on_table() && e.admissible());
    }
    assert!(ArmEnv::from_slice(&[0.5, 0.0, 0.6]).is_err());
    assert!(ArmEnv::from_slice(&[0.5, f64::NAN, 0.6, 0.1]).is_err());
    let e = ArmEnv::from_slice(&[0.5, 0.0, 0.6, 0.1]).unwrap();
    assert_eq!(e.to_vec(), vec![0.5, 0.0, 0.6, 0.1]);
}

#[test]
fn demonstrations_go_around_on_the_shorter_side() {
    let set = arm_demonstrations(&mut proguide::rng::stream(0, "arm-demos", 0), 20, 3);
    assert_eq!(set.len(), 20);
    let (mut close, mut total) = (0, 0);
    for (env, ds) in &set {
        for d in ds {
            total += 1;
            let s = d[0];
            let g = d[d.len() - 1];
            assert!((s[0] - START[0]).hypot(s[1] - START[1]) < 0.03);
            assert!((g[0] - env.goal[0]).hypot(g[1] - env.goal[1]) < 0.03);
            let dmin = d
                .iter()
                .map(|p| (p[0] - env.obstacle[0]).hypot(p[1] - env.obstacle[1]))
                .fold(f64::INFINITY, f64::min);
            close += (dmin < 0.10) as usize;
        }
    }
    // Human-like: most demonstrations clear the cylinder, not all by the margin.
    assert!(close * 4 < total, "{close} of {total} within 0.10 m");
    let wp = demo_waypoints(&ArmEnv::new(0.55, -0.02, 0.65, 0.30));
    assert_eq!(wp.len(), 3);
    // The direct line passes x = 0.543 at the cylinder's y, on its -x side:
    // so does the waypoint.
    assert!(wp[1][0] < 0.55 - 0.1, "{wp:?}");
}

#[test]
fn plan_has_zero_end_velocity_and_reaches_the_target() {
    let t = task();
    let env = ArmEnv::new(0.65, 0.2, 0.55, 0.30);
    let (plan, q) = plan_path(&t, &env.direct_path(100), 3.0).unwrap();
    assert_eq!(q.len(), 100);
    for tt in [0.0, 3.0] {
        let s = plan.sample(tt);
        assert!(s.qd.iter().all(|v| v.abs() < 1e-12));
    }
    let end = plan.sample(3.0);
    let p = t
        .robot
        .chain()
        .tool_pose(&end.q.as_slice()[..7], &t.robot.ik().tool())
        .translation
        .vector;
    assert!((p.x - 0.55).abs() < 1e-3 && (p.y - 0.30).abs() < 1e-3 && (p.z - 0.25).abs() < 1e-3);
}

#[test]
fn small_refinement_loop_fixes_what_gpr_only_gets_wrong() {
    // A reduced setting: the demonstrated environments plus the grid entries
    // whose cylinder is at x = 0.55 and target at x = 0.70, y > 0.2 (some
    // have the cylinder on the direct path), one inference each.
    let t = task();
    let fit = t.settings.fit_config();
    let (envs, means, vars, _, _) = arm_initial_dataset(0, &fit).unwrap();
    let keep: Vec<usize> = (0..envs.len())
        .filter(|&i| {
            let e = ArmEnv::from_slice(&envs[i]).unwrap();
            i < 20
                || ((e.obstacle[0] - 0.55).abs() < 1e-9
                    && (e.goal[0] - 0.70).abs() < 1e-9
                    && e.goal[1] > 0.2)
        })
        .collect();
    let pick = |v: &Vec<Vec<f64>>| keep.iter().map(|&i| v[i].clone()).collect::<Vec<_>>();
    let init = (pick(&envs), pick(&means), pick(&vars));
    let m = init.0.len();
    assert_eq!(m, 34);
    let cfg = LoopConfig {
        iterations: m,
        held_out: 4,
        gp: proguide::GpConfig {
            alpha: ArmConfig::new(0, true).alpha.fixed().unwrap(),
            ..Default::default()
        },
        ..LoopConfig::default()
    };
    let envs = init.0.clone();
    let r = run_refine_loop(&t, init, &cfg, &mut NoLoopObserver).unwrap();
    assert_eq!(r.records.len(), m);
    assert!(r.solved * 10 >= m * 7, "{} of {m}", r.solved);
    // Where GPR only fails, the refined mapping's own inference (no
    // optimization) passes the success test for some of them (measured: 4 of
    // 11; the GP with alpha = 1 blurs detours that flip sides, see docs/arm.md).
    let shape = t.shape();
    let q = |map| proguide::modes::ModalQuery::exact(&t, map, &shape, Default::default()).unwrap();
    let (q_only, q_pro) = (q(&r.baseline), q(&r.mapping));
    let (mut wrong, mut fixed) = (0, 0);
    for e in &envs {
        let env = ArmEnv::from_slice(e).unwrap();
        let test = |q: &proguide::modes::ModalQuery<'_>| {
            let p: Vec<f64> = mean_path(q, &env).unwrap().into_iter().flatten().collect();
            t.solved(&t.metrics(e, &p))
        };
        if !test(&q_only) {
            wrong += 1;
            fixed += test(&q_pro) as usize;
        }
    }
    assert!(wrong >= 3, "{wrong}");
    assert!(fixed * 4 >= wrong, "{fixed} of {wrong}");
}

#[test]
fn train_mapping_trains_what_the_experiment_saves() {
    // The teleoperation study trains its mapping with `train_mapping` when
    // no arm model is at hand: it must be the mapping `run` (`reproduce
    // arm`) saves for the same settings, entry for entry (a small run: 12
    // inferences, 6 held-out environments, 2 switching trials).
    let cfg = ArmConfig {
        inferences: Some(12),
        held_out: 6,
        switch_trials: 2,
        ..ArmConfig::new(3, true)
    };
    let (model, r) = proguide::trainer::arm::train_mapping(&cfg, &mut NoLoopObserver).unwrap();
    let out = proguide::trainer::arm::run(&cfg, &mut NoLoopObserver).unwrap();
    assert_eq!(r.records.len(), 12);
    let saved =
        proguide::mapping::MappingModel::of_task(&out.task, out.result.mapping.clone()).unwrap();
    assert_eq!(model.to_json(), saved.to_json());
    assert_eq!(r.gpr_pro.success_rate, out.result.gpr_pro.success_rate);
    // One GP per side of the cylinder, as the experiment's default.
    assert_eq!(model.mapping.modes().len(), 2);
    // What `plan` delivers: every environment the best mode's inferred
    // path solves, plus some of the others (another mode, or PRO's
    // refinement); refinement is tried exactly where the best path fails.
    let p = &out.summary.plan;
    let failed = out
        .held_out_gpr_pro
        .iter()
        .filter(|m| !out.task.solved(m))
        .count();
    assert_eq!(p.tried, failed);
    assert!(p.refined <= p.tried);
    let n = out.held_out_gpr_pro.len() as f64;
    let ok = (p.success_rate * n).round() as usize;
    assert!(ok >= out.held_out_gpr_pro.len() - failed && ok <= out.held_out_gpr_pro.len());
    assert!(p.success_rate >= out.summary.gpr_pro.success_rate);
}
