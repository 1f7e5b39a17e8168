//! Kinematics and dynamics against an independent rigid-body implementation:
//! Pinocchio's values in `tests/fixtures/robot/*.json` (written by
//! `tools/robot_reference.py`), compared to 1e-9.

// Tests index several joint arrays in step.
#![allow(clippy::needless_range_loop)]

use proguide::robot::{BuiltinRobot, Chain};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn fixture(name: &str) -> Value {
    let path = format!(
        "{}/tests/fixtures/robot/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn vec(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vec).collect()
}

fn close(what: &str, k: usize, got: f64, want: f64) -> f64 {
    let err = (got - want).abs();
    assert!(
        err <= TOL * want.abs().max(1.0),
        "{what} sample {k}: got {got}, reference {want} (error {err:e})"
    );
    err
}

fn check(name: &str, chain: &Chain) {
    let doc = fixture(name);
    let names: Vec<String> = doc["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(chain.joint_names(), names, "{name}: joint order");
    assert_eq!(chain.tip_link(), doc["tip"].as_str().unwrap());
    assert_eq!(chain.base_link(), doc["base"].as_str().unwrap());
    let n = chain.dof();
    let samples = doc["samples"].as_array().unwrap();
    assert!(samples.len() >= 20);
    let mut worst = [0.0f64; 5];
    for (k, s) in samples.iter().enumerate() {
        let (q, qd, qdd) = (vec(&s["q"]), vec(&s["qd"]), vec(&s["qdd"]));
        let pose = chain.tip_pose(&q);
        let p = vec(&s["tip_position"]);
        let r = mat(&s["tip_rotation"]);
        let rot = pose.rotation.to_rotation_matrix();
        for i in 0..3 {
            worst[0] = worst[0].max(close("position", k, pose.translation.vector[i], p[i]));
            for j in 0..3 {
                worst[0] = worst[0].max(close("rotation", k, rot[(i, j)], r[i][j]));
            }
        }
        let jac = chain.jacobian(&q);
        let jr = mat(&s["jacobian"]);
        for i in 0..6 {
            for j in 0..n {
                worst[1] = worst[1].max(close("jacobian", k, jac[(i, j)], jr[i][j]));
            }
        }
        let mut tau = vec![0.0; n];
        chain.rnea(&q, &qd, &qdd, &mut tau);
        for (i, want) in vec(&s["tau"]).iter().enumerate() {
            worst[2] = worst[2].max(close("rnea", k, tau[i], *want));
        }
        let mut h = vec![0.0; n];
        chain.bias_forces(&q, &qd, &mut h);
        for (i, want) in vec(&s["bias"]).iter().enumerate() {
            worst[3] = worst[3].max(close("bias", k, h[i], *want));
        }
        let m = chain.mass_matrix(&q);
        let mr = mat(&s["mass"]);
        for i in 0..n {
            for j in 0..n {
                worst[4] = worst[4].max(close("crba", k, m[(i, j)], mr[i][j]));
            }
        }
    }
    eprintln!(
        "{name}: max abs error vs Pinocchio: pose {:.1e}, jacobian {:.1e}, rnea {:.1e}, bias {:.1e}, crba {:.1e} ({} samples)",
        worst[0],
        worst[1],
        worst[2],
        worst[3],
        worst[4],
        samples.len()
    );
}

#[test]
fn iiwa14_matches_pinocchio() {
    check("iiwa14", &Chain::iiwa14());
}

#[test]
fn panda_matches_pinocchio() {
    check("panda", &Chain::panda());
}

#[test]
fn panda_hand_through_fixed_joints_matches_pinocchio() {
    check(
        "panda_hand",
        &BuiltinRobot::Panda.chain(Some("panda_hand")).unwrap(),
    );
}

#[test]
fn iiwa14_from_the_vendored_file_equals_the_embedded_one() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/robots/kuka_iiwa14.urdf");
    let from_file = proguide::robot::chain_from_urdf_file(&path, None).unwrap();
    let q = [0.3, -0.4, 0.5, -1.1, 0.2, 0.7, -0.3];
    let a = from_file.tip_pose(&q);
    let b = Chain::iiwa14().tip_pose(&q);
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-15);
    assert_eq!(from_file.tip_link(), "lbr_iiwa_link_7");
}
