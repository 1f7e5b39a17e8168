//! PRO (paper Algorithm 2, Eqs. 2, 4, 5) and the RWR and RWPO baselines (docs/math.md).
//!
//! The types and the entry point [`optimize`] live here; the loop itself
//! (one driver for every variant) in `run`, the diagonal and
//! full-covariance PRO steps in `pro`, full-covariance RWR in `rwr`. The
//! update rules live beside them and never import them:
//! `reward_weights` and `weighted_update` (Eqs. 3–5) in `update`, the
//! RWPO relevance learner in [`rwpo`].
//!
//! The loop is small and observable: every iteration produces one
//! [`IterationRecord`] for an [`Observer`] (the trace, progress bars, plots and
//! the web UI are all observers). The update is a pure function of the current
//! state, the samples and their costs (`update::weighted_update`).

use crate::error::{Error, Result};
use crate::gaussian::Gaussian;
use crate::objective::CostModel;
use crate::relevance::{RelevanceConfig, SkipReason};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

mod pro;
mod run;
mod runner;
pub mod rwpo;
mod rwr;
pub use runner::Optimizer;
mod update;
pub(crate) use update::{directional_update, reward_weights, weighted_update};

/// Which optimizer to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// PRO: Pearson-correlation relevance recomputed every iteration (paper §3).
    Pro,
    /// Reward-weighted regression (Peters and Schaal 2007): relevance 1 everywhere.
    Rwr,
    /// RWPO (Ewerton et al. 2018): relevance learned once by an inner RWR over
    /// sigmoid-basis parameters (docs/math.md).
    Rwpo,
}

impl Algo {
    /// Name as used on the command line and in result files.
    pub fn name(&self) -> &'static str {
        match self {
            Algo::Pro => "pro",
            Algo::Rwr => "rwr",
            Algo::Rwpo => "rwpo",
        }
    }
}

/// Which covariance an optimizer learns: `cov = "diag"` or `"full"` in task
/// files, `--cov diag|full` on the command line. Maps to
/// [`OptimConfig::full_covariance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CovChoice {
    /// A diagonal covariance (the paper's PRO; the default).
    #[default]
    Diag,
    /// A full covariance (PRO: the relevance of directions, docs/math.md).
    Full,
}

impl CovChoice {
    /// `"diag"` or `"full"`.
    pub fn name(&self) -> &'static str {
        match self {
            CovChoice::Diag => "diag",
            CovChoice::Full => "full",
        }
    }

    /// True for [`CovChoice::Full`].
    pub fn is_full(&self) -> bool {
        *self == CovChoice::Full
    }
}

/// Optimizer settings (docs/math.md defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OptimConfig {
    /// Reward temperature `beta` in `R = exp(-beta o)`.
    pub beta: f64,
    /// Samples per objective per iteration `S` (default 100).
    pub samples: usize,
    /// Relevance settings (Algorithm 1).
    pub relevance: RelevanceConfig,
    /// Maximum number of iterations (default 200).
    pub max_iterations: usize,
    /// Convergence threshold `epsilon` on the spread of sampled objective values (default `1e-3`).
    pub epsilon: f64,
    /// Number of recent iterations in the convergence window (default 5).
    pub window: usize,
    /// Variance floor after Eq. 5 (default `1e-10`).
    pub var_floor: f64,
    /// Learn a full covariance instead of a diagonal one (PRO and RWR;
    /// `cov = "full"` in task files, `--cov full` on the command line).
    /// Default `false`: the diagonal covariance of the paper. RWPO is
    /// diagonal only (an error).
    pub full_covariance: bool,
    /// Evaluate every objective on the mean after each iteration (for the trace).
    pub trace_mean: bool,
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig {
            beta: 10.0,
            samples: 100,
            relevance: RelevanceConfig::default(),
            max_iterations: 200,
            epsilon: 1e-3,
            window: 5,
            var_floor: 1e-10,
            full_covariance: false,
            trace_mean: true,
        }
    }
}

