//! Environment-to-ProMP mapping by Gaussian-process regression (paper §4,
//! Eqs. 6–9; docs/math.md).
//!
//! One GP per ProMP weight `w_n` (`W = D * N` of them), all sharing the
//! squared-exponential kernel `k(e_i, e_j) = exp(-alpha |e_i - e_j|^2)` and the
//! environments `e_1..e_M`, each with its own heteroscedastic noise
//! `Sigma_n = diag(sigma^2_{w_n,1..M})` (Eq. 9) taken from the stored
//! per-environment variances. The prior mean `mu_{w_n}` and prior variance
//! `sigma^2_{w_n}` are the averages of the stored means and variances of weight
//! `n`, recomputed whenever the dataset changes.
//!
//! # What is stored (exact method)
//! Per weight: the Cholesky factor `L_n` of `A_n = K + Sigma_n + j I`
//! (`j` = [`Mapping::jitter`], normally 0), packed row-major (row `i` holds
//! `i + 1` entries: `8 M (M + 1) / 2` bytes, 64 MB per weight at `M = 4000`,
//! 1.28 GB for 20 weights, plus at most ~13 % capacity slack for appends);
//! the forward-solved vectors `L_n^-1 y_n` and `L_n^-1 1`; and the weights
//! `alpha_n = A_n^-1 (y_n - mu_{w_n} 1)` of Eq. 6, kept as an `M x W`
//! row-major table so the mean query is one pass over it. No explicit inverse
//! is ever formed.
//!
//! # Costs
//! - [`Mapping::fit`]: `O(M^2 E)` for `K` plus one blocked Cholesky
//!   (`M^3 / 3`) per weight, parallel across weights.
//! - [`Mapping::query_mean`]: `O(M E + M W)`, single-threaded (Eq. 6).
//! - [`Mapping::query`]: the mean plus one forward substitution per weight for
//!   Eq. 7, `O(M^2 W)`; memory-bound (it streams every factor once).
//! - [`Mapping::add`]: no refactorization. Per weight, a forward solve
//!   `L l = k_new` (`O(M^2)`) gives the appended row and the new pivot
//!   `sqrt(1 + sigma^2_new + j - l.l)`; the forward-solved vectors grow by one
//!   entry in `O(M)`. Because the prior mean changes with the data, the
//!   weights `alpha_n = L^-T (L^-1 y - mu L^-1 1)` must be refreshed by one
//!   back substitution, also `O(M^2)` per weight; that refresh is **lazy**: it
//!   runs at the next [`Mapping::query_mean`] / [`Mapping::query`] (once for
//!   any number of adds in between).
//! - [`Mapping::infer`] + [`Mapping::add_inferred`] (the self-improvement
//!   loop, docs/math.md): `infer` computes the exact mean and variance from one
//!   forward solve `v_n = L_n^-1 k_*` per weight (the mean as
//!   `mu + v_n^T (L^-1 y - mu L^-1 1)`, no `alpha_n` needed) and keeps the
//!   `v_n`; adding that same environment afterwards reuses them as the
//!   appended rows, so the add is `O(M W)`. One loop iteration then streams
//!   each factor once instead of three times (query, add's forward solve,
//!   add's back substitution). (Caching `A^-1 y` and `A^-1 1` separately would make the refresh
//!   `O(M)` only if the prior mean could change without the factor changing,
//!   which never happens; one back substitution of the combined right-hand
//!   side costs the same memory traffic and avoids the cancellation in
//!   `A^-1 y - mu A^-1 1`.)
//! - [`Mapping::infer_stored`] + [`Mapping::replace_inferred`] (the arm's
//!   loop: inference at a stored environment and replacement of its entry):
//!   one forward substitution over the trailing rows `q..M` per weight and a
//!   structured rank-one rewrite of those rows, `O((M - q)^2)` each; see
//!   `replace.rs`.
//! - [`Mapping::fast_path`]: a low-rank (Nyström / pivoted Cholesky) snapshot
//!   whose queries give the exact mean and an approximate variance in
//!   `O(M E + M W + r E + r^2 W)`; see [`FastPath`].
//!
//! Measured at `M = 4000`, `E = 4`, `W = 20` (release build, 2-core Xeon VM
//! shared with other jobs, `cargo bench --bench gp`): fit 6–15 s, mean query
//! 39 µs, exact mean + variance 155 ms, add 337 ms, fast-path query 54 µs,
//! 1.27 GB resident (the add figure includes the back substitution, which is
//! now deferred to the next mean query). At `M = 1000` with the lazy
//! refresh: add 5.4 ms, exact mean + variance 5.9 ms (`cargo bench --bench
//! gp -- m1000`, load 0.8); inside the self-improvement loop an
//! [`Mapping::add_inferred`] takes about 0.25 ms. The exact variance and the add are bound by memory
//! bandwidth: they stream the 1.28 GB of factors once (variance) or twice
//! (add: forward solve for the new row, back substitution for `alpha_n`).
//!
//! # Jitter
//! A factorization fails when a pivot is not positive or its square is below
//! `f64::EPSILON` times the diagonal entry (numerically singular). Then the
//! whole mapping is refactored with jitter `1e-10 * 10^k` (`k = 0, 1, ..`, at
//! most `1e-4`) added to every diagonal, one level for all weights; the level
//! in use is reported by [`Mapping::jitter`] (the caller prints it). Past
//! `1e-4` the operation fails with [`Error::Numerical`]. Exactly duplicated
//! environments whose variances are (near) zero are the typical cause.
//!
//! # Determinism
//! Parallel work is split by weight only; each weight is computed by
//! sequential code with a fixed summation order, so results are bit-identical
//! for any number of threads.

