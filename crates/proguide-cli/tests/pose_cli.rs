//! Demonstrations with orientation (x, y, z, qw, qx, qy, qz) through `fit`
//! and `sample`: a 6-D ProMP over positions and rotation vectors that
//! records its reference orientation and gives quaternions back.

mod common;
use common::*;

/// `n` demonstrations of a beam moving in x while turning about z from
/// `a0` to `a1` radians (plus a small per-demonstration offset); with
/// `flip`, every other sample's quaternion has its sign flipped (the same
/// orientation).
fn pose_csv(n: usize, a0: f64, a1: f64, flip: bool) -> String {
    let mut s = String::from("demo,t,x,y,z,qw,qx,qy,qz\n");
    for d in 0..n {
        let off = 0.02 * d as f64;
        for i in 0..50 {
            let u = i as f64 / 49.0;
            let a = a0 + (a1 - a0) * u + off;
            let sg = if flip && i % 2 == 1 { -1.0 } else { 1.0 };
            let (w, z) = ((a / 2.0).cos() * sg, (a / 2.0).sin() * sg);
            s.push_str(&format!(
                "{d},{u},{},{},0.4,{w},0,0,{z}\n",
                0.2 + 0.6 * u,
                off
            ));
        }
    }
    s
}

/// The rotation angle about z of the quaternions in a sampled CSV, at the
/// first and last sample of each demonstration.
fn end_angles(csv: &str) -> Vec<(f64, f64)> {
    let mut by_demo: std::collections::BTreeMap<usize, Vec<[f64; 4]>> = Default::default();
    for line in csv.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        by_demo
            .entry(v[0] as usize)
            .or_default()
            .push([v[5], v[6], v[7], v[8]]);
    }
    by_demo
        .values()
        .map(|qs| {
            let ang = |q: &[f64; 4]| {
                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!((n - 1.0).abs() < 1e-9, "not a unit quaternion: {q:?}");
                2.0 * (q[3] * q[0].signum()).atan2(q[0].abs())
            };
            (ang(&qs[0]), ang(qs.last().unwrap()))
        })
        .collect()
}

#[test]
fn pose_demonstrations_fit_a_6d_promp_and_samples_give_quaternions_back() {
    let d = tmp("pose");
    // Turning from 150 to 210 degrees: across +-pi of the identity, and the
    // reference (the mean start orientation) is at about 150 degrees.
    let (a0, a1) = (150f64.to_radians(), 210f64.to_radians());
    for (name, flip) in [("plain", false), ("flipped", true)] {
        let csv = d.join(format!("{name}.csv"));
        std::fs::write(&csv, pose_csv(5, a0, a1, flip)).unwrap();
        let promp = d.join(format!("{name}.json"));
        ok(&run(bin()
            .args(["fit", "--demos"])
            .arg(&csv)
            .arg("-o")
            .arg(&promp)
            .arg("--quiet")));
        let p = json(&promp);
        assert_eq!(p["dofs"], 6);
        assert_eq!(
            p["dof_names"],
            serde_json::json!(["x", "y", "z", "rx", "ry", "rz"])
        );
        let q = p["orientation_ref"].as_array().unwrap();
        let ref_angle = 2.0 * q[3].as_f64().unwrap().atan2(q[0].as_f64().unwrap());
        assert!(
            (ref_angle.abs() - (a0 + 0.04)).abs() < 0.01,
            "reference at {ref_angle}"
        );
        let out = d.join(format!("{name}_samples.csv"));
        ok(&run(bin()
            .arg("sample")
            .arg(&promp)
            .args(["--n", "4", "--seed", "1", "-o"])
            .arg(&out)));
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(
            text.starts_with("demo,t,x,y,z,qw,qx,qy,qz\n"),
            "{}",
            &text[..60]
        );
        for (s, e) in end_angles(&text) {
            // Angles wrap: compare on the circle.
            let diff = |x: f64, y: f64| {
                ((x - y + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI)
                    .abs()
            };
            assert!(diff(s, a0 + 0.04) < 0.1, "start {s}");
            assert!(diff(e, a1 + 0.04) < 0.1, "end {e}");
        }
    }
    // Sign flips do not change the fit.
    assert_eq!(
        json(&d.join("plain.json"))["mean"],
        json(&d.join("flipped.json"))["mean"]
    );
    // A zero quaternion is refused with its line.
    let bad = d.join("bad.csv");
    std::fs::write(&bad, "demo,t,x,y,z,qw,qx,qy,qz\n0,0,0,0,0,1,0,0,0\n0,1,1,0,0,0,0,0,0\n1,0,0,0,0,1,0,0,0\n1,1,1,0,0,1,0,0,0\n").unwrap();
    let o = run(bin()
        .args(["fit", "--demos"])
        .arg(&bad)
        .arg("-o")
        .arg(d.join("b.json")));
    fails_with(&o, "bad.csv");
}
