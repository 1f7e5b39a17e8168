//! File formats (docs/formats.md, docs/cli.md task files, §11 reliability): every malformed
//! input gives one error naming the file and the line or field, never a
//! panic; every writer round-trips exactly through its reader.

use proguide::io::{
    promp_from_json, promp_to_json, read_demos, read_demos_csv, read_demos_npy, read_env_dataset,
    read_promp, write_demos_csv, write_demos_npy, write_env_dataset, write_promp, DemoSet,
    EnvDemoSet, TaskFile,
};
use proguide::{Basis, Covariance, Demo, Error, Gaussian, ProMp};
use std::path::{Path, PathBuf};

/// A fresh, unique directory under the system temp dir for one test.
fn temp_dir(test: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let k = COUNTER.fetch_add(1, Ordering::SeqCst);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!(
        "proguide-io-{test}-{}-{k}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write fixture");
    p
}

/// The error message, asserting it names the file and contains every `needle`.
#[track_caller]
fn assert_err<T: std::fmt::Debug>(r: Result<T, Error>, path: &Path, needles: &[&str]) -> String {
    let e = match r {
        Ok(v) => panic!("expected an error for {}, got {v:?}", path.display()),
        Err(e) => e,
    };
    let msg = e.to_string();
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        msg.contains(&name),
        "error does not name the file {name}: {msg}"
    );
    assert!(!msg.contains('\n'), "error is not one line: {msg}");
    for n in needles {
        assert!(msg.contains(n), "error lacks {n:?}: {msg}");
    }
    msg
}

/// A tiny deterministic generator for test values (xorshift64*).
struct Gen(u64);
impl Gen {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    /// Values with awkward decimal expansions and a wide range of magnitudes.
    fn awkward(&mut self) -> f64 {
        let e = (self.next() * 12.0).round() as i32;
        self.next() * 10f64.powi(e) / 3.0
    }
}

// ---------------------------------------------------------------------------
// CSV

fn csv_err(test: &str, text: &str, needles: &[&str]) -> String {
    let dir = temp_dir(test);
    let p = write(&dir, "demos.csv", text.as_bytes());
    assert_err(read_demos_csv(&p), &p, needles)
}

#[test]
fn csv_empty_file() {
    csv_err("csv_empty", "", &["line 1", "empty"]);
    csv_err("csv_blank", "\n\n", &["line", "empty"]);
}

#[test]
fn csv_header_problems() {
    csv_err("csv_short_header", "demo\n0\n", &["line 1", "demo,t"]);
    csv_err("csv_bad_header", "id,t,x\n0,0,1\n", &["line 1", "demo,t"]);
    csv_err(
        "csv_swapped_header",
        "t,demo,x\n0,0,1\n",
        &["line 1", "demo,t"],
    );
    csv_err(
        "csv_no_dofs",
        "demo,t\n0,0\n0,1\n",
        &["line 1", "no DoF columns"],
    );
    csv_err("csv_dup_dof", "demo,t,x,x\n0,0,1,2\n", &["line 1", "twice"]);
}

#[test]
fn csv_no_rows() {
    csv_err(
        "csv_header_only",
        "demo,t,x,y\n",
        &["line 2", "no data rows"],
    );
}

#[test]
fn csv_wrong_number_of_fields() {
    let text = "demo,t,x,y\n0,0,1,2\n0,1,1\n";
    csv_err(
        "csv_short_row",
        text,
        &["line 3", "expected 4 fields", "got 3"],
    );
    let text = "demo,t,x,y\n0,0,1,2\n0,1,1,2\n0,2,1,2,5\n";
    csv_err(
        "csv_long_row",
        text,
        &["line 4", "expected 4 fields", "got 5"],
    );
}

#[test]
fn csv_non_numeric_names_column() {
    let text = "demo,t,x,y\n0,0,1,2\n0,1,1,abc\n";
    csv_err("csv_non_numeric", text, &["line 3", "column `y`", "abc"]);
    let text = "demo,t,x,y\n0,0,1,2\n0,one,1,2\n";
    csv_err("csv_non_numeric_t", text, &["line 3", "column `t`"]);
    let text = "demo,t,x,y\n0,0,1,2\n0.5,1,1,2\n";
    csv_err(
        "csv_non_integer_id",
        text,
        &["line 3", "column `demo`", "integer"],
    );
    let text = "demo,t,x,y\n0,0,1,2\n0,1,,2\n";
    csv_err("csv_empty_value", text, &["line 3", "column `x`"]);
}

#[test]
fn csv_nan_and_inf() {
    let text = "demo,t,x,y\n0,0,1,2\n0,1,NaN,2\n";
    csv_err("csv_nan", text, &["line 3", "column `x`", "not finite"]);
    let text = "demo,t,x,y\n0,0,1,2\n0,1,1,2\n0,2,1,-inf\n";
    csv_err("csv_inf", text, &["line 4", "column `y`", "not finite"]);
    let text = "demo,t,x,y\n0,0,1,2\n0,inf,1,2\n";
    csv_err("csv_inf_t", text, &["line 3", "column `t`", "not finite"]);
}

