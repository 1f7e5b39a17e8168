//! `train` end to end: the free-start layout, user datasets, tasks declared
//! in a file, and result folders written as a unit.

mod common;
use common::*;
use std::path::Path;

/// `train --task particle` with a few iterations into `dir`.
fn train_particle(dir: &Path, extra: &[&str]) -> std::process::Output {
    run(bin()
        .args([
            "train",
            "--task",
            "particle",
            "--iterations",
            "20",
            "--quiet",
        ])
        .args(extra)
        .arg("--out-dir")
        .arg(dir))
}

#[test]
fn free_start_trains_from_its_own_demonstrations_and_query_checks_the_layout() {
    let d = tmp("free");
    let out = d.join("sim");
    ok(&train_particle(&out, &["--start", "free"]));
    let s = json(&out.join("summary.json"));
    assert_eq!(s["start"], "free");
    assert_eq!(
        s["env_names"],
        serde_json::json!(["xs", "ys", "xc", "yc", "xg", "yg"])
    );
    assert_eq!(s["data"]["source"], "simulated demonstrator");
    assert_eq!(s["data"]["environments"], 30);
    assert_eq!(s["data"]["demonstrations"], 90);
    let model = json(&out.join("model.json"));
    assert_eq!(model["task"]["layout"], "free");
    assert_eq!(model["envs"][0].as_array().unwrap().len(), 6);
    // The dataset it used has 6 values per environment and trains again.
    let ds = out.join("demonstrations.json");
    let v = json(&ds);
    assert_eq!(v["environments"][0]["env"].as_array().unwrap().len(), 6);
    let again = d.join("again");
    ok(&train_particle(
        &again,
        &["--start", "free", "--demos", ds.to_str().unwrap()],
    ));
    let s2 = json(&again.join("summary.json"));
    assert_eq!(s2["data"]["source"], ds.display().to_string());
    // Same demonstrations, same seed: the same mapping.
    assert_eq!(json(&again.join("model.json"))["means"], model["means"]);
    // The fixed layout refuses 6-value environments and says why.
    fails_with(
        &train_particle(&d.join("bad"), &["--demos", ds.to_str().unwrap()]),
        "use a free start",
    );
    // query checks the environment length against the layout.
    let q = run(bin()
        .args(["query"])
        .arg(out.join("model.json"))
        .args(["--env", "5,5,8,2"]));
    fails_with(&q, "xs, ys, xc, yc, xg, yg");
    let q = run(bin()
        .args(["query"])
        .arg(out.join("model.json"))
        .args(["--env", "0.5,5,5,5,8,2"]));
    ok(&q);
    let p: serde_json::Value = serde_json::from_slice(&q.stdout).unwrap();
    assert_eq!(p["format"], "proguide.promp.v1");
}

#[test]
fn train_takes_the_fit_flags() {
    let d = tmp("fitflags");
    ok(&train_particle(
        &d.join("m"),
        &[
            "--basis", "8", "--width", "0.09", "--steps", "150", "--ridge", "1e-4",
        ],
    ));
    let m = json(&d.join("m/model.json"));
    assert_eq!(m["promp"]["basis"]["n"], 8);
    assert_eq!(m["promp"]["basis"]["width"], 0.09);
    assert_eq!(m["promp"]["steps"], 150);
    assert_eq!(m["means"][0].as_array().unwrap().len(), 16);
    fails_with(&train_particle(&d.join("x"), &["--basis", "1"]), "--basis");
    fails_with(&train_particle(&d.join("x"), &["--ridge", "-1"]), "--ridge");
    fails_with(&train_particle(&d.join("x"), &["--steps", "1"]), "--steps");
    assert!(!d.join("x").exists(), "a refused run wrote its folder");
}

