//! Bad input refused cleanly (docs/choices.md): one test per defect class found by
//! fuzzing — sizes taken on trust, non-finite values arising inside, outputs,
//! messages — plus the time-stamp phase rule and the dataset reader's
//! merging, checked against independent references.

use proguide::io::{self, parse_demos_csv, parse_demos_npy, promp_from_bytes, EnvDemoSet};
use proguide::limits;
use proguide::objective::CostModel;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::promp::{count_far_from_start, environment_statistics_with_floor};
use proguide::{Basis, Covariance, Demo, FitConfig, Gaussian, MappingModel, PhaseRule, ProMp};
use std::path::{Path, PathBuf};

fn temp_dir(test: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let d = std::env::temp_dir().join(format!(
        "proguide-rel-{test}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[track_caller]
fn err_contains<T: std::fmt::Debug>(r: proguide::Result<T>, needles: &[&str]) -> String {
    let msg = match r {
        Ok(v) => panic!("expected an error, got {v:?}"),
        Err(e) => e.to_string(),
    };
    assert!(!msg.contains('\n'), "not one line: {msg}");
    for n in needles {
        assert!(msg.contains(n), "error lacks {n:?}: {msg}");
    }
    msg
}

const P: &str = "f.json";

fn promp_text(dofs: &str, n: &str, width: &str, steps: &str) -> String {
    format!(
        r#"{{"format": "proguide.promp.v1", "dofs": {dofs},
            "basis": {{"n": {n}, "width": {width}, "centers": [0.0, 1.0]}},
            "steps": {steps}, "mean": [0.0, 1.0], "var": [1.0, 1.0]}}"#
    )
}

// ---------------------------------------------------------------------------
// Phase from time stamps

/// The curve every recording samples: x(s) = sin(pi s) + s, y(s) = s^2 over
/// the normalized time s in [0, 1].
fn curve(s: f64) -> [f64; 2] {
    [(std::f64::consts::PI * s).sin() + s, s * s]
}

/// A CSV of 3 recordings of the curve at deliberately uneven times
/// (dense at the start: t_i = 2 (i / (n - 1))^2 seconds, plus an offset).
fn uneven_csv() -> String {
    let mut s = String::from("demo,t,x,y\n");
    for (k, n) in [60usize, 81, 97].iter().enumerate() {
        for i in 0..*n {
            let u = i as f64 / (*n - 1) as f64;
            let t = 2.0 * u * u;
            let p = curve(u * u);
            s.push_str(&format!("{k},{},{},{}\n", 10.0 + t, p[0], p[1]));
        }
    }
    s
}

/// An independent resampling by time: for each phase z, the segment is
/// found by a linear search over (t_i - t_0) / (t_{n-1} - t_0).
fn reference_resample(points: &[[f64; 2]], times: &[f64], steps: usize) -> Vec<[f64; 2]> {
    let n = times.len();
    let s: Vec<f64> = times
        .iter()
        .map(|t| (t - times[0]) / (times[n - 1] - times[0]))
        .collect();
    (0..steps)
        .map(|k| {
            let z = k as f64 / (steps - 1) as f64;
            let mut i = 0;
            while i + 2 < n && s[i + 1] < z {
                i += 1;
            }
            let a = ((z - s[i]) / (s[i + 1] - s[i])).clamp(0.0, 1.0);
            [
                points[i][0] + a * (points[i + 1][0] - points[i][0]),
                points[i][1] + a * (points[i + 1][1] - points[i][1]),
            ]
        })
        .collect()
}

#[test]
fn phase_time_recovers_an_unevenly_sampled_curve_and_index_distorts_it() {
    let set = parse_demos_csv(&uneven_csv(), Path::new("uneven.csv")).unwrap();
    // Resampling by time matches the independent reference.
    for d in &set.demos {
        let pts: Vec<[f64; 2]> = d.points.chunks(2).map(|p| [p[0], p[1]]).collect();
        let r = reference_resample(&pts, d.times.as_ref().unwrap(), 100);
        let got = d.resample_with(100, PhaseRule::Time).unwrap();
        for (k, want) in r.iter().enumerate() {
            assert!((got[2 * k] - want[0]).abs() < 1e-12);
            assert!((got[2 * k + 1] - want[1]).abs() < 1e-12);
        }
    }
    let fit = |phase| {
        let cfg = FitConfig {
            basis: 15,
            phase,
            ..FitConfig::default()
        };
        ProMp::fit(&set.demos, Some(set.dof_names.clone()), &cfg).unwrap()
    };
    let err = |p: &ProMp| {
        let m = p.mean_trajectory();
        (0..p.steps())
            .map(|t| {
                let c = curve(t as f64 / (p.steps() - 1) as f64);
                ((m[2 * t] - c[0]).powi(2) + (m[2 * t + 1] - c[1]).powi(2)).sqrt()
            })
            .fold(0.0f64, f64::max)
    };
    let by_time = err(&fit(PhaseRule::Time));
    let by_index = err(&fit(PhaseRule::Index));
    assert!(by_time < 0.02, "time phase: max error {by_time}");
    assert!(
        by_index > 0.3,
        "index phase should distort the curve: {by_index}"
    );
}

#[test]
fn phase_time_needs_valid_time_stamps() {
    let d = Demo::from_rows(&[vec![0.0], vec![1.0], vec![2.0]]).unwrap();
    err_contains(
        d.resample_with(10, PhaseRule::Time),
        &["time stamps", "index"],
    );
    err_contains(
        d.clone().with_times(vec![0.0, 1.0]),
        &["2 time stamps for 3"],
    );
    err_contains(
        d.clone().with_times(vec![0.0, 1.0, 1.0]),
        &["times[2]", "does not increase"],
    );
    let ok = d.with_times(vec![0.0, 0.1, 1.0]).unwrap();
    let r = ok.resample_with(3, PhaseRule::Time).unwrap();
    // Phase 0.5 lies in the second segment (0.1 .. 1.0 s): 1 + (0.4 / 0.9).
    assert!((r[1] - (1.0 + 0.4 / 0.9)).abs() < 1e-12, "{r:?}");
    // A JSON dataset's times are read and validated, naming the field.
    let p = Path::new("ds.json");
    let ds = |times: &str| {
        let text = format!(
            r#"{{"environments": [{{"env": [1], "demos": [[[0], [1], [2]]], "times": {times}}}]}}"#
        );
        io::env_dataset_from_bytes(text.as_bytes(), p)
    };
    let set = ds("[[0, 0.5, 3]]").unwrap();
    assert_eq!(set.envs[0].1[0].times, Some(vec![0.0, 0.5, 3.0]));
    err_contains(
        ds("[[0, 2, 1]]"),
        &[
            "ds.json",
            "environments[0].times[0][2]",
            "does not increase",
        ],
    );
    err_contains(
        ds("[[0, 1]]"),
        &["environments[0].times[0]", "2 time stamps"],
    );
    err_contains(ds("[]"), &["environments[0].times", "for 1 demonstrations"]);
    // The CSV keeps its t column as time stamps.
    let c = parse_demos_csv("demo,t,x\n0,0.5,1\n0,0.7,2\n", Path::new("c.csv")).unwrap();
    assert_eq!(c.demos[0].times, Some(vec![0.5, 0.7]));
}

#[test]
fn velocity_per_second_divides_by_the_duration() {
    let set = parse_demos_csv(&uneven_csv(), Path::new("uneven.csv")).unwrap();
    let p = ProMp::fit(&set.demos, None, &FitConfig::default()).unwrap();
    let v = p.velocity(&p.weights().mean);
    let vs = p.velocity_per_second(&p.weights().mean, 2.0).unwrap();
    for (a, b) in v.iter().zip(&vs) {
        assert!((a / 2.0 - b).abs() <= 1e-15 * a.abs().max(1.0));
    }
    err_contains(p.velocity_per_second(&p.weights().mean, 0.0), &["duration"]);
    err_contains(p.velocity_per_second(&[1.0], 1.0), &["weights"]);
}

// ---------------------------------------------------------------------------
// Datasets as a user brings them

#[test]
fn dataset_merges_identical_environments() {
    let text = r#"{"environments": [
        {"env": [1, 2], "demos": [[[0, 0], [1, 1]]]},
        {"env": [3, 4], "demos": [[[0, 0], [2, 2]]]},
        {"env": [1.0, 2.0], "demos": [[[0, 1], [1, 2]], [[0, 2], [1, 3]]]},
        {"env": [-0.0, 0], "demos": [[[5, 5], [6, 6]]]},
        {"env": [0, 0], "demos": [[[5, 6], [6, 7]]]}
    ]}"#;
    let set: EnvDemoSet = io::env_dataset_from_bytes(text.as_bytes(), Path::new("d.json")).unwrap();
    assert_eq!(set.merged, 2);
    assert_eq!(set.envs.len(), 3);
    assert_eq!(set.envs[0].0, vec![1.0, 2.0]);
    assert_eq!(set.envs[0].1.len(), 3);
    assert_eq!(set.envs[2].1.len(), 2);
    err_contains(
        io::env_dataset_from_bytes(
            br#"{"dof_names": ["x", "x"], "environments": [{"env": [1], "demos": [[[0, 0], [1, 1]]]}]}"#,
            Path::new("d.json"),
        ),
        &["dof_names[1]", "\"x\"", "twice"],
    );
}