#[test]
fn csv_non_consecutive_demo() {
    let text = "demo,t,x\n0,0,1\n0,1,2\n1,0,1\n1,1,2\n0,2,3\n";
    csv_err(
        "csv_reappear",
        text,
        &["line 6", "demo 0", "line 2", "consecutive"],
    );
}

#[test]
fn csv_demo_with_one_sample() {
    let text = "demo,t,x\n0,0,1\n0,1,2\n1,0,1\n2,0,1\n2,1,2\n";
    csv_err("csv_single_mid", text, &["line 4", "demo 1", "at least 2"]);
    let text = "demo,t,x\n0,0,1\n0,1,2\n7,0,1\n";
    csv_err("csv_single_last", text, &["line 4", "demo 7", "at least 2"]);
}

#[test]
fn csv_t_must_increase() {
    let text = "demo,t,x\n0,0,1\n0,0.5,2\n0,0.5,3\n";
    csv_err("csv_t_equal", text, &["line 4", "column `t`", "demo 0"]);
    let text = "demo,t,x\n0,0,1\n0,2,2\n0,1,3\n";
    csv_err("csv_t_back", text, &["line 4", "does not increase"]);
}

#[test]
fn csv_accepts_crlf_blank_lines_and_any_increasing_t() {
    let dir = temp_dir("csv_ok");
    let text =
        "demo,t,x,y\r\n5,0.0,1,2\r\n5,0.25,3,4\r\n\r\n-2,10,5,6\r\n-2,11.5,7,8\r\n-2,100,9,10\r\n";
    let p = write(&dir, "ok.csv", text.as_bytes());
    let s = read_demos(&p).unwrap();
    assert_eq!(s.dof_names, vec!["x", "y"]);
    assert_eq!(s.demos.len(), 2);
    assert_eq!(s.demos[0].points, vec![1.0, 2.0, 3.0, 4.0]);
    assert_eq!(s.demos[1].points, vec![5.0, 6.0, 7.0, 8.0, 9.0, 10.0]);
    assert!(s.demos.iter().all(|d| d.dofs == 2));
    let p = write(
        &dir,
        "bom.csv",
        "\u{feff}demo,t,x\n0,0,1\n0,1,2\n".as_bytes(),
    );
    assert_eq!(read_demos(&p).unwrap().demos[0].points, vec![1.0, 2.0]);
}

#[test]
fn csv_missing_file_names_path() {
    let dir = temp_dir("csv_missing");
    let p = dir.join("nope.csv");
    assert_err(read_demos_csv(&p), &p, &[]);
}

#[test]
fn unknown_extension_is_an_error() {
    let dir = temp_dir("ext");
    let p = write(&dir, "demos.txt", b"demo,t,x\n0,0,1\n0,1,2\n");
    assert_err(read_demos(&p), &p, &[".csv", ".json", ".npy"]);
}

fn random_demos(g: &mut Gen, lens: &[usize], d: usize) -> Vec<Demo> {
    lens.iter()
        .map(|&n| Demo {
            dofs: d,
            points: (0..n * d).map(|_| g.awkward()).collect(),
            times: None,
        })
        .collect()
}

#[test]
fn csv_round_trip_is_exact() {
    let dir = temp_dir("csv_rt");
    let mut g = Gen(0x9E37_79B9_7F4A_7C15);
    let mut demos = random_demos(&mut g, &[2, 17, 50], 3);
    demos[0].points[0] = 0.1 + 0.2;
    demos[0].points[1] = std::f64::consts::PI;
    demos[0].points[2] = -0.0;
    demos[1].points[0] = 1e-300;
    demos[1].points[1] = proguide::limits::MAX_ABS_VALUE;
    demos[1].points[2] = f64::MIN_POSITIVE;
    let set = DemoSet {
        dof_names: vec!["a".into(), "b c".into(), "q,uoted".into()],
        demos,
    };
    let p = dir.join("rt.csv");
    write_demos_csv(&p, &set).unwrap();
    let back = read_demos(&p).unwrap();
    assert_eq!(back.dof_names, set.dof_names);
    assert_eq!(back.demos.len(), set.demos.len());
    for (a, b) in back.demos.iter().zip(&set.demos) {
        assert_eq!(a.dofs, b.dofs);
        let bits = |d: &Demo| d.points.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a), bits(b), "values must round-trip bit for bit");
    }
    // No temporary file is left behind by the atomic write.
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(left.len(), 1);
}