mod fast;
mod fit;
mod kernels;
mod modal;
mod model;
mod packed;
mod query;
mod replace;
pub mod select;

pub use fast::FastPath;
pub use modal::{
    ModalFastPath, ModalInference, ModalMapping, Mode, ModeEstimate, ModeInference, MAX_OBSTACLES,
};
pub use model::{MappingModel, PrompShape, TaskInfo, MAPPING_FORMAT, MAPPING_FORMAT_V2};
pub use replace::StoredInference;
pub use select::{
    loo_log_likelihood, select_alpha, AlphaGrid, AlphaSetting, KernelReport, KernelSelection,
    KernelTracker, Selection,
};

/// `(envs, means, vars)`: a GP dataset (per-environment weight means and
/// variances, `M x E`, `M x W`, `M x W`).
pub type Dataset = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

use crate::error::{Error, Result};
use crate::simd::dispatch_wide;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};
use packed::{dot, Packed};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use self::fit::*;
use self::kernels::*;
use self::query::*;

/// Jitter levels tried in order: none, then `1e-10 * 10^k` up to `1e-4`.
const JITTER_LEVELS: [f64; 8] = [0.0, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4];

/// Settings of the GP mapping (docs/math.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GpConfig {
    /// Kernel parameter `alpha > 0` of `k(e_i, e_j) = exp(-alpha |e_i - e_j|^2)`
    /// (paper §4; `1e-3` for the particle task, `1` for the arm).
    pub alpha: f64,
    /// Lower bound applied to every stored variance before it is used as GP
    /// noise (`>= 0`).
    pub var_floor: f64,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            alpha: 1e-3,
            var_floor: 1e-10,
        }
    }
}

impl GpConfig {
    /// Check `alpha > 0` and `var_floor >= 0`, both finite.
    pub fn validate(&self) -> Result<()> {
        if !(self.alpha.is_finite() && self.alpha > 0.0) {
            return Err(Error::invalid(
                "alpha",
                format!(
                    "kernel parameter must be a positive finite number, got {}",
                    self.alpha
                ),
            ));
        }
        if !(self.var_floor.is_finite() && self.var_floor >= 0.0) {
            return Err(Error::invalid(
                "var_floor",
                format!("must be a finite number >= 0, got {}", self.var_floor),
            ));
        }
        Ok(())
    }
}