#[test]
fn a_task_file_gives_the_built_in_particle_results_on_the_same_data() {
    let d = tmp("taskfile");
    ok(&train_particle(&d.join("builtin"), &[]));
    let ds = d.join("builtin/demonstrations.json");
    let o = run(bin()
        .args(["train", "--task-file"])
        .arg(task_file("particle.toml"))
        .arg("--demos")
        .arg(&ds)
        .args(["--iterations", "20", "--quiet", "--out-dir"])
        .arg(d.join("file")));
    ok(&o);
    let a = json(&d.join("builtin/summary.json"));
    let b = json(&d.join("file/summary.json"));
    assert_eq!(a["solved"], b["solved"]);
    assert_eq!(a["gpr_pro"]["success_rate"], b["gpr_pro"]["success_rate"]);
    assert_eq!(a["gpr_only"]["success_rate"], b["gpr_only"]["success_rate"]);
    assert_eq!(
        b["gpr_pro"]["objectives"]["end"], a["gpr_pro"]["end_error"],
        "the end objective is the end error"
    );
    assert_eq!(b["task"], "particle");
    assert_eq!(b["success_max"]["walls"], 0.0);
    assert_eq!(
        json(&d.join("file/model.json"))["means"],
        json(&d.join("builtin/model.json"))["means"]
    );
    for f in [
        "learning_curves.png",
        "learning_curves.csv",
        "held_out.csv",
        "held_out.png",
        "report.md",
        "model_gpr_only.json",
        "model.npz",
    ] {
        assert!(d.join("file").join(f).is_file(), "{f}");
    }
    let report = std::fs::read_to_string(d.join("file/report.md")).unwrap();
    assert!(
        report.contains("demonstrations.json: 30 environments, 90 demonstrations"),
        "{report}"
    );
    // A task file needs a dataset.
    let o = run(bin()
        .args(["train", "--task-file"])
        .arg(task_file("particle.toml"))
        .args(["--iterations", "2", "--out-dir"])
        .arg(d.join("nodemos")));
    fails_with(&o, "--demos");
    // A broken task file is one error naming the file and the field.
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(task_file("particle.toml"))
            .unwrap()
            .replace(r#"point = ["xg", "yg"]"#, r#"point = ["xg", "yq"]"#),
    )
    .unwrap();
    let o = run(bin()
        .args(["train", "--task-file"])
        .arg(&bad)
        .arg("--demos")
        .arg(&ds)
        .args(["--iterations", "2", "--out-dir"])
        .arg(d.join("badout")));
    fails_with(&o, "bad.toml");
    fails_with(&o, "objective[2].point[1]");
}

#[test]
fn train_cov_full_runs_full_covariance_pro_in_the_loop() {
    let d = tmp("covfull");
    ok(&train_particle(&d.join("diag"), &[]));
    ok(&train_particle(&d.join("full"), &["--cov", "full"]));
    let diag = json(&d.join("diag/model.json"));
    let full = json(&d.join("full/model.json"));
    // The same demonstrations, a different PRO: the stored results differ.
    let m = |v: &serde_json::Value| v["means"].as_array().unwrap().len();
    assert_eq!(
        m(&diag),
        30 + json(&d.join("diag/summary.json"))["solved"]
            .as_u64()
            .unwrap() as usize
    );
    assert_eq!(
        m(&full),
        30 + json(&d.join("full/summary.json"))["solved"]
            .as_u64()
            .unwrap() as usize
    );
    assert_eq!(
        diag["means"].as_array().unwrap()[..30],
        full["means"].as_array().unwrap()[..30]
    );
    assert_ne!(diag["means"], full["means"]);
    // A task file with cov = "full" is the same run on the same data, and
    // --cov diag on the command line overrides it back to the diagonal.
    let ds = d.join("diag/demonstrations.json");
    let file = d.join("particle_full.toml");
    let text = std::fs::read_to_string(task_file("particle.toml")).unwrap();
    std::fs::write(&file, format!("cov = \"full\"\n{text}")).unwrap();
    let train_file = |out: &str, extra: &[&str]| {
        run(bin()
            .args(["train", "--task-file"])
            .arg(&file)
            .arg("--demos")
            .arg(&ds)
            .args(["--iterations", "20", "--quiet"])
            .args(extra)
            .arg("--out-dir")
            .arg(d.join(out)))
    };
    ok(&train_file("file_full", &[]));
    assert_eq!(
        json(&d.join("file_full/model.json"))["means"],
        full["means"]
    );
    ok(&train_file("file_diag", &["--cov", "diag"]));
    assert_eq!(
        json(&d.join("file_diag/model.json"))["means"],
        diag["means"]
    );
    // Not offered by the arm task.
    fails_with(
        &run(bin()
            .args(["train", "--task", "arm", "--cov", "full", "--out-dir"])
            .arg(d.join("arm"))),
        "--cov: not offered by --task arm",
    );
}

