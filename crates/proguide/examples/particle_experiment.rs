//! The full particle experiment (docs/tasks.md, BENCHMARKS.md): 1000 self-improvement
//! iterations, the GPR-only baseline and 200 held-out environments; prints
//! `summary.json` and the wall time.
//!
//! ```text
//! cargo run --release -p proguide --example particle_experiment [ITERATIONS] [SEED] [walls|hole_center] [diag|full]
//! ```
//!
//! `diag|full` is the covariance PRO learns (`ParticleTask::cov`); with the
//! environment variable `PARTICLE_UNSOLVED` set, the unsolved environments
//! and their metrics are listed on stderr.

use proguide::optimizer::CovChoice;
use proguide::selfimprove::EnvRecord;
use proguide::tasks::particle::{ParticleObjective, ParticleTask};
use proguide::trainer::particle;

fn main() {
    let mut args = std::env::args().skip(1);
    let iterations = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(particle::ITERATIONS);
    let seed = args.next().and_then(|a| a.parse().ok()).unwrap_or(0u64);
    let objective = match args.next().as_deref() {
        Some("hole_center") => ParticleObjective::HoleCenter,
        _ => ParticleObjective::Walls,
    };
    let cov = match args.next().as_deref() {
        Some("full") => CovChoice::Full,
        _ => CovChoice::Diag,
    };
    let mut task = ParticleTask {
        objective,
        ..ParticleTask::default()
    };
    task.pro.cov = cov;
    let t0 = std::time::Instant::now();
    let mut progress = |rec: &EnvRecord, done: usize, total: usize| {
        if done.is_multiple_of(100) || done == total {
            eprintln!(
                "{done}/{total}  dataset {}  solved {}  pro iterations {}  jitter {:e}  {:.1} s",
                rec.dataset_size,
                rec.solved,
                rec.pro_iterations,
                rec.jitter,
                t0.elapsed().as_secs_f64()
            );
        }
    };
    let out = particle::run_config(
        task,
        &particle::loop_config(seed, iterations),
        &mut progress,
    )
    .expect("particle experiment");
    println!(
        "{}",
        serde_json::to_string_pretty(&out.summary).expect("serialize")
    );
    println!("wall time: {:.2} s", t0.elapsed().as_secs_f64());
    if std::env::var_os("PARTICLE_UNSOLVED").is_some() {
        for r in out.result.records.iter().filter(|r| !r.solved) {
            eprintln!(
                "unsolved {:4} env {:?}: start {:.3} end {:.3} clearance {:.3} (pre: {:.3} {:.3} {:.3}) {:?}",
                r.index,
                r.env.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>(),
                r.optimized.start_error,
                r.optimized.end_error,
                r.optimized.clearance,
                r.gpr_pro.start_error,
                r.gpr_pro.end_error,
                r.gpr_pro.clearance,
                r.pro_error
            );
        }
    }
}
