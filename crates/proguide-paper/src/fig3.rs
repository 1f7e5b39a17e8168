//! Fig. 3: preserving irrelevant variance (docs/tasks.md).
//!
//! Parameter space `w in R^2`, initial `N(0, I)`, objective `o(w) = |w_1 - 2|`
//! (vertical line) or `|w_1 + w_2 - 2| / sqrt 2` (rotated line), `beta = 10`,
//! `S = 20`, 100 relevance samples, exactly 50 iterations (no early stop),
//! seeds 0–19. The paper's three variants: PRO with `z_rel = 3`, PRO with
//! the paper's exact relevance (`z_rel = 0`) and diagonal RWR; beyond the
//! paper (its §6), full-covariance PRO with `z_rel = 3` and `z_rel = 0`,
//! and full-covariance RWR.

use proguide::error::Result;
use proguide::gaussian::{Covariance, Gaussian};
use proguide::objective::CostModel;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::relevance::RelevanceConfig;
use serde::Serialize;

/// The Fig. 3 objective on `R^2`.
#[derive(Debug, Clone, Copy)]
pub struct LineObjective {
    /// `false`: `|w_1 - 2|`; `true`: `|w_1 + w_2 - 2| / sqrt 2`.
    pub rotated: bool,
}

impl CostModel for LineObjective {
    fn dim(&self) -> usize {
        2
    }
    fn objective_names(&self) -> Vec<String> {
        vec![if self.rotated {
            "rotated_line"
        } else {
            "vertical_line"
        }
        .to_string()]
    }
    fn evaluate(&self, _k: usize, samples: &[f64], out: &mut [f64], _ws: &mut Vec<f64>) {
        for (o, w) in out.iter_mut().zip(samples.chunks_exact(2)) {
            *o = if self.rotated {
                (w[0] + w[1] - 2.0).abs() / std::f64::consts::SQRT_2
            } else {
                (w[0] - 2.0).abs()
            };
        }
    }
}

/// The variants compared: the paper's three, then the full-covariance ones.
pub const VARIANTS: [&str; 6] = [
    "pro_threshold",
    "pro_paper",
    "rwr",
    "pro_full",
    "pro_full_paper",
    "rwr_full",
];

/// Settings of one variant.
pub fn variant_config(variant: &str) -> (Algo, OptimConfig) {
    let z_rel = if matches!(variant, "pro_threshold" | "pro_full") {
        3.0
    } else {
        0.0
    };
    let algo = if variant.starts_with("rwr") {
        Algo::Rwr
    } else {
        Algo::Pro
    };
    (
        algo,
        OptimConfig {
            beta: 10.0,
            samples: 20,
            relevance: RelevanceConfig {
                samples: 100,
                sigma2: 1e-5,
                z_rel,
            },
            max_iterations: 50,
            // Fig. 3 runs exactly 50 iterations: disable the convergence stop.
            epsilon: f64::MIN_POSITIVE,
            full_covariance: variant.contains("full"),
            ..OptimConfig::default()
        },
    )
}

/// Median final mean and variances over the seeds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Moments {
    /// Median of the final means `[m1, m2]`.
    pub mean: [f64; 2],
    /// Median of the final variances `[v1, v2]`.
    pub var: [f64; 2],
    /// Median of the final covariance of `w_1` and `w_2` (0 for the
    /// diagonal variants).
    pub cov_w1w2: f64,
    /// Median of the final variance along the line (`u^T Sigma u`, `u` the
    /// line's unit direction: `(0, 1)` or `(1, -1) / sqrt 2`); it starts at 1.
    pub var_along_line: f64,
    /// Median of the final variance across the line (`n^T Sigma n`, `n`
    /// the unit normal); it starts at 1.
    pub var_across_line: f64,
    /// Median of the objective on the final mean (its distance to the line).
    pub line_distance: f64,
}

/// One line's results.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LineResults {
    /// PRO with `z_rel = 3`.
    pub pro_threshold: Moments,
    /// PRO with `z_rel = 0` (the paper's Algorithm 1).
    pub pro_paper: Moments,
    /// Diagonal RWR.
    pub rwr: Moments,
    /// Full-covariance PRO with `z_rel = 3` (beyond the paper).
    pub pro_full: Moments,
    /// Full-covariance PRO with `z_rel = 0`.
    pub pro_full_paper: Moments,
    /// Full-covariance RWR.
    pub rwr_full: Moments,
}