#[test]
fn csv_writer_rejects_bad_data() {
    let dir = temp_dir("csv_w_bad");
    let p = dir.join("bad.csv");
    let set = DemoSet {
        dof_names: vec!["x".into()],
        demos: vec![Demo {
            dofs: 1,
            points: vec![0.0, f64::NAN],
            times: None,
        }],
    };
    assert_err(
        write_demos_csv(&p, &set),
        &p,
        &["demos[0][1]", "not finite"],
    );
    let set = DemoSet {
        dof_names: vec!["x".into()],
        demos: vec![Demo {
            dofs: 2,
            points: vec![0.0, 1.0],
            times: None,
        }],
    };
    assert_err(write_demos_csv(&p, &set), &p, &["demos[0]", "DoFs"]);
    assert!(!p.exists());
}

// ---------------------------------------------------------------------------
// JSON dataset

fn json_err(test: &str, text: &str, needles: &[&str]) -> String {
    let dir = temp_dir(test);
    let p = write(&dir, "dataset.json", text.as_bytes());
    assert_err(read_env_dataset(&p), &p, needles)
}

#[test]
fn dataset_malformed_json_gives_line() {
    let text = "{\"dof_names\": [\"x\"],\n \"environments\": [\n {\"env\": [1,], \"demos\": []}]}";
    json_err("ds_syntax", text, &["line 3", "column", "malformed JSON"]);
    json_err("ds_empty_file", "", &["line 1", "malformed JSON"]);
}

#[test]
fn dataset_nan_and_wrong_types_name_the_field() {
    let text = r#"{"dof_names": ["x", "y"], "environments": [
        {"env": [1, 2], "demos": [[[0, 0], [1, 1]], [[0, 0], [null, 1], [2, 2]]]}]}"#;
    json_err(
        "ds_null",
        text,
        &["environments[0].demos[1][1][0]", "finite number", "null"],
    );
    let text = r#"{"dof_names": ["x"], "environments": [
        {"env": [1, "NaN"], "demos": [[[0], [1]]]}]}"#;
    json_err("ds_string", text, &["environments[0].env[1]", "a string"]);
    let text = r#"{"dof_names": ["x"], "environments": [{"env": [1], "demos": 5}]}"#;
    json_err(
        "ds_demos_num",
        text,
        &["environments[0].demos", "expected an array"],
    );
    json_err("ds_top_array", "[1, 2]", &["top level", "object"]);
}

#[test]
fn dataset_ragged_points() {
    let text = r#"{"dof_names": ["x", "y"], "environments": [
        {"env": [1], "demos": [[[0, 0], [1, 1]]]},
        {"env": [2], "demos": [[[0, 0], [1, 1], [2, 2, 2]]]}]}"#;
    json_err(
        "ds_ragged",
        text,
        &["environments[1].demos[0][2]", "3 coordinates", "expected 2"],
    );
    // Without dof_names, the first point fixes the DoF count.
    let text = r#"{"environments": [{"env": [1], "demos": [[[0, 0], [1]]]}]}"#;
    json_err(
        "ds_ragged_nonames",
        text,
        &["environments[0].demos[0][1]", "expected 2"],
    );
}

#[test]
fn dataset_environment_lengths_must_agree() {
    let text = r#"{"dof_names": ["x"], "environments": [
        {"env": [1, 2], "demos": [[[0], [1]]]},
        {"env": [1, 2], "demos": [[[0], [1]]]},
        {"env": [1, 2, 3], "demos": [[[0], [1]]]}]}"#;
    json_err(
        "ds_env_len",
        text,
        &["environments[2].env", "3 values", "same length"],
    );
    let text = r#"{"dof_names": ["x"], "environments": [{"env": [], "demos": [[[0], [1]]]}]}"#;
    json_err("ds_env_empty", text, &["environments[0].env", "empty"]);
}

#[test]
fn dataset_empty_parts() {
    json_err(
        "ds_no_envs",
        r#"{"dof_names": ["x"], "environments": []}"#,
        &["environments", "empty"],
    );
    json_err(
        "ds_missing_envs",
        r#"{"dof_names": ["x"]}"#,
        &["environments", "missing"],
    );
    let text = r#"{"dof_names": ["x"], "environments": [
        {"env": [1], "demos": [[[0], [1]]]}, {"env": [2], "demos": []}]}"#;
    json_err(
        "ds_no_demos",
        text,
        &["environments[1].demos", "at least one demonstration"],
    );
    let text = r#"{"dof_names": ["x"], "environments": [{"env": [1], "demos": [[[0]]]}]}"#;
    json_err(
        "ds_one_sample",
        text,
        &["environments[0].demos[0]", "at least 2"],
    );
    let text = r#"{"dof_names": ["x"], "environments": [{"demos": [[[0], [1]]]}]}"#;
    json_err("ds_no_env", text, &["environments[0].env", "missing"]);
    let text = r#"{"dof_names": [], "environments": [{"env": [1], "demos": [[[0], [1]]]}]}"#;
    json_err("ds_no_names", text, &["dof_names", "at least one"]);
}

