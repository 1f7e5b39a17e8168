//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `proguide` binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proguide"))
}

/// A vendored real-data file under `data/` (fails naming the path when missing).
pub fn data(rel: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data")
        .join(rel);
    assert!(
        p.exists(),
        "missing real data file {} (vendored under data/; see data/README.md)",
        p.display()
    );
    p
}

/// A fresh, empty temporary folder for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proguide-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run a command to completion.
pub fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("run proguide")
}

/// The command succeeded (else its output is shown).
pub fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "command failed: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
}

/// Bad input: non-zero exit, exactly one line on stderr starting with `error:`,
/// containing `needle`, and never a panic.
pub fn fails_with(o: &Output, needle: &str) {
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

/// A JSON file's contents.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The repository's `examples/tasks/<name>`.
pub fn task_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/tasks")
        .join(name)
}

/// A small arm model saved as `dir/arm_model.json`: 40 grid environments
/// with their direct paths (what `plan` and the plot tests read).
pub fn arm_model(dir: &Path) -> PathBuf {
    use proguide::mapping::{GpConfig, Mapping, MappingModel, TaskInfo};
    use proguide::selfimprove::Task;
    use proguide::tasks::arm::{prior_grid, ArmSettings, ArmTask, ENV_NAMES, TABLE};
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let fit = task.settings.fit_config();
    let fitter = proguide::promp::WeightFitter::new(&fit).unwrap();
    let grid: Vec<_> = prior_grid().into_iter().step_by(50).collect();
    let envs: Vec<Vec<f64>> = grid.iter().map(|e| e.to_vec()).collect();
    let means: Vec<Vec<f64>> = grid
        .iter()
        .map(|e| {
            fitter
                .weights(&proguide::promp::Demo::from_points2(&e.direct_path(100)))
                .unwrap()
        })
        .collect();
    let vars = vec![vec![1e-5; 20]; envs.len()];
    let cfg = GpConfig {
        alpha: 1.0,
        ..Default::default()
    };
    let mapping = Mapping::fit(cfg, envs, means, vars).unwrap();
    let mut model = MappingModel::single(task.shape(), mapping).unwrap();
    model.task = Some(TaskInfo {
        name: "arm".into(),
        layout: None,
        env_names: ENV_NAMES.iter().map(|s| s.to_string()).collect(),
        env_ranges: vec![TABLE[0], TABLE[1], TABLE[0], TABLE[1]],
        source: None,
    });
    let p = dir.join("arm_model.json");
    model.save(&p).unwrap();
    p
}
