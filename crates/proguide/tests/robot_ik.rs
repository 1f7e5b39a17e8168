//! Inverse kinematics: table-top targets with the tool pointing down (the arm
//! task's requirement: position error <= 1 mm, tool axis within 1 degree,
//! joint limits respected), warm-started paths, and full-pose targets.

// Tests index several joint arrays in step.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proguide::robot::{down, tool_offset, Chain, IkConfig, IkSolver, IkTarget, ARM_TOOL_LENGTH};

/// A bent iiwa posture with the flange roughly down over the table.
pub const IIWA_HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];

fn iiwa_solver() -> IkSolver {
    IkSolver::new(
        &Chain::iiwa14(),
        tool_offset(ARM_TOOL_LENGTH),
        IkConfig::default(),
    )
    .unwrap()
}

fn check_tool_down(s: &IkSolver, q: &[f64], target: &Vector3<f64>) -> (f64, f64) {
    let pose = s.chain().tool_pose(q, &s.tool());
    let pos = (pose.translation.vector - target).norm();
    let axis = pose.rotation * Vector3::z();
    let angle = axis.dot(&down()).clamp(-1.0, 1.0).acos();
    (pos, angle)
}

#[test]
fn tool_down_table_targets_converge_within_limits() {
    let s = iiwa_solver();
    let mut worst = (0.0f64, 0.0f64, 0usize);
    let mut count = 0;
    for i in 0..7 {
        for k in 0..8 {
            let x = 0.40 + 0.05 * i as f64;
            let y = -0.35 + 0.1 * k as f64;
            let target = Vector3::new(x, y, 0.25);
            let sol = s.solve(&IkTarget::ToolDown(target), &IIWA_HOME);
            let (pos, angle) = check_tool_down(&s, &sol.q, &target);
            assert!(
                sol.report.converged,
                "({x}, {y}): not converged: {:?}",
                sol.report
            );
            assert!(pos <= 1e-3, "({x}, {y}): position error {pos}");
            assert!(
                angle <= 1f64.to_radians(),
                "({x}, {y}): axis off by {angle}"
            );
            assert!((pos - sol.report.position_error).abs() < 1e-12);
            assert!((angle - sol.report.rotation_error).abs() < 1e-6);
            assert!(
                s.chain().within_limits(&sol.q, 0.0),
                "({x}, {y}): {:?}",
                sol.q
            );
            worst.0 = worst.0.max(pos);
            worst.1 = worst.1.max(angle);
            worst.2 = worst.2.max(sol.report.iterations);
            count += 1;
        }
    }
    eprintln!(
        "{count} tool-down targets from the home posture: max position error {:.2e} m, \
         max axis error {:.2e} rad, max iterations {}",
        worst.0, worst.1, worst.2
    );
}

/// A 100-step table-top path that swerves around an obstacle at (0.55, 0).
fn swerving_path(steps: usize) -> Vec<[f64; 2]> {
    (0..steps)
        .map(|k| {
            let s = k as f64 / (steps - 1) as f64;
            let x = 0.45 + 0.2 * s + 0.12 * (std::f64::consts::PI * s).sin();
            let y = -0.3 + 0.6 * s;
            [x, y]
        })
        .collect()
}

#[test]
fn warm_started_path_converges_at_every_step() {
    let s = iiwa_solver();
    let xy = swerving_path(100);
    let start = s.solve(
        &IkTarget::ToolDown(Vector3::new(xy[0][0], xy[0][1], 0.25)),
        &IIWA_HOME,
    );
    assert!(start.report.converged);
    let path = s.solve_tool_down_path(&xy, 0.25, &start.q);
    assert_eq!(path.q.len(), 100);
    assert!(path.all_converged(), "{:?}", path.reports);
    let mut max_jump = 0.0f64;
    let mut total_iterations = 0;
    for (k, q) in path.q.iter().enumerate() {
        let target = Vector3::new(xy[k][0], xy[k][1], 0.25);
        let (pos, angle) = check_tool_down(&s, q, &target);
        assert!(pos <= 1e-3 && angle <= 1f64.to_radians(), "step {k}");
        assert!(s.chain().within_limits(q, 0.0));
        if k > 0 {
            let jump = q
                .iter()
                .zip(&path.q[k - 1])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            max_jump = max_jump.max(jump);
        }
        total_iterations += path.reports[k].iterations;
    }
    eprintln!(
        "100-step path: max position error {:.2e} m, max axis error {:.2e} rad, \
         {:.1} iterations per step, largest joint change between steps {:.3} rad",
        path.max_position_error(),
        path.max_rotation_error(),
        total_iterations as f64 / 100.0,
        max_jump
    );
    // Warm starts keep the path continuous: no branch flips between steps.
    assert!(max_jump < 0.2, "joint jump {max_jump}");
}

#[test]
fn full_pose_targets_are_reached_from_nearby_seeds() {
    for c in [Chain::iiwa14(), Chain::panda()] {
        let s = IkSolver::new(&c, Isometry3::identity(), IkConfig::default()).unwrap();
        let mut worst = 0usize;
        for k in 0..20 {
            let a = k as f64 * 0.37;
            let q_true: Vec<f64> = c
                .joints()
                .iter()
                .enumerate()
                .map(|(i, j)| {
                    let m = j.limits.middle();
                    let r = 0.5 * (j.limits.upper - j.limits.lower);
                    m + 0.6 * r * (a + i as f64).sin()
                })
                .collect();
            let target = c.tip_pose(&q_true);
            let seed: Vec<f64> = q_true
                .iter()
                .enumerate()
                .map(|(i, q)| q + 0.3 * ((i as f64) + a).cos())
                .collect();
            let sol = s.solve(&IkTarget::Pose(target), &seed);
            assert!(sol.report.converged, "{}: {k}: {:?}", c.name(), sol.report);
            let got = c.tip_pose(&sol.q);
            assert!((got.translation.vector - target.translation.vector).norm() <= 1e-5);
            assert!(got.rotation.angle_to(&target.rotation) <= 1e-4);
            assert!(c.within_limits(&sol.q, 0.0));
            worst = worst.max(sol.report.iterations);
        }
        eprintln!("{}: 20 full-pose targets, max iterations {worst}", c.name());
    }
}

#[test]
fn unreachable_targets_report_not_converged_and_stay_within_limits() {
    let s = iiwa_solver();
    let sol = s.solve(
        &IkTarget::ToolDown(Vector3::new(2.0, 0.0, 0.25)),
        &IIWA_HOME,
    );
    assert!(!sol.report.converged);
    assert!(sol.report.position_error > 0.5);
    assert!(s.chain().within_limits(&sol.q, 0.0));
    assert!(sol.q.iter().all(|v| v.is_finite()));
    let pose = Isometry3::from_parts(
        Translation3::new(0.5, 0.0, 0.3),
        UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1),
    );
    // A seed outside the limits is clamped first.
    let sol = s.solve(&IkTarget::Pose(pose), &[4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(s.chain().within_limits(&sol.q, 0.0));
    assert!(IkSolver::new(
        s.chain(),
        Isometry3::identity(),
        IkConfig {
            position_tolerance: 0.0,
            ..IkConfig::default()
        }
    )
    .is_err());
}