impl OptimConfig {
    /// Validate every field; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let pos = |v: f64, f: &str| -> Result<()> {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    f,
                    format!("must be a positive number, got {v}"),
                ));
            }
            if v > crate::limits::MAX_ABS_VALUE {
                return Err(Error::invalid(
                    f,
                    format!(
                        "{v:e} is too large (at most {:e}, proguide::limits::MAX_ABS_VALUE)",
                        crate::limits::MAX_ABS_VALUE
                    ),
                ));
            }
            Ok(())
        };
        pos(self.beta, "beta")?;
        pos(self.relevance.sigma2, "sigma_rel2")?;
        pos(self.epsilon, "epsilon")?;
        pos(self.var_floor, "var_floor")?;
        if !(self.relevance.z_rel.is_finite()
            && self.relevance.z_rel >= 0.0
            && self.relevance.z_rel <= crate::limits::MAX_ABS_VALUE)
        {
            return Err(Error::invalid(
                "z_rel",
                format!(
                    "must be a non-negative number, got {}",
                    self.relevance.z_rel
                ),
            ));
        }
        if self.samples < 2 {
            return Err(Error::invalid(
                "samples",
                format!("need at least 2, got {}", self.samples),
            ));
        }
        if self.relevance.samples < 3 {
            return Err(Error::invalid(
                "relevance_samples",
                format!("need at least 3, got {}", self.relevance.samples),
            ));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid("max_iterations", "must be at least 1"));
        }
        use crate::limits::{check_size, MAX_ITERATIONS, MAX_SAMPLES};
        check_size("samples", self.samples, MAX_SAMPLES, "MAX_SAMPLES")?;
        check_size(
            "relevance_samples",
            self.relevance.samples,
            MAX_SAMPLES,
            "MAX_SAMPLES",
        )?;
        check_size(
            "max_iterations",
            self.max_iterations,
            MAX_ITERATIONS,
            "MAX_ITERATIONS",
        )?;
        if self.window == 0 {
            return Err(Error::invalid("window", "must be at least 1"));
        }
        Ok(())
    }
}

/// Why the optimizer stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stopped {
    /// The sampled objective values settled (docs/math.md rule).
    Converged,
    /// `max_iterations` reached.
    MaxIterations,
}

/// What happened to one objective in one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveStep {
    /// Objective name.
    pub name: String,
    /// Set when the relevance was all zero and the objective was skipped.
    pub skipped: Option<SkipReason>,
    /// Mean of the sampled objective values; for a skipped objective (no
    /// samples were drawn), its value on the current mean.
    pub mean_sampled: f64,
    /// Minimum sampled value.
    pub min_sampled: f64,
    /// Maximum sampled value.
    pub max_sampled: f64,
    /// Relevance used (None when skipped).
    pub relevance: Option<Vec<f64>>,
}

/// One iteration's record, given to the [`Observer`].
#[derive(Debug, Clone)]
pub struct IterationRecord<'a> {
    /// Iteration index (0-based).
    pub iteration: usize,
    /// Per-objective outcome, in order.
    pub objectives: &'a [ObjectiveStep],
    /// Each objective evaluated on the mean after this iteration (empty if `trace_mean` is off).
    pub mean_objectives: &'a [f64],
    /// Mean after this iteration.
    pub mean: &'a [f64],
    /// Variances after this iteration.
    pub var: &'a [f64],
}

/// Receives one record per iteration.
pub trait Observer {
    /// Called after every iteration.
    fn on_iteration(&mut self, record: &IterationRecord<'_>);
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {
    fn on_iteration(&mut self, _: &IterationRecord<'_>) {}
}

impl<F: FnMut(&IterationRecord<'_>)> Observer for F {
    fn on_iteration(&mut self, record: &IterationRecord<'_>) {
        self(record)
    }
}

/// One row of the trace kept in [`OptimResult`] (docs/cli.md `result.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    /// Iteration index.
    pub iteration: usize,
    /// Per objective: the mean sampled value.
    pub objectives: Vec<(String, f64)>,
    /// Per objective: the value on the mean trajectory after the iteration.
    pub mean_trajectory_objectives: Vec<(String, f64)>,
    /// Names of objectives skipped this iteration.
    pub skipped: Vec<String>,
}

/// Result of an optimization.
#[derive(Debug, Clone)]
pub struct OptimResult {
    /// The optimized distribution (diagonal for PRO, RWPO and RWR unless
    /// [`OptimConfig::full_covariance`] is set).
    pub distribution: Gaussian,
    /// Iterations run.
    pub iterations: usize,
    /// Why it stopped.
    pub stopped: Stopped,
    /// The trace.
    pub trace: Vec<TraceRow>,
    /// RWPO: the learned relevance per objective, and the seconds spent learning it.
    pub rwpo_relevance: Option<(Vec<Vec<f64>>, f64)>,
    /// The relevance of the last iteration per objective (None when skipped).
    pub last_relevance: Vec<Option<Vec<f64>>>,
}

/// An error unless every value is finite; names the objective.
fn check_values(name: &str, what: &str, it: usize, values: &[f64]) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::Numerical(format!(
            "objective {name:?}: {what} {} (index {i}, iteration {it}) is not finite: the \
             trajectories or the objective's parameters are too large",
            values[i]
        )));
    }
    Ok(())
}

