//! Fig. 4: a trajectory through a window, PRO vs RWR vs RWPO (docs/tasks.md).
//!
//! Unit square; start `(0.1, 0.1)`, window center `(0.5, 0.5)` in a wall at
//! `x = 0.5` (hole `y in [0.45, 0.55]`), end `(0.9, 0.9)`. Five simulated user
//! demonstrations that miss the window by 0.08–0.2; `T = 100`, `N = 10` per
//! DoF; objectives `start`, `via(c)`, `end`; `beta = 100`, `S = 100`, at most
//! 200 iterations, 200 relevance samples. Beyond the paper, full-covariance
//! PRO (docs/math.md) from the same start as PRO (the fitted ProMP's
//! variances).

use proguide::error::Result;
use proguide::gaussian::{Covariance, Gaussian};
use proguide::objective::{CostModel, TrajectoryCost};
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig, OptimResult};
use proguide::promp::{Demo, FitConfig, ProMp};
use proguide::relevance::{relevance_into, Relevance, RelevanceWorkspace};
use proguide::tasks::fig4::{
    fig4_config, fig4_demonstrations, fig4_objectives, FIG4_RELEVANCE_SAMPLES,
};
use serde::Serialize;
use std::time::Instant;

/// One method's row of `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct MethodSummary {
    /// `|tau(0) - s|` of the optimized mean trajectory.
    pub start_error: f64,
    /// `min_t |tau(t) - c|` of the optimized mean trajectory.
    pub window_error: f64,
    /// `|tau(T-1) - g|` of the optimized mean trajectory.
    pub end_error: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Wall-clock seconds of the whole optimization.
    pub seconds: f64,
    /// `"converged"` or `"max_iterations"`.
    pub stopped: String,
    /// RWPO only: seconds spent learning the relevance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub relevance_seconds: Option<f64>,
}

/// `summary.json` of `reproduce fig4` (keys documented in docs/experiments.md).
#[derive(Debug, Clone, Serialize)]
pub struct Fig4Summary {
    /// PRO.
    pub pro: MethodSummary,
    /// Diagonal RWR.
    pub rwr: MethodSummary,
    /// RWPO.
    pub rwpo: MethodSummary,
    /// Samples per relevance computation (200).
    pub relevance_samples: usize,
    /// Median seconds of one Algorithm-1 call for the `via` objective.
    pub relevance_seconds_median: f64,
    /// Median seconds of one relevance computation for all three objectives.
    pub relevance_seconds_all_median: f64,
    /// Number of timed calls behind the medians.
    pub relevance_timing_calls: usize,
    /// Seed of the demonstrations and optimizers.
    pub seed: u64,
    /// Full-covariance PRO (beyond the paper), started from the fitted
    /// ProMP's variances like PRO.
    pub pro_full: MethodSummary,
}

