//! `reproduce teleop`: outputs and the summary's fields, with a small arm
//! model in `<out-dir>/arm/model.json` (so nothing is trained) and two trials.

use proguide::basis::Basis;
use proguide::mapping::{GpConfig, Mapping, MappingModel, PrompShape};
use proguide::promp::{Demo, FitConfig, WeightFitter};
use std::process::Command;

fn tiny_model(path: &std::path::Path) {
    let fitter = WeightFitter::new(&FitConfig {
        basis: 10,
        steps: 100,
        ..FitConfig::default()
    })
    .unwrap();
    let (mut envs, mut means, mut vars) = (Vec::new(), Vec::new(), Vec::new());
    for (xp, yp, xg, yg) in [
        (0.55, 0.0, 0.55, 0.3),
        (0.6, 0.05, 0.5, 0.25),
        (0.5, -0.05, 0.65, 0.3),
    ] {
        // Around the cylinder on the +x side, then to the target.
        let pts: Vec<[f64; 2]> = (0..100)
            .map(|k| {
                let s = k as f64 / 99.0;
                let bump = 0.13 * (std::f64::consts::PI * s).sin();
                [0.45 + (xg - 0.45) * s + bump, -0.3 + (yg + 0.3) * s]
            })
            .collect();
        envs.push(vec![xp, yp, xg, yg]);
        means.push(fitter.weights(&Demo::from_points2(&pts)).unwrap());
        vars.push(vec![1e-4; 20]);
    }
    let gp = GpConfig {
        alpha: 1.0,
        ..GpConfig::default()
    };
    let shape = PrompShape {
        dofs: 2,
        dof_names: vec!["x".into(), "y".into()],
        basis: Basis::new(10, None).unwrap(),
        steps: 100,
    };
    let m = MappingModel::single(shape, Mapping::fit(gp, envs, means, vars).unwrap()).unwrap();
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    m.save(path).unwrap();
}

#[test]
fn reproduce_teleop_writes_its_folder() {
    let dir = std::env::temp_dir().join(format!("proguide-teleop-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    tiny_model(&dir.join("arm").join("model.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_proguide"))
        .args([
            "reproduce",
            "teleop",
            "--trials",
            "2",
            "--quiet",
            "--out-dir",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = dir.join("teleop");
    for f in [
        "summary.json",
        "trials.csv",
        "changes.csv",
        "paths.csv",
        "guides.csv",
        "teleop_fig11.png",
        "teleop_fig11_as_inferred.png",
        "report.md",
    ] {
        assert!(t.join(f).exists(), "{f} missing");
    }
    for f in ["teleop_fig11.png", "teleop_fig11_as_inferred.png"] {
        let png = std::fs::read(t.join(f)).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["trials"], 2);
    for c in ["unguided", "guided"] {
        for k in ["collision_rate", "success_rate", "time_s"] {
            assert!(s[c][k].is_number() || k == "time_s", "{c}.{k}: {}", s[c][k]);
        }
        let r = s[c]["collision_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&r));
    }
    assert!(s["reinfer_ms"].as_f64().unwrap() > 0.0);
    let names: Vec<&str> = s["variants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "bend",
            "as_inferred",
            "as_inferred_withhold_0.06",
            "reference_guide",
            "reference_guide_withhold_0.06"
        ]
    );
    let report = std::fs::read_to_string(t.join("report.md")).unwrap();
    assert!(report.contains("| guided, `reference_guide` |"), "{report}");
    assert!(
        report.contains("| completion rate >= unguided | guided, `as_inferred` |"),
        "{report}"
    );
    assert!(
        report.contains("| completion rate >= unguided | guided, `bend` |"),
        "{report}"
    );
    assert!(
        report.contains("| completion rate >= unguided | guided |"),
        "{report}"
    );
    // The study tracks the operator's mode and does not bend (the bend is
    // the `bend` variant).
    assert!(s["settings"]["detour"].is_null(), "{}", s["settings"]);
    assert_eq!(s["settings"]["track_modes"]["hysteresis"], 10.0);
    assert_eq!(s["mapping"]["trained_here"], false);
    assert_eq!(s["mapping"]["environments"], 3);
    let trials = std::fs::read_to_string(t.join("trials.csv")).unwrap();
    assert_eq!(trials.lines().count(), 1 + 4);
    let _ = std::fs::remove_dir_all(&dir);
}
