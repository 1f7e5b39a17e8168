//! `proguide guide eval|serve|bench` end to end.

use proguide::guide::protocol::{decode, encode_pose, ErrorCode, Message, PoseMsg};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proguide"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proguide-guide-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "command failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

fn fails_with(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "expected failure; stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one error line, got: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(needle), "expected {needle:?} in: {err}");
}

/// Demonstrations as CSV (long format), fitted with `proguide fit`.
fn fit(dir: &Path, name: &str, dofs: usize) -> PathBuf {
    let mut csv = String::from(match dofs {
        2 => "demo,t,x,y\n",
        3 => "demo,t,x,y,z\n",
        _ => "demo,t,x,y,z,rx,ry,rz\n",
    });
    for (k, &o) in [-0.01f64, 0.0, 0.01].iter().enumerate() {
        for i in 0..100 {
            let a = 2.0 * i as f64 / 99.0;
            let row = [
                0.3 * a.cos() + o,
                0.3 * a.sin(),
                0.1 * a - o,
                0.0,
                o,
                (1.0 + 5.0 * o) * a,
            ];
            let vals: Vec<String> = row[..dofs].iter().map(|v| v.to_string()).collect();
            csv.push_str(&format!("{k},{i},{}\n", vals.join(",")));
        }
    }
    let demos = dir.join(format!("{name}.csv"));
    std::fs::write(&demos, csv).unwrap();
    let out = dir.join(format!("{name}.json"));
    let o = bin()
        .args(["fit", "--demos"])
        .arg(&demos)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn nums(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn eval_prints_force_phase_and_stiffness() {
    let d = tmp("eval");
    let p2 = fit(&d, "arc2", 2);
    let v = ok(&bin()
        .arg("guide")
        .arg("eval")
        .arg(&p2)
        .args(["--pos", "0.25,0.2"])
        .output()
        .unwrap());
    assert_eq!(nums(&v["force"]).len(), 2);
    assert!(nums(&v["torque"]).is_empty());
    assert_eq!(nums(&v["stiffness"]).len(), 1);
    let z = v["phase"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&z));
    // With the previous phase, and on the mean: no force.
    let m = nums(&v["mean"]);
    let v2 = ok(&bin()
        .arg("guide")
        .arg("eval")
        .arg(&p2)
        .arg("--pos")
        .arg(format!("{},{}", m[0], m[1]))
        .arg("--prev-phase")
        .arg(z.to_string())
        .output()
        .unwrap());
    assert!(nums(&v2["force"]).iter().all(|f| f.abs() < 1e-6));
    assert!((v2["phase"].as_f64().unwrap() - z).abs() < 1e-6);

    let p3 = fit(&d, "arc3", 3);
    let v = ok(&bin()
        .arg("guide")
        .arg("eval")
        .arg(&p3)
        .args([
            "--pos",
            "0.25,0.2,0.05",
            "--vel",
            "0,0,0.1",
            "--k-ref",
            "100",
        ])
        .output()
        .unwrap());
    assert_eq!(nums(&v["force"]).len(), 3);
    assert_eq!(nums(&v["stiffness"]).len(), 2);
    assert!(v["min_stiffness"].as_f64().unwrap() <= nums(&v["stiffness"])[1]);

    // 6-D pose guide: needs the orientation, returns a torque.
    let p6 = fit(&d, "pose6", 6);
    let v = ok(&bin()
        .arg("guide")
        .arg("eval")
        .arg(&p6)
        .args([
            "--pos",
            "0.25,0.2,0.05",
            "--quat",
            "0.9,0,0,0.3",
            "--q-ref",
            "1,0,0,0",
        ])
        .output()
        .unwrap());
    assert_eq!(nums(&v["torque"]).len(), 3);
    assert_eq!(nums(&v["rot_stiffness"]).len(), 3);

    // Errors: one line, non-zero exit.
    let ev = |args: &[&str], p: &Path| {
        bin()
            .arg("guide")
            .arg("eval")
            .arg(p)
            .args(args)
            .output()
            .unwrap()
    };
    fails_with(&ev(&["--pos", "1,2,3"], &p2), "--pos");
    fails_with(&ev(&["--pos", "nan,2"], &p2), "--pos");
    fails_with(
        &ev(&["--pos", "0.1,0.2", "--prev-phase", "1.5"], &p2),
        "--prev-phase",
    );
    fails_with(&ev(&["--pos", "0.1,0.2", "--k-min", "-1"], &p2), "--k-min");
    fails_with(
        &ev(&["--pos", "0.1,0.2", "--reacquire", "-0.5"], &p2),
        "--reacquire",
    );
    // The device at the end of the arc, the previous phase at its start:
    // the window keeps the phase near the start; re-acquisition jumps to
    // the end.
    let end = format!("{},{}", 0.3 * 2f64.cos(), 0.3 * 2f64.sin());
    let args = ["--pos", end.as_str(), "--prev-phase", "0"];
    let stay = ok(&ev(&args, &p2))["phase"].as_f64().unwrap();
    assert!(stay <= 0.1 + 1e-9, "{stay}");
    let jump = ok(&ev(&[&args[..], &["--reacquire", "0.05"]].concat(), &p2))["phase"]
        .as_f64()
        .unwrap();
    assert!(jump > 0.98, "{jump}");
    fails_with(&ev(&["--pos", "0.1,0.2,0.3"], &p6), "--quat");
    fails_with(
        &ev(&["--pos", "0.1,0.2,0.3", "--quat", "0,0,0,0"], &p6),
        "--quat",
    );
    fails_with(
        &ev(&["--pos", "0.1,0.2"], &d.join("missing.json")),
        "missing.json",
    );
    let o = bin()
        .args(["guide", "eval", "--pos", "1,2"])
        .output()
        .unwrap();
    fails_with(&o, "ProMP");
}

#[test]
fn serve_answers_poses_and_errors_and_bench_measures() {
    let d = tmp("serve");
    let p3 = fit(&d, "arc3", 3);
    let mut child = bin()
        .arg("guide")
        .arg("serve")
        .arg(&p3)
        .args([
            "--addr",
            "127.0.0.1:0",
            "--duration",
            "20",
            "--spin-ms",
            "20",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line
        .split("udp://")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut buf = [0u8; 1024];
    let pose = encode_pose(&PoseMsg {
        seq: 42,
        position: [0.25, 0.2, 0.05],
        orientation: [1.0, 0.0, 0.0, 0.0],
    });
    s.send(&pose).unwrap();
    let n = s.recv(&mut buf).unwrap();
    match decode(&buf[..n]).unwrap() {
        Message::Reply(r) => {
            assert_eq!(r.seq, 42);
            assert!(r.force.iter().all(|f| f.is_finite()) && r.stiffness > 0.0);
        }
        other => panic!("{other:?}"),
    }
    s.send(&pose[..20]).unwrap();
    let n = s.recv(&mut buf).unwrap();
    match decode(&buf[..n]).unwrap() {
        Message::Error { code, .. } => assert_eq!(code, ErrorCode::Length as u32),
        other => panic!("{other:?}"),
    }
    // The bench client against it.
    let v = ok(&bin()
        .args([
            "guide",
            "bench",
            "--addr",
            &addr,
            "--seconds",
            "0.5",
            "--rate",
            "500",
        ])
        .output()
        .unwrap());
    assert_eq!(v["sent"].as_u64(), Some(250));
    assert!(v["received"].as_u64().unwrap() >= 200, "{v}");
    assert!(v["p99_us"].as_f64().unwrap() > 0.0);
    child.kill().unwrap();
    let _ = child.wait();

    // Without --addr: an in-process server.
    let v = ok(&bin()
        .args([
            "guide",
            "bench",
            "--seconds",
            "0.3",
            "--rate",
            "500",
            "--spin",
        ])
        .output()
        .unwrap());
    assert!(v["server"].as_str().unwrap().starts_with("in-process"));
    fails_with(
        &bin()
            .args(["guide", "bench", "--rate", "0"])
            .output()
            .unwrap(),
        "--rate",
    );
    fails_with(
        &bin()
            .args(["guide", "serve", "--addr", "127.0.0.1:0"])
            .output()
            .unwrap(),
        "ProMP",
    );
    fails_with(
        &bin()
            .arg("guide")
            .arg("serve")
            .arg(&p3)
            .args(["--addr", "not an address"])
            .output()
            .unwrap(),
        "--addr",
    );
    fails_with(
        &bin()
            .arg("guide")
            .arg("serve")
            .arg(&p3)
            .args(["--addr", "127.0.0.1:0", "--spin-ms", "nan"])
            .output()
            .unwrap(),
        "--spin-ms",
    );
}
