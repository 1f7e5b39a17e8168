//! The self-improvement loop (docs/math.md, paper §4 and Fig. 5), written once for
//! any [`Task`].
//!
//! 1. The dataset starts with the demonstrated environments (and prior
//!    knowledge): their per-environment weight means and variances.
//! 2. `iterations` times: draw an environment from `stream(seed, "env", i)`,
//!    infer its ProMP with the GP (Eqs. 6–7, exact mean and diagonal
//!    variance), record the **pre-optimization metrics** of the inferred mean,
//!    run PRO (paper Algorithm 2, `z_rel` as the task sets it, default 0) from
//!    `N(mean, diag(var))` with `stream(seed, "pro", i)`, and if the task's
//!    success test passes on PRO's mean trajectory, add
//!    `(e, mu, sigma^2)` to the dataset, `sigma^2` being PRO's variance state
//!    after its last iteration (Eq. 5, not `sigma^2 * f`) capped at the
//!    inferred variance ([`StoredVariance`] says why), floored at
//!    `var_floor`. Unsolved environments are counted, not added.
//! 3. GPR-only baseline: the same environment sequence, the dataset fixed to
//!    the demonstrations, no PRO: the pre-optimization metrics per
//!    environment (one mean query each).
//! 4. Held-out set: `held_out` environments from
//!    `stream(held_out_seed, "held-out", i)` (shared by both methods and by
//!    quick and full runs); each final mapping infers the mean, the task's
//!    success test is applied to it (no optimization) and the metrics are
//!    aggregated ([`HeldOut`]).
//! 5. Learning curves: [`running_mean`] (window 50, trailing) of the
//!    per-inference metrics.
//!
//! # Choices where docs/math.md is silent
//! - A PRO run that fails numerically (every reward weight 0 or not
//!   finite, docs/formats.md) makes its environment unsolved; the message is kept
//!   in [`EnvRecord::pro_error`] and the loop goes on. Other errors (bad
//!   settings, bad data) stop the loop.
//! - PRO's per-iteration trace (`trace_mean`) is switched off in the loop;
//!   it changes no result.
//! - The GPR-only baseline's metrics come from [`Mapping::query_mean`](crate::mapping::Mapping::query_mean)
//!   (the mean is all the metrics need); GPR+PRO's inference uses
//!   [`Mapping::infer`](crate::mapping::Mapping::infer), whose mean equals Eq. 6 up to rounding.
//! - `solved` is applied to PRO's optimized mean trajectory (recorded as
//!   [`EnvRecord::optimized`]); the learning curves use the
//!   pre-optimization metrics ([`EnvRecord::gpr_pro`],
//!   [`EnvRecord::gpr_only`]).
//!
//! # Determinism
//! Every random draw comes from [`crate::rng::stream`]. The PRO runs are
//! sequential (each depends on the dataset so far); the baseline and the
//! held-out evaluation run in parallel with rayon, one item per environment,
//! collected in order, and the GP itself splits work by weight only. So the
//! same seed gives the same result whatever the number of threads.
//!
//! # Cost
//! Each iteration needs the exact inference (one forward substitution per
//! weight, `O(M^2 W)`), one PRO run and, if solved, one
//! [`Mapping::add_inferred`](crate::mapping::Mapping::add_inferred), which reuses the inference's forward solves
//! (`O(M W)`); the mean weights `alpha_n` are never refreshed inside the
//! loop. The forward substitutions are done for batches of 16 upcoming
//! environments at once (each factor row is read from memory once per
//! batch instead of once per environment), spread over the PRO runs of the
//! previous batch and run beside them on another core
//! ([`Mapping::advance_inferences`](crate::mapping::Mapping::advance_inferences)); just before use, each inference is
//! extended by the rows appended since ([`Mapping::update_inference`](crate::mapping::Mapping::update_inference),
//! `O(M)` per row), which makes it bit-identical to inferring on the
//! current mapping.
//!
//! On the particle task (1000 environments, docs/tasks.md) the whole run takes
//! about 10 s on the 2-core test machine, almost all of it in PRO; see
//! [`crate::trainer::particle`] for the measured results.

use crate::error::{Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::mapping::select::{fit_modal, KernelReport, KernelSelection, KernelTracker};
use crate::mapping::Dataset;
use crate::mapping::{
    GpConfig, ModalInference, ModalMapping, Mode, ModeInference, PrompShape, StoredInference,
};
use crate::modes::{within_margin, ScoreSettings, Scorer};
use crate::objective::TrajectoryCost;
use crate::optimizer::{optimize, Algo, NoObserver, OptimConfig, Stopped};
use crate::promp::trajectory_from_design;
use crate::rng::stream;
pub use crate::task::{HeldOut, Metrics, Task};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

mod config;
mod jobs;
mod record;
mod run;
mod setup;
mod state;
pub use config::*;
pub use jobs::*;
pub use record::*;
pub use run::*;
use setup::*;
pub use state::*;

/// Environments per inference batch in [`run_loop`] (see its source).
const INFER_BATCH: usize = 16;

/// Relative trace tolerance of the fast paths that give the variances for
/// scoring the modes of the baseline and in the held-out evaluation.
pub const SCORE_FAST_TOL: f64 = 1e-8;

#[cfg(test)]
mod tests;
