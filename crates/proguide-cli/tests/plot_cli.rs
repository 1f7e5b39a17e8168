//! `proguide plot` on files the command line itself writes: every kind
//! draws a PNG of the expected size that is not blank, two files of a kind
//! side by side, `--plot` beside the output, and one clear error line for a
//! wrong or unknown file.

mod common;
use common::*;
use std::path::{Path, PathBuf};

/// Pixel size of a figure of `rows x cols` default panels (480 x 400) under
/// a title: the title strip is twice the figure-title font, 24 px scaled
/// by 400/450 and rounded (21 px).
fn size(rows: u32, cols: u32) -> (u32, u32) {
    (480 * cols, 400 * rows + 42)
}

/// Decodes a PNG: its size, the number of distinct colors, and how many
/// pixels are saturated (data drawn in color, not black text, gray grid
/// or white background).
fn png_stats(path: &Path) -> ((u32, u32), usize, usize) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("{}: unexpected color type {other:?}", path.display()),
    };
    let mut colors = std::collections::HashSet::new();
    let mut saturated = 0;
    for px in buf[..info.buffer_size()].chunks_exact(channels) {
        let (r, g, b) = (px[0], px[1], px[2]);
        colors.insert((r, g, b));
        if r.max(g).max(b) - r.min(g).min(b) > 40 {
            saturated += 1;
        }
    }
    ((info.width, info.height), colors.len(), saturated)
}

/// The PNG has `rows x cols` panels' size and drawn data in it.
fn drawn(path: &Path, rows: u32, cols: u32) {
    let (wh, colors, saturated) = png_stats(path);
    assert_eq!(wh, size(rows, cols), "{}", path.display());
    assert!(colors > 50, "{}: only {colors} colors", path.display());
    let min = (wh.0 * wh.1 / 200) as usize;
    assert!(
        saturated > min,
        "{}: only {saturated} colored pixels (want > {min})",
        path.display()
    );
}

fn plot(args: &[&Path], extra: &[&str]) -> std::process::Output {
    run(bin().arg("plot").args(args).args(extra))
}

const TASK: &str = r#"
steps = 100
beta = 2.0
max_iterations = 100
relevance_samples = 50
sigma_rel2 = 1e-3

[[objective]]
kind = "via"
point = [-17.0, 31.0]

[[objective]]
kind = "end"
point = [0.0, 0.0]
"#;

/// A ProMP of the LASA Angle shape, written by `fit --plot`.
fn fit_angle(d: &Path) -> PathBuf {
    let promp = d.join("angle.json");
    ok(&run(bin()
        .args(["fit", "--quiet", "--plot", "--demos"])
        .arg(data("lasa/Angle.csv"))
        .arg("-o")
        .arg(&promp)));
    promp
}

