//! Where the particle experiment fails (docs/tasks.md): runs the default
//! experiment for a seed and prints the held-out environments GPR+PRO does
//! not solve (with the distance to the nearest stored environment and the
//! GP's largest posterior variance there), the unsolved training
//! environments near them, all unsolved training environments with their
//! pre- and post-optimization metrics, and statistics of the variances PRO
//! stored.
//!
//! ```text
//! cargo run --release -p proguide --example particle_diagnose [SEED]
//! ```
use proguide::selfimprove::{NoLoopObserver, Task};
use proguide::trainer::particle;

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2);
    let out = particle::run(seed, 1000, &mut NoLoopObserver).unwrap();
    let r = &out.result;
    let task = &out.task;
    for (i, (e, m)) in r.held_out_envs.iter().zip(&r.held_out_gpr_pro).enumerate() {
        if !task.solved(m) {
            let nearest = r
                .mapping
                .as_single()
                .unwrap()
                .envs()
                .iter()
                .map(|x| {
                    x.iter()
                        .zip(e)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            let (_, var) = r.mapping.as_single().unwrap().query(e).unwrap();
            let vmax = var.iter().cloned().fold(0.0, f64::max);
            println!(
                "held-out {i}: env {:?} metrics {:?} nearest stored env {:.3} max var {:.2e}",
                e, m, nearest, vmax
            );
            // Unsolved training envs near it?
            for rec in r.records.iter().filter(|x| !x.solved) {
                let d = rec
                    .env
                    .iter()
                    .zip(e)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                if d < 1.5 {
                    println!(
                        "   unsolved training env {} at {:.2}: {:?} optimized {:?}",
                        rec.index, d, rec.env, rec.optimized
                    );
                }
            }
        }
    }
    let unsolved: Vec<_> = r.records.iter().filter(|x| !x.solved).collect();
    let early = unsolved.iter().filter(|x| x.index < 200).count();
    println!(
        "unsolved during training: {} (first 200: {early})",
        unsolved.len()
    );
    for u in unsolved.iter().take(30) {
        println!(
            "  {} env {:?} pre {:?} post {:?} it {} {:?}",
            u.index,
            u.env
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect::<Vec<_>>(),
            u.gpr_pro,
            u.optimized,
            u.pro_iterations,
            u.pro_stopped
        );
    }
    let vars: Vec<f64> = r.mapping.as_single().unwrap().vars()[90..]
        .iter()
        .flatten()
        .cloned()
        .collect();
    let mut v = vars.clone();
    v.sort_by(f64::total_cmp);
    println!(
        "stored PRO variances: min {:e} median {:e} max {:e}, fraction at floor {:.3}",
        v[0],
        v[v.len() / 2],
        v[v.len() - 1],
        v.iter().filter(|x| **x <= 1e-10).count() as f64 / v.len() as f64
    );
    let pv = r.mapping.as_single().unwrap().prior_var();
    println!(
        "prior var {:?}",
        pv.iter().map(|x| format!("{x:.1e}")).collect::<Vec<_>>()
    );
}