#[test]
fn environment_statistics_needs_two_demos_unless_floored() {
    let demo =
        |a: f64| Demo::from_rows(&(0..20).map(|i| vec![a * i as f64]).collect::<Vec<_>>()).unwrap();
    let envs = vec![
        (vec![0.0, 1.0], vec![demo(1.0), demo(2.0)]),
        (vec![5.0, 7.5], vec![demo(1.5)]),
    ];
    let cfg = FitConfig {
        basis: 4,
        steps: 20,
        ..FitConfig::default()
    };
    err_contains(
        environment_statistics_with_floor(&envs, &cfg, None),
        &[
            "environments[1]",
            "[5.0, 7.5]",
            "1 demonstration",
            "--init-var",
        ],
    );
    err_contains(
        proguide::promp::environment_statistics(&envs, &cfg),
        &["environments[1]"],
    );
    let st = environment_statistics_with_floor(&envs, &cfg, Some(0.25)).unwrap();
    assert!(st[1].2.iter().all(|&v| v == 0.25), "{:?}", st[1].2);
    // Environments with several demonstrations keep their own variances.
    let plain = environment_statistics_with_floor(&envs[..1], &cfg, None).unwrap();
    assert_eq!(st[0], plain[0]);
    err_contains(
        environment_statistics_with_floor(&envs, &cfg, Some(-1.0)),
        &["var_floor"],
    );
}