#[test]
fn dataset_round_trip_is_exact() {
    let dir = temp_dir("ds_rt");
    let mut g = Gen(42);
    let envs = (0..4)
        .map(|m| {
            let env: Vec<f64> = (0..4).map(|_| g.awkward()).collect();
            (env, random_demos(&mut g, &[3 + m, 20, 7], 2))
        })
        .collect();
    let set = EnvDemoSet {
        dof_names: vec!["x".into(), "y".into()],
        envs,
        merged: 0,
    };
    let p = dir.join("ds.json");
    write_env_dataset(&p, &set).unwrap();
    let back = read_env_dataset(&p).unwrap();
    assert_eq!(back, set);
    // read_demos on a dataset flattens every environment's demonstrations.
    let flat = read_demos(&p).unwrap();
    assert_eq!(flat.demos.len(), 12);
    assert_eq!(flat.demos[3], set.envs[1].1[0]);
}

#[test]
fn dataset_writer_rejects_mismatched_envs() {
    let dir = temp_dir("ds_w_bad");
    let p = dir.join("bad.json");
    let demo = Demo::from_points2(&[[0.0, 0.0], [1.0, 1.0]]);
    let set = EnvDemoSet {
        dof_names: vec!["x".into(), "y".into()],
        envs: vec![
            (vec![1.0], vec![demo.clone()]),
            (vec![1.0, 2.0], vec![demo]),
        ],
        merged: 0,
    };
    assert_err(write_env_dataset(&p, &set), &p, &["environments[1].env"]);
    assert!(!p.exists());
}

// ---------------------------------------------------------------------------
// NPY

fn npy_bytes<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
    shape: &[u64],
    data: &[T],
) -> Vec<u8> {
    use npyz::WriterBuilder;
    let mut buf = Vec::new();
    let mut w = npyz::WriteOptions::<T>::new()
        .default_dtype()
        .shape(shape)
        .writer(&mut buf)
        .begin_nd()
        .unwrap();
    w.extend(data.iter().copied()).unwrap();
    w.finish().unwrap();
    buf
}

fn npy_err(test: &str, bytes: &[u8], needles: &[&str]) -> String {
    let dir = temp_dir(test);
    let p = write(&dir, "demos.npy", bytes);
    assert_err(read_demos_npy(&p), &p, needles)
}

#[test]
fn npy_wrong_dtype() {
    npy_err(
        "npy_i32",
        &npy_bytes::<i32>(&[1, 2, 2], &[1, 2, 3, 4]),
        &["dtype", "<i4", "float64"],
    );
    npy_err(
        "npy_f32",
        &npy_bytes::<f32>(&[1, 2, 2], &[1.0; 4]),
        &["dtype", "float64"],
    );
}

#[test]
fn npy_wrong_ndim_and_zero_dims() {
    npy_err(
        "npy_2d",
        &npy_bytes::<f64>(&[2, 3], &[0.0; 6]),
        &["2 dimensions", "expected 3"],
    );
    npy_err(
        "npy_4d",
        &npy_bytes::<f64>(&[1, 2, 1, 1], &[0.0; 2]),
        &["4 dimensions"],
    );
    npy_err(
        "npy_zero",
        &npy_bytes::<f64>(&[0, 3, 2], &[]),
        &["zero-sized", "n_demos"],
    );
    npy_err(
        "npy_zero_dofs",
        &npy_bytes::<f64>(&[2, 3, 0], &[]),
        &["zero-sized", "n_dofs"],
    );
    npy_err(
        "npy_one_step",
        &npy_bytes::<f64>(&[2, 1, 2], &[0.0; 4]),
        &["n_steps = 1", "at least 2"],
    );
}

#[test]
fn npy_nan_names_the_element() {
    let mut data = vec![0.5; 2 * 3 * 2];
    data[(3 + 2) * 2 + 1] = f64::NAN; // demo 1, step 2, dof 1
    npy_err(
        "npy_nan",
        &npy_bytes::<f64>(&[2, 3, 2], &data),
        &["element [1, 2, 1]", "not finite"],
    );
}

#[test]
fn npy_garbage_and_truncated() {
    npy_err(
        "npy_garbage",
        b"this is not an npy file",
        &["NPY header", "not a valid NPY file"],
    );
    let mut bytes = npy_bytes::<f64>(&[2, 3, 2], &[1.0; 12]);
    bytes.truncate(bytes.len() - 8);
    npy_err("npy_truncated", &bytes, &["NPY data"]);
}

