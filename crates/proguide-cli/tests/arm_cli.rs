//! `proguide plan` and `query` on an arm model: the CSV's columns, a plan at
//! rest at both ends, and one clear error line for bad input.

mod common;
use common::*;
use proguide::selfimprove::Task;
use proguide::tasks::arm::{ArmSettings, ArmTask};

fn plan(args: &[&str]) -> std::process::Output {
    run(bin().arg("plan").args(args))
}

#[test]
fn plan_writes_joint_trajectory_at_rest_at_both_ends() {
    let d = tmp("arm-plan");
    let model = arm_model(&d);
    let out = d.join("plan.csv");
    let o = plan(&[
        model.to_str().unwrap(),
        "--env",
        "0.65,0.2,0.55,0.30",
        "--rate",
        "100",
        "-o",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 22);
    assert_eq!(header[0], "t");
    assert_eq!(header[1], "q1");
    assert_eq!(header[8], "qd1");
    assert_eq!(header[21], "qdd7");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 301);
    assert_eq!(rows[0][0], 0.0);
    assert!((rows[300][0] - 3.0).abs() < 1e-12);
    for r in [&rows[0], &rows[300]] {
        assert!(r[8..15].iter().all(|v| v.abs() < 1e-9), "{r:?}");
    }
    // The final configuration puts the tool tip on the target.
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let q = &rows[300][1..8];
    let p = task
        .robot
        .chain()
        .tool_pose(q, &task.robot.ik().tool())
        .translation
        .vector;
    assert!(
        (p.x - 0.55).abs() < 0.02 && (p.y - 0.30).abs() < 0.02,
        "{p:?}"
    );
    assert_eq!(task.shape().steps, 100);

    // query on the same model gives a 2-DoF ProMP.
    let o = run(bin()
        .arg("query")
        .arg(&model)
        .args(["--env", "0.65,0.2,0.55,0.30"]));
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["dofs"], 2);
}

#[test]
fn plan_errors_are_one_line() {
    let d = tmp("arm-plan-errors");
    let model = arm_model(&d);
    let m = model.to_str().unwrap();
    let out = d.join("p.csv");
    let o = out.to_str().unwrap();
    fails_with(&plan(&[m, "--env", "0.5,0.1,0.6", "-o", o]), "4 values");
    fails_with(&plan(&[m, "--env", "0.5,NaN,0.6,0.1", "-o", o]), "finite");
    fails_with(
        &plan(&[m, "--env", "0.5,0.1,0.6,0.1", "--duration", "0", "-o", o]),
        "--duration",
    );
    fails_with(
        &plan(&[m, "--env", "0.5,0.1,0.6,0.1", "--robot", "ur5", "-o", o]),
        "--robot",
    );
    fails_with(
        &plan(&[
            "/nonexistent/model.json",
            "--env",
            "0.5,0.1,0.6,0.1",
            "-o",
            o,
        ]),
        "model.json",
    );
    assert!(!out.exists(), "no partial output");
}