#[test]
fn demonstrations_far_from_the_start_are_counted() {
    let d = |x: f64| Demo::from_rows(&[vec![x, 0.0], vec![1.0, 1.0]]).unwrap();
    let demos = [d(0.0), d(0.05), d(0.5), d(-2.0)];
    assert_eq!(count_far_from_start(&demos, &[0.0, 0.0], 0.1).unwrap(), 2);
    assert_eq!(count_far_from_start(&demos, &[0.0, 0.0], 10.0).unwrap(), 0);
    err_contains(count_far_from_start(&demos, &[0.0], 0.1), &["start"]);
}

// ---------------------------------------------------------------------------
// Sizes taken on trust

#[test]
fn declared_sizes_are_checked_before_allocating() {
    let p = Path::new(P);
    for (dofs, n, steps, limit) in [
        ("1000000000", "2", "10", "MAX_DOFS"),
        ("18446744073709551615", "2", "10", "MAX_DOFS"),
        ("1", "1000000000", "10", "MAX_BASIS"),
        ("1", "2", "1000000000", "MAX_STEPS"),
        ("1", "2", "18446744073709551615", "MAX_STEPS"),
    ] {
        let t0 = std::time::Instant::now();
        err_contains(
            promp_from_bytes(promp_text(dofs, n, "0.5", steps).as_bytes(), p),
            &[P, limit],
        );
        assert!(t0.elapsed().as_secs_f64() < 1.0);
    }
    // A full covariance of too many weights.
    let w = limits::MAX_FULL_COV_WEIGHTS + 1;
    let cfg = FitConfig {
        basis: 10,
        ..FitConfig::default()
    };
    let wide = Demo {
        dofs: w / 10 + 1,
        points: vec![0.0; 2 * (w / 10 + 1)],
        times: None,
    };
    err_contains(ProMp::fit(&[wide], None, &cfg), &["MAX_FULL_COV_WEIGHTS"]);
    for cfg in [
        FitConfig {
            basis: 1_000_000_000,
            ..FitConfig::default()
        },
        FitConfig {
            steps: 1_000_000_000,
            ..FitConfig::default()
        },
    ] {
        err_contains(cfg.validate(), &["limit"]);
    }
    let o = OptimConfig {
        samples: 1_000_000_000,
        ..OptimConfig::default()
    };
    err_contains(o.validate(), &["samples", "MAX_SAMPLES"]);
    let o = OptimConfig {
        max_iterations: 1_000_000_000,
        ..OptimConfig::default()
    };
    err_contains(o.validate(), &["max_iterations", "MAX_ITERATIONS"]);
    let l = proguide::selfimprove::LoopConfig {
        iterations: 1_000_000_000,
        ..Default::default()
    };
    err_contains(l.validate(), &["iterations", "MAX_LOOP_ITERATIONS"]);
}

