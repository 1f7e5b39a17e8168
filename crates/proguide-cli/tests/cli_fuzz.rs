//! A light end-to-end fuzz of the binary: a few hundred runs of every
//! subcommand on generated malformed files and flag values. Each run must
//! exit non-zero with exactly one `error:` line on stderr, no panic text,
//! and leave no output file (nor a temporary one) behind.
//!
//! `PROGUIDE_CLI_FUZZ_RUNS` sets the number of runs (default 300).

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proguide"))
}

/// xorshift64*: a small deterministic generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

/// Number tokens that are never valid where a number is expected.
const BAD_NUMBERS: &[&str] = &[
    "NaN", "1e400", "-1e400", "1e308", "abc", "\"7\"", "[]", "{}",
];
/// Flag values that are invalid for the flags they are given to below.
const BAD_SIZES: &[&str] = &[
    "0",
    "-3",
    "abc",
    "1000000000",
    "18446744073709551616",
    "1e9",
    "",
];
const BAD_FLOATS: &[&str] = &["nan", "inf", "-inf", "-1", "1e308", "abc", "", "0x10"];

fn number_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let start = b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'));
        if start {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b"+-.".contains(&b[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// A malformed variant of a JSON document: truncated before its end, a
/// number replaced by an invalid token, or a key duplicated.
fn bad_json(g: &mut Rng, doc: &str) -> Vec<u8> {
    let b = doc.as_bytes().to_vec();
    match g.below(3) {
        0 => {
            let end = doc.trim_end().len();
            b[..g.below(end)].to_vec()
        }
        1 => {
            let spans = number_spans(&b);
            let (s, e) = *g.pick(&spans);
            let mut out = b[..s].to_vec();
            out.extend(g.pick(BAD_NUMBERS).bytes());
            out.extend(&b[e..]);
            out
        }
        _ => {
            // Repeat the first member of the top-level object.
            let s = doc.find('"').unwrap();
            let e = doc[s..].find(',').map(|e| s + e).unwrap();
            let mut out = b[..s].to_vec();
            out.extend(&b[s..e]);
            out.extend(b", ");
            out.extend(&b[s..]);
            out
        }
    }
}

fn bad_csv(g: &mut Rng, doc: &str) -> Vec<u8> {
    let lines: Vec<&str> = doc.lines().collect();
    let k = 1 + g.below(lines.len() - 1);
    let mut fields: Vec<String> = lines[k].split(',').map(|s| s.to_string()).collect();
    match g.below(4) {
        0 => {
            let j = g.below(fields.len());
            fields[j] = g
                .pick(&["abc", "nan", "inf", "1e308", "", "1e400"])
                .to_string();
        }
        1 => {
            fields.pop();
        }
        2 => fields[1] = "-5".into(), // t goes backwards (a row after the first)
        _ => {
            fields.push("1".into());
        }
    }
    let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    if k == 1 && fields[1] == "-5" {
        out[2] = out[2].replace(',', ";"); // keep the file malformed
    }
    out[k] = fields.join(",");
    (out.join("\n") + "\n").into_bytes()
}

fn bad_toml(g: &mut Rng, doc: &str) -> Vec<u8> {
    match g.below(4) {
        0 => format!("{doc}\nunknown_key = 1\n").into_bytes(),
        1 => doc
            .replace(
                "beta = 2.0",
                &format!(
                    "beta = {}",
                    g.pick(&["nan", "-1.0", "0.0", "1e308", "\"x\""])
                ),
            )
            .into_bytes(),
        2 => doc
            .replace(
                "kind = \"end\"",
                &format!(
                    "kind = {}",
                    g.pick(&["\"teleport\"", "1", "\"end\"\nphase = 0.5"])
                ),
            )
            .into_bytes(),
        _ => {
            let cut = doc.find("point = [").unwrap() + 9 + g.below(6);
            doc.as_bytes()[..cut.min(doc.len() - 2)].to_vec()
        }
    }
}

fn bad_npy(g: &mut Rng, good: &[u8]) -> Vec<u8> {
    let mut b = good.to_vec();
    match g.below(4) {
        0 => b.truncate(b.len() - 1 - g.below(16)),
        1 => b[0] = b'X',
        2 => b[8..10].copy_from_slice(&0xFFFFu16.to_le_bytes()),
        _ => {
            let s = String::from_utf8_lossy(&b).into_owned();
            let i = s.find("'shape': (").unwrap() + 10;
            b.splice(
                i..i,
                g.pick(&["4294967296", "99999999999", "0"])
                    .bytes()
                    .chain(*b"0"),
            );
        }
    }
    b
}

fn good_npy(path: &Path) -> Vec<u8> {
    let demos: Vec<proguide::Demo> = (0..3)
        .map(|k| {
            proguide::Demo::from_rows(
                &(0..20)
                    .map(|i| {
                        vec![
                            i as f64 / 19.0,
                            (k as f64 + 1.0) * (i as f64 / 19.0).powi(2),
                        ]
                    })
                    .collect::<Vec<_>>(),
            )
            .unwrap()
        })
        .collect();
    proguide::io::write_demos_npy(path, &demos).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn malformed_files_and_flags_give_one_clean_error_and_no_output() {
    let runs: usize = std::env::var("PROGUIDE_CLI_FUZZ_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    let dir = std::env::temp_dir().join(format!("proguide-cli-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let lasa = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lasa/Angle.csv");
    let csv: String = std::fs::read_to_string(&lasa)
        .unwrap()
        .lines()
        .take(400)
        .collect::<Vec<_>>()
        .join("\n");
    let promp_path = dir.join("good_promp.json");
    let st = bin()
        .args(["fit", "--quiet", "--steps", "30", "--basis", "5", "--demos"])
        .arg(&lasa)
        .arg("-o")
        .arg(&promp_path)
        .status()
        .unwrap();
    assert!(st.success());
    let promp = std::fs::read_to_string(&promp_path).unwrap();
    let dataset = r#"{"dof_names": ["x", "y"], "environments": [{"env": [5.0, 5.0, 8.0, 2.0], "demos": [[[0.5, 5.0], [5.0, 5.2], [8.0, 2.1]], [[0.6, 4.9], [5.1, 4.8], [7.9, 2.0]]]}, {"env": [3.0, 7.0, 9.0, 8.0], "demos": [[[0.5, 5.0], [3.0, 7.0], [9.0, 8.0]], [[0.4, 5.1], [3.1, 7.0], [9.0, 8.1]]]}]}"#;
    let model = r#"{"format": "proguide.mapping.v1", "alpha": 0.5, "var_floor": 1e-10, "promp": {"dofs": 1, "dof_names": ["x"], "basis": {"n": 2, "width": 0.7, "centers": [0.0, 1.0]}, "steps": 5}, "envs": [[0.0], [1.0]], "means": [[0.0, 1.0], [1.0, 2.0]], "vars": [[0.01, 0.01], [0.02, 0.02]]}"#;
    let task = "steps = 30\nbeta = 2.0\nmax_iterations = 3\n[[objective]]\nkind = \"end\"\npoint = [0.0, 0.0]\n";
    let npy = good_npy(&dir.join("good.npy"));

    let mut g = Rng(0x00C0_FFEE_1234_5678);
    let mut failures = Vec::new();
    for run in 0..runs {
        let case = dir.join(format!("case{run}"));
        std::fs::create_dir_all(&case).unwrap();
        let out = case.join("out.file");
        let write = |name: &str, bytes: &[u8]| {
            let p = case.join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        let good_promp = write("p.json", promp.as_bytes());
        let good_task = write("t.toml", task.as_bytes());
        let mut cmd = bin();
        let what: String = match g.below(12) {
            0 => {
                let f = write("d.csv", &bad_csv(&mut g, &csv));
                cmd.args(["fit", "--demos"]).arg(&f);
                "fit bad csv".into()
            }
            1 => {
                let f = write("d.json", &bad_json(&mut g, dataset));
                cmd.args(["fit", "--demos"]).arg(&f);
                "fit bad dataset".into()
            }
            2 => {
                let f = write("d.npy", &bad_npy(&mut g, &npy));
                cmd.args(["fit", "--demos"]).arg(&f);
                "fit bad npy".into()
            }
            3 => {
                let flag = *g.pick(&["--basis", "--steps", "--width", "--ridge", "--phase"]);
                let v = match flag {
                    "--basis" | "--steps" => g.pick(BAD_SIZES),
                    "--phase" => g.pick(&["timed", "", "1"]),
                    _ => g.pick(BAD_FLOATS),
                };
                let v = if flag == "--ridge" && *v == "1e308" {
                    "-1"
                } else {
                    v
                };
                cmd.args(["fit", "--demos"]).arg(&lasa).args([flag, v]);
                format!("fit {flag} {v:?}")
            }
            4 => {
                let f = write("p.json", &bad_json(&mut g, &promp));
                cmd.arg("sample").arg(&f).args(["--n", "3"]);
                "sample bad promp".into()
            }
            5 => {
                let v = g.pick(&["0", "-1", "abc", "1000000000", ""]);
                cmd.arg("sample").arg(&good_promp).args(["--n", v]);
                format!("sample --n {v:?}")
            }
            6 => {
                let (flag, v) = match g.below(3) {
                    0 => ("--phase", *g.pick(&["nan", "-0.5", "2", "abc"])),
                    1 => (
                        "--point",
                        *g.pick(&["1", "1,2,3", "nan,1", "1e308,0", "a,b"]),
                    ),
                    _ => ("--var", *g.pick(&["0", "-1", "nan", "1e308"])),
                };
                cmd.arg("condition").arg(&good_promp);
                if flag != "--phase" {
                    cmd.args(["--phase", "0.5"]);
                }
                if flag != "--point" {
                    cmd.args(["--point", "0,0"]);
                }
                cmd.args([flag, v]);
                format!("condition {flag} {v:?}")
            }
            7 => {
                let f = write("t.toml", &bad_toml(&mut g, task));
                cmd.arg("relevance").arg(&good_promp).arg("--task").arg(&f);
                "relevance bad task".into()
            }
            8 => {
                let f = write("t.toml", &bad_toml(&mut g, task));
                cmd.arg("optimize").arg(&good_promp).arg("--task").arg(&f);
                "optimize bad task".into()
            }
            9 => {
                let flag = *g.pick(&[
                    "--iterations",
                    "--samples",
                    "--relevance-samples",
                    "--z-rel",
                    "--init-var",
                    "--algo",
                ]);
                let v = match flag {
                    "--iterations" | "--samples" | "--relevance-samples" => g.pick(BAD_SIZES),
                    "--algo" => g.pick(&["cma", "", "PRO!"]),
                    _ => g.pick(&["nan", "inf", "-1", "1e308", "abc"]),
                };
                // 1 sample or 2 relevance samples are too few; 0 iterations are none.
                let v = match (flag, *v) {
                    ("--samples", "") | ("--relevance-samples", "") => "1",
                    _ => v,
                };
                cmd.arg("optimize")
                    .arg(&good_promp)
                    .arg("--task")
                    .arg(&good_task)
                    .args([flag, v]);
                format!("optimize {flag} {v:?}")
            }
            10 => {
                let f = write("m.json", &bad_json(&mut g, model));
                cmd.arg("query").arg(&f).args(["--env", "0.5"]);
                "query bad model".into()
            }
            _ => {
                let f = write("m.json", model.as_bytes());
                let v = g.pick(&["", "1,2", "nan", "1e308", "a"]);
                cmd.arg("query").arg(&f).args(["--env", v]);
                format!("query --env {v:?}")
            }
        };
        cmd.arg("-o").arg(&out);
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        let leftovers: Vec<PathBuf> = std::fs::read_dir(&case)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                let n = p.file_name().unwrap().to_string_lossy();
                n == "out.file" || n.ends_with(".tmp")
            })
            .collect();
        let bad = o.status.success()
            || err.contains("panicked at")
            || lines.len() != 1
            || !lines[0].starts_with("error: ")
            || !leftovers.is_empty();
        if bad {
            failures.push(format!(
                "run {run} ({what}): exit {:?}, stderr {err:?}, leftovers {leftovers:?}",
                o.status.code()
            ));
        } else {
            let _ = std::fs::remove_dir_all(&case);
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {runs} runs misbehaved:\n{}",
        failures.len(),
        failures.join("\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