#[test]
fn npy_round_trip_is_exact_and_fortran_order_reads() {
    let dir = temp_dir("npy_rt");
    let mut g = Gen(7);
    let demos = random_demos(&mut g, &[9, 9, 9, 9], 3);
    let p = dir.join("rt.npy");
    write_demos_npy(&p, &demos).unwrap();
    let back = read_demos_npy(&p).unwrap();
    assert_eq!(back.dof_names, vec!["x0", "x1", "x2"]);
    assert_eq!(back.demos, demos);
    assert_eq!(read_demos(&p).unwrap().demos, demos);

    // The same array stored in Fortran order (as NumPy writes `np.asfortranarray`).
    use npyz::WriterBuilder;
    let (m, n, d) = (4usize, 9usize, 3usize);
    let mut f = vec![0.0; m * n * d];
    for i in 0..m {
        for t in 0..n {
            for k in 0..d {
                f[i + m * (t + n * k)] = demos[i].points[t * d + k];
            }
        }
    }
    let mut buf = Vec::new();
    let mut w = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .order(npyz::Order::Fortran)
        .shape(&[m as u64, n as u64, d as u64])
        .writer(&mut buf)
        .begin_nd()
        .unwrap();
    w.extend(f).unwrap();
    w.finish().unwrap();
    let pf = write(&dir, "fortran.npy", &buf);
    assert_eq!(read_demos_npy(&pf).unwrap().demos, demos);
}

#[test]
fn npy_writer_needs_equal_lengths() {
    let dir = temp_dir("npy_w_bad");
    let p = dir.join("bad.npy");
    let mut g = Gen(3);
    let demos = random_demos(&mut g, &[5, 6], 2);
    assert_err(
        write_demos_npy(&p, &demos),
        &p,
        &["demos[1]", "equal lengths"],
    );
    assert_err(write_demos_npy(&p, &[]), &p, &["no demonstrations"]);
    assert!(!p.exists());
}

// ---------------------------------------------------------------------------
// ProMP JSON

fn sample_promp(diag: bool) -> ProMp {
    let mut g = Gen(11);
    let (d, n) = (2usize, 5usize);
    let w = d * n;
    let basis = Basis::new(n, None).unwrap();
    let mean: Vec<f64> = (0..w).map(|_| g.awkward()).collect();
    let cov = if diag {
        Covariance::Diag((0..w).map(|_| g.next().abs() / 7.0).collect())
    } else {
        // A A^T with A random: symmetric positive semi-definite.
        let a: Vec<f64> = (0..w * w).map(|_| g.next() / 3.0).collect();
        let mut c = vec![0.0; w * w];
        for i in 0..w {
            for j in 0..w {
                c[i * w + j] = (0..w).map(|k| a[i * w + k] * a[j * w + k]).sum();
            }
        }
        Covariance::Full(c)
    };
    ProMp::new(
        basis,
        100,
        vec!["x".into(), "y".into()],
        Gaussian::new(mean, cov).unwrap(),
    )
    .unwrap()
}

#[test]
fn promp_round_trip_is_exact_full_and_diag() {
    let dir = temp_dir("promp_rt");
    for diag in [false, true] {
        let p = sample_promp(diag);
        let path = dir.join(format!("p{diag}.json"));
        write_promp(&path, &p).unwrap();
        let back = read_promp(&path).unwrap();
        assert_eq!(back, p, "round trip (diag = {diag})");
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("\"proguide.promp.v1\""));
        assert_eq!(text.contains("\"var\""), diag);
        assert_eq!(text.contains("\"cov\""), !diag);
        let v = promp_to_json(&p);
        assert_eq!(promp_from_json(&v, &path).unwrap(), p);
    }
}

#[test]
fn promp_dof_names_default() {
    let dir = temp_dir("promp_names");
    let mut v = promp_to_json(&sample_promp(true));
    v.as_object_mut().unwrap().remove("dof_names");
    let p = write(&dir, "p.json", v.to_string().as_bytes());
    assert_eq!(read_promp(&p).unwrap().dof_names(), vec!["x0", "x1"]);
}

/// Write a modified ProMP JSON and return the reader's error message.
fn promp_err(test: &str, edit: impl FnOnce(&mut serde_json::Value), needles: &[&str]) -> String {
    let dir = temp_dir(test);
    let mut v = promp_to_json(&sample_promp(false));
    edit(&mut v);
    let p = write(&dir, "promp.json", v.to_string().as_bytes());
    assert_err(read_promp(&p), &p, needles)
}

#[test]
fn promp_rejects_non_symmetric_cov() {
    promp_err(
        "promp_asym",
        |v| v["cov"][1][3] = serde_json::json!(v["cov"][1][3].as_f64().unwrap() + 0.01),
        &["cov[1][3]", "not symmetric"],
    );
}