#[test]
fn the_arm_takes_the_fit_flags_and_names_a_bad_one() {
    let d = tmp("armfit");
    // --width, --ridge and --phase reach the arm's settings: their checks
    // run (and name the flag) before anything is trained or written.
    let arm = |extra: &[&str]| {
        run(bin()
            .args(["train", "--task", "arm", "--quiet"])
            .args(extra)
            .arg("--out-dir")
            .arg(d.join("arm")))
    };
    fails_with(&arm(&["--width", "-1"]), "--basis.width");
    fails_with(&arm(&["--ridge", "-1"]), "--ridge");
    fails_with(
        &arm(&["--phase", "time"]),
        "--phase time: the simulated demonstrations have no time stamps",
    );
    assert!(!d.join("arm").exists(), "a refused run wrote its folder");
}

#[test]
fn result_folders_are_replaced_as_a_unit() {
    let d = tmp("unit");
    let out = d.join("m");
    ok(&train_particle(&out, &[]));
    let before = std::fs::read(out.join("model.json")).unwrap();
    std::fs::write(out.join("stale.txt"), "old").unwrap();
    // A run that fails midway (a dataset with a bad environment) leaves the
    // old folder exactly as it was, and no staging folder behind.
    let bad = d.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"dof_names": ["x", "y"], "environments": [{"env": [5, 5, 8], "demos": [[[0.5, 5], [8, 2]], [[0.5, 5], [8, 2]]]}]}"#,
    )
    .unwrap();
    fails_with(
        &train_particle(&out, &["--demos", bad.to_str().unwrap()]),
        "environments[0].env",
    );
    assert_eq!(std::fs::read(out.join("model.json")).unwrap(), before);
    assert!(out.join("stale.txt").exists());
    // A successful run replaces the whole folder: the stale file is gone.
    ok(&train_particle(&out, &["--seed", "1"]));
    assert!(!out.join("stale.txt").exists());
    assert_ne!(std::fs::read(out.join("model.json")).unwrap(), before);
    let leftovers: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".pg-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// A small user dataset: environments with their demonstrations (straight
/// paths start -> hole center -> goal, slightly perturbed).
fn dataset(entries: &[([f64; 4], usize)]) -> String {
    let envs: Vec<serde_json::Value> = entries
        .iter()
        .enumerate()
        .map(|(k, (e, n))| {
            let demos: Vec<serde_json::Value> = (0..*n)
                .map(|d| {
                    let off = 0.05 * (d as f64 + k as f64);
                    let pts: Vec<[f64; 2]> = (0..60)
                        .map(|i| {
                            let s = i as f64 / 59.0;
                            if s < 0.5 {
                                [
                                    0.5 + 2.0 * s * (e[0] - 0.5),
                                    5.0 + 2.0 * s * (e[1] - 5.0) + off,
                                ]
                            } else {
                                let u = 2.0 * s - 1.0;
                                [e[0] + u * (e[2] - e[0]), e[1] + u * (e[3] - e[1]) + off]
                            }
                        })
                        .collect();
                    serde_json::json!(pts)
                })
                .collect();
            serde_json::json!({"env": e, "demos": demos})
        })
        .collect();
    serde_json::json!({"dof_names": ["x", "y"], "environments": envs}).to_string()
}