fn npy(header: &str, version: u8, data: &[u8]) -> Vec<u8> {
    let mut b = b"\x93NUMPY".to_vec();
    b.push(version);
    b.push(0);
    if version == 1 {
        b.extend((header.len() as u16).to_le_bytes());
    } else {
        b.extend((header.len() as u32).to_le_bytes());
    }
    b.extend(header.as_bytes());
    b.extend(data);
    b
}

#[test]
fn npy_header_sizes_use_checked_arithmetic() {
    let p = Path::new("a.npy");
    // A shape whose product overflows usize.
    let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296, 2), }\n";
    err_contains(
        parse_demos_npy(&npy(h, 1, &[0; 32]), p),
        &["a.npy", "NPY data"],
    );
    let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (18446744073709551615, 2, 1), }\n";
    err_contains(
        parse_demos_npy(&npy(h, 1, &[0; 32]), p),
        &["more than 2^64"],
    );
    // A header length field of 0xFFFFFFFF.
    let mut b = b"\x93NUMPY\x02\x00\xFF\xFF\xFF\xFF".to_vec();
    b.extend([b' '; 64]);
    err_contains(
        parse_demos_npy(&b, p),
        &["4294967295 bytes", "MAX_NPY_HEADER_BYTES"],
    );
    // A valid file reads.
    let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 2, 1), }\n";
    let data: Vec<u8> = [1.5f64, -2.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let set = parse_demos_npy(&npy(h, 1, &data), p).unwrap();
    assert_eq!(set.demos[0].points, vec![1.5, -2.0]);
    // Duplicate or unknown header keys.
    let h = "{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (1, 2, 1), }\n";
    err_contains(
        parse_demos_npy(&npy(h, 1, &data), p),
        &["duplicate header key"],
    );
}