/// The result of [`Mapping::infer`]: the posterior means and variances of
/// every weight at one environment, plus the forward solves
/// `v_n = L_n^-1 k_*` behind them.
///
/// The solves let [`Mapping::add_inferred`] append that environment in
/// `O(M W)`, and let [`Mapping::update_inference`] bring an inference made
/// on an earlier state of the same mapping up to date after environments
/// were appended, in `O(M)` per weight and appended row (the leading rows of
/// a Cholesky factor do not change when rows are appended). An updated
/// inference is bit-identical to a fresh [`Mapping::infer`].
#[derive(Clone, Debug)]
pub struct Inference {
    /// Posterior means `mu_{w_n,new}` (Eq. 6), one per weight.
    pub mean: Vec<f64>,
    /// Posterior variances `sigma^2_{w_n,new}` (Eq. 7), one per weight.
    pub var: Vec<f64>,
    env: Vec<f64>,
    /// `L_n^-1 k_*` for every weight (length `len` each).
    solves: Vec<Vec<f64>>,
    /// `|L_n^-1 k_*|^2`, accumulated in row order.
    sq: Vec<f64>,
    /// Number of environments the solves cover.
    len: usize,
    /// Stamp of row `len - 1` of the mapping when solved.
    stamp: u64,
}

impl Inference {
    /// The environment the inference was made for.
    pub fn env(&self) -> &[f64] {
        &self.env
    }

    /// Number of stored environments the inference covers.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always `false` (an inference covers at least one environment).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Per-weight GP state.
#[derive(Clone, Debug)]
struct WeightGp {
    /// Cholesky factor of `K + Sigma_n + jitter I`.
    l: Packed,
    /// `L^-1 y_n`.
    fy: Vec<f64>,
    /// `L^-1 1`.
    f1: Vec<f64>,
}

impl WeightGp {
    /// `alpha_n = A^-1 (y - mu 1) = L^-T (L^-1 y - mu L^-1 1)`.
    fn alpha(&self, mu: f64) -> Vec<f64> {
        let mut a: Vec<f64> = self
            .fy
            .iter()
            .zip(&self.f1)
            .map(|(y, o)| y - mu * o)
            .collect();
        self.l.backward(&mut a);
        a
    }
}

/// GP regression from environments to ProMP weight means and variances
/// (paper §4, Eqs. 6–9). See the [module documentation](self) for what is
/// stored, the costs and the numerics.
#[derive(Clone)]
pub struct Mapping {
    config: GpConfig,
    envs: Vec<Vec<f64>>,
    means: Vec<Vec<f64>>,
    vars: Vec<Vec<f64>>,
    /// Environments, `M x E` row-major.
    env_flat: Vec<f64>,
    env_dim: usize,
    weights: usize,
    /// `mu_{w_n}` (average stored mean).
    prior_mean: Vec<f64>,
    /// `sigma^2_{w_n}` (average stored, floored variance).
    prior_var: Vec<f64>,
    gps: Vec<WeightGp>,
    /// `alpha_n[m]` at `m * W + n`, computed on first use after a change
    /// (lazy: [`Mapping::add`] only invalidates it).
    alpha_rows: OnceLock<Vec<f64>>,
    jitter_level: usize,
    /// Per stored row, a stamp from a global counter: fresh for every
    /// appended row and for every row of a (re)factorization, so an
    /// [`Inference`] can tell whether the rows it solved against are still
    /// the leading rows of the factors.
    row_stamp: Vec<u64>,
}

/// Source of row stamps (unique across all mappings).
static GENERATION: AtomicU64 = AtomicU64::new(1);

fn next_generation() -> u64 {
    GENERATION.fetch_add(1, Ordering::Relaxed)
}

impl std::fmt::Debug for Mapping {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mapping")
            .field("config", &self.config)
            .field("len", &self.len())
            .field("env_dim", &self.env_dim)
            .field("weights", &self.weights)
            .field("jitter", &self.jitter())
            .finish_non_exhaustive()
    }
}

impl Mapping {
    /// Number of stored environments `M`.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always `false`: a mapping holds at least one environment.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Environment dimension `E`.
    pub fn env_dim(&self) -> usize {
        self.env_dim
    }

