//! The binary on bad input: one `error:` line naming the flag, file or
//! limit, no repeated OS text, outputs checked before work, special files and
//! long names handled, `--quiet` silent, and `fit --phase time` end to end.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proguide"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proguide-cli-err-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn lasa() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lasa/Angle.csv")
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run proguide")
}

/// Failure with exactly one `error:` line containing every needle.
#[track_caller]
fn fails(o: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "expected failure; stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one line: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    for n in needles {
        assert!(lines[0].contains(n), "expected {n:?} in: {err}");
    }
    lines[0].to_string()
}

#[track_caller]
fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

const TASK: &str = "steps = 100\nbeta = 2.0\nmax_iterations = 3\n[[objective]]\nkind = \"end\"\npoint = [0.0, 0.0]\n";

fn promp(d: &Path) -> PathBuf {
    let p = d.join("p.json");
    ok(&bin()
        .args(["fit", "--quiet", "--demos"])
        .arg(lasa())
        .arg("-o")
        .arg(&p)
        .output()
        .unwrap());
    p
}

#[test]
fn os_errors_are_printed_once() {
    let e = fails(
        &run(&["fit", "--demos", "/nonexistent/d.csv", "-o", "/tmp/x.json"]),
        &["/nonexistent/d.csv", "No such file"],
    );
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
}

#[test]
fn usage_errors_name_the_missing_flags() {
    let o = run(&["fit"]);
    assert_eq!(o.status.code(), Some(2));
    fails(&o, &["required", "--demos", "--out"]);
    let o = run(&["optimize", "p.json"]);
    fails(&o, &["--task", "--out"]);
}

#[test]
fn negative_z_rel_is_a_validation_error() {
    let d = tmp("zrel");
    let p = promp(&d);
    let t = d.join("t.toml");
    std::fs::write(&t, TASK).unwrap();
    let o = bin()
        .arg("optimize")
        .arg(&p)
        .arg("--task")
        .arg(&t)
        .args(["--z-rel", "-1", "-o"])
        .arg(d.join("r.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    fails(&o, &["--z-rel", "non-negative"]);
}

#[test]
fn outputs_are_checked_before_work() {
    let d = tmp("outdir");
    let p = promp(&d);
    let t = d.join("t.toml");
    std::fs::write(
        &t,
        TASK.replace("max_iterations = 3", "max_iterations = 100000"),
    )
    .unwrap();
    let t0 = std::time::Instant::now();
    let o = bin()
        .arg("optimize")
        .arg(&p)
        .arg("--task")
        .arg(&t)
        .args(["-o", "/nonexistent/dir/r.json"])
        .output()
        .unwrap();
    fails(&o, &["/nonexistent/dir", "does not exist"]);
    assert!(
        t0.elapsed().as_secs_f64() < 5.0,
        "ran before checking the output"
    );
    fails(
        &bin()
            .args(["fit", "--demos"])
            .arg(lasa())
            .arg("-o")
            .arg(&d)
            .output()
            .unwrap(),
        &["folder"],
    );
}

#[test]
fn special_files_and_long_names_are_written() {
    let d = tmp("special");
    let p = promp(&d);
    // Never `-o /dev/null` itself: a regression would replace the machine's
    // device. A named pipe in the test's folder, read by a thread, takes the
    // same path (an existing file that is not a regular file).
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let fifo = d.join("pipe.csv");
        let made = Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let f2 = fifo.clone();
            let reader = std::thread::spawn(move || std::fs::read_to_string(&f2).unwrap());
            ok(&bin()
                .arg("sample")
                .arg(&p)
                .args(["--n", "2", "-o"])
                .arg(&fifo)
                .output()
                .unwrap());
            assert!(std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo());
            assert!(reader.join().unwrap().starts_with("demo,t,x,y\n"));
        }
        let dev = d.join("null-link.csv");
        std::os::unix::fs::symlink("/dev/null", &dev).unwrap();
        ok(&bin()
            .arg("sample")
            .arg(&p)
            .args(["--n", "2", "-o"])
            .arg(&dev)
            .output()
            .unwrap());
        assert!(std::fs::symlink_metadata(&dev)
            .unwrap()
            .file_type()
            .is_symlink());
        assert!(std::fs::metadata(&dev)
            .unwrap()
            .file_type()
            .is_char_device());
    }
    let long = d.join(format!("{}.csv", "s".repeat(246)));
    ok(&bin()
        .arg("sample")
        .arg(&p)
        .args(["--n", "2", "-o"])
        .arg(&long)
        .output()
        .unwrap());
    assert!(long.exists());
}

