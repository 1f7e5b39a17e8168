//! Plan timing, computed-torque tracking on the mismatched plant (the arm
//! issue's acceptance criteria: tool-tip RMS <= 5 mm, max <= 15 mm for a 3 s
//! table-top reach with the tool down), and switching plans mid-execution.

// Tests index several joint arrays in step.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector3;
use proguide::robot::{
    minimum_jerk, tool_offset, Chain, Executor, ExecutorConfig, IkConfig, IkSolver, IkTarget,
    Integrator, Plan, ARM_TOOL_LENGTH,
};

const IIWA_HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];

/// IK of a 100-step table-top path at z = 0.25 m from `from` to `to`, bulging
/// sideways by `bulge` (m) around the middle.
fn joint_path(solver: &IkSolver, from: [f64; 2], to: [f64; 2], bulge: f64) -> Vec<Vec<f64>> {
    let xy: Vec<[f64; 2]> = (0..100)
        .map(|k| {
            let s = k as f64 / 99.0;
            let b = bulge * (std::f64::consts::PI * s).sin();
            [
                from[0] + (to[0] - from[0]) * s + b,
                from[1] + (to[1] - from[1]) * s,
            ]
        })
        .collect();
    let start = solver.solve(
        &IkTarget::ToolDown(Vector3::new(xy[0][0], xy[0][1], 0.25)),
        &IIWA_HOME,
    );
    assert!(start.report.converged);
    let path = solver.solve_tool_down_path(&xy, 0.25, &start.q);
    assert!(path.all_converged());
    path.q
}

fn solver() -> IkSolver {
    IkSolver::new(
        &Chain::iiwa14(),
        tool_offset(ARM_TOOL_LENGTH),
        IkConfig::default(),
    )
    .unwrap()
}

#[test]
fn minimum_jerk_plan_is_c2_with_zero_end_velocity() {
    let s = solver();
    let q = joint_path(&s, [0.45, -0.3], [0.6, 0.3], 0.1);
    let plan = Plan::new(&q, 3.0).unwrap();
    assert_eq!(plan.steps(), 100);
    let a = plan.sample(0.0);
    let b = plan.sample(3.0);
    for j in 0..7 {
        assert!((a.q[j] - q[0][j]).abs() < 1e-12);
        assert!((b.q[j] - q[99][j]).abs() < 1e-12);
        assert!(a.qd[j].abs() < 1e-12 && b.qd[j].abs() < 1e-12);
        assert!(a.qdd[j].abs() < 1e-12 && b.qdd[j].abs() < 1e-12);
    }
    // Waypoint k is reached when s(t / D) = k / 99.
    let (s_mid, _, _) = minimum_jerk(0.5);
    assert!((s_mid - 0.5).abs() < 1e-15);
    let mid = plan.sample(1.5);
    for j in 0..7 {
        let w = 0.5 * (q[49][j] + q[50][j]);
        assert!((mid.q[j] - w).abs() < 1e-3);
    }
    // Velocity and acceleration are the derivatives of the samples.
    let h = 1e-5;
    for k in 1..300 {
        let t = k as f64 * 0.01;
        let (m, p, c) = (plan.sample(t - h), plan.sample(t + h), plan.sample(t));
        for j in 0..7 {
            let dq = (p.q[j] - m.q[j]) / (2.0 * h);
            let ddq = (p.qd[j] - m.qd[j]) / (2.0 * h);
            assert!((dq - c.qd[j]).abs() < 1e-6, "qd at {t}");
            assert!((ddq - c.qdd[j]).abs() < 1e-4, "qdd at {t}");
        }
    }
    assert!(Plan::new(&q[..1], 3.0).is_err());
    assert!(Plan::new(&q, 0.0).is_err());
    let mut bad = q.clone();
    bad[3][2] = f64::NAN;
    assert!(Plan::new(&bad, 3.0).is_err());
}