#[test]
fn promps_samples_and_pairs_are_drawn() {
    let d = tmp("plot-promp");
    let promp = fit_angle(&d);
    // fit --plot: path x-y, x and y over phase, the demonstrations overlaid.
    drawn(&d.join("angle.png"), 1, 3);

    let out = d.join("angle_samples.png");
    ok(&plot(
        &[&promp],
        &[
            "--samples",
            "5",
            "--demos",
            data("lasa/Angle.csv").to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
    ));
    drawn(&out, 1, 3);

    // sample's CSV: the trajectories (path, x, y); -o defaults beside it.
    let csv = d.join("paths.csv");
    ok(&run(bin()
        .arg("sample")
        .arg(&promp)
        .args(["--n", "8", "-o"])
        .arg(&csv)));
    ok(&plot(&[&csv], &[]));
    drawn(&d.join("paths.png"), 1, 3);

    // condition --plot, then before and after side by side: one column of
    // three panels per file.
    let via = d.join("via.json");
    ok(&run(bin()
        .arg("condition")
        .arg(&promp)
        .args(["--phase", "0.5", "--point", "-17,31", "--plot", "-o"])
        .arg(&via)));
    drawn(&d.join("via.png"), 1, 3);
    let pair = d.join("pair.png");
    ok(&plot(&[&promp, &via], &["-o", pair.to_str().unwrap()]));
    drawn(&pair, 3, 2);

    // --svg writes an SVG beside the input.
    ok(&plot(&[&via], &["--svg"]));
    let svg = std::fs::read_to_string(d.join("via.svg")).unwrap();
    assert!(
        svg.contains("<svg") && svg.contains("via.json"),
        "{}",
        &svg[..200.min(svg.len())]
    );

    // --panel sets each panel's size.
    let small = d.join("small.png");
    ok(&plot(
        &[&promp],
        &["--panel", "300x200", "-o", small.to_str().unwrap()],
    ));
    let ((w, h), _, _) = png_stats(&small);
    assert_eq!(w, 900);
    assert!(h > 200 && h < 250, "{h}");
}

#[test]
fn optimize_results_and_relevance_are_drawn() {
    let d = tmp("plot-optimize");
    let promp = fit_angle(&d);
    let task = d.join("task.toml");
    std::fs::write(&task, TASK).unwrap();
    let result = d.join("result.json");
    ok(&run(bin()
        .arg("optimize")
        .arg(&promp)
        .arg("--task")
        .arg(&task)
        .args([
            "--iterations",
            "6",
            "--samples",
            "20",
            "--quiet",
            "--plot",
            "-o",
        ])
        .arg(&result)));
    // The result records its start: the ProMP's mean, its variances.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&promp).unwrap()).unwrap();
    assert_eq!(v["start"]["mean"], p["mean"]);
    assert_eq!(v["start"]["var"].as_array().unwrap().len(), 20);
    // Path, x, y, and the trace: 2 x 2.
    drawn(&d.join("result.png"), 2, 2);

    // Two results (PRO and RWR) side by side: a 2 x 2 block each.
    let rwr = d.join("rwr.json");
    ok(&run(bin()
        .arg("optimize")
        .arg(&promp)
        .arg("--task")
        .arg(&task)
        .args([
            "--algo",
            "rwr",
            "--iterations",
            "6",
            "--samples",
            "20",
            "--quiet",
            "-o",
        ])
        .arg(&rwr)));
    let pair = d.join("pro_rwr.png");
    ok(&plot(
        &[&result, &rwr],
        &["--samples", "3", "-o", pair.to_str().unwrap()],
    ));
    drawn(&pair, 2, 4);

    let rel = d.join("relevance.json");
    ok(&run(bin()
        .arg("relevance")
        .arg(&promp)
        .arg("--task")
        .arg(&task)
        .args(["--plot", "-o"])
        .arg(&rel)));
    // One heat map, twice the default panel width (960 x 400).
    drawn(&d.join("relevance.png"), 1, 2);
    // The heat map's darkest bin (relevance 0.8-1, the maximum of each
    // objective) is drawn.
    let file = std::fs::File::open(d.join("relevance.png")).unwrap();
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = if info.color_type == png::ColorType::Rgba {
        4
    } else {
        3
    };
    let darkest = buf[..info.buffer_size()]
        .chunks_exact(ch)
        .filter(|p| (p[0], p[1], p[2]) == (37, 52, 148))
        .count();
    assert!(darkest > 500, "{darkest} pixels of the 0.8-1 bin");
}

#[test]
fn mapping_models_and_their_modes_are_drawn() {
    let d = tmp("plot-model");
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/tasks");
    let out = d.join("model");
    ok(&run(bin()
        .args(["train", "--task-file"])
        .arg(examples.join("one_obstacle.toml"))
        .arg("--demos")
        .arg(examples.join("one_obstacle.json"))
        .args(["--iterations", "4", "--quiet", "--out-dir"])
        .arg(&out)));
    let model = out.join("model.json");
    // The stored environments (xo-yo, xg-yg) and the stored mean paths.
    ok(&plot(&[&model], &[]));
    drawn(&out.join("model.png"), 1, 3);
    // With --env: every mode inferred there, path and both DoFs.
    let at = d.join("at.png");
    ok(&plot(
        &[&model],
        &["--env", "5,5,9,5", "-o", at.to_str().unwrap()],
    ));
    drawn(&at, 2, 3);

    // query --all-modes' file: path, x, y.
    let modes = d.join("modes.json");
    ok(&run(bin()
        .arg("query")
        .arg(&model)
        .args(["--env", "5,5,9,5", "--all-modes"])
        .arg(&modes)));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&modes).unwrap()).unwrap();
    assert_eq!(v["modes"].as_array().unwrap().len(), 2);
    ok(&plot(&[&modes], &["--samples", "4"]));
    drawn(&d.join("modes.png"), 1, 3);

    fails_with(&plot(&[&model], &["--env", "5,5"]), "--env");
    fails_with(&plot(&[&modes], &["--env", "5,5,9,5"]), "--env");
}

#[test]
fn plans_and_arm_models_are_drawn() {
    let d = tmp("plot-plan");
    let model = arm_model(&d);
    let plan = d.join("plan.csv");
    ok(&run(bin()
        .arg("plan")
        .arg(&model)
        .args(["--env", "0.65,0.2,0.55,0.30", "--rate", "100", "-o"])
        .arg(&plan)));
    // Positions, velocities, accelerations with the iiwa's limits.
    ok(&plot(&[&plan], &[]));
    drawn(&d.join("plan.png"), 1, 3);
    let panda = d.join("panda.png");
    ok(&plot(
        &[&plan],
        &["--robot", "panda", "-o", panda.to_str().unwrap()],
    ));
    drawn(&panda, 1, 3);
    fails_with(&plot(&[&plan], &["--robot", "ur5"]), "--robot");
    // The arm model at an environment: its cylinder and target.
    let at = d.join("arm_at.png");
    ok(&plot(
        &[&model],
        &["--env", "0.65,0.2,0.55,0.30", "-o", at.to_str().unwrap()],
    ));
    drawn(&at, 2, 3);
}