/// Everything `reproduce fig4` needs for its files and plots.
#[derive(Debug, Clone)]
pub struct Fig4Output {
    /// The headline numbers.
    pub summary: Fig4Summary,
    /// The raw demonstrations.
    pub demos: Vec<Vec<[f64; 2]>>,
    /// The ProMP fitted to them.
    pub initial: ProMp,
    /// Optimized distributions per method (`pro`, `rwr`, `rwpo`, `pro_full`).
    pub results: Vec<(&'static str, ProMp, OptimResult)>,
    /// PRO's relevance at the initial mean, per objective (Fig. 4D).
    pub pro_relevance: Vec<Vec<f64>>,
    /// RWPO's learned relevance per objective (Fig. 4C).
    pub rwpo_relevance: Vec<Vec<f64>>,
}

/// Distances of a trajectory to the start, window center and end.
pub fn errors(traj: &[f64]) -> [f64; 3] {
    let objs = fig4_objectives();
    [
        objs[0].eval_trajectory(traj, 2),
        objs[1].eval_trajectory(traj, 2),
        objs[2].eval_trajectory(traj, 2),
    ]
}

/// Run Fig. 4 with a seed; `timing_calls` relevance calls are timed (>= 100 for the report).
pub fn run(seed: u64, timing_calls: usize) -> Result<Fig4Output> {
    let demos = fig4_demonstrations(&mut proguide::rng::stream(seed, "fig4-demos", 0), 5);
    let fit = FitConfig {
        basis: 10,
        steps: 100,
        ..FitConfig::default()
    };
    let ds: Vec<Demo> = demos.iter().map(|d| Demo::from_points2(d)).collect();
    let initial = ProMp::fit(&ds, Some(vec!["x".into(), "y".into()]), &fit)?;
    let cost = TrajectoryCost::new(initial.basis(), initial.steps(), 2, fig4_objectives())?;
    let cfg = fig4_config();

    // Relevance timing (Algorithm 1, 200 samples) at the initial mean.
    let mean = initial.weights().mean.clone();
    let mut ws = RelevanceWorkspace::default();
    let mut rng = proguide::rng::stream(seed, "fig4-relevance", 0);
    let mut pro_relevance = Vec::new();
    for k in 0..3 {
        match relevance_into(&cost, k, &mean, &cfg.relevance, &mut rng, &mut ws) {
            Relevance::Weights(f) => pro_relevance.push(f),
            Relevance::Skipped(_) => pro_relevance.push(vec![0.0; cost.dim()]),
        }
    }
    let mut via_times = Vec::with_capacity(timing_calls);
    let mut all_times = Vec::with_capacity(timing_calls);
    for _ in 0..timing_calls {
        let t0 = Instant::now();
        let r = relevance_into(&cost, 1, &mean, &cfg.relevance, &mut rng, &mut ws);
        via_times.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(r);
        let t0 = Instant::now();
        for k in 0..3 {
            std::hint::black_box(relevance_into(
                &cost,
                k,
                &mean,
                &cfg.relevance,
                &mut rng,
                &mut ws,
            ));
        }
        all_times.push(t0.elapsed().as_secs_f64());
    }

    let mut results = Vec::new();
    let mut rows = Vec::new();
    let mut rwpo_relevance = Vec::new();
    // Full-covariance PRO starts from the variances PRO uses (the fitted
    // covariance of five demonstrations has rank 4 at most).
    let diag_start = Gaussian::new(
        initial.weights().mean.clone(),
        Covariance::Diag(initial.weights().variances()),
    )?;
    let full_cfg = OptimConfig {
        full_covariance: true,
        ..cfg.clone()
    };
    for (algo, name, stream_index) in [
        (Algo::Pro, "pro", Algo::Pro as u64),
        (Algo::Rwr, "rwr", Algo::Rwr as u64),
        (Algo::Rwpo, "rwpo", Algo::Rwpo as u64),
        (Algo::Pro, "pro_full", 3),
    ] {
        let mut rng = proguide::rng::stream(seed, "fig4-optimize", stream_index);
        let (start, c) = if name == "pro_full" {
            (&diag_start, &full_cfg)
        } else {
            (initial.weights(), &cfg)
        };
        let t0 = Instant::now();
        let r = optimize(&cost, start, algo, c, &mut rng, &mut NoObserver)?;
        let seconds = t0.elapsed().as_secs_f64();
        let p = initial.with_weights(Gaussian::new(
            r.distribution.mean.clone(),
            r.distribution.cov.clone(),
        )?)?;
        let e = errors(&p.mean_trajectory());
        let rel_secs = r.rwpo_relevance.as_ref().map(|(rel, s)| {
            rwpo_relevance = rel.clone();
            *s
        });
        rows.push(MethodSummary {
            start_error: e[0],
            window_error: e[1],
            end_error: e[2],
            iterations: r.iterations,
            seconds,
            stopped: match r.stopped {
                proguide::optimizer::Stopped::Converged => "converged".into(),
                proguide::optimizer::Stopped::MaxIterations => "max_iterations".into(),
            },
            relevance_seconds: rel_secs,
        });
        results.push((name, p, r));
    }
    let pro_full = rows.pop().expect("pro_full");
    let rwpo = rows.pop().expect("rwpo");
    let rwr = rows.pop().expect("rwr");
    let pro = rows.pop().expect("pro");
    Ok(Fig4Output {
        summary: Fig4Summary {
            pro,
            rwr,
            rwpo,
            relevance_samples: FIG4_RELEVANCE_SAMPLES,
            relevance_seconds_median: crate::summary::median(&via_times),
            relevance_seconds_all_median: crate::summary::median(&all_times),
            relevance_timing_calls: timing_calls,
            seed,
            pro_full,
        },
        demos,
        initial,
        results,
        pro_relevance,
        rwpo_relevance,
    })
}
