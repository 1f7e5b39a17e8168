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

/// `guide eval --model` on an arm model starts from the arm task's guide
/// lengths (end capture 0.05 m, re-acquisition 0.03 m, as the teleoperation
/// study): a device 3 cm before the mean's end is at phase 1, and
/// `--end-capture 0` turns that off.
#[test]
fn guide_eval_with_an_arm_model_uses_the_arm_guide_lengths() {
    let d = tmp("arm-guide");
    let model = arm_model(&d);
    let m = model.to_str().unwrap();
    let eval = |pos: [f64; 2], extra: &[&str]| -> serde_json::Value {
        let o = run(bin()
            .args(["guide", "eval", "--model", m, "--env", "0.65,0.2,0.55,0.30"])
            .arg("--pos")
            .arg(format!("{},{}", pos[0], pos[1]))
            .args(extra));
        ok(&o);
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    let xy = |v: &serde_json::Value| {
        [
            v["mean"][0].as_f64().unwrap(),
            v["mean"][1].as_f64().unwrap(),
        ]
    };
    // The mean's end: where the guide of a device at the target points.
    let end = eval([0.55, 0.30], &["--prev-phase", "1"]);
    let e = xy(&end);
    let start = proguide::tasks::arm::START;
    let (dx, dy) = (e[0] - start[0], e[1] - start[1]);
    let len = dx.hypot(dy);
    let before = [e[0] - 0.03 * dx / len, e[1] - 0.03 * dy / len];
    let captured = eval(before, &[]);
    assert_eq!(num(&captured, "phase"), 1.0, "{captured}");
    let free = eval(before, &["--end-capture", "0"]);
    assert!(num(&free, "phase") < 0.99, "{free}");
}

#[test]
fn plan_refines_with_pro_when_no_inferred_path_passes() {
    // The small model's single GP infers about the direct path; a cylinder
    // 8 cm beside the line from the start to the target: the inferred path
    // passes it closer than the 0.10 m the success test asks. Without
    // refinement that is an error and nothing is written; by default PRO
    // refines the inference and the plan's tool tip clears the cylinder.
    let d = tmp("arm-plan-refine");
    let model = arm_model(&d);
    let m = model.to_str().unwrap();
    let out = d.join("plan.csv");
    let o = out.to_str().unwrap();
    let env = "0.421,0.0132,0.55,0.3";
    let plain = plan(&[m, "--env", env, "--rate", "100", "-o", o, "--no-refine"]);
    fails_with(&plain, "passes the arm task's success test");
    assert!(String::from_utf8_lossy(&plain.stderr)
        .contains("from the cylinder's axis (needs 0.1000 m)"));
    assert!(!out.exists());
    let r = plan(&[m, "--env", env, "--rate", "100", "-o", o]);
    ok(&r);
    let note = String::from_utf8_lossy(&r.stderr);
    assert!(note.contains("mode single refined by PRO ("), "{note}");
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let tool = task.robot.ik().tool();
    let mut closest = f64::INFINITY;
    let mut last = [0.0; 2];
    for l in text.lines().skip(1) {
        let row: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
        let p = task
            .robot
            .chain()
            .tool_pose(&row[1..8], &tool)
            .translation
            .vector;
        closest = closest.min((p.x - 0.421).hypot(p.y - 0.0132));
        last = [p.x, p.y];
    }
    assert!(
        closest >= 0.098,
        "the executed tool tip passes {closest} m from the axis"
    );
    assert!((last[0] - 0.55).hypot(last[1] - 0.3) <= 0.02, "{last:?}");
}
