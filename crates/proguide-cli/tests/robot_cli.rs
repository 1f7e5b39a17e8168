//! End-to-end tests of `proguide robot`: JSON outputs against the library,
//! and one clear error line with a non-zero exit for bad input.

use proguide::robot::{tool_offset, Chain};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn robot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_proguide"))
        .arg("robot")
        .args(args)
        .output()
        .expect("run proguide")
}

fn json_ok(args: &[&str]) -> Value {
    let o = robot(args);
    assert!(
        o.status.success(),
        "proguide robot {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

/// Non-zero exit, one `error:` line on stderr containing `needle`, no panic.
fn fails_with(args: &[&str], needle: &str) {
    let o = robot(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "{args:?}: expected failure; stderr: {err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(
        lines.len(),
        1,
        "{args:?}: expected one error line, got: {err}"
    );
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(needle), "expected {needle:?} in: {err}");
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(nums).collect()
}

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data")
        .join(rel)
}

const Q: &str = "0.3,-0.4,0.5,-1.1,0.2,0.7,-0.3";
const QV: [f64; 7] = [0.3, -0.4, 0.5, -1.1, 0.2, 0.7, -0.3];

#[test]
fn info_lists_joints_limits_and_tip() {
    let v = json_ok(&["info"]);
    assert_eq!(v["tip"], "lbr_iiwa_link_7");
    assert_eq!(v["joints"].as_array().unwrap().len(), 7);
    assert_eq!(v["joints"][0], "lbr_iiwa_joint_1");
    let (lo, hi) = (nums(&v["lower"]), nums(&v["upper"]));
    assert_eq!(lo.len(), 7);
    assert!((hi[1] - 2.09439510239).abs() < 1e-12 && (lo[1] + 2.09439510239).abs() < 1e-12);
    let p = json_ok(&["info", "--robot", "panda"]);
    assert_eq!(p["tip"], "panda_link8");
    assert_eq!(p["joints"][6], "panda_joint7");
    let h = json_ok(&["info", "--robot", "panda", "--tip", "panda_hand"]);
    assert_eq!(h["tip"], "panda_hand");
    let f = json_ok(&[
        "info",
        "--urdf",
        data("robots/kuka_iiwa14.urdf").to_str().unwrap(),
    ]);
    assert_eq!(f["tip"], "lbr_iiwa_link_7");
}

#[test]
fn fk_jacobian_rnea_mass_match_the_library() {
    let c = Chain::iiwa14();
    let v = json_ok(&["fk", "--q", Q]);
    let pose = c.tip_pose(&QV);
    let p = nums(&v["position"]);
    let r = matrix(&v["rotation"]);
    let rot = pose.rotation.to_rotation_matrix();
    for i in 0..3 {
        assert_eq!(p[i], pose.translation.vector[i]);
        for j in 0..3 {
            assert_eq!(r[i][j], rot[(i, j)]);
        }
    }
    let j = matrix(&json_ok(&["jacobian", "--q", Q])["jacobian"]);
    let jl = c.jacobian(&QV);
    assert_eq!(j.len(), 6);
    for (i, row) in j.iter().enumerate() {
        assert_eq!(row.len(), 7);
        for (k, x) in row.iter().enumerate() {
            assert_eq!(*x, jl[(i, k)]);
        }
    }
    let qd = "0.1,0.2,-0.3,0.4,-0.5,0.6,-0.7";
    let qdd = "1,-1,0.5,-0.5,2,-2,0";
    let tau = nums(&json_ok(&["rnea", "--q", Q, "--qd", qd, "--qdd", qdd])["tau"]);
    let mut tl = [0.0; 7];
    c.rnea(
        &QV,
        &[0.1, 0.2, -0.3, 0.4, -0.5, 0.6, -0.7],
        &[1.0, -1.0, 0.5, -0.5, 2.0, -2.0, 0.0],
        &mut tl,
    );
    assert_eq!(tau, tl.to_vec());
    let m = matrix(&json_ok(&["mass", "--q", Q])["mass"]);
    let ml = c.mass_matrix(&QV);
    assert_eq!(m.len(), 7);
    for i in 0..7 {
        for k in 0..7 {
            assert_eq!(m[i][k], ml[(i, k)]);
            assert_eq!(m[i][k], m[k][i]);
        }
    }
    // Panda through the --robot flag.
    let pv = json_ok(&["fk", "--robot", "panda", "--q", "0,-0.3,0,-2,0,1.8,0.8"]);
    let pp = Chain::panda().tip_pose(&[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]);
    assert_eq!(nums(&pv["position"])[2], pp.translation.vector.z);
}

