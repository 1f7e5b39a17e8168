//! Orientation representation for 6-D ProMPs (`proguide::pose`).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use proguide::pose::{
    self, angle_between, exp, exp_rel, fit_pose_promp, log, log_rel, mean_orientation, pose_demos,
    quat_from_wxyz, rotvec_near, Pose, PoseFrame, Quat,
};
use proguide::{Demo, FitConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn random_quat(rng: &mut ChaCha8Rng) -> Quat {
    loop {
        let v: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.1 && n <= 1.0 {
            return UnitQuaternion::new_normalize(Quaternion::new(v[0], v[1], v[2], v[3]));
        }
    }
}

fn flip(q: &Quat) -> Quat {
    UnitQuaternion::new_unchecked(-q.into_inner())
}

#[test]
fn log_exp_round_trip_random_rotations() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..10_000 {
        let q = random_quat(&mut rng);
        let r = log(&q);
        assert!(r.norm() <= PI + 1e-15);
        let q2 = exp(&r);
        // Same orientation, and the same quaternion up to sign.
        let d = (q.coords - q2.coords)
            .norm()
            .min((q.coords + q2.coords).norm());
        assert!(d < 1e-12, "q {q:?} -> {q2:?}: {d}");
        // r -> exp -> log for r inside the ball.
        let r2 = log(&exp(&r));
        assert!((r - r2).norm() < 1e-12 * (1.0 + r.norm()), "{r} vs {r2}");
    }
    // Near the identity (series branch) and tiny angles.
    for &t in &[0.0, 1e-14, 1e-9, 1e-7, 1e-5, 1e-3] {
        let r = Vector3::new(0.3, -0.5, 0.8).normalize() * t;
        assert!((log(&exp(&r)) - r).norm() < 1e-12 * (1.0 + t));
    }
}

#[test]
fn relative_log_exp_round_trip() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..2000 {
        let q_ref = random_quat(&mut rng);
        let q = random_quat(&mut rng);
        let r = log_rel(&q_ref, &q);
        let q2 = exp_rel(&q_ref, &r);
        assert!(angle_between(&q, &q2) < 1e-12);
        // Body-frame convention: q = q_ref * exp(r).
        let q3 = q_ref * exp(&r);
        assert!(angle_between(&q, &q3) < 1e-12);
    }
}

#[test]
fn sign_flipped_quaternions_are_the_same_orientation() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..1000 {
        let q = random_quat(&mut rng);
        let q_ref = random_quat(&mut rng);
        let mq = flip(&q);
        assert!((log(&q) - log(&mq)).norm() < 1e-12);
        assert!((log_rel(&q_ref, &q) - log_rel(&flip(&q_ref), &mq)).norm() < 1e-12);
        assert!(angle_between(&q, &mq) < 1e-12);
        assert!(angle_between(&mq, &q) < 1e-12);
    }
    // The mean orientation ignores the signs.
    let qs: Vec<Quat> = (0..10)
        .map(|i| UnitQuaternion::from_euler_angles(0.1 * i as f64, 0.05, -0.02 * i as f64))
        .collect();
    let flipped: Vec<Quat> = qs
        .iter()
        .enumerate()
        .map(|(i, q)| if i % 2 == 0 { flip(q) } else { *q })
        .collect();
    let a = mean_orientation(&qs).unwrap();
    let b = mean_orientation(&flipped).unwrap();
    assert!(angle_between(&a, &b) < 1e-12);
    // ... and is the midpoint of a symmetric pair.
    let axis = Vector3::new(0.0, 0.0, 1.0);
    let pair = [exp(&(axis * 0.4)), flip(&exp(&(axis * -0.4)))];
    assert!(angle_between(&mean_orientation(&pair).unwrap(), &Quat::identity()) < 1e-12);
    assert!(mean_orientation(&[]).is_err());
}