#[test]
fn promp_rejects_wrong_sized_cov_and_mean() {
    promp_err(
        "promp_cov_rows",
        |v| {
            v["cov"].as_array_mut().unwrap().pop();
        },
        &["\"cov\"", "9 rows", "expected 10"],
    );
    promp_err(
        "promp_cov_row",
        |v| {
            v["cov"][4]
                .as_array_mut()
                .unwrap()
                .push(serde_json::json!(0.0));
        },
        &["cov[4]", "11 values"],
    );
    promp_err(
        "promp_mean",
        |v| {
            v["mean"].as_array_mut().unwrap().pop();
        },
        &["\"mean\"", "9 values", "2 x 5 = 10"],
    );
    promp_err(
        "promp_cov_scalar",
        |v| v["cov"] = serde_json::json!(3),
        &["\"cov\"", "array"],
    );
}

#[test]
fn promp_rejects_indefinite_and_negative() {
    promp_err(
        "promp_indefinite",
        |v| {
            // Symmetric with a strongly negative eigenvalue: [[1, 2], [2, 1]] block.
            let c = v["cov"].as_array_mut().unwrap();
            for (i, row) in c.iter_mut().enumerate() {
                for (j, x) in row.as_array_mut().unwrap().iter_mut().enumerate() {
                    *x = serde_json::json!(if i == j {
                        1.0
                    } else if i + j == 1 {
                        2.0
                    } else {
                        0.0
                    });
                }
            }
        },
        &["\"cov\"", "positive semi-definite"],
    );
    promp_err(
        "promp_neg_diag",
        |v| v["cov"][2][2] = serde_json::json!(-1.0),
        &["cov[2][2]", "negative"],
    );
    promp_err(
        "promp_neg_var",
        |v| {
            let o = v.as_object_mut().unwrap();
            o.remove("cov");
            let mut var = vec![0.5; 10];
            var[6] = -0.1;
            o.insert("var".into(), serde_json::json!(var));
        },
        &["var[6]", "negative"],
    );
}

#[test]
fn promp_rejects_bad_fields() {
    promp_err(
        "promp_format",
        |v| v["format"] = "proguide.promp.v9".into(),
        &["\"format\"", "proguide.promp.v1"],
    );
    promp_err(
        "promp_no_format",
        |v| {
            v.as_object_mut().unwrap().remove("format");
        },
        &["\"format\"", "missing"],
    );
    promp_err(
        "promp_both",
        |v| v["var"] = serde_json::json!(vec![1.0; 10]),
        &["both", "exactly one"],
    );
    promp_err(
        "promp_neither",
        |v| {
            v.as_object_mut().unwrap().remove("cov");
        },
        &["\"cov\"", "missing"],
    );
    promp_err(
        "promp_names_len",
        |v| v["dof_names"] = serde_json::json!(["x"]),
        &["dof_names", "1 names"],
    );
    promp_err(
        "promp_basis_n",
        |v| v["basis"]["n"] = 1.into(),
        &["basis.n", "at least 2"],
    );
    promp_err(
        "promp_basis_width",
        |v| v["basis"]["width"] = (-0.1).into(),
        &["basis.width"],
    );
    promp_err(
        "promp_basis_centers",
        |v| v["basis"]["centers"] = serde_json::json!([0.0, 1.0]),
        &["basis.centers"],
    );
    promp_err(
        "promp_basis_extra",
        |v| v["basis"]["sigma"] = 1.into(),
        &["basis.sigma", "unknown"],
    );
    promp_err(
        "promp_steps",
        |v| v["steps"] = 1.into(),
        &["\"steps\"", "at least 2"],
    );
    promp_err(
        "promp_steps_neg",
        |v| v["steps"] = (-5).into(),
        &["\"steps\"", "integer"],
    );
    promp_err(
        "promp_dofs",
        |v| v["dofs"] = 0.into(),
        &["\"dofs\"", "at least 1"],
    );
    promp_err(
        "promp_mean_null",
        |v| v["mean"][3] = serde_json::Value::Null,
        &["mean[3]", "null"],
    );
    promp_err(
        "promp_cov_null",
        |v| v["cov"][0][1] = serde_json::Value::Null,
        &["cov[0][1]", "null"],
    );
}

#[test]
fn promp_malformed_json_gives_line() {
    let dir = temp_dir("promp_syntax");
    let p = write(
        &dir,
        "p.json",
        b"{\n  \"format\": \"proguide.promp.v1\",\n  \"dofs\": 2,,\n}",
    );
    assert_err(read_promp(&p), &p, &["line 3", "malformed JSON"]);
}

// ---------------------------------------------------------------------------
// Task TOML

const TASK: &str = r#"
steps = 100
beta = 100.0
relevance_samples = 200
z_rel = 3.0

[[objective]]
kind = "start"
point = [0.1, 0.1]

[[objective]]
kind = "via"
point = [0.5, 0.5]
add = [{ kind = "length", weight = 0.5 }, { kind = "jerk", weight = 1e5 }]

