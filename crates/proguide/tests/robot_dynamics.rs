//! Self-consistency of the robot models: RNEA against CRBA, the Jacobian
//! against finite differences, forward dynamics against RNEA, and energy
//! conservation of the free, undamped arm.

// Tests index several joint arrays in step.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector3;
use proguide::robot::{tool_offset, Chain, Integrator, ARM_TOOL_LENGTH};

/// A small deterministic generator (SplitMix64) for test states.
struct Gen(u64);

impl Gen {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        lo + (hi - lo) * (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn config(&mut self, chain: &Chain) -> Vec<f64> {
        chain
            .joints()
            .iter()
            .map(|j| self.uniform(j.limits.lower, j.limits.upper))
            .collect()
    }

    fn vector(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(-scale, scale)).collect()
    }
}

fn robots() -> [(&'static str, Chain); 2] {
    [("iiwa14", Chain::iiwa14()), ("panda", Chain::panda())]
}

#[test]
fn rnea_equals_mass_matrix_times_qdd_plus_bias() {
    let mut g = Gen(1);
    for (name, c) in robots() {
        let n = c.dof();
        for _ in 0..50 {
            let (q, qd, qdd) = (g.config(&c), g.vector(n, 2.0), g.vector(n, 5.0));
            let mut tau = vec![0.0; n];
            c.rnea(&q, &qd, &qdd, &mut tau);
            let mut h = vec![0.0; n];
            c.bias_forces(&q, &qd, &mut h);
            let m = c.mass_matrix(&q);
            for i in 0..n {
                let mq: f64 = (0..n).map(|j| m[(i, j)] * qdd[j]).sum();
                assert!(
                    (tau[i] - mq - h[i]).abs() < 1e-10 * tau[i].abs().max(1.0),
                    "{name}: tau {} vs M qdd + h {}",
                    tau[i],
                    mq + h[i]
                );
            }
            // Symmetric, positive definite, identity padding.
            for i in 0..n {
                for j in 0..n {
                    assert_eq!(m[(i, j)], m[(j, i)]);
                }
            }
            assert!(nalgebra::Cholesky::new(m).is_some(), "{name}: M not PD");
            for i in n..proguide::robot::MAX_DOF {
                assert_eq!(m[(i, i)], 1.0);
            }
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_at_a_tool_point() {
    let mut g = Gen(2);
    let tool = tool_offset(ARM_TOOL_LENGTH);
    for (name, c) in robots() {
        let n = c.dof();
        for _ in 0..20 {
            let q = g.config(&c);
            let (pose, jac) = c.tool_pose_and_jacobian(&q, &tool);
            let jat = c.jacobian_at(&q, &Vector3::new(0.0, 0.0, ARM_TOOL_LENGTH));
            assert!((jac - jat).norm() < 1e-14);
            assert!(
                (c.tool_pose(&q, &tool).translation.vector - pose.translation.vector).norm()
                    < 1e-15
            );
            let eps = 1e-6;
            for k in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[k] += eps;
                qm[k] -= eps;
                let (tp, tm) = (c.tool_pose(&qp, &tool), c.tool_pose(&qm, &tool));
                let dv = (tp.translation.vector - tm.translation.vector) / (2.0 * eps);
                // Quaternion log (atan2-based: accurate for tiny angles).
                let dw = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * eps);
                for i in 0..3 {
                    assert!(
                        (jac[(i, k)] - dv[i]).abs() < 1e-7,
                        "{name}: linear J[{i},{k}] {} vs {}",
                        jac[(i, k)],
                        dv[i]
                    );
                    assert!(
                        (jac[(i + 3, k)] - dw[i]).abs() < 1e-7,
                        "{name}: angular J[{},{k}] {} vs {}",
                        i + 3,
                        jac[(i + 3, k)],
                        dw[i]
                    );
                }
            }
        }
    }
}

#[test]
fn forward_dynamics_inverts_rnea() {
    let mut g = Gen(3);
    for (name, c) in robots() {
        let n = c.dof();
        for _ in 0..50 {
            let (q, qd, qdd) = (g.config(&c), g.vector(n, 2.0), g.vector(n, 5.0));
            let mut tau = vec![0.0; n];
            c.rnea(&q, &qd, &qdd, &mut tau);
            let mut back = vec![0.0; n];
            c.forward_dynamics(&q, &qd, &tau, &mut back).unwrap();
            for i in 0..n {
                assert!(
                    (back[i] - qdd[i]).abs() < 1e-8,
                    "{name}: qdd {} vs {}",
                    back[i],
                    qdd[i]
                );
            }
        }
    }
}

#[test]
fn link_poses_and_joint_origins_agree_with_frames() {
    let c = Chain::iiwa14();
    let q = [0.2, 0.5, -0.3, -1.2, 0.4, 0.8, -0.6];
    let f = c.frames(&q);
    let o = c.joint_origins(&q);
    assert_eq!(o.as_slice().len(), 9);
    assert_eq!(o.as_slice()[0], Vector3::zeros());
    for i in 0..7 {
        assert_eq!(o.as_slice()[i + 1], f.joint_origin(i));
        let name = format!("lbr_iiwa_link_{}", i + 1);
        let lp = c.link_pose(&q, &name).unwrap();
        assert!((lp.translation.vector - f.joint_origin(i)).norm() < 1e-15);
    }
    assert_eq!(o.as_slice()[8], f.tip_position());
    assert_eq!(o.segments().count(), 8);
    // Joint 1 sits 0.1575 m above the base, joint 2 0.2025 m above joint 1.
    assert!((o.as_slice()[1] - Vector3::new(0.0, 0.0, 0.1575)).norm() < 1e-12);
    assert!((o.as_slice()[2] - Vector3::new(0.0, 0.0, 0.36)).norm() < 1e-12);
    let err = c.link_pose(&q, "panda_link3").unwrap_err().to_string();
    assert!(
        err.contains("panda_link3") && err.contains("lbr_iiwa_link_0"),
        "{err}"
    );
    // Panda: the flange is 0.107 m beyond link 7 along its z axis.
    let p = Chain::panda();
    let qp = [0.1, -0.3, 0.2, -2.0, 0.1, 1.8, 0.5];
    let l7 = p.link_pose(&qp, "panda_link7").unwrap();
    let l8 = p.tip_pose(&qp);
    let d = l7.inverse() * l8;
    assert!((d.translation.vector - Vector3::new(0.0, 0.0, 0.107)).norm() < 1e-12);
}

fn energy(c: &Chain, q: &[f64], qd: &[f64]) -> (f64, f64) {
    let k = c.kinetic_energy(q, qd);
    (k + c.potential_energy(q), k)
}

#[test]
fn free_undamped_arm_conserves_energy() {
    // No torque, no friction: RK4 at 1 kHz for 2 s from a bent, moving state.
    for (name, c) in robots() {
        let n = c.dof();
        let mut q: Vec<f64> = c.joints().iter().map(|j| j.limits.middle()).collect();
        q[1] += 0.6;
        q[3] = if name == "panda" { -1.2 } else { -0.9 };
        let mut qd = vec![0.5; n];
        let (e0, _) = energy(&c, &q, &qd);
        let tau = vec![0.0; n];
        let mut worst: f64 = 0.0;
        let mut kmax: f64 = 0.0;
        for _ in 0..2000 {
            Integrator::Rk4
                .step(&c, 0.0, &tau, 1e-3, &mut q, &mut qd)
                .unwrap();
            let (e, k) = energy(&c, &q, &qd);
            worst = worst.max((e - e0).abs());
            kmax = kmax.max(k);
        }
        let rel_total = worst / e0.abs();
        let rel_swing = worst / kmax;
        eprintln!(
            "{name}: E0 = {e0:.4} J, max kinetic {kmax:.3} J, max |E - E0| = {worst:.3e} J \
             ({rel_total:.2e} of |E0|, {rel_swing:.2e} of the max kinetic energy)"
        );
        // The arm really moves (it falls), and energy drifts < 0.1 % of
        // both the total and the kinetic energy it gains.
        assert!(kmax > 1.0, "{name}: kinetic energy only {kmax}");
        assert!(
            rel_total < 1e-3 && rel_swing < 1e-3,
            "{name}: drift {worst}"
        );
    }
}

#[test]
fn chain_rejects_bad_urdfs_with_clear_errors() {
    use proguide::robot::{chain_from_urdf_str, BuiltinRobot};
    let e = BuiltinRobot::Iiwa14
        .chain(Some("nope"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"nope\"") && e.contains("lbr_iiwa_link_7"),
        "{e}"
    );
    let e = chain_from_urdf_str("<robot name='x'><link name='a'/>", None, "bad.urdf")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("bad.urdf"), "{e}");
    let e = chain_from_urdf_str(proguide::robot::PANDA_URDF, None, "panda.urdf")
        .unwrap_err()
        .to_string();
    assert!(e.contains("--tip") && e.contains("panda_leftfinger"), "{e}");
    let e = BuiltinRobot::Iiwa14
        .chain(Some("lbr_iiwa_link_0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no movable joint"), "{e}");
    let e = BuiltinRobot::from_name("ur5").unwrap_err().to_string();
    assert!(e.contains("ur5") && e.contains("iiwa14"), "{e}");
    let c = Chain::iiwa14();
    assert!(c.check_joint_vector("--q", &[0.0; 6]).is_err());
    assert!(c
        .check_joint_vector("--q", &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
        .is_err());
    // Limits, effort and velocity are read.
    let j = &c.joints()[0];
    assert!((j.limits.upper - 2.96705972839).abs() < 1e-12 && j.limits.effort == 300.0);
    assert_eq!(j.limits.velocity, 10.0);
    let p = Chain::panda();
    assert_eq!(p.joints()[3].limits.upper, 0.0);
    assert_eq!(p.dof(), 7);
}
