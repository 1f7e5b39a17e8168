//! `proguide optimize`: PRO, RWR or RWPO on a task file.

use crate::common::args::CovArg;
use crate::common::checks::{check_no_null, check_out, check_positive, config_error, load_task};
use crate::common::output;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use proguide::io;
use proguide::optimizer::{Algo, Observer, OptimConfig, Stopped};
use proguide::{Covariance, Gaussian};
use serde_json::{json, Map, Value};
use std::path::PathBuf;

/// Optimizer choice.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum AlgoArg {
    /// PRO (paper §3).
    Pro,
    /// Reward-weighted regression.
    Rwr,
    /// RWPO (Ewerton et al. 2018).
    Rwpo,
}

/// `proguide optimize`
#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// ProMP JSON (the initial distribution).
    pub promp: PathBuf,
    /// Task TOML.
    #[arg(long)]
    pub task: PathBuf,
    /// Optimizer.
    #[arg(long, value_enum, default_value_t = AlgoArg::Pro)]
    pub algo: AlgoArg,
    /// Covariance learned by PRO or RWR (default: the task file's `cov`, else diag).
    #[arg(long, value_enum)]
    pub cov: Option<CovArg>,
    /// Maximum iterations (default: task file, else 200).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Samples per objective per iteration S (default: task file, else 100).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Relevance samples S_rel (default: task file, else 100).
    #[arg(long)]
    pub relevance_samples: Option<usize>,
    /// Chance-correlation threshold z_rel (0 = the paper's rule).
    #[arg(long, allow_hyphen_values = true)]
    pub z_rel: Option<f64>,
    /// Start from N(mean, V I) instead of the ProMP's covariance (needed for a single demonstration).
    #[arg(long, allow_hyphen_values = true)]
    pub init_var: Option<f64>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output result JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

struct Progress {
    quiet: bool,
    every: usize,
}

impl Observer for Progress {
    fn on_iteration(&mut self, r: &proguide::optimizer::IterationRecord<'_>) {
        if self.quiet || !(r.iteration + 1).is_multiple_of(self.every) {
            return;
        }
        let parts: Vec<String> = r
            .objectives
            .iter()
            .map(|o| format!("{}={}", o.name, output::g(o.mean_sampled)))
            .collect();
        eprintln!("iteration {:>4}: {}", r.iteration + 1, parts.join(" "));
    }
}

pub fn optimize(a: OptimizeArgs) -> Result<()> {
    check_positive("--init-var", a.init_var)?;
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    let (task, cost) = load_task(&a.task, &p)?;
    let mut cfg: OptimConfig = task.optim_config();
    if let Some(i) = a.iterations {
        cfg.max_iterations = i;
    }
    if let Some(s) = a.samples {
        cfg.samples = s;
    }
    if let Some(s) = a.relevance_samples {
        cfg.relevance.samples = s;
    }
    if let Some(z) = a.z_rel {
        cfg.relevance.z_rel = z;
    }
    let flags = [
        ("max_iterations", "--iterations", a.iterations.is_some()),
        ("samples", "--samples", a.samples.is_some()),
        (
            "relevance_samples",
            "--relevance-samples",
            a.relevance_samples.is_some(),
        ),
        ("z_rel", "--z-rel", a.z_rel.is_some()),
    ];
    cfg.validate().map_err(|e| config_error(e, &flags))?;
    proguide::optimizer::check_batch(&cost, &cfg).map_err(|e| config_error(e, &flags))?;
    let algo = match a.algo {
        AlgoArg::Pro => Algo::Pro,
        AlgoArg::Rwr => Algo::Rwr,
        AlgoArg::Rwpo => Algo::Rwpo,
    };
    if let Some(c) = a.cov {
        cfg.full_covariance = c == CovArg::Full;
    }
    if cfg.full_covariance && algo == Algo::Rwpo {
        if a.cov.is_some() {
            bail!("--cov full: RWPO learns a diagonal covariance only; use --algo pro or --algo rwr for a full covariance");
        }
        bail!(
            "{}: cov = \"full\": RWPO learns a diagonal covariance only; use --algo pro or --algo rwr, or --cov diag",
            a.task.display()
        );
    }
    let init = match a.init_var {
        Some(v) => Gaussian::new(
            p.weights().mean.clone(),
            Covariance::Diag(vec![v; p.num_weights()]),
        )?,
        None => p.weights().clone(),
    };
    let mut rng = proguide::rng::stream(a.seed, "cli-optimize", 0);
    let mut obs = Progress {
        quiet: a.quiet,
        every: 10,
    };
    let r = proguide::optimize(&cost, &init, algo, &cfg, &mut rng, &mut obs).map_err(|e| match e {
        proguide::Error::Invalid { ref field, ref message } if field == "relevance_samples" => {
            if a.relevance_samples.is_some() {
                anyhow::anyhow!("--relevance-samples: {message}")
            } else {
                anyhow::anyhow!("{}: relevance_samples: {message} (set relevance_samples or --relevance-samples)", a.task.display())
            }
        }
        e => anyhow::anyhow!("{}: {e}", a.promp.display()),
    })?;
    let out = p.with_weights(r.distribution.clone())?;
    let trace: Vec<Value> = r
        .trace
        .iter()
        .map(|row| {
            let o: Map<String, Value> = row.objectives.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
            let m: Map<String, Value> = row
                .mean_trajectory_objectives
                .iter()
                .map(|(k, v)| (k.clone(), json!(v)))
                .collect();
            let mut e = json!({"iteration": row.iteration, "objectives": o, "mean_trajectory_objectives": m});
            if !row.skipped.is_empty() {
                e["skipped"] = json!(row.skipped);
            }
            e
        })
        .collect();
    let mut result = json!({
        "promp": io::promp_to_json(&out),
        "algo": algo.name(),
        "iterations": r.iterations,
        "stopped": match r.stopped { Stopped::Converged => "converged", Stopped::MaxIterations => "max_iterations" },
        "trace": trace,
    });
    // The distribution the optimizer started from (its diagonal unless it
    // learns a full covariance), for `proguide plot`.
    let start = p.with_weights(if cfg.full_covariance {
        init
    } else {
        Gaussian::new(init.mean.clone(), Covariance::Diag(init.variances()))?
    })?;
    result["start"] = io::promp_to_json(&start);
    if let Some((_, secs)) = &r.rwpo_relevance {
        result["relevance_seconds"] = json!(secs);
    }
    check_no_null(&result, "")?;
    output::write_json(&a.out, &result).context("writing the result")?;
    if a.plot {
        crate::view::plot_beside(&a.out, None)?;
    }
    if !a.quiet {
        let last = r.trace.last();
        let summary: Vec<String> = last
            .map(|l| {
                l.mean_trajectory_objectives
                    .iter()
                    .map(|(k, v)| format!("{k}={}", output::g(*v)))
                    .collect()
            })
            .unwrap_or_default();
        eprintln!(
            "{} stopped after {} iterations ({}); mean trajectory: {} -> {}",
            algo.name(),
            r.iterations,
            if r.stopped == Stopped::Converged {
                "converged"
            } else {
                "max iterations"
            },
            summary.join(" "),
            a.out.display()
        );
    }
    Ok(())
}