#[test]
fn pose_promps_show_positions_and_rotation_vectors() {
    let d = tmp("plot-pose");
    let mut csv = String::from("demo,t,x,y,z,qw,qx,qy,qz\n");
    for k in 0..4 {
        for i in 0..40 {
            let u = i as f64 / 39.0;
            let a = 0.8 * u + 0.05 * k as f64;
            csv.push_str(&format!(
                "{k},{u},{},{},{},{},0,0,{}\n",
                0.2 + 0.5 * u,
                0.1 * (3.0 * u).sin() + 0.01 * k as f64,
                0.4 + 0.1 * u * u,
                (a / 2.0).cos(),
                (a / 2.0).sin()
            ));
        }
    }
    let demos = d.join("pose.csv");
    std::fs::write(&demos, csv).unwrap();
    let promp = d.join("pose.json");
    ok(&run(bin()
        .args(["fit", "--quiet", "--plot", "--demos"])
        .arg(&demos)
        .arg("-o")
        .arg(&promp)));
    // x-y and x-z paths, then x, y, z, rx, ry, rz: 2 rows of 4.
    drawn(&d.join("pose.png"), 2, 4);
    let samples = d.join("pose_samples.csv");
    ok(&run(bin()
        .arg("sample")
        .arg(&promp)
        .args(["--n", "5", "-o"])
        .arg(&samples)));
    // Two paths and 7 columns (positions, quaternion): 9 panels, 3 rows of 4 (the last blank).
    ok(&plot(&[&samples], &[]));
    drawn(&d.join("pose_samples.png"), 3, 4);
}

#[test]
fn wrong_and_unknown_files_are_one_clear_error() {
    let d = tmp("plot-errors");
    let promp = fit_angle(&d);
    let task = d.join("task.toml");
    std::fs::write(&task, TASK).unwrap();
    fails_with(
        &plot(&[&task], &[]),
        "task.toml: not a file proguide plot knows",
    );
    let other = d.join("other.json");
    std::fs::write(&other, r#"{"hello": [1, 2]}"#).unwrap();
    fails_with(
        &plot(&[&other], &[]),
        "other.json: not a file proguide plot knows (expected a ProMP",
    );
    let fmt = d.join("fmt.json");
    std::fs::write(&fmt, r#"{"format": "proguide.thing.v9"}"#).unwrap();
    fails_with(
        &plot(&[&fmt], &[]),
        "fmt.json: format \"proguide.thing.v9\"",
    );
    let broken = d.join("broken.json");
    std::fs::write(&broken, "{\"format\": \"proguide.promp.v1\", \"dofs\": 2").unwrap();
    fails_with(&plot(&[&broken], &[]), "broken.json");
    let rel = d.join("rel.json");
    std::fs::write(&rel, r#"{"objectives": ["a"], "relevance": [[0.5, "x"]]}"#).unwrap();
    fails_with(&plot(&[&rel], &[]), "relevance[0][1]");
    let csv = d.join("table.csv");
    std::fs::write(&csv, "a,b\n1,2\n").unwrap();
    fails_with(
        &plot(&[&csv], &[]),
        "table.csv: not a file proguide plot knows",
    );
    let plan = d.join("plan.csv");
    std::fs::write(&plan, "t,q1,qd1,qdd1\n0,0,0,0\n1,0.5,x,0\n").unwrap();
    fails_with(&plot(&[&plan], &[]), "plan.csv: line 3");
    fails_with(&plot(&[&d.join("missing.json")], &[]), "missing.json");
    // Two files of different kinds.
    std::fs::write(&rel, r#"{"objectives": ["a"], "relevance": [[0.5, 1.0]]}"#).unwrap();
    fails_with(&plot(&[&promp, &rel], &[]), "of the same kind");
    fails_with(&plot(&[&promp, &promp, &promp], &[]), "two");
    // Flags for another kind.
    fails_with(&plot(&[&rel], &["--demos", "x.csv"]), "--demos");
    fails_with(&plot(&[&promp], &["--env", "1,2"]), "--env");
    fails_with(&plot(&[&promp], &["--panel", "20x20"]), "--panel");
    // The figure never replaces its input, and nothing is left behind.
    let png = d.join("angle.png");
    fails_with(&plot(&[&png], &["-o", png.to_str().unwrap()]), "overwrite");
    let leftovers: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
