//! `proguide relevance`: PRO's relevance of every weight to every objective (Algorithm 1).

use crate::common::checks::{check_no_null, check_out, check_positive, config_error, load_task};
use crate::common::output;
use anyhow::Result;
use clap::Args;
use proguide::io;
use proguide::objective::CostModel;
use proguide::relevance::Relevance;
use serde_json::json;
use std::path::PathBuf;

/// `proguide relevance`
#[derive(Args, Debug)]
pub struct RelevanceArgs {
    /// ProMP JSON.
    pub promp: PathBuf,
    /// Task TOML (steps, beta, [[objective]] ...).
    #[arg(long)]
    pub task: PathBuf,
    /// Relevance samples S_rel (default: task file, else 100).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Perturbation variance sigma_rel^2 (default: task file, else 1e-5).
    #[arg(long, allow_hyphen_values = true)]
    pub sigma2: Option<f64>,
    /// Chance-correlation threshold z_rel (0 = the paper's Algorithm 1).
    #[arg(long, allow_hyphen_values = true)]
    pub z_rel: Option<f64>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output relevance JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

pub fn relevance(a: RelevanceArgs) -> Result<()> {
    check_positive("--sigma2", a.sigma2)?;
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    let (task, cost) = load_task(&a.task, &p)?;
    let mut cfg = task.optim_config();
    if let Some(s) = a.samples {
        cfg.relevance.samples = s;
    }
    if let Some(s) = a.sigma2 {
        cfg.relevance.sigma2 = s;
    }
    if let Some(z) = a.z_rel {
        cfg.relevance.z_rel = z;
    }
    cfg.validate().map_err(|e| {
        config_error(
            e,
            &[
                ("relevance_samples", "--samples", a.samples.is_some()),
                ("sigma_rel2", "--sigma2", a.sigma2.is_some()),
                ("z_rel", "--z-rel", a.z_rel.is_some()),
            ],
        )
    })?;
    proguide::optimizer::check_batch(&cost, &cfg).map_err(|e| {
        config_error(
            e,
            &[("relevance_samples", "--samples", a.samples.is_some())],
        )
    })?;
    let mut rng = proguide::rng::stream(a.seed, "cli-relevance", 0);
    let t0 = std::time::Instant::now();
    let rel: Vec<Vec<f64>> = (0..cost.objective_names().len())
        .map(|k| {
            proguide::relevance::try_relevance(
                &cost,
                k,
                &p.weights().mean,
                &cfg.relevance,
                &mut rng,
            )
            .map(|r| match r {
                Relevance::Weights(f) => f,
                Relevance::Skipped(_) => vec![0.0; cost.dim()],
            })
        })
        .collect::<proguide::Result<_>>()
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.promp.display()))?;
    let seconds = t0.elapsed().as_secs_f64();
    let out = json!({
        "objectives": cost.objective_names(),
        "relevance": rel,
        "samples": cfg.relevance.samples,
        "seconds": seconds,
    });
    check_no_null(&out, "")?;
    output::write_json(&a.out, &out)?;
    if a.plot {
        crate::view::plot_beside(&a.out, None)?;
    }
    Ok(())
}