[[objective]]
kind = "end"
point = [0.9, 0.9]
"#;

fn task_err(test: &str, text: &str, needles: &[&str]) -> String {
    let dir = temp_dir(test);
    let p = write(&dir, "task.toml", text.as_bytes());
    assert_err(TaskFile::read(&p), &p, needles)
}

#[test]
fn task_reads_and_fills_config() {
    let dir = temp_dir("task_ok");
    let p = write(&dir, "task.toml", TASK.as_bytes());
    let t = TaskFile::read(&p).unwrap();
    assert_eq!(t.steps, 100);
    let c = t.optim_config();
    assert_eq!(c.beta, 100.0);
    assert_eq!(c.relevance.samples, 200);
    assert_eq!(c.relevance.z_rel, 3.0);
    let d = proguide::optimizer::OptimConfig::default();
    assert_eq!(c.samples, d.samples);
    assert_eq!(c.relevance.sigma2, d.relevance.sigma2);
    assert_eq!(c.max_iterations, d.max_iterations);
    assert_eq!(c.epsilon, d.epsilon);
    assert_eq!(c.var_floor, d.var_floor);
    let objs = t.objectives().unwrap();
    let names: Vec<&str> = objs.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["start", "via", "end"]);
    assert_eq!(objs[1].add.len(), 2);
    assert_eq!(objs[1].add[1].weight, 1e5);

    let full = "steps = 50\nbeta = 2\nsigma_rel2 = 1e-4\nz_rel = 0\nsamples = 30\nrelevance_samples = 40\nmax_iterations = 7\nepsilon = 0.5\nvar_floor = 1e-8\n[[objective]]\nkind = \"end\"\npoint = [1]\n";
    let t = TaskFile::parse(full, Path::new("full.toml")).unwrap();
    let c = t.optim_config();
    assert_eq!(
        (
            c.beta,
            c.relevance.sigma2,
            c.relevance.z_rel,
            c.samples,
            c.relevance.samples
        ),
        (2.0, 1e-4, 0.0, 30, 40)
    );
    assert_eq!((c.max_iterations, c.epsilon, c.var_floor), (7, 0.5, 1e-8));
    assert!(!c.full_covariance, "diagonal unless cov = \"full\"");
    // cov = "full" | "diag" (PRO's covariance); anything else names the line.
    for (v, want) in [("full", true), ("diag", false)] {
        let text = format!("cov = \"{v}\"\n{full}");
        let t = TaskFile::parse(&text, Path::new("cov.toml")).unwrap();
        assert_eq!(t.optim_config().full_covariance, want, "{v}");
    }
    task_err(
        "task_cov",
        &format!("cov = \"dense\"\n{full}"),
        &["line 1", "dense", "diag", "full"],
    );
}

#[test]
fn task_syntax_error_gives_line() {
    let text = "steps = 100\nbeta = 10\n[[objective]\nkind = \"start\"\n";
    task_err("task_syntax", text, &["line 3", "invalid task file"]);
    let text = "steps = 100\nbeta = \n";
    task_err("task_syntax2", text, &["line 2"]);
}

#[test]
fn task_type_errors_give_line() {
    let text = "steps = 100\nbeta = \"high\"\n[[objective]]\nkind = \"start\"\npoint = [0]\n";
    task_err("task_type", text, &["line 2"]);
    let text = "steps = -3\nbeta = 1\n[[objective]]\nkind = \"start\"\npoint = [0]\n";
    task_err("task_neg_steps", text, &["line 1"]);
}

#[test]
fn task_unknown_keys() {
    let text = "steps = 100\nbeta = 10\nbetta = 3\n[[objective]]\nkind = \"start\"\npoint = [0]\n";
    task_err("task_unknown_top", text, &["line 3", "betta"]);
    let text = "steps = 100\nbeta = 10\n[[objective]]\nkind = \"start\"\npoint = [0]\nradius = 2\n";
    task_err("task_unknown_obj", text, &["line 6", "radius"]);
    let text = "steps = 100\n[[objective]]\nkind = \"start\"\npoint = [0]\n";
    task_err("task_missing_beta", text, &["beta"]);
}

#[test]
fn task_unknown_objective_kind() {
    let text = "steps = 100\nbeta = 10\n[[objective]]\nkind = \"start\"\npoint = [0]\n[[objective]]\nkind = \"teleport\"\n";
    task_err(
        "task_kind",
        text,
        &["objective[1].kind", "teleport", "unknown objective kind"],
    );
    let text = "steps = 100\nbeta = 10\n[[objective]]\nkind = \"start\"\npoint = [0]\nadd = [{kind = \"fly\", weight = 1}]\n";
    task_err("task_add_kind", text, &["objective[0].add[0].kind", "fly"]);
    let text = "steps = 100\nbeta = 10\n[[objective]]\nkind = \"via\"\n";
    task_err("task_missing_point", text, &["objective[0].point", "needs"]);
    task_err(
        "task_no_objectives",
        "steps = 100\nbeta = 10\n",
        &["objective", "no objectives"],
    );
}