#[test]
fn wide_csv_is_refused_before_its_covariance() {
    let mut header = String::from("demo,t");
    let mut row = String::from("0,0");
    let mut row2 = String::from("0,1");
    for i in 0..2000 {
        header.push_str(&format!(",x{i}"));
        row.push_str(",1");
        row2.push_str(",2");
    }
    let text = format!("{header}\n{row}\n{row2}\n");
    err_contains(
        parse_demos_csv(&text, Path::new("w.csv")),
        &["w.csv", "line 1", "MAX_DOFS"],
    );
}

// ---------------------------------------------------------------------------
// Non-finite values arising inside

#[test]
fn tiny_width_is_refused_where_the_math_breaks() {
    err_contains(Basis::new(3, Some(1e-160)), &["basis.width", "too small"]);
    assert!(Basis::new(3, Some(1e-150)).is_ok());
    let e = err_contains(
        promp_from_bytes(
            promp_text("1", "2", "1e-160", "10").as_bytes(),
            Path::new(P),
        ),
        &[P, "basis.width"],
    );
    assert!(!e.contains("ridge"), "{e}");
    let cfg = FitConfig {
        width: Some(1e-170),
        ..FitConfig::default()
    };
    err_contains(cfg.validate(), &["basis.width"]);
    // Narrow but valid widths and far centers give finite activations.
    let b = Basis::from_centers(vec![0.0, 0.5, 1e100], 1e-150).unwrap();
    assert_eq!((b.n(), b.width()), (3, 1e-150));
    for z in [0.0, 0.2, 0.7, 1.0] {
        let a = b.activations(z);
        assert!(a.iter().all(|v| v.is_finite()), "{a:?}");
        assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    b.check_design(1000).unwrap();
}

#[test]
fn extreme_values_in_files_name_value_and_place() {
    let e = err_contains(
        parse_demos_csv("demo,t,x,y\n0,0,1,2\n0,1,1e308,2\n", Path::new("big.csv")),
        &["big.csv", "line 3, column 3", "1e308", "MAX_ABS_VALUE"],
    );
    assert!(!e.contains("NaN"), "{e}");
    err_contains(
        io::TaskFile::parse(
            "steps = 10\nbeta = 1.0\n[[objective]]\nkind = \"end\"\npoint = [1e308, 0]\n",
            Path::new("t.toml"),
        ),
        &["t.toml", "objective[0].point[0]", "too large"],
    );
    err_contains(
        io::TaskFile::parse(
            "steps = 10\nbeta = 1.0\n[[objective]]\nkind = \"end\"\npoint = [1, 0]\nadd = [{kind = \"length\", weight = 1e308}]\n",
            Path::new("t.toml"),
        ),
        &["objective[0].add[0].weight"],
    );
    err_contains(
        io::TaskFile::parse(
            "steps = 10\nbeta = 1.0\nvar_floor = 1e308\n[[objective]]\nkind = \"end\"\npoint = [1, 0]\n",
            Path::new("t.toml"),
        ),
        &["var_floor", "too large"],
    );
    let text = r#"{"format": "proguide.promp.v1", "dofs": 1,
        "basis": {"n": 2, "width": 0.5, "centers": [0.0, 1.0]},
        "steps": 10, "mean": [0.0, 1e308], "var": [1.0, 1.0]}"#;
    err_contains(
        promp_from_bytes(text.as_bytes(), Path::new(P)),
        &["mean[1]", "too large"],
    );
}

/// A cost model whose values overflow for some samples.
struct Overflowing;
impl CostModel for Overflowing {
    fn dim(&self) -> usize {
        2
    }
    fn objective_names(&self) -> Vec<String> {
        vec!["boom".into()]
    }
    fn evaluate(&self, _k: usize, s: &[f64], out: &mut [f64], _: &mut Vec<f64>) {
        for (o, w) in out.iter_mut().zip(s.chunks_exact(2)) {
            *o = if w[0] > 0.5 {
                f64::INFINITY
            } else {
                w[0].abs()
            };
        }
    }
}

