//! Tests of the parent module.

use super::*;
use nalgebra::UnitQuaternion;

fn quiet() -> OperatorModel {
    let mut m = OperatorModel::default();
    let p = &mut m.perception;
    p.depth_sd = 0.0;
    p.lateral_sd = 0.0;
    p.orientation_sd = 0.0;
    p.noise_sd = 0.0;
    p.noise_orientation_sd = 0.0;
    let n = &mut m.motor;
    n.signal_dependent = 0.0;
    n.floor = 0.0;
    n.rot_floor = 0.0;
    n.tremor = 0.0;
    n.rot_tremor = 0.0;
    m
}

fn hold_plan() -> Plan {
    let start = Pose::new([0.0, 0.0, 0.0], UnitQuaternion::identity());
    Plan {
        start,
        waypoints: vec![Waypoint {
            pose: start,
            landmark: 0,
        }],
        landmark_scales: vec![0.0],
    }
}

fn config(goal: Pose, time_limit: f64) -> TrialConfig {
    TrialConfig {
        dt: 0.001,
        time_limit,
        record_every: 10,
        goal: Goal {
            pose: goal,
            position_tol: 0.01,
            angle_tol: 0.1,
            max_speed: 0.05,
        },
        stop_at_goal: false,
    }
}

#[test]
fn min_jerk_profile() {
    assert_eq!(min_jerk(-0.5), (0.0, 0.0, 0.0));
    assert_eq!(min_jerk(1.5), (1.0, 0.0, 0.0));
    let (s, ds, _) = min_jerk(0.5);
    assert!((s - 0.5).abs() < 1e-15 && (ds - 1.875).abs() < 1e-12);
    for i in 1..100 {
        let u = i as f64 / 100.0;
        let h = 1e-6;
        let (a, da, dda) = min_jerk(u);
        let (b, db, _) = min_jerk(u + h);
        assert!(((b - a) / h - da).abs() < 1e-4);
        assert!(((db - da) / h - dda).abs() < 1e-3);
    }
}

#[test]
fn intent_applies_landmark_errors_and_overlaps() {
    let m = OperatorModel::default();
    let start = Pose::new([0.0, 0.0, 0.0], UnitQuaternion::identity());
    let wp = |x: f64, l: usize| Waypoint {
        pose: Pose::new([x, 0.0, 0.0], UnitQuaternion::identity()),
        landmark: l,
    };
    let plan = Plan {
        start,
        waypoints: vec![wp(0.2, 1), wp(0.4, 1), wp(0.6, 0)],
        landmark_scales: vec![0.0, 1.0],
    };
    let mut rng = crate::rng::stream(1, "teleop-test", 0);
    let it = m.intent(&plan, &mut rng).unwrap();
    // Landmark 0 has scale 0: no error; landmark 1 moves both its waypoints alike.
    assert_eq!(it.landmarks[0].shift, [0.0; 3]);
    assert!((it.waypoints[2].position - plan.waypoints[2].pose.position).norm() == 0.0);
    let d0 = it.waypoints[0].position - plan.waypoints[0].pose.position;
    let d1 = it.waypoints[1].position - plan.waypoints[1].pose.position;
    assert!((d0 - d1).norm() < 1e-15 && d0.norm() > 0.0);
    // Depth is the component along the line of sight (x by default).
    assert!((d0.x - it.landmarks[1].depth).abs() < 1e-15);
    // Submovements start after the delay and overlap within the range.
    let s = &it.submovements;
    assert!((s[0].t0 - it.delay).abs() < 1e-15);
    for k in 1..s.len() {
        let done = (s[k].t0 - s[k - 1].t0) / s[k - 1].duration;
        assert!((1.0 - m.timing.overlap_max..=1.0 - m.timing.overlap_min).contains(&done));
    }
    // The intended path ends at the last intended waypoint.
    let end = it.pose_at(it.end_time() + 1.0);
    assert!((end.position - it.waypoints[2].position).norm() < 1e-12);
}

#[test]
fn invalid_parameters_are_errors() {
    let plan = hold_plan();
    let mut rng = crate::rng::stream(0, "teleop-test", 1);
    let mut m = OperatorModel::default();
    m.arm.stiffness = -1.0;
    assert!(m.intent(&plan, &mut rng).is_err());
    let mut m = OperatorModel::default();
    m.timing.overlap_max = 1.0;
    assert!(m.intent(&plan, &mut rng).is_err());
    let mut m = OperatorModel::default();
    m.perception.view_dir = [0.0; 3];
    assert!(m.intent(&plan, &mut rng).is_err());
    let m = OperatorModel::default();
    let mut bad = hold_plan();
    bad.waypoints[0].landmark = 3;
    assert!(m.intent(&bad, &mut rng).is_err());
    bad.waypoints.clear();
    assert!(m.intent(&bad, &mut rng).is_err());
    let cfg = TrialConfig {
        dt: 0.0,
        ..config(plan.start, 1.0)
    };
    assert!(m
        .simulate(&plan, &Device::default(), &FreeSpace, None, &cfg, &mut rng)
        .is_err());
}

/// A constant force along y.
struct Push(f64);
impl Assist for Push {
    fn reset(&mut self) {}
    fn wrench(&mut self, _: &DeviceState) -> Result<Wrench> {
        Ok(Wrench {
            force: Vector3::new(0.0, self.0, 0.0),
            torque: Vector3::zeros(),
        })
    }
}

#[test]
fn a_steady_push_moves_the_device_by_the_static_compliance() {
    // Holding still against 2 N: the operator resists with K (1 + g tau)
    // (module docs, items 3 and 4); yielding adds rate tau_y F / K.
    let plan = hold_plan();
    for (rate, want) in [(0.0, 2.0 / 600.0), (1.0, 2.0 / 200.0 * (1.0 / 3.0 + 1.0))] {
        let mut m = quiet();
        m.arm.yield_rate = rate;
        let mut rng = crate::rng::stream(0, "teleop-test", 2);
        let mut push = Push(2.0);
        let t = m
            .simulate(
                &plan,
                &Device::default(),
                &FreeSpace,
                Some(&mut push),
                &config(plan.start, 12.0),
                &mut rng,
            )
            .unwrap();
        let y = t.poses.last().unwrap().position.y;
        assert!((y - want).abs() < 0.02 * want, "rate {rate}: {y} vs {want}");
        assert!((t.assist_effort - 2.0 * 12.0).abs() < 1e-6);
    }
}

#[test]
fn a_reach_in_free_space_completes() {
    let m = OperatorModel::default();
    let start = Pose::new([0.0, 0.0, 0.0], UnitQuaternion::identity());
    let goal = Pose::new([0.3, 0.1, 0.0], UnitQuaternion::identity());
    let plan = Plan {
        start,
        waypoints: vec![Waypoint {
            pose: goal,
            landmark: 0,
        }],
        landmark_scales: vec![0.0],
    };
    let mut rng = crate::rng::stream(3, "teleop-test", 3);
    let cfg = TrialConfig {
        stop_at_goal: true,
        ..config(goal, 5.0)
    };
    let t = m
        .simulate(&plan, &Device::default(), &FreeSpace, None, &cfg, &mut rng)
        .unwrap();
    assert!(t.completed && !t.collided);
    let done = t.completion_time.unwrap();
    assert!(done > 1.0 && done < 3.0, "{done}");
    assert_eq!(t.duration, done);
    assert_eq!(*t.times.last().unwrap(), done);
}