#[test]
fn task_negative_and_zero_parameters() {
    let obj = "[[objective]]\nkind = \"start\"\npoint = [0]\n";
    let cases: &[(&str, &str)] = &[
        ("beta = 0\n", "\"beta\""),
        ("beta = -10\n", "\"beta\""),
        ("beta = 1\nepsilon = 0\n", "\"epsilon\""),
        ("beta = 1\nepsilon = -1e-3\n", "\"epsilon\""),
        ("beta = 1\nsigma_rel2 = -1e-5\n", "\"sigma_rel2\""),
        ("beta = 1\nvar_floor = 0\n", "\"var_floor\""),
        ("beta = 1\nz_rel = -1\n", "\"z_rel\""),
        ("beta = 1\nsamples = 0\n", "\"samples\""),
        ("beta = 1\nrelevance_samples = 1\n", "\"relevance_samples\""),
        ("beta = 1\nmax_iterations = 0\n", "\"max_iterations\""),
        ("beta = nan\n", "\"beta\""),
    ];
    for (i, (top, field)) in cases.iter().enumerate() {
        let text = format!("steps = 100\n{top}{obj}");
        task_err(&format!("task_param_{i}"), &text, &[field]);
    }
    let text = "steps = 1\nbeta = 1\n[[objective]]\nkind = \"start\"\npoint = [0]\n";
    task_err("task_steps1", text, &["\"steps\"", "at least 2"]);
    let text =
        "steps = 100\nbeta = 1\n[[objective]]\nkind = \"clearance\"\npoint = [0, 0]\nclip = -0.2\n";
    task_err("task_clip", text, &["objective[0].clip", "positive"]);
    let text = "steps = 100\nbeta = 1\n[[objective]]\nkind = \"via\"\npoint = [0]\nadd = [{kind = \"length\", weight = 0}]\n";
    task_err(
        "task_weight0",
        text,
        &["objective[0].add[0].weight", "positive"],
    );
    let text = "steps = 100\nbeta = 1\n[[objective]]\nkind = \"via\"\npoint = [0]\nadd = [{kind = \"length\", weight = -2}]\n";
    task_err(
        "task_weight_neg",
        text,
        &["objective[0].add[0].weight", "positive"],
    );
    let text = "steps = 100\nbeta = 1\n[[objective]]\nkind = \"via\"\npoint = [0]\nadd = [{kind = \"length\"}]\n";
    task_err("task_weight_missing", text, &["objective[0].add[0].weight"]);
    let text =
        "steps = 100\nbeta = 1\n[[objective]]\nkind = \"via_at\"\npoint = [0]\nphase = 1.5\n";
    task_err("task_phase", text, &["objective[0].phase", "[0, 1]"]);
    let text = "steps = 100\nbeta = 1\n[[objective]]\nkind = \"start\"\npoint = [0, nan]\n";
    task_err(
        "task_point_nan",
        text,
        &["objective[0].point", "not finite"],
    );
}

#[test]
fn task_checked_against_promp() {
    let dir = temp_dir("task_promp");
    let p = write(&dir, "task.toml", TASK.as_bytes());
    let t = TaskFile::read(&p).unwrap();
    let promp = sample_promp(true); // 2 DoFs, 100 steps
    assert_eq!(t.objectives_for(&promp, &p).unwrap().len(), 3);
    let (basis, _, names, weights) = promp.clone().into_parts();
    let short = ProMp::new(basis, 50, names, weights).unwrap();
    assert_err(
        t.objectives_for(&short, &p),
        &p,
        &["\"steps\"", "100", "50"],
    );
    let text = TASK.replace("point = [0.9, 0.9]", "point = [0.9, 0.9, 0.9]");
    let p3 = write(&dir, "task3.toml", text.as_bytes());
    let t3 = TaskFile::read(&p3).unwrap();
    assert_err(
        t3.objectives_for(&promp, &p3),
        &p3,
        &["objective[2]", "point", "expected 2"],
    );
}

// ---------------------------------------------------------------------------
// Real data

#[test]
fn reads_lasa_angle() {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/lasa/Angle.csv"
    ));
    assert!(
        path.exists(),
        "LASA data missing: {} does not exist (the repository vendors it under data/lasa/; see data/README.md)",
        path.display()
    );
    let set = read_demos(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    assert_eq!(set.dof_names, vec!["x", "y"]);
    assert_eq!(set.demos.len(), 7);
    for d in &set.demos {
        assert_eq!(d.dofs, 2);
        assert_eq!(d.len(), 1000);
        assert!(d.points.iter().all(|v| v.is_finite() && v.abs() < 1e3));
    }
}