#[test]
fn non_finite_objective_values_are_errors_naming_the_objective() {
    let init = Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![1.0, 1.0])).unwrap();
    for algo in [Algo::Pro, Algo::Rwr] {
        let mut rng = proguide::rng::stream(1, "t", 0);
        let cfg = OptimConfig {
            relevance: proguide::relevance::RelevanceConfig {
                sigma2: 1.0,
                ..Default::default()
            },
            ..OptimConfig::default()
        };
        err_contains(
            optimize(&Overflowing, &init, algo, &cfg, &mut rng, &mut NoObserver),
            &["\"boom\"", "not finite"],
        );
    }
    let mut rng = proguide::rng::stream(1, "t", 0);
    let rc = proguide::relevance::RelevanceConfig {
        sigma2: 1.0,
        ..Default::default()
    };
    err_contains(
        proguide::relevance::try_relevance(&Overflowing, 0, &[0.0, 0.0], &rc, &mut rng),
        &["\"boom\"", "relevance"],
    );
    // Large but finite values no longer look like zero spread.
    let mut out = [0.0; 2];
    let w = [1e200, 0.0, -1e200, 1.0, 3e200, 0.5];
    let o = [1e300, -1e300, 3e300];
    assert!(proguide::relevance::abs_pearson(&w, 2, &o, &mut out));
    assert!((out[0] - 1.0).abs() < 1e-9, "{out:?}");
}

// ---------------------------------------------------------------------------
// Messages

#[test]
fn duplicate_json_keys_are_refused_in_every_reader() {
    let p = Path::new(P);
    let promp = r#"{"format": "proguide.promp.v1", "dofs": 1,
        "basis": {"n": 2, "width": 0.5, "centers": [0.0, 1.0]},
        "steps": 10, "mean": [0.0, 1.0], "var": [1.0, 1.0], "mean": [5, 5]}"#;
    err_contains(
        promp_from_bytes(promp.as_bytes(), p),
        &["duplicate key \"mean\"", "line 3"],
    );
    let ds = r#"{"environments": [{"env": [1], "env": [2], "demos": [[[0], [1]]]}]}"#;
    err_contains(
        io::env_dataset_from_bytes(ds.as_bytes(), p),
        &["duplicate key \"env\"", "line 1"],
    );
    let model = r#"{"format": "proguide.mapping.v1", "alpha": 0.5, "alpha": 1.0,
        "promp": {"dofs": 1, "basis": {"n": 2, "width": 0.7, "centers": [0.0, 1.0]}, "steps": 5},
        "envs": [[0.0]], "means": [[0.0, 1.0]], "vars": [[0.01, 0.01]]}"#;
    err_contains(
        MappingModel::from_json(model, p),
        &["duplicate key \"alpha\""],
    );
}

#[test]
fn mapping_model_with_one_step_is_refused_at_load() {
    let model = r#"{"format": "proguide.mapping.v1",
        "promp": {"dofs": 1, "basis": {"n": 2, "width": 0.7, "centers": [0.0, 1.0]}, "steps": 1},
        "envs": [[0.0]], "means": [[0.0, 1.0]], "vars": [[0.01, 0.01]]}"#;
    err_contains(
        MappingModel::from_json(model, Path::new("m.json")),
        &["m.json", "promp.steps"],
    );
}

#[test]
fn invalid_utf8_gives_a_position_once() {
    let mut b = promp_text("1", "2", "0.5", "10").into_bytes();
    b.insert(30, 0xFF);
    let e = err_contains(
        promp_from_bytes(&b, Path::new(P)),
        &["line 1", "byte offset 30"],
    );
    assert_eq!(e.matches("UTF-8").count(), 1, "{e}");
    let e = err_contains(
        io::TaskFile::from_bytes(b"steps = 10\n\xC3(", Path::new("t.toml")),
        &["line 2", "byte offset 11"],
    );
    assert_eq!(e.matches("UTF-8").count(), 1, "{e}");
}

