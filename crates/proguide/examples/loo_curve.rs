//! The kernel choice's score over a grid of `alpha` for the stored entries
//! of a single-GP mapping model (`proguide.mapping.v1`, e.g. the
//! `model.json` of `proguide reproduce particle`): per candidate the score
//! (the LOO log-likelihood with the variance scale profiled out), the
//! unscaled LOO log-likelihood, the RMS of the LOO residuals and the mean log
//! LOO variance (docs/math.md, "Choosing alpha by leave-one-out"). Run with
//! `cargo run --release -p proguide --example loo_curve MODEL.json`.

// Two tables indexed alike.
#![allow(clippy::needless_range_loop)]

use proguide::mapping::select::loo_predictions;

type Table = Vec<Vec<f64>>;

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: loo_curve MODEL.json (a proguide.mapping.v1 file)");
        std::process::exit(2);
    };
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let table = |k: &str| -> Table {
        serde_json::from_value(v[k].clone())
            .unwrap_or_else(|e| panic!("{path}: {k}: {e} (a proguide.mapping.v1 file?)"))
    };
    let (envs, means, vars) = (table("envs"), table("means"), table("vars"));
    let floor = v["var_floor"].as_f64().unwrap_or(1e-10);
    let (m, w) = (envs.len(), means[0].len());
    println!("{path}: {m} entries, {w} weights");
    for k in -16..=8 {
        let alpha = 10f64.powf(k as f64 / 4.0);
        match loo_predictions(&envs, &means, &vars, alpha, floor) {
            Ok(p) => {
                let (mut se, mut lv, mut raw) = (0.0, 0.0, 0.0);
                for i in 0..m {
                    for n in 0..w {
                        let (r, var) = (p.mean[i][n] - means[i][n], p.var[i][n]);
                        se += r * r;
                        lv += var.ln();
                        raw += -0.5 * (2.0 * std::f64::consts::PI * var).ln() - 0.5 * r * r / var;
                    }
                }
                let cnt = (m * w) as f64;
                println!(
                    "alpha {alpha:.3e}: score {:.1}, unscaled LOO {raw:.4e}, LOO rmse {:.4e}, \
                     mean ln var {:.2}",
                    p.log_likelihood,
                    (se / cnt).sqrt(),
                    lv / cnt
                );
            }
            Err(err) => println!("alpha {alpha:.3e}: {err}"),
        }
    }
}