#[test]
fn sizes_on_the_command_line_are_limited() {
    let d = tmp("sizes");
    let p = promp(&d);
    let out = d.join("o.json");
    let o = out.to_str().unwrap();
    let l = lasa();
    let l = l.to_str().unwrap();
    fails(
        &run(&["fit", "--demos", l, "--basis", "1000000000", "-o", o]),
        &["--basis", "MAX_BASIS"],
    );
    fails(
        &run(&["fit", "--demos", l, "--steps", "1000000000", "-o", o]),
        &["--steps", "MAX_STEPS"],
    );
    fails(
        &run(&["fit", "--demos", l, "--width", "1e-160", "-o", o]),
        &["--width", "too small"],
    );
    let pp = p.to_str().unwrap();
    fails(
        &run(&["sample", pp, "--n", "1000000000", "-o", o]),
        &["--n", "MAX_SAMPLES"],
    );
    let t = d.join("t.toml");
    std::fs::write(&t, TASK).unwrap();
    let tt = t.to_str().unwrap();
    fails(
        &run(&[
            "optimize",
            pp,
            "--task",
            tt,
            "--samples",
            "1000000000",
            "-o",
            o,
        ]),
        &["--samples", "MAX_SAMPLES"],
    );
    fails(
        &run(&[
            "optimize",
            pp,
            "--task",
            tt,
            "--relevance-samples",
            "1000000000",
            "-o",
            o,
        ]),
        &["--relevance-samples", "MAX_SAMPLES"],
    );
    fails(
        &run(&[
            "optimize",
            pp,
            "--task",
            tt,
            "--iterations",
            "1000000000",
            "-o",
            o,
        ]),
        &["--iterations", "MAX_ITERATIONS"],
    );
    fails(
        &run(&[
            "relevance",
            pp,
            "--task",
            tt,
            "--samples",
            "1000000000",
            "-o",
            o,
        ]),
        &["--samples", "MAX_SAMPLES"],
    );
    fails(
        &run(&["optimize", pp, "--task", tt, "--init-var", "1e308", "-o", o]),
        &["--init-var", "too large"],
    );
    assert!(!out.exists());
}

#[test]
fn fit_flag_errors_name_the_flag() {
    let d = tmp("fitflags");
    let o = d.join("o.json");
    let e = fails(
        &bin()
            .args(["fit", "--basis", "1", "--demos"])
            .arg(lasa())
            .arg("-o")
            .arg(&o)
            .output()
            .unwrap(),
        &["--basis", "at least 2"],
    );
    assert!(!e.contains("Angle.csv"), "{e}");
    fails(
        &bin()
            .args(["fit", "--ridge", "-1", "--demos"])
            .arg(lasa())
            .arg("-o")
            .arg(&o)
            .output()
            .unwrap(),
        &["--ridge"],
    );
}

#[test]
fn quiet_commands_print_nothing() {
    let d = tmp("quiet");
    let p = d.join("p.json");
    let o = bin()
        .args(["fit", "--quiet", "--demos"])
        .arg(lasa())
        .arg("-o")
        .arg(&p)
        .output()
        .unwrap();
    ok(&o);
    assert!(o.stderr.is_empty() && o.stdout.is_empty());
    let t = d.join("t.toml");
    std::fs::write(
        &t,
        TASK.replace("max_iterations = 3", "max_iterations = 20"),
    )
    .unwrap();
    let o = bin()
        .arg("optimize")
        .arg(&p)
        .arg("--task")
        .arg(&t)
        .args(["--quiet", "-o"])
        .arg(d.join("r.json"))
        .output()
        .unwrap();
    ok(&o);
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn fit_phase_time_uses_the_time_stamps() {
    let d = tmp("phase");
    // y = t on a clock sampled densely at the start: t_i = (i / 49)^2.
    let mut csv = String::from("demo,t,y\n");
    for k in 0..2 {
        for i in 0..50 {
            let u = i as f64 / 49.0;
            let t = u * u;
            csv.push_str(&format!("{k},{t},{}\n", t + 0.01 * k as f64));
        }
    }
    let c = d.join("uneven.csv");
    std::fs::write(&c, csv).unwrap();
    let mid = |phase: &str| {
        let p = d.join(format!("{phase}.json"));
        ok(&bin()
            .args([
                "fit", "--quiet", "--basis", "8", "--phase", phase, "--demos",
            ])
            .arg(&c)
            .arg("-o")
            .arg(&p)
            .output()
            .unwrap());
        let pr = proguide::io::read_promp(&p).unwrap();
        pr.mean_trajectory()[50]
    };
    let t = mid("time");
    let i = mid("index");
    // At phase 50/99 the time rule gives y ~ 0.505 + 0.005; the index rule ~ 0.26.
    assert!((t - 0.51).abs() < 0.02, "time: {t}");
    assert!((i - 0.26).abs() < 0.03, "index: {i}");
    // NPY files have no time stamps.
    let npy = d.join("d.npy");
    let demos = vec![proguide::Demo::from_rows(&[vec![0.0], vec![1.0]]).unwrap()];
    proguide::io::write_demos_npy(&npy, &demos).unwrap();
    fails(
        &bin()
            .args(["fit", "--phase", "time", "--demos"])
            .arg(&npy)
            .arg("-o")
            .arg(d.join("n.json"))
            .output()
            .unwrap(),
        &["--phase time", "NPY", "no time stamps"],
    );
}

#[test]
fn reproduce_alpha_is_refused_where_it_means_nothing() {
    let d = tmp("reproalpha");
    let out = d.join("r");
    let o = out.to_str().unwrap();
    fails(
        &run(&["reproduce", "fig3", "--alpha", "1e-3", "--out-dir", o]),
        &["--alpha", "particle"],
    );
    fails(
        &run(&["reproduce", "all", "--alpha", "1e-3", "--out-dir", o]),
        &["--alpha", "auto"],
    );
    fails(
        &run(&["reproduce", "particle", "--alpha", "0", "--out-dir", o]),
        &["--alpha"],
    );
    fails(
        &run(&["reproduce", "arm", "--alpha", "sometimes", "--out-dir", o]),
        &["--alpha", "auto"],
    );
    assert!(!out.exists(), "a refused run wrote its folder");
}