#[test]
fn computed_torque_tracks_a_table_top_reach_on_the_mismatched_plant() {
    let s = solver();
    let chain = s.chain().clone();
    let q = joint_path(&s, [0.45, -0.3], [0.6, 0.3], 0.1);
    let plan = Plan::new(&q, 3.0).unwrap();
    let mut ex = Executor::new(&chain, plan, s.tool(), ExecutorConfig::default()).unwrap();
    let trace = ex.run_to_end().unwrap().clone();
    assert_eq!(trace.len(), 3000);
    let tr = trace.tracking(&chain);
    // The last tick: at rest near the goal.
    let last = trace.len() - 1;
    let goal = chain.tool_pose(&q[99], &s.tool()).translation.vector;
    let end_error = (trace.tool[last] - goal).norm();
    eprintln!(
        "3 s reach, plant +10 % mass, 0.5 N·m·s/rad friction, default gains: tool-tip RMS {:.3} mm, \
         max {:.3} mm, end error {:.3} mm, peak torque {:.0} % of the effort limit",
        tr.rms * 1e3,
        tr.max * 1e3,
        end_error * 1e3,
        tr.peak_effort_ratio * 100.0
    );
    assert!(tr.rms <= 5e-3, "RMS {}", tr.rms);
    assert!(tr.max <= 15e-3, "max {}", tr.max);
    assert!(tr.peak_effort_ratio < 1.0);
    assert!(trace.tau.iter().all(|v| v.is_finite()));
    // Without the mismatch the same controller tracks almost perfectly.
    let cfg = ExecutorConfig {
        plant_mass_scale: 1.0,
        plant_viscous_friction: 0.0,
        ..ExecutorConfig::default()
    };
    let mut exact = Executor::new(&chain, Plan::new(&q, 3.0).unwrap(), s.tool(), cfg).unwrap();
    let t2 = exact.run_to_end().unwrap().tracking(&chain);
    eprintln!(
        "same reach, exact model: RMS {:.2e} m, max {:.2e} m",
        t2.rms, t2.max
    );
    assert!(t2.max < 0.1 * tr.max);
    // Semi-implicit Euler for the plant gives the same picture.
    let cfg = ExecutorConfig {
        integrator: Integrator::SemiImplicitEuler,
        ..ExecutorConfig::default()
    };
    let mut euler = Executor::new(&chain, Plan::new(&q, 3.0).unwrap(), s.tool(), cfg).unwrap();
    let t3 = euler.run_to_end().unwrap().tracking(&chain);
    eprintln!(
        "semi-implicit Euler plant: RMS {:.3} mm, max {:.3} mm",
        t3.rms * 1e3,
        t3.max * 1e3
    );
    assert!(t3.rms <= 5e-3 && t3.max <= 15e-3);
}

#[test]
fn switching_plans_mid_execution_blends_smoothly_onto_the_new_plan() {
    let s = solver();
    let chain = s.chain().clone();
    // Around an obstacle, then the target moves by about 9 cm.
    let first = joint_path(&s, [0.45, -0.3], [0.6, 0.3], 0.12);
    let second = joint_path(&s, [0.45, -0.3], [0.52, 0.25], 0.12);
    let mut ex = Executor::new(
        &chain,
        Plan::new(&first, 3.0).unwrap(),
        s.tool(),
        ExecutorConfig::default(),
    )
    .unwrap();
    ex.run_for(1.2).unwrap();
    assert!((ex.phase() - 0.4).abs() < 1e-9);
    let before = ex.reference();
    let gap = {
        let other = Plan::new(&second, 3.0).unwrap().sample(ex.plan_time());
        let a = chain.tool_pose(&before.q.as_slice()[..7], &s.tool());
        let b = chain.tool_pose(&other.q.as_slice()[..7], &s.tool());
        (a.translation.vector - b.translation.vector).norm()
    };
    ex.switch_plan(Plan::new(&second, 3.0).unwrap(), 0.15)
        .unwrap();
    let after = ex.reference();
    for j in 0..7 {
        assert!((before.q[j] - after.q[j]).abs() < 1e-12);
        assert!((before.qd[j] - after.qd[j]).abs() < 1e-12);
        assert!((before.qdd[j] - after.qdd[j]).abs() < 1e-9);
    }
    // At the end of the blend the reference is the new plan's.
    ex.run_for(0.15).unwrap();
    let joined = ex.reference();
    let new_ref = ex.plan().sample(ex.plan_time());
    for j in 0..7 {
        assert!(
            (joined.q[j] - new_ref.q[j]).abs() < 1e-9,
            "{j}: {} vs {} (t {}, plan t {})",
            joined.q[j],
            new_ref.q[j],
            ex.time(),
            ex.plan_time()
        );
        assert!((joined.qd[j] - new_ref.qd[j]).abs() < 1e-9);
    }
    let trace = ex.run_to_end().unwrap().clone();
    assert_eq!(trace.len(), 3000);
    // The reference never jumps: per-tick changes stay within the velocity limits.
    let mut max_step = 0.0f64;
    for k in 1..trace.len() {
        for j in 0..7 {
            max_step = max_step.max((trace.q_ref_at(k)[j] - trace.q_ref_at(k - 1)[j]).abs());
        }
    }
    let tr = trace.tracking(&chain);
    let goal = chain.tool_pose(&second[99], &s.tool()).translation.vector;
    let end_error = (trace.tool[trace.len() - 1] - goal).norm();
    eprintln!(
        "switch at 1.2 s to a plan {:.1} mm away, 150 ms blend: tool-tip RMS {:.3} mm, max {:.3} mm, \
         end error {:.3} mm, largest reference change per tick {:.2e} rad",
        gap * 1e3,
        tr.rms * 1e3,
        tr.max * 1e3,
        end_error * 1e3,
        max_step
    );
    assert!(gap > 0.02);
    assert!(max_step < 10.0 * ex.dt()); // the iiwa URDF's velocity limit: 10 rad/s
    assert!(tr.rms <= 5e-3 && tr.max <= 15e-3);
    assert!(end_error < 2e-3);
    // Errors for bad switches.
    assert!(ex
        .switch_plan(Plan::new(&[vec![0.0; 6], vec![0.0; 6]], 1.0).unwrap(), 0.15)
        .is_err());
    assert!(ex
        .switch_plan(Plan::new(&second, 3.0).unwrap(), f64::NAN)
        .is_err());
}