#[test]
fn angle_distance_helper() {
    let z = Vector3::new(0.0, 0.0, 1.0);
    for &a in &[0.0, 0.1, 1.0, 2.0, 3.0, PI] {
        let q = exp(&(z * a));
        assert!(
            (angle_between(&Quat::identity(), &q) - a).abs() < 1e-12,
            "{a}"
        );
    }
    // Beyond pi the angle wraps: a 1.5 pi turn is 0.5 pi away.
    let q = exp(&(z * 1.5 * PI));
    assert!((angle_between(&Quat::identity(), &q) - 0.5 * PI).abs() < 1e-12);
    // Symmetric and invariant under a common rotation.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..200 {
        let (a, b, c) = (
            random_quat(&mut rng),
            random_quat(&mut rng),
            random_quat(&mut rng),
        );
        let d = angle_between(&a, &b);
        assert!((d - angle_between(&b, &a)).abs() < 1e-12);
        assert!((d - angle_between(&(c * a), &(c * b))).abs() < 1e-12);
        assert!((0.0..=PI).contains(&d));
    }
}

#[test]
fn rotvec_near_continues_past_pi() {
    let z = Vector3::new(0.0, 0.0, 1.0);
    let mut prev = Vector3::zeros();
    // A turn of 3.5 pi about z in small steps reads as a continuous r.
    for i in 1..=700 {
        let a = 3.5 * PI * i as f64 / 700.0;
        let q = exp(&(z * a));
        let r = rotvec_near(&q, &prev);
        assert!((r - z * a).norm() < 1e-9, "step {i}: {r} vs {}", a);
        prev = r;
    }
    // The shortest log stays inside the ball and jumps instead.
    assert!(log(&exp(&(z * 1.2 * PI))).norm() <= PI);
}