#[test]
fn a_dataset_reader_given_another_kind_of_file_says_so() {
    let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 2, 1), }\n";
    let data = [0u8; 16];
    err_contains(
        io::env_dataset_from_bytes(&npy(h, 1, &data), Path::new("x.npy")),
        &["x.npy", "NPY array", "JSON dataset"],
    );
    err_contains(
        io::env_dataset_from_bytes(b"demo,t,x\n0,0,1\n", Path::new("x.csv")),
        &["demonstration CSV", "JSON dataset"],
    );
}

#[test]
fn parameters_a_kind_does_not_use_are_refused() {
    let t = |obj: &str| {
        io::TaskFile::parse(
            &format!("steps = 10\nbeta = 1.0\n[[objective]]\n{obj}\n"),
            Path::new("t.toml"),
        )
    };
    err_contains(
        t("kind = \"end\"\npoint = [1, 0]\nphase = 0.5"),
        &["objective[0].phase", "\"end\" does not use `phase`"],
    );
    err_contains(
        t("kind = \"length\"\nclip = 0.5"),
        &["objective[0].clip", "\"length\""],
    );
    err_contains(
        t("kind = \"end\"\npoint = [1, 0]\nadd = [{kind = \"jerk\", weight = 1.0, point = [0, 0]}]"),
        &["objective[0].add[0].point", "\"jerk\""],
    );
    assert!(t("kind = \"via_at\"\npoint = [1, 0]\nphase = 0.5").is_ok());
}

// ---------------------------------------------------------------------------
// Outputs

#[test]
fn atomic_writes_keep_special_files_and_long_names() {
    let d = temp_dir("atomic");
    // A 250-byte name (the file-name limit is 255).
    let long = d.join(format!("{}.json", "n".repeat(245)));
    io::write_atomic(&long, b"{}").unwrap();
    assert_eq!(std::fs::read(&long).unwrap(), b"{}");
    let left: Vec<_> = std::fs::read_dir(&d).unwrap().collect();
    assert_eq!(left.len(), 1, "a temporary file was left behind");
    // Special files are written to, not replaced.
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        // Never `/dev/null` itself: a regression would replace the machine's
        // device. A named pipe in the test's folder, read by a thread (a
        // rename over it would leave the reader waiting, and the checks fail).
        let fifo = d.join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let f2 = fifo.clone();
            let reader = std::thread::spawn(move || std::fs::read(&f2).unwrap());
            io::write_atomic(&fifo, b"through the pipe").unwrap();
            assert!(std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo());
            assert_eq!(reader.join().unwrap(), b"through the pipe");
            std::fs::remove_file(&fifo).unwrap();
        }
        // A link to a device: the device is written to, the link stays.
        let dev = d.join("null-link");
        std::os::unix::fs::symlink("/dev/null", &dev).unwrap();
        io::write_atomic(&dev, b"x").unwrap();
        assert!(std::fs::symlink_metadata(&dev)
            .unwrap()
            .file_type()
            .is_symlink());
        assert!(std::fs::metadata(&dev)
            .unwrap()
            .file_type()
            .is_char_device());
        std::fs::remove_file(&dev).unwrap();
        // A symbolic link is kept and its target replaced.
        let target = d.join("target.txt");
        std::fs::write(&target, b"old").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        io::write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
    }
    // A missing folder or a folder as destination is refused before any work.
    err_contains(
        io::check_output(&d.join("missing/x.json")),
        &["missing", "does not exist"],
    );
    err_contains(io::check_output(&d), &["folder"]);
    io::check_output(&d.join("fine.json")).unwrap();
    assert!(!d.join("fine.json").exists());
    // The probe left nothing behind.
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".pg-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