#[test]
fn ik_reaches_tool_down_and_full_pose_targets() {
    let c = Chain::iiwa14();
    let v = json_ok(&[
        "ik",
        "--position",
        "0.55,0.1,0.25",
        "--tool-down",
        "--tool-length",
        "0.225",
        "--seed-q",
        "0,0.6,0,-1.4,0,1.1,0",
    ]);
    assert_eq!(v["converged"], true);
    let q = nums(&v["q"]);
    let tool = c.tool_pose(&q, &tool_offset(0.225));
    let err = (tool.translation.vector - nalgebra::Vector3::new(0.55, 0.1, 0.25)).norm();
    assert!(err <= 1e-3 && v["position_error"].as_f64().unwrap() <= 1e-3);
    let axis = tool.rotation * nalgebra::Vector3::z();
    assert!(axis.z < -0.9998);
    assert!(v["rotation_error"].as_f64().unwrap() <= 1f64.to_radians());
    // A full pose taken from FK at a known configuration.
    let fk = json_ok(&["fk", "--q", Q]);
    let p = nums(&fk["position"]);
    let r: Vec<String> = matrix(&fk["rotation"])
        .concat()
        .iter()
        .map(|x| format!("{x}"))
        .collect();
    let pos = format!("{},{},{}", p[0], p[1], p[2]);
    let v = json_ok(&[
        "ik",
        "--position",
        &pos,
        "--rotation",
        &r.join(","),
        "--seed-q",
        "0.2,-0.3,0.4,-1.0,0.1,0.8,-0.2",
    ]);
    assert_eq!(v["converged"], true);
    assert!(v["position_error"].as_f64().unwrap() <= 1e-5);
    assert!(v["rotation_error"].as_f64().unwrap() <= 1e-4);
}

#[test]
fn bad_input_is_one_clear_error_line() {
    fails_with(&["fk", "--q", "1,2"], "--q: expected 7 values");
    fails_with(&["fk", "--q", "0,0,0,0,0,0,nan"], "--q");
    fails_with(&["fk", "--q", "0,0,0,0,0,0,inf"], "not finite");
    fails_with(&["fk"], "--q: required");
    fails_with(&["jacobian", "--q", "0,0,0,0,0,0,0,0"], "got 8");
    fails_with(
        &[
            "rnea",
            "--q",
            "0,0,0,0,0,0,0",
            "--qd",
            "0",
            "--qdd",
            "0,0,0,0,0,0,0",
        ],
        "--qd",
    );
    fails_with(
        &["mass", "--robot", "panda", "--q", "0,0,0,0,0,0,0,0,0"],
        "--q",
    );
    fails_with(&["info", "--tip", "nope"], "\"nope\"");
    fails_with(&["info", "--tip", "nope"], "lbr_iiwa_link_7");
    fails_with(&["info", "--robot", "ur5"], "ur5");
    fails_with(
        &["info", "--urdf", "/nonexistent/robot.urdf"],
        "/nonexistent/robot.urdf",
    );
    let dir = std::env::temp_dir().join(format!("proguide-robot-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken.urdf");
    std::fs::write(&bad, "<robot name='r'><link name='a'></robot>").unwrap();
    fails_with(&["info", "--urdf", bad.to_str().unwrap()], "broken.urdf");
    let cyc = dir.join("unknown_link.urdf");
    std::fs::write(
        &cyc,
        "<robot name='r'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>\
         <child link='b'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/>\
         </joint></robot>",
    )
    .unwrap();
    fails_with(&["info", "--urdf", cyc.to_str().unwrap()], "unknown link");
    fails_with(
        &[
            "info",
            "--urdf",
            data("robots/franka_panda.urdf").to_str().unwrap(),
        ],
        "panda_leftfinger",
    );
    fails_with(
        &[
            "info",
            "--urdf",
            data("robots/kuka_iiwa14.urdf").to_str().unwrap(),
            "--robot",
            "panda",
        ],
        "cannot be used with",
    );
    fails_with(&["ik", "--position", "0.5,0,0.3"], "--tool-down");
    fails_with(&["ik", "--position", "0.5,0", "--tool-down"], "--position");
    fails_with(
        &["ik", "--position", "0.5,0,nan", "--tool-down"],
        "--position",
    );
    fails_with(
        &[
            "ik",
            "--position",
            "0.5,0,0.3",
            "--rotation",
            "1,0,0,0,1,0,0,0,2",
        ],
        "not a rotation matrix",
    );
    fails_with(
        &["ik", "--position", "0.5,0,0.3", "--rotation", "1,0,0"],
        "expected 9 values",
    );
    fails_with(
        &[
            "ik",
            "--position",
            "0.5,0,0.3",
            "--tool-down",
            "--seed-q",
            "0,0",
        ],
        "--seed-q",
    );
    let _ = std::fs::remove_dir_all(&dir);
}