#[test]
fn quaternions_are_validated_and_normalized() {
    assert!(quat_from_wxyz([0.0; 4]).is_err());
    assert!(quat_from_wxyz([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    let q = quat_from_wxyz([2.0, 0.0, 0.0, 0.0]).unwrap();
    assert!((q.w - 1.0).abs() < 1e-15);
    assert!(Pose::from_row(&[0.0; 6]).is_err());
    let p = Pose::from_row(&[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 2.0]).unwrap();
    assert_eq!(p.to_row(), [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]);
}

/// Demonstration `k`: position along a line, orientation turning about an
/// axis near z by `1.3 pi + delta_k` from a start near `q0`, with the
/// quaternion's sign flipped on every other sample (as recorded data may be).
fn turning_demo(q0: &Quat, k: usize, n: usize) -> (Demo, Vec<Quat>) {
    let deltas = [-0.15, -0.05, 0.05, 0.15];
    let tilts = [0.03, -0.02, 0.02, -0.03];
    let axis = Vector3::new(tilts[k], -tilts[k], 1.0).normalize();
    let total = 1.3 * PI + deltas[k];
    let mut rows = Vec::new();
    let mut qs = Vec::new();
    for i in 0..n {
        let s = i as f64 / (n - 1) as f64;
        let q = q0 * exp(&(axis * (total * s)));
        qs.push(q);
        let c = if i % 2 == 0 { q.coords } else { -q.coords };
        // coords = (x, y, z, w)
        rows.push(vec![
            s,
            0.2 * s,
            0.1 + deltas[k] * s,
            c[3],
            c[0],
            c[1],
            c[2],
        ]);
    }
    (Demo::from_rows(&rows).unwrap(), qs)
}

#[test]
fn promp_fit_across_pi_reproduces_orientations() {
    let q0 = UnitQuaternion::from_euler_angles(0.4, -0.3, 2.9);
    let n = 150;
    let demos: Vec<(Demo, Vec<Quat>)> = (0..4).map(|k| turning_demo(&q0, k, n)).collect();
    let d7: Vec<Demo> = demos.iter().map(|d| d.0.clone()).collect();
    let (frame, d6) = pose_demos(&d7).unwrap();
    // The reference is the common start.
    assert!(angle_between(&frame.q_ref, &q0) < 1e-9);
    // Each converted demonstration is continuous across |r| = pi.
    for d in &d6 {
        let mut max_step: f64 = 0.0;
        for i in 1..d.len() {
            let a = &d.points[(i - 1) * 6 + 3..i * 6];
            let b = &d.points[i * 6 + 3..(i + 1) * 6];
            let step = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
            max_step = max_step.max(step);
        }
        assert!(max_step < 0.05, "rotation vector jumps by {max_step}");
        let last = &d.points[(d.len() - 1) * 6 + 3..];
        let len = (last[0].powi(2) + last[1].powi(2) + last[2].powi(2)).sqrt();
        assert!(len > 1.2 * PI, "the curve continues past pi: |r| = {len}");
    }
    let cfg = FitConfig {
        steps: 100,
        basis: 15,
        ..FitConfig::default()
    };
    let (frame2, promp) = fit_pose_promp(&d7, &cfg).unwrap();
    assert_eq!(frame, frame2);
    assert_eq!(promp.dofs(), 6);
    assert_eq!(
        promp.dof_names(),
        pose::POSE_DOF_NAMES.map(String::from).to_vec()
    );
    let poses = frame.poses(&promp.mean_trajectory()).unwrap();
    // The mean demonstration turns by exactly 1.3 pi about z (the deltas and
    // tilts are symmetric); the ProMP mean reproduces it.
    let mut worst: f64 = 0.0;
    for (t, p) in poses.iter().enumerate() {
        let s = t as f64 / 99.0;
        let want = q0 * exp(&(Vector3::z() * (1.3 * PI * s)));
        let err = angle_between(&p.orientation, &want);
        // The tilt's first-order terms cancel; second-order ones stay small.
        worst = worst.max(err);
        // And each demonstration's own orientation is within its spread.
        let idx = ((s * (n - 1) as f64).round() as usize).min(n - 1);
        for d in &demos {
            assert!(angle_between(&p.orientation, &d.1[idx]) < 0.25);
        }
    }
    assert!(worst < 0.02, "mean orientation error {worst} rad");
    // Positions too.
    let last = poses.last().unwrap();
    assert!((last.position - Vector3::new(1.0, 0.2, 0.1)).norm() < 0.02);
    // Rows back to x, y, z, qw, qx, qy, qz.
    let rows = frame.pose_rows(&promp.mean_trajectory()).unwrap();
    assert_eq!(rows.len(), 100);
    let q = quat_from_wxyz([rows[50][3], rows[50][4], rows[50][5], rows[50][6]]).unwrap();
    assert!(angle_between(&q, &poses[50].orientation) < 1e-12);
}

#[test]
fn naive_shortest_log_would_break_the_fit() {
    // The same data converted with the shortest log only (no continuity)
    // jumps at |r| = pi; the continuous conversion does not.
    let q0 = Quat::identity();
    let (d, qs) = turning_demo(&q0, 1, 150);
    let frame = PoseFrame::new(q0);
    let d6 = frame.demo_to_6d(&d).unwrap();
    let naive: Vec<Vector3<f64>> = qs.iter().map(|q| frame.rotvec(q)).collect();
    let naive_jump = naive
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .fold(0.0, f64::max);
    assert!(naive_jump > 5.0, "{naive_jump}");
    for (i, q) in qs.iter().enumerate() {
        let r = Vector3::new(
            d6.points[i * 6 + 3],
            d6.points[i * 6 + 4],
            d6.points[i * 6 + 5],
        );
        assert!(angle_between(&frame.orientation(&r), q) < 1e-12);
    }
}

#[test]
fn bad_pose_demonstrations_are_errors() {
    let frame = PoseFrame::default();
    let bad = Demo::from_rows(&[vec![0.0; 7], vec![0.0; 7]]).unwrap();
    let e = frame.demo_to_6d(&bad).unwrap_err().to_string();
    assert!(e.contains("sample 0") && e.contains("quaternion"), "{e}");
    let wrong = Demo::from_rows(&[vec![0.0; 6], vec![0.0; 6]]).unwrap();
    assert!(frame.demo_to_6d(&wrong).is_err());
    let mut rows = vec![vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]; 3];
    rows[2][4] = f64::INFINITY;
    let inf = Demo::from_rows(&rows).unwrap();
    let ok = Demo::from_rows(&vec![vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]; 3]).unwrap();
    let e = frame.demos_to_6d(&[ok, inf]).unwrap_err().to_string();
    assert!(e.contains("demo 1") && e.contains("sample 2"), "{e}");
    assert!(pose_demos(&[]).is_err());
    assert!(frame.poses(&[0.0; 7]).is_err());
}