/// `summary.json` of `reproduce fig3` (keys documented in docs/experiments.md).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Fig3Summary {
    /// Number of seeds (20).
    pub seeds: usize,
    /// Vertical line `w_1 = 2`.
    pub vertical: LineResults,
    /// Rotated line `w_1 + w_2 = 2`.
    pub rotated: LineResults,
}

/// Per-seed final state, for the CSV and plots.
#[derive(Debug, Clone)]
pub struct Fig3Run {
    /// `"vertical"` or `"rotated"`.
    pub line: &'static str,
    /// Variant name.
    pub variant: &'static str,
    /// Seed.
    pub seed: u64,
    /// Final mean.
    pub mean: [f64; 2],
    /// Final variances.
    pub var: [f64; 2],
    /// Final covariance of `w_1` and `w_2`.
    pub cov_w1w2: f64,
}

impl Fig3Run {
    /// The line's unit direction and unit normal.
    fn axes(&self) -> ([f64; 2], [f64; 2]) {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        if self.line == "rotated" {
            ([h, -h], [h, h])
        } else {
            ([0.0, 1.0], [1.0, 0.0])
        }
    }

    fn quad(&self, u: [f64; 2]) -> f64 {
        u[0] * u[0] * self.var[0] + 2.0 * u[0] * u[1] * self.cov_w1w2 + u[1] * u[1] * self.var[1]
    }

    /// Variance along the line.
    pub fn var_along_line(&self) -> f64 {
        self.quad(self.axes().0)
    }

    /// Variance across the line.
    pub fn var_across_line(&self) -> f64 {
        self.quad(self.axes().1)
    }

    /// The objective on the final mean.
    pub fn line_distance(&self) -> f64 {
        let mut o = [0.0];
        LineObjective {
            rotated: self.line == "rotated",
        }
        .evaluate(0, &self.mean, &mut o, &mut Vec::new());
        o[0]
    }
}

/// Run one variant on one line with one seed; returns the final distribution.
pub fn run_one(rotated: bool, variant: &str, seed: u64) -> Result<Gaussian> {
    let (algo, cfg) = variant_config(variant);
    let init = Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![1.0, 1.0]))?;
    let mut rng = proguide::rng::stream(seed, "fig3", rotated as u64);
    let r = optimize(
        &LineObjective { rotated },
        &init,
        algo,
        &cfg,
        &mut rng,
        &mut NoObserver,
    )?;
    Ok(r.distribution)
}

/// Run everything: 2 lines x 3 variants x `seeds` seeds (in parallel; results
/// do not depend on the thread count).
pub fn run(seeds: u64) -> Result<(Fig3Summary, Vec<Fig3Run>)> {
    use rayon::prelude::*;
    let mut jobs = Vec::new();
    for line in ["vertical", "rotated"] {
        for variant in VARIANTS {
            for seed in 0..seeds {
                jobs.push((line, variant, seed));
            }
        }
    }
    let runs: Vec<Fig3Run> = jobs
        .par_iter()
        .map(|&(line, variant, seed)| {
            let g = run_one(line == "rotated", variant, seed)?;
            let v = g.variances();
            Ok(Fig3Run {
                line,
                variant,
                seed,
                mean: [g.mean[0], g.mean[1]],
                var: [v[0], v[1]],
                cov_w1w2: g.full_cov()[1],
            })
        })
        .collect::<Result<_>>()?;
    let moments = |line: &str, variant: &str| {
        let sel: Vec<&Fig3Run> = runs
            .iter()
            .filter(|r| r.line == line && r.variant == variant)
            .collect();
        let col = |f: &dyn Fn(&Fig3Run) -> f64| {
            crate::summary::median(&sel.iter().map(|r| f(r)).collect::<Vec<_>>())
        };
        Moments {
            mean: [col(&|r| r.mean[0]), col(&|r| r.mean[1])],
            var: [col(&|r| r.var[0]), col(&|r| r.var[1])],
            cov_w1w2: col(&|r| r.cov_w1w2),
            var_along_line: col(&|r| r.var_along_line()),
            var_across_line: col(&|r| r.var_across_line()),
            line_distance: col(&|r| r.line_distance()),
        }
    };
    let line = |l: &str| LineResults {
        pro_threshold: moments(l, "pro_threshold"),
        pro_paper: moments(l, "pro_paper"),
        rwr: moments(l, "rwr"),
        pro_full: moments(l, "pro_full"),
        pro_full_paper: moments(l, "pro_full_paper"),
        rwr_full: moments(l, "rwr_full"),
    };
    Ok((
        Fig3Summary {
            seeds: seeds as usize,
            vertical: line("vertical"),
            rotated: line("rotated"),
        },
        runs,
    ))
}