/// Check that batches of `samples` (and of the relevance samples) fit the
/// limits before they are allocated.
pub fn check_batch(model: &dyn CostModel, cfg: &OptimConfig) -> Result<()> {
    use crate::limits::{checked_product, MAX_BATCH_VALUES};
    let per = model.dim().max(model.values_per_sample());
    for (field, s) in [
        ("samples", cfg.samples),
        ("relevance_samples", cfg.relevance.samples),
    ] {
        checked_product(
            field,
            &[s, per],
            MAX_BATCH_VALUES,
            "MAX_BATCH_VALUES (samples x values per sample)",
        )?;
    }
    Ok(())
}

/// Run an optimizer from `init` on `model`.
///
/// `init` may be full (then PRO, RWPO and RWR use its diagonal unless
/// [`OptimConfig::full_covariance`] is set; full-covariance PRO and RWR use
/// the whole matrix, which may be rank-deficient) or diagonal. Random draws
/// come from `rng` only, in a fixed order, so the same seed gives
/// bit-identical results whatever the number of threads.
pub fn optimize(
    model: &dyn CostModel,
    init: &Gaussian,
    algo: Algo,
    cfg: &OptimConfig,
    rng: &mut Rng,
    observer: &mut dyn Observer,
) -> Result<OptimResult> {
    cfg.validate()?;
    init.validate()?;
    check_batch(model, cfg)?;
    let dim = model.dim();
    if init.dim() != dim {
        return Err(Error::invalid(
            "mean",
            format!(
                "the distribution has {} weights, the objectives expect {dim}",
                init.dim()
            ),
        ));
    }
    if algo == Algo::Rwpo && cfg.full_covariance {
        return Err(Error::invalid(
            "cov",
            "RWPO learns a diagonal covariance only; a full covariance is available with PRO and RWR",
        ));
    }
    // Every variant explores by sampling: it needs some variance (the
    // diagonal of a full covariance is its variances).
    if init.variances().iter().all(|&v| v == 0.0) {
        return Err(Error::invalid(
            "cov",
            "the initial distribution has zero variance, so the optimizer cannot explore; set an initial variance (--init-var)",
        ));
    }
    let names = model.objective_names();
    if algo == Algo::Rwr && cfg.full_covariance {
        return rwr::optimize_rwr_full(model, init, cfg, rng, observer, &names);
    }
    if algo == Algo::Pro && cfg.full_covariance {
        return pro::optimize_pro_full(model, init, cfg, rng, observer, &names);
    }
    pro::optimize_diag(model, init, algo, cfg, rng, observer, &names)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gaussian::Covariance;

    /// `o(w) = |w_0 - 2|` on R^2 (the Fig. 3 setting).
    struct Line;
    impl CostModel for Line {
        fn dim(&self) -> usize {
            2
        }
        fn objective_names(&self) -> Vec<String> {
            vec!["line".into()]
        }
        fn evaluate(&self, _k: usize, s: &[f64], out: &mut [f64], _: &mut Vec<f64>) {
            for (o, w) in out.iter_mut().zip(s.chunks_exact(2)) {
                *o = (w[0] - 2.0).abs();
            }
        }
    }

    /// Two objectives on R^3, one of which skips now and then (its value is
    /// flat in a region), counting calls and rows; `prefer` says whether
    /// they ask for the mean as an extra row.
    struct Counting {
        prefer: bool,
        calls: std::sync::atomic::AtomicUsize,
        rows: std::sync::atomic::AtomicUsize,
    }
    impl Counting {
        fn new(prefer: bool) -> Self {
            Counting {
                prefer,
                calls: 0.into(),
                rows: 0.into(),
            }
        }
    }
    impl CostModel for Counting {
        fn dim(&self) -> usize {
            3
        }
        fn objective_names(&self) -> Vec<String> {
            vec!["a".into(), "b".into()]
        }
        fn evaluate(&self, k: usize, s: &[f64], out: &mut [f64], _: &mut Vec<f64>) {
            use std::sync::atomic::Ordering::Relaxed;
            self.calls.fetch_add(1, Relaxed);
            self.rows.fetch_add(out.len(), Relaxed);
            for (o, w) in out.iter_mut().zip(s.chunks_exact(3)) {
                *o = if k == 0 {
                    (w[0] - 2.0).abs() + 0.1 * (w[1] * w[2]).sin()
                } else {
                    (w[1] + 1.0).max(0.0).powi(2) + 0.5 * (w[2] - w[0]).abs()
                };
            }
        }
        fn prefers_fewer_calls(&self, _k: usize) -> bool {
            self.prefer
        }
    }

    /// One record as numbers: iteration, mean sampled values, values on the
    /// mean, mean, variances.
    type Record = (usize, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

    /// Every record the observer gets.
    #[derive(Default)]
    struct Records(Vec<Record>);
    impl Observer for Records {
        fn on_iteration(&mut self, r: &IterationRecord<'_>) {
            self.0.push((
                r.iteration,
                r.objectives.iter().map(|o| o.mean_sampled).collect(),
                r.mean_objectives.to_vec(),
                r.mean.to_vec(),
                r.var.to_vec(),
            ));
        }
    }

    #[test]
    fn the_mean_as_an_extra_row_gives_the_same_run_in_fewer_calls() {
        use std::sync::atomic::Ordering::Relaxed;
        let init =
            Gaussian::new(vec![0.0, 0.5, -0.5], Covariance::Diag(vec![1.0, 0.5, 2.0])).unwrap();
        let mut checked = 0;
        for (algo, full, epsilon, iters) in [
            (Algo::Pro, false, 1e-12, 30),
            // Converges before the last iteration (the record at once).
            (Algo::Pro, false, 0.5, 200),
            (Algo::Rwr, false, 1e-12, 12),
            (Algo::Rwpo, false, 1e-12, 12),
            (Algo::Pro, true, 1e-12, 15),
            (Algo::Rwr, true, 1e-12, 15),
        ] {
            let cfg = OptimConfig {
                beta: 5.0,
                samples: 20,
                relevance: RelevanceConfig {
                    samples: 30,
                    sigma2: 1e-3,
                    z_rel: 1.0,
                },
                max_iterations: iters,
                epsilon,
                window: 3,
                full_covariance: full,
                ..OptimConfig::default()
            };
            let run = |m: &Counting| {
                let mut rng = crate::rng::stream(3, "rows", 0);
                let mut obs = Records::default();
                let r = optimize(m, &init, algo, &cfg, &mut rng, &mut obs).unwrap();
                (r, obs.0)
            };
            let (plain, merged) = (Counting::new(false), Counting::new(true));
            let (a, ra) = run(&plain);
            let (b, rb) = run(&merged);
            let what = format!("{algo:?} full {full} epsilon {epsilon}");
            assert_eq!(a.distribution, b.distribution, "{what}");
            assert_eq!(
                (a.iterations, a.stopped),
                (b.iterations, b.stopped),
                "{what}"
            );
            assert_eq!(a.trace, b.trace, "{what}");
            assert_eq!(ra, rb, "{what}");
            assert_eq!(ra.len(), a.iterations);
            if epsilon > 0.1 {
                assert!(
                    a.stopped == Stopped::Converged && a.iterations < iters,
                    "{what}"
                );
            }
            // One call per objective and iteration fewer (but the last
            // iteration's, made on their own), one row more.
            let (ca, cb) = (plain.calls.load(Relaxed), merged.calls.load(Relaxed));
            assert_eq!(
                ca - cb,
                2 * (a.iterations - 1),
                "{what}: {ca} calls against {cb}"
            );
            assert_eq!(
                plain.rows.load(Relaxed),
                merged.rows.load(Relaxed),
                "{what}"
            );
            checked += 1;
        }
        assert_eq!(checked, 6);
    }

    #[test]
    fn every_variant_refuses_a_start_without_variance() {
        // One check before the variants: zero variance (diagonal, or a full
        // covariance of zeros) is the same error for every optimizer; RWPO
        // with a full covariance is refused for that first.
        let cfg = OptimConfig::default();
        for init in [
            Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![0.0, 0.0])).unwrap(),
            Gaussian::new(vec![0.0, 0.0], Covariance::Full(vec![0.0; 4])).unwrap(),
        ] {
            for (algo, full) in [
                (Algo::Pro, false),
                (Algo::Rwr, false),
                (Algo::Rwpo, false),
                (Algo::Pro, true),
                (Algo::Rwr, true),
            ] {
                let cfg = OptimConfig {
                    full_covariance: full,
                    ..cfg.clone()
                };
                let mut rng = crate::rng::stream(0, "zero-var", 0);
                let e = optimize(&Line, &init, algo, &cfg, &mut rng, &mut NoObserver).unwrap_err();
                assert!(
                    matches!(&e, Error::Invalid { field, message } if field == "cov" && message.contains("zero variance")),
                    "{algo:?} full={full}: {e}"
                );
            }
            let full = OptimConfig {
                full_covariance: true,
                ..cfg.clone()
            };
            let mut rng = crate::rng::stream(0, "zero-var", 0);
            let e =
                optimize(&Line, &init, Algo::Rwpo, &full, &mut rng, &mut NoObserver).unwrap_err();
            assert!(
                e.to_string()
                    .contains("RWPO learns a diagonal covariance only"),
                "{e}"
            );
        }
    }

    #[test]
    fn weighted_update_matches_eqs_4_and_5() {
        let w = [1.0, 10.0, 3.0, 20.0];
        let r = [1.0, 3.0];
        let mut mean = vec![0.0, 5.0];
        let mut var = vec![1.0, 2.0];
        weighted_update(&w, &r, 4.0, &[0.5, 0.0], &mut mean, &mut var, 1e-10);
        // mean_0 = (1 + 9) / 4 = 2.5; C_00 = (1 * 1 + 3 * 9) / 4 = 7 (old mean 0)
        assert!((mean[0] - 2.5).abs() < 1e-15);
        assert!((var[0] - (0.5 * 1.0 + 0.5 * 7.0)).abs() < 1e-15);
        // relevance 0: unchanged
        assert_eq!((mean[1], var[1]), (5.0, 2.0));
    }

    #[test]
    fn directional_update_along_one_weight_is_the_diagonal_update() {
        // Diagonal Sigma, relevance on weight 1 only: b = sigma_1 e_1, and the
        // samples are those of Eq. 2 with f = e_1.
        let var: Vec<f64> = vec![2.0, 0.5, 3.0];
        let mean = vec![0.1, -0.4, 2.0];
        let s = [0.3, -1.2, 0.8, 2.1, -0.5];
        let r = [0.2, 1.0, 0.05, 0.4, 0.7];
        let rsum: f64 = r.iter().sum();
        let sd = var[1].sqrt();
        let b = [0.0, sd, 0.0];
        let w: Vec<f64> = s
            .iter()
            .flat_map(|si| [mean[0], mean[1] + sd * si, mean[2]])
            .collect();
        let (mut m_diag, mut v_diag) = (mean.clone(), var.clone());
        weighted_update(
            &w,
            &r,
            rsum,
            &[0.0, 1.0, 0.0],
            &mut m_diag,
            &mut v_diag,
            1e-10,
        );
        let mut m_full = mean.clone();
        let mut c_full = vec![2.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 3.0];
        directional_update(&b, &s, &r, rsum, &mut m_full, &mut c_full, 1e-10);
        assert!(
            (m_full[1] - m_diag[1]).abs() < 1e-15,
            "{m_full:?} {m_diag:?}"
        );
        assert!(
            (c_full[4] - v_diag[1]).abs() < 1e-15,
            "{c_full:?} {v_diag:?}"
        );
        // The other weights: bit for bit, and no covariance appears.
        assert_eq!((m_full[0], m_full[2]), (mean[0], mean[2]));
        assert_eq!(
            c_full,
            vec![2.0, 0.0, 0.0, 0.0, c_full[4], 0.0, 0.0, 0.0, 3.0]
        );
        // The floor: all reward on s = 0 gives c = 0, floored at var_floor / |b|^2.
        let mut m = mean.clone();
        let mut c = vec![2.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 3.0];
        directional_update(&b, &[0.0, 1.0], &[1.0, 0.0], 1.0, &mut m, &mut c, 1e-6);
        assert!((c[4] - 1e-6).abs() < 1e-20, "{}", c[4]);
    }

    #[test]
    fn full_pro_rejects_rwpo_and_too_few_relevance_samples() {
        let init = Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![1.0, 1.0])).unwrap();
        let cfg = OptimConfig {
            full_covariance: true,
            ..OptimConfig::default()
        };
        let mut rng = crate::rng::stream(0, "pro", 0);
        let e = optimize(&Line, &init, Algo::Rwpo, &cfg, &mut rng, &mut NoObserver).unwrap_err();
        assert!(
            matches!(&e, Error::Invalid { field, .. } if field == "cov"),
            "{e}"
        );
        let few = OptimConfig {
            relevance: RelevanceConfig {
                samples: 3,
                ..RelevanceConfig::default()
            },
            ..cfg
        };
        let e = optimize(&Line, &init, Algo::Pro, &few, &mut rng, &mut NoObserver).unwrap_err();
        assert!(
            matches!(&e, Error::Invalid { field, .. } if field == "relevance_samples"),
            "{e}"
        );
        // An indefinite initial covariance is refused, naming `cov`.
        let bad =
            Gaussian::new(vec![0.0, 0.0], Covariance::Full(vec![1.0, 2.0, 2.0, 1.0])).unwrap();
        let e = optimize(&Line, &bad, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap_err();
        assert!(
            e.to_string().contains("cov") && e.to_string().contains("semi-definite"),
            "{e}"
        );
    }

    #[test]
    fn reward_weights_shift_and_errors() {
        let mut r = [0.0; 3];
        let s = reward_weights(&[1000.0, 1001.0, 1002.0], 1.0, &mut r, "o").unwrap();
        assert!((r[0] - 1.0).abs() < 1e-15 && (r[1] - (-1.0f64).exp()).abs() < 1e-15);
        assert!((s - (1.0 + (-1.0f64).exp() + (-2.0f64).exp())).abs() < 1e-15);
        let e = reward_weights(&[f64::NAN, 2.0, 1.0], 1.0, &mut r, "o").unwrap_err();
        assert!(
            e.to_string().contains("\"o\"") && e.to_string().contains("NaN"),
            "{e}"
        );
        let e = reward_weights(&[f64::INFINITY; 3], 1.0, &mut r, "via").unwrap_err();
        assert!(e.to_string().contains("via"));
    }

    #[test]
    fn pro_reaches_line_and_is_deterministic() {
        let init = Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![1.0, 1.0])).unwrap();
        let cfg = OptimConfig {
            beta: 10.0,
            samples: 20,
            relevance: RelevanceConfig {
                samples: 100,
                sigma2: 1e-5,
                z_rel: 3.0,
            },
            max_iterations: 50,
            ..OptimConfig::default()
        };
        let run = || {
            let mut rng = crate::rng::stream(7, "pro", 0);
            optimize(&Line, &init, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap()
        };
        let a = run();
        let b = run();
        assert_eq!(a.distribution, b.distribution);
        assert!(
            (a.distribution.mean[0] - 2.0).abs() < 0.05,
            "{:?}",
            a.distribution.mean
        );
        // The irrelevant weight keeps most of its variance with the threshold
        // (a chance correlation above 3/sqrt(100) can touch it in a rare iteration).
        assert!(
            a.distribution.variances()[1] > 0.5,
            "{:?}",
            a.distribution.variances()
        );
        assert!(a.distribution.mean[1].abs() < 0.2);
    }

    #[test]
    fn zero_variance_is_rejected() {
        let init = Gaussian::new(vec![0.0, 0.0], Covariance::Diag(vec![0.0, 0.0])).unwrap();
        let mut rng = crate::rng::stream(0, "pro", 0);
        let e = optimize(
            &Line,
            &init,
            Algo::Pro,
            &OptimConfig::default(),
            &mut rng,
            &mut NoObserver,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--init-var"), "{e}");
    }
}