#[test]
fn user_datasets_merge_repeated_environments_and_single_demonstrations_need_init_var() {
    let d = tmp("userdata");
    let ds = d.join("user.json");
    // Environment (5, 5, 8, 2) appears twice (two sessions): merged into one.
    std::fs::write(
        &ds,
        dataset(&[
            ([5.0, 5.0, 8.0, 2.0], 2),
            ([4.0, 6.0, 7.0, 8.0], 2),
            ([5.0, 5.0, 8.0, 2.0], 1),
            ([6.0, 3.0, 9.0, 5.0], 2),
        ]),
    )
    .unwrap();
    let out = d.join("m");
    ok(&train_particle(&out, &["--demos", ds.to_str().unwrap()]));
    let s = json(&out.join("summary.json"));
    assert_eq!(s["data"]["environments"], 3);
    assert_eq!(s["data"]["demonstrations"], 7);
    assert_eq!(s["data"]["merged_entries"], 1);
    assert_eq!(
        json(&out.join("model_gpr_only.json"))["envs"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    // An environment with one demonstration: refused unless --init-var.
    let one = d.join("one.json");
    std::fs::write(
        &one,
        dataset(&[([5.0, 5.0, 8.0, 2.0], 2), ([4.0, 6.0, 7.0, 8.0], 1)]),
    )
    .unwrap();
    fails_with(
        &train_particle(&d.join("x"), &["--demos", one.to_str().unwrap()]),
        "--init-var",
    );
    ok(&train_particle(
        &d.join("y"),
        &["--demos", one.to_str().unwrap(), "--init-var", "1e-3"],
    ));
    let vars = &json(&d.join("y/model_gpr_only.json"))["vars"][1];
    assert!(
        vars.as_array()
            .unwrap()
            .iter()
            .all(|v| v.as_f64().unwrap() >= 1e-3),
        "{vars}"
    );
    fails_with(
        &train_particle(
            &d.join("z"),
            &["--demos", one.to_str().unwrap(), "--init-var", "-1"],
        ),
        "init",
    );
    // Time-stamp phases need time stamps.
    fails_with(
        &train_particle(&d.join("t"), &["--phase", "time"]),
        "--phase time",
    );
}

#[test]
fn alpha_auto_chooses_the_kernel_and_reports_it() {
    let d = tmp("alphaauto");
    ok(&train_particle(&d.join("auto"), &["--alpha", "auto"]));
    let s = json(&d.join("auto/summary.json"));
    // 20 iterations: one choice, at the start, for the particle's one mode.
    let chosen = s["alpha_chosen"]["single"].as_f64().expect("alpha_chosen");
    assert!(chosen > 0.0 && chosen.is_finite());
    let h = s["alpha_history"].as_array().unwrap();
    assert_eq!(h.len(), 1);
    assert!(h[0]["iteration"].is_null());
    assert_eq!(h[0]["entries"], 30);
    assert_eq!(h[0]["alpha"].as_f64().unwrap(), chosen);
    assert!(h[0]["loo_log_likelihood"].as_f64().unwrap().is_finite());
    // The chosen value is on the lattice 10^(k/16) and is what the model uses.
    let k = chosen.log10() * 16.0;
    assert!((k - k.round()).abs() < 1e-9, "{chosen}");
    let m = json(&d.join("auto/model.json"));
    let used = m["modes"]
        .as_array()
        .map(|v| v[0]["alpha"].as_f64().unwrap())
        .unwrap_or_else(|| m["alpha"].as_f64().unwrap());
    assert_eq!(used, chosen);
    let report = std::fs::read_to_string(d.join("auto/report.md")).unwrap();
    assert!(report.contains("chosen by leave-one-out"), "{report}");
    assert!(report.contains("## Kernel choices"), "{report}");
    // A fixed alpha writes none of these keys and is the model's alpha.
    ok(&train_particle(&d.join("fixed"), &["--alpha", "0.01"]));
    let f = json(&d.join("fixed/summary.json"));
    assert!(f.get("alpha_chosen").is_none() && f.get("alpha_history").is_none());
    assert_eq!(json(&d.join("fixed/model.json"))["alpha"], 0.01);
    // A task file's alpha = "auto" does the same, and --alpha overrides it.
    let ds = d.join("auto/demonstrations.json");
    let file = d.join("auto.toml");
    std::fs::write(
        &file,
        std::fs::read_to_string(task_file("particle.toml"))
            .unwrap()
            .replace("alpha = 1e-3", "alpha = \"auto\""),
    )
    .unwrap();
    let train_file = |out: &str, extra: &[&str]| {
        run(bin()
            .args(["train", "--task-file"])
            .arg(&file)
            .arg("--demos")
            .arg(&ds)
            .args(["--iterations", "20", "--quiet"])
            .args(extra)
            .arg("--out-dir")
            .arg(d.join(out)))
    };
    ok(&train_file("file", &[]));
    let sf = json(&d.join("file/summary.json"));
    assert_eq!(sf["alpha_chosen"]["single"].as_f64(), Some(chosen));
    ok(&train_file("file_fixed", &["--alpha", "1e-3"]));
    assert!(json(&d.join("file_fixed/summary.json"))
        .get("alpha_chosen")
        .is_none());
    // Bad values are one error naming the flag or the field.
    for bad in ["0", "-1", "nan", "often"] {
        fails_with(&train_particle(&d.join("x"), &["--alpha", bad]), "--alpha");
    }
    std::fs::write(
        &file,
        std::fs::read_to_string(task_file("particle.toml"))
            .unwrap()
            .replace("alpha = 1e-3", "alpha = \"sometimes\""),
    )
    .unwrap();
    let o = train_file("x", &[]);
    fails_with(&o, "auto.toml");
    fails_with(&o, "alpha");
    assert!(!d.join("x").exists(), "a refused run wrote its folder");
}

/// `train --task-file` on an example task with obstacles and its dataset,
/// `iterations` iterations.
fn train_example(name: &str, out: &Path, iterations: u32, extra: &[&str]) -> std::process::Output {
    run(bin()
        .args(["train", "--task-file"])
        .arg(task_file(&format!("{name}.toml")))
        .arg("--demos")
        .arg(task_file(&format!("{name}.json")))
        .arg("--iterations")
        .arg(iterations.to_string())
        .arg("--quiet")
        .args(extra)
        .arg("--out-dir")
        .arg(out))
}

#[test]
fn task_files_with_obstacles_keep_a_gp_per_mode_and_modes_1_one() {
    use proguide::selfimprove::Task;
    let d = tmp("obstacles");
    ok(&train_example("one_obstacle", &d.join("one"), 10, &[]));
    let s = json(&d.join("one/summary.json"));
    let modes = s["modes"].as_array().unwrap();
    let names: Vec<&str> = modes.iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["obstacle:right", "obstacle:left"]);
    let count =
        |key: &str| -> Vec<u64> { modes.iter().map(|m| m[key].as_u64().unwrap()).collect() };
    // The dataset's 15 environments go either way, none through the obstacle.
    assert_eq!(count("initial_entries"), [4, 11]);
    assert_eq!(s["initial_through"], 0);
    let solved = s["solved"].as_u64().unwrap();
    assert!(count("entries").iter().sum::<u64>() >= 15 + solved);
    assert!(count("entries")
        .iter()
        .zip(count("initial_entries"))
        .all(|(a, b)| *a >= b));
    assert_eq!(count("held_out").iter().sum::<u64>(), 200);
    let model = json(&d.join("one/model.json"));
    assert_eq!(model["format"], "proguide.mapping.v2");
    let report = std::fs::read_to_string(d.join("one/report.md")).unwrap();
    assert!(report.contains("`obstacle:left`: 11 -> "), "{report}");
    // held_out.csv names the chosen mode; query gives that mode's mean,
    // which keeps the clearance on a solved held-out environment.
    let csv = std::fs::read_to_string(d.join("one/held_out.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"gpr_pro_mode"));
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let row: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|r| r[col("gpr_pro_solved")] == "1")
        .expect("a solved held-out environment");
    let env: Vec<f64> = row[..4].iter().map(|v| v.parse().unwrap()).collect();
    let promp = d.join("one/promp.json");
    ok(&run(bin()
        .arg("query")
        .arg(d.join("one/model.json"))
        .arg("--env")
        .arg(
            env.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(","),
        )
        .arg("-o")
        .arg(&promp)));
    let traj = proguide::io::read_promp(&promp).unwrap().mean_trajectory();
    let task =
        proguide::tasks::declared::DeclaredTask::read(&task_file("one_obstacle.toml")).unwrap();
    assert!(task.solved(&task.metrics(&env, &traj)));
    let mode: u32 = row[col("gpr_pro_mode")].parse().unwrap();
    assert_eq!(task.mode(&env, &traj).0, mode);

    // --modes 1: the paper's single GP, a v1 model, no mode column.
    ok(&train_example(
        "one_obstacle",
        &d.join("single"),
        10,
        &["--modes", "1"],
    ));
    let s1 = json(&d.join("single/summary.json"));
    assert_eq!(s1["modes"].as_array().unwrap().len(), 1);
    assert_eq!(s1["modes"][0]["name"], "single");
    assert_eq!(s1["modes"][0]["initial_entries"], 15);
    assert_eq!(
        json(&d.join("single/model.json"))["format"],
        "proguide.mapping.v1"
    );
    let csv1 = std::fs::read_to_string(d.join("single/held_out.csv")).unwrap();
    assert!(!csv1.lines().next().unwrap().contains("gpr_pro_mode"));
    let r1 = std::fs::read_to_string(d.join("single/report.md")).unwrap();
    assert!(
        r1.contains("One GP for every way past the obstacles"),
        "{r1}"
    );

    // Two obstacles: the dataset's three ways round (none passes both on
    // the right), named per obstacle.
    ok(&train_example("two_obstacles", &d.join("two"), 5, &[]));
    let s2 = json(&d.join("two/summary.json"));
    let with_data: Vec<&str> = s2["modes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["initial_entries"].as_u64().unwrap() > 0)
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        with_data,
        [
            "first:left,second:right",
            "first:right,second:left",
            "first:left,second:left"
        ]
    );
    assert_eq!(s2["env_names"].as_array().unwrap().len(), 6);
    fails_with(
        &train_example("one_obstacle", &d.join("bad"), 10, &["--modes", "2"]),
        "--modes",
    );
}
