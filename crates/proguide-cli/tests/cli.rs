//! End-to-end tests of the `proguide` binary: the commands of docs/cli.md on real
//! LASA data, and one clear error line with a non-zero exit for bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proguide"))
}

fn lasa(shape: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../data/lasa/{shape}.csv"));
    assert!(
        p.exists(),
        "missing real data file {} (vendored under data/lasa/; see data/README.md)",
        p.display()
    );
    p
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proguide-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("run proguide")
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "command failed: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
}

/// Bad input: non-zero exit, exactly one line on stderr starting with `error:`,
/// containing `needle`, and never a panic.
fn fails_with(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "expected failure, got success; stderr: {err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one error line, got: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(needle), "expected {needle:?} in: {err}");
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

const TASK: &str = r#"
steps = 100
beta = 2.0
max_iterations = 100
relevance_samples = 200
sigma_rel2 = 1e-3

[[objective]]
kind = "via"
point = [-17.0, 31.0]

[[objective]]
kind = "end"
point = [0.0, 0.0]
"#;

#[test]
fn fit_sample_condition_relevance_optimize_on_lasa() {
    let d = tmp("pipeline");
    let promp = d.join("promp.json");
    ok(&run(bin()
        .args(["fit", "--demos"])
        .arg(lasa("Angle"))
        .args(["--basis", "10", "-o"])
        .arg(&promp)));
    let p = json(&promp);
    assert_eq!(p["format"], "proguide.promp.v1");
    assert_eq!(p["dofs"], 2);
    assert_eq!(p["mean"].as_array().unwrap().len(), 20);
    assert_eq!(p["cov"].as_array().unwrap().len(), 20);
    assert_eq!(p["dof_names"], serde_json::json!(["x", "y"]));

    let samples = d.join("samples.csv");
    ok(&run(bin()
        .arg("sample")
        .arg(&promp)
        .args(["--n", "4", "--seed", "3", "-o"])
        .arg(&samples)));
    let text = std::fs::read_to_string(&samples).unwrap();
    assert!(text.starts_with("demo,t,x,y\n"));
    assert_eq!(text.lines().count(), 1 + 4 * 100);
    // Same seed, same samples.
    let samples2 = d.join("samples2.csv");
    ok(&run(bin()
        .arg("sample")
        .arg(&promp)
        .args(["--n", "4", "--seed", "3", "-o"])
        .arg(&samples2)));
    assert_eq!(text, std::fs::read_to_string(&samples2).unwrap());

    let cond = d.join("cond.json");
    ok(&run(bin()
        .arg("condition")
        .arg(&promp)
        .args(["--phase", "0.5", "--point", "-20,-5", "-o"])
        .arg(&cond)));
    let c = proguide::io::read_promp(&cond).unwrap();
    let a = c.basis().activations(0.5);
    let x: f64 = (0..10).map(|i| a[i] * c.weights().mean[i]).sum();
    let y: f64 = (0..10).map(|i| a[i] * c.weights().mean[10 + i]).sum();
    assert!(
        (x + 20.0).abs() < 1e-3 && (y + 5.0).abs() < 1e-3,
        "({x}, {y})"
    );

    let task = d.join("task.toml");
    std::fs::write(&task, TASK).unwrap();
    let rel = d.join("relevance.json");
    ok(&run(bin()
        .arg("relevance")
        .arg(&promp)
        .arg("--task")
        .arg(&task)
        .args(["-o"])
        .arg(&rel)));
    let r = json(&rel);
    assert_eq!(r["objectives"], serde_json::json!(["via", "end"]));
    assert_eq!(r["samples"], 200);
    let end_rel: Vec<f64> = r["relevance"][1]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(end_rel.len(), 20);
    // The end point depends most on the last weight of a DoF.
    let imax = (0..20)
        .max_by(|&i, &j| end_rel[i].total_cmp(&end_rel[j]))
        .unwrap();
    assert!(
        imax == 9 || imax == 19,
        "most relevant weight for `end`: {imax}"
    );

    for algo in ["pro", "rwr"] {
        let res = d.join(format!("result-{algo}.json"));
        ok(&run(bin()
            .arg("optimize")
            .arg(&promp)
            .arg("--task")
            .arg(&task)
            .args(["--algo", algo, "--quiet", "-o"])
            .arg(&res)));
        let v = json(&res);
        assert_eq!(v["algo"], algo);
        let it = v["iterations"].as_u64().unwrap();
        assert!((1..=100).contains(&it));
        assert!(v["stopped"] == "converged" || v["stopped"] == "max_iterations");
        let trace = v["trace"].as_array().unwrap();
        assert_eq!(trace.len() as u64, it);
        let last = &trace[trace.len() - 1]["mean_trajectory_objectives"];
        assert!(last["via"].as_f64().unwrap() < 1.0, "{algo}: {last}");
        assert!(last["end"].as_f64().unwrap() < 1.0, "{algo}: {last}");
        let p = &v["promp"];
        assert_eq!(p["format"], "proguide.promp.v1");
        assert_eq!(
            p["var"].as_array().unwrap().len(),
            20,
            "{algo} writes a diagonal ProMP"
        );
    }
}

/// Symmetric and positive semi-definite (smallest eigenvalue at least
/// `-1e-12` times the trace), from the JSON rows of a `cov`.
fn assert_symmetric_psd(cov: &serde_json::Value) -> Vec<f64> {
    let rows = cov.as_array().unwrap();
    let n = rows.len();
    let c: Vec<f64> = rows
        .iter()
        .flat_map(|r| {
            let r = r.as_array().unwrap();
            assert_eq!(r.len(), n);
            r.iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>()
        })
        .collect();
    for i in 0..n {
        for j in 0..n {
            assert_eq!(c[i * n + j], c[j * n + i], "cov ({i}, {j})");
        }
    }
    let trace: f64 = (0..n).map(|i| c[i * n + i]).sum();
    let min = nalgebra::DMatrix::from_row_slice(n, n, &c)
        .symmetric_eigen()
        .eigenvalues
        .min();
    assert!(min >= -1e-12 * trace, "eigenvalue {min} (trace {trace})");
    c
}

#[test]
fn optimize_pro_with_a_full_covariance_on_lasa() {
    let d = tmp("pro-full");
    let promp = d.join("promp.json");
    ok(&run(bin()
        .args(["fit", "--demos"])
        .arg(lasa("Angle"))
        .args(["--basis", "10", "-o"])
        .arg(&promp)));
    let task = d.join("task.toml");
    std::fs::write(&task, TASK).unwrap();
    let optimize = |task: &Path, extra: &[&str], out: &Path| {
        run(bin()
            .arg("optimize")
            .arg(&promp)
            .arg("--task")
            .arg(task)
            .args(extra)
            .args(["--quiet", "-o"])
            .arg(out))
    };
    // From the demonstrations' (rank-deficient) full covariance and from --init-var.
    for (name, extra) in [
        ("fitted", vec!["--cov", "full"]),
        ("init-var", vec!["--cov", "full", "--init-var", "1"]),
    ] {
        let res = d.join(format!("full-{name}.json"));
        ok(&optimize(&task, &extra, &res));
        let v = json(&res);
        assert_eq!(v["algo"], "pro");
        let last = &v["trace"].as_array().unwrap().last().unwrap()["mean_trajectory_objectives"];
        assert!(last["via"].as_f64().unwrap() < 1.0, "{name}: {last}");
        assert!(last["end"].as_f64().unwrap() < 1.0, "{name}: {last}");
        let p = &v["promp"];
        assert!(
            p.get("var").is_none(),
            "{name}: a full covariance is written as `cov`"
        );
        let c = assert_symmetric_psd(&p["cov"]);
        assert_eq!(c.len(), 400);
        // The ProMP reads back (docs/formats.md) with the same covariance.
        let back = d.join(format!("back-{name}.json"));
        std::fs::write(&back, serde_json::to_string(p).unwrap()).unwrap();
        let q = proguide::io::read_promp(&back).unwrap();
        assert_eq!(q.weights().full_cov(), c);
    }
    // The task file's `cov = "full"` is the same run as the flag; `--cov diag` overrides it.
    let task_full = d.join("task-full.toml");
    std::fs::write(&task_full, format!("cov = \"full\"\n{TASK}")).unwrap();
    let from_file = d.join("from-file.json");
    ok(&optimize(&task_full, &[], &from_file));
    assert_eq!(
        std::fs::read_to_string(&from_file).unwrap(),
        std::fs::read_to_string(d.join("full-fitted.json")).unwrap()
    );
    let diag = d.join("diag.json");
    ok(&optimize(&task_full, &["--cov", "diag"], &diag));
    assert_eq!(json(&diag)["promp"]["var"].as_array().unwrap().len(), 20);
    // Errors: one line each.
    fails_with(
        &optimize(&task_full, &["--algo", "rwpo"], &d.join("x.json")),
        "task-full.toml: cov = \"full\": RWPO",
    );
    fails_with(
        &optimize(
            &task,
            &["--cov", "full", "--relevance-samples", "10"],
            &d.join("x.json"),
        ),
        "--relevance-samples: full-covariance PRO",
    );
    let few = d.join("few.toml");
    std::fs::write(
        &few,
        TASK.replace("relevance_samples = 200", "relevance_samples = 12"),
    )
    .unwrap();
    fails_with(
        &optimize(&few, &["--cov", "full"], &d.join("x.json")),
        "few.toml: relevance_samples",
    );
    let bad = d.join("bad-cov.toml");
    std::fs::write(&bad, format!("cov = \"fulll\"\n{TASK}")).unwrap();
    let o = optimize(&bad, &[], &d.join("x.json"));
    fails_with(&o, "bad-cov.toml: line 1");
    fails_with(&o, "fulll");
    fails_with(
        &optimize(&task, &["--cov", "fulll"], &d.join("x.json")),
        "fulll",
    );
    assert!(!d.join("x.json").exists());
}

#[test]
fn bad_inputs_give_one_clear_error() {
    let d = tmp("errors");
    let promp = d.join("promp.json");
    ok(&run(bin()
        .args(["fit", "--demos"])
        .arg(lasa("CShape"))
        .args(["-o"])
        .arg(&promp)));

    // Missing file.
    let o = run(bin()
        .args(["fit", "--demos", "/nonexistent/demos.csv", "-o"])
        .arg(d.join("x.json")));
    fails_with(&o, "/nonexistent/demos.csv");
    // Malformed CSV: the line is named.
    let bad = d.join("bad.csv");
    std::fs::write(&bad, "demo,t,x,y\n0,0,1,2\n0,1,1,oops\n").unwrap();
    fails_with(
        &run(bin()
            .args(["fit", "--demos"])
            .arg(&bad)
            .args(["-o"])
            .arg(d.join("x.json"))),
        "line 3",
    );
    // Basis too small.
    fails_with(
        &run(bin()
            .args(["fit", "--basis", "1", "--demos"])
            .arg(lasa("CShape"))
            .args(["-o"])
            .arg(d.join("x.json"))),
        "basis",
    );
    // Phase out of range and wrong point length.
    fails_with(
        &run(bin()
            .arg("condition")
            .arg(&promp)
            .args(["--phase", "2", "--point", "0,0", "-o"])
            .arg(d.join("c.json"))),
        "phase",
    );
    fails_with(
        &run(bin()
            .arg("condition")
            .arg(&promp)
            .args(["--phase", "0.5", "--point", "0", "-o"])
            .arg(d.join("c.json"))),
        "point",
    );
    // Unknown objective kind in a task file.
    let task = d.join("bad.toml");
    std::fs::write(
        &task,
        "steps = 100\nbeta = 10.0\n[[objective]]\nkind = \"teleport\"\npoint = [0.0, 0.0]\n",
    )
    .unwrap();
    fails_with(
        &run(bin()
            .arg("optimize")
            .arg(&promp)
            .arg("--task")
            .arg(&task)
            .args(["-o"])
            .arg(d.join("r.json"))),
        "teleport",
    );
    // Steps mismatch between the task and the ProMP.
    std::fs::write(
        &task,
        "steps = 50\nbeta = 10.0\n[[objective]]\nkind = \"end\"\npoint = [0.0, 0.0]\n",
    )
    .unwrap();
    fails_with(
        &run(bin()
            .arg("optimize")
            .arg(&promp)
            .arg("--task")
            .arg(&task)
            .args(["-o"])
            .arg(d.join("r.json"))),
        "steps",
    );
    // --cov full with RWPO (diagonal only).
    std::fs::write(
        &task,
        "steps = 100\nbeta = 10.0\n[[objective]]\nkind = \"end\"\npoint = [0.0, 0.0]\n",
    )
    .unwrap();
    fails_with(
        &run(bin()
            .arg("optimize")
            .arg(&promp)
            .arg("--task")
            .arg(&task)
            .args(["--algo", "rwpo", "--cov", "full", "-o"])
            .arg(d.join("r.json"))),
        "--cov full: RWPO",
    );
    // A negative parameter on the command line.
    fails_with(
        &run(bin()
            .arg("optimize")
            .arg(&promp)
            .arg("--task")
            .arg(&task)
            .args(["--init-var", "-1", "-o"])
            .arg(d.join("r.json"))),
        "--init-var",
    );
    // One demonstration: zero covariance, optimize refuses without --init-var and works with it.
    let one = d.join("one.csv");
    std::fs::write(&one, "demo,t,x,y\n0,0,0,0\n0,1,1,1\n0,2,2,2\n").unwrap();
    let p1 = d.join("p1.json");
    ok(&run(bin()
        .args(["fit", "--demos"])
        .arg(&one)
        .args(["-o"])
        .arg(&p1)));
    fails_with(
        &run(bin()
            .arg("optimize")
            .arg(&p1)
            .arg("--task")
            .arg(&task)
            .args(["-o"])
            .arg(d.join("r.json"))),
        "--init-var",
    );
    ok(&run(bin()
        .arg("optimize")
        .arg(&p1)
        .arg("--task")
        .arg(&task)
        .args(["--init-var", "0.01", "--iterations", "5", "--quiet", "-o"])
        .arg(d.join("r.json"))));
    // A malformed ProMP file names the field.
    let bad_p = d.join("bad_promp.json");
    std::fs::write(&bad_p, r#"{"format": "proguide.promp.v1", "dofs": 2, "basis": {"n": 3, "width": 0.3, "centers": [0, 0.5, 1]}, "steps": 10, "mean": [1, 2], "var": [1, 1]}"#).unwrap();
    fails_with(
        &run(bin()
            .arg("sample")
            .arg(&bad_p)
            .args(["--n", "2", "-o"])
            .arg(d.join("s.csv"))),
        "mean",
    );
    // Nothing half-written is left behind by failures.
    assert!(!d.join("r.json").exists() || json(&d.join("r.json"))["algo"] == "pro");
}

#[test]
fn reproduce_fig4_writes_summary_plots_and_report() {
    let d = tmp("fig4");
    ok(&run(bin().args(["reproduce", "fig4", "--out-dir"]).arg(&d)));
    let s = json(&d.join("fig4/summary.json"));
    for m in ["pro", "rwr", "rwpo"] {
        for k in [
            "start_error",
            "window_error",
            "end_error",
            "iterations",
            "seconds",
        ] {
            assert!(s[m][k].is_number(), "summary.{m}.{k} missing: {s}");
        }
    }
    assert!(s["rwpo"]["relevance_seconds"].is_number());
    assert_eq!(s["relevance_samples"], 200);
    assert!(s["relevance_seconds_median"].as_f64().unwrap() > 0.0);
    for k in ["start_error", "window_error", "end_error"] {
        assert!(s["pro"][k].as_f64().unwrap() < 0.01, "pro {k}: {s}");
    }
    for f in [
        "fig4_trajectories.png",
        "fig4_relevance.png",
        "fig4_convergence.png",
        "report.md",
        "demos.csv",
        "relevance.csv",
        "trace.csv",
        "trajectories.csv",
    ] {
        let p = d.join("fig4").join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{} missing or empty", p.display());
    }
    let png = std::fs::read(d.join("fig4/fig4_trajectories.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let report = std::fs::read_to_string(d.join("fig4/report.md")).unwrap();
    assert!(
        report.contains("84.47") && report.contains("0.02"),
        "report compares with the paper's timings"
    );
}

fn without_timing(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().unwrap();
    o.remove("seconds");
    o.remove("timing");
    v
}

#[test]
fn train_is_deterministic_across_thread_counts_and_query_reads_the_model() {
    let d = tmp("train");
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let dir = d.join(format!("t{threads}"));
        ok(&run(bin()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "train",
                "--task",
                "particle",
                "--iterations",
                "25",
                "--seed",
                "3",
                "--quiet",
                "--out-dir",
            ])
            .arg(&dir)));
        outs.push(dir);
    }
    let model_a = std::fs::read(outs[0].join("model.json")).unwrap();
    let model_b = std::fs::read(outs[1].join("model.json")).unwrap();
    assert!(
        model_a == model_b,
        "model.json differs between 1 and 2 threads"
    );
    let sa = without_timing(json(&outs[0].join("summary.json")));
    let sb = without_timing(json(&outs[1].join("summary.json")));
    assert_eq!(sa, sb);
    assert_eq!(sa["iterations"], 25);
    let solved = sa["solved"].as_u64().unwrap();
    assert_eq!(solved + sa["unsolved"].as_u64().unwrap(), 25);
    for m in ["gpr_pro", "gpr_only"] {
        for k in [
            "success_rate",
            "start_error",
            "end_error",
            "clearance_mean",
            "clearance_min",
            "collision_rate",
        ] {
            assert!(sa[m][k].is_number(), "summary.{m}.{k}");
        }
    }
    let model = json(&outs[0].join("model.json"));
    assert_eq!(model["format"], "proguide.mapping.v1");
    assert_eq!(model["envs"].as_array().unwrap().len() as u64, 30 + solved);
    for f in [
        "learning_curves.png",
        "learning_curves.csv",
        "held_out.png",
        "report.md",
        "model.npz",
    ] {
        assert!(outs[0].join(f).exists(), "{f} missing");
    }

    // query: stdout and -o agree, and give a diagonal ProMP of the right size.
    let model_path = outs[0].join("model.json");
    let o = run(bin()
        .arg("query")
        .arg(&model_path)
        .args(["--env", "5,5,8,5"]));
    ok(&o);
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(printed["var"].as_array().unwrap().len(), 20);
    assert_eq!(printed["steps"], 200);
    let qp = d.join("q.json");
    ok(&run(bin()
        .arg("query")
        .arg(&model_path)
        .args(["--env", "5,5,8,5", "-o"])
        .arg(&qp)));
    assert_eq!(json(&qp), printed);
    // The inferred mean equals the library's GP query on the loaded model.
    let m = proguide::MappingModel::load(&model_path).unwrap();
    let (mean, var) = m
        .mapping
        .as_single()
        .unwrap()
        .query(&[5.0, 5.0, 8.0, 5.0])
        .unwrap();
    let pm: Vec<f64> = printed["mean"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let pv: Vec<f64> = printed["var"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(pm, mean);
    assert_eq!(pv, var);

    // Bad queries and models.
    fails_with(
        &run(bin().arg("query").arg(&model_path).args(["--env", "5,5"])),
        "--env",
    );
    fails_with(
        &run(bin()
            .arg("query")
            .arg(&model_path)
            .args(["--env", "5,5,nan,1"])),
        "env",
    );
    let bad = d.join("bad_model.json");
    let mut v = model.clone();
    v["vars"][0] = serde_json::json!([1.0, 2.0]);
    std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
    fails_with(
        &run(bin().arg("query").arg(&bad).args(["--env", "5,5,8,5"])),
        "vars",
    );
    fails_with(
        &run(bin()
            .args(["train", "--task", "nonsense", "--out-dir"])
            .arg(d.join("nonsense"))),
        "unknown task \"nonsense\"",
    );
    fails_with(
        &run(bin()
            .args(["train", "--task", "arm", "--start", "free", "--out-dir"])
            .arg(d.join("arm"))),
        "--start and --objective belong to --task particle",
    );
    // A user dataset with a wrong environment length.
    let ds = d.join("dataset.json");
    std::fs::write(
        &ds,
        r#"{"dof_names": ["x", "y"], "environments": [{"env": [5, 5, 8], "demos": [[[0.5, 5], [5, 5], [8, 5]], [[0.5, 5.1], [5, 5.2], [8, 5]]]}]}"#,
    )
    .unwrap();
    fails_with(
        &run(bin()
            .args([
                "train",
                "--task",
                "particle",
                "--iterations",
                "5",
                "--quiet",
                "--demos",
            ])
            .arg(&ds)
            .arg("--out-dir")
            .arg(d.join("u"))),
        "environments[0].env",
    );
}

#[test]
fn reproduce_beam_quick_writes_summary_plots_and_report() {
    let d = tmp("beam");
    ok(&run(bin()
        .args(["reproduce", "beam", "--quick", "--out-dir"])
        .arg(&d)));
    let s = json(&d.join("beam/summary.json"));
    assert_eq!(s["trials"], 30);
    assert_eq!(s["quick"], true);
    for c in ["unguided", "guided"] {
        for k in ["collision_rate", "completion_rate", "time_s", "effort"] {
            assert!(s[c][k].is_number(), "summary.{c}.{k} missing: {s}");
        }
    }
    for k in [
        "optimized_samples_collision_free",
        "trials_samples_collision_free",
        "guide_call_us",
    ] {
        assert!(s[k].is_number(), "summary.{k} missing: {s}");
    }
    assert!(s["optimized_samples_collision_free"].as_f64().unwrap() >= 0.95);
    assert!(
        s["guided"]["collision_rate"].as_f64().unwrap()
            < s["unguided"]["collision_rate"].as_f64().unwrap()
    );
    for f in [
        "beam_fig6.png",
        "beam_dofs.png",
        "beam_study.png",
        "beam_convergence.png",
        "report.md",
        "demos.csv",
        "study_trials.csv",
        "study_paths.csv",
        "promp_dofs.csv",
        "trace.csv",
        "promp.json",
        "trials_promp.json",
    ] {
        let p = d.join("beam").join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{} missing or empty", p.display());
    }
    // The optimized ProMP is a 6-D guide the guide command accepts.
    let promp = json(&d.join("beam/promp.json"));
    assert_eq!(promp["dofs"], 6);
    assert_eq!(
        promp["orientation_ref"].as_array().map(|a| a.len()),
        Some(4)
    );
    ok(&run(bin()
        .args(["guide", "eval"])
        .arg(d.join("beam/promp.json"))
        .args([
            "--pos",
            "0.5,0.01,0.4",
            "--quat",
            "0.7071068,0.7071068,0,0",
        ])));
    let report = std::fs::read_to_string(d.join("beam/report.md")).unwrap();
    assert!(report.contains("docs/teleoperation.md") && !report.contains("SPEC"));
}