    /// Number of weights `W` (one GP each).
    pub fn weights(&self) -> usize {
        self.weights
    }

    /// The stored environments (`M x E`).
    pub fn envs(&self) -> &[Vec<f64>] {
        &self.envs
    }

    /// The stored weight means `y_n` (`M x W`).
    pub fn means(&self) -> &[Vec<f64>] {
        &self.means
    }

    /// The stored weight variances (`M x W`), as given but floored at
    /// `var_floor`: the noise of Eq. 9.
    pub fn vars(&self) -> &[Vec<f64>] {
        &self.vars
    }

    /// The configuration.
    pub fn config(&self) -> &GpConfig {
        &self.config
    }

    /// The jitter currently added to every diagonal of `K + Sigma_n` (0 if none
    /// was needed).
    pub fn jitter(&self) -> f64 {
        JITTER_LEVELS[self.jitter_level]
    }

    /// Prior means `mu_{w_n}` (averages of the stored means).
    pub fn prior_mean(&self) -> &[f64] {
        &self.prior_mean
    }

    /// Prior variances `sigma^2_{w_n}` (averages of the stored, floored variances).
    pub fn prior_var(&self) -> &[f64] {
        &self.prior_var
    }

    /// Bytes held by the GP state: factors (with capacity slack), cached
    /// vectors and the stored data.
    pub fn memory_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        let m = self.len();
        let w = self.weights;
        let factors: usize = self.gps.iter().map(|g| g.l.capacity_bytes()).sum();
        let vectors = 2 * m * w * f + self.alpha_rows.get().map_or(0, |a| a.len()) * f;
        let data = (2 * m * self.env_dim + 2 * m * w) * f;
        factors + vectors + data
    }

    /// Build the low-rank fast path (see [`FastPath`]) with relative trace
    /// tolerance `tol >= 0` for the pivoted Cholesky of `K`.
    pub fn fast_path(&self, tol: f64) -> Result<FastPath> {
        FastPath::build(self, tol)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_nonpositive_matches_libm() {
        let mut worst = 0.0f64;
        // Down to -707 (below -708 the argument is clamped).
        for i in 0..191_000 {
            let x = -(i as f64) * 0.0037;
            let (e, f) = (x.exp(), exp_nonpositive(x));
            worst = worst.max(((f - e) / e).abs());
        }
        assert!(worst < 5e-16, "max relative error {worst:e}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(-800.0) >= 0.0 && exp_nonpositive(-800.0) < 1e-300);
    }

    #[test]
    fn config_defaults_and_validation() {
        let c = GpConfig::default();
        assert_eq!(c.alpha, 1e-3);
        assert_eq!(c.var_floor, 1e-10);
        assert!(GpConfig { alpha: 0.0, ..c }.validate().is_err());
        assert!(GpConfig {
            alpha: f64::NAN,
            ..c
        }
        .validate()
        .is_err());
        assert!(GpConfig {
            var_floor: -1.0,
            ..c
        }
        .validate()
        .is_err());
        let parsed: GpConfig = serde_json::from_str(r#"{"alpha": 1.0}"#).unwrap();
        assert_eq!(
            parsed,
            GpConfig {
                alpha: 1.0,
                var_floor: 1e-10
            }
        );
    }

    #[test]
    fn impossible_factorization_is_a_numerical_error() {
        // K + Sigma is always positive definite for valid input, and 1e-4 of
        // jitter always rescues it, so the error path is exercised on an
        // indefinite matrix handed to the internal factorization directly.
        let kmat = vec![1.0, 2.0, 0.0, 1.0]; // [[1, 2], [2, 1]] (lower: 1, 2, 1)
        for jit in JITTER_LEVELS {
            assert!(factor_one(&kmat, 2, |_| jit).is_none());
        }
        // And a singular one is rejected without jitter, accepted with it.
        let kmat = vec![1.0, 1.0, 0.0, 1.0];
        assert!(factor_one(&kmat, 2, |_| 0.0).is_none());
        assert!(factor_one(&kmat, 2, |_| 1e-10).is_some());
    }
}
