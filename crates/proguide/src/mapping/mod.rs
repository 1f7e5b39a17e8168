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
mod modal;
mod model;
mod packed;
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

/// The kernel `k(a, b) = exp(-alpha |a - b|^2)` (paper §4, Eq. 8 entries).
#[inline(always)]
pub(crate) fn kernel(alpha: f64, a: &[f64], b: &[f64]) -> f64 {
    let mut d2 = 0.0;
    for (x, y) in a.iter().zip(b) {
        let d = x - y;
        d2 += d * d;
    }
    exp_nonpositive(-alpha * d2)
}

/// `exp(x)` for `x <= 0` (the kernel's argument), without a libm call:
/// Cody-Waite reduction `x = n ln 2 + r`, `|r| <= ln 2 / 2`, a degree-13
/// Taylor polynomial for `exp(r)` and `2^n` built from its exponent bits.
/// Measured relative error against `f64::exp` at most `2.3e-16` (about one
/// ulp) over `[-707, 0]`; arguments below `-708` are clamped (the result,
/// about `3e-308`, is then not exact but far below any kernel value that
/// matters). Pure arithmetic in a fixed order, so it gives the same bits on
/// every x86-64 and aarch64 machine, unlike libm implementations.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 * 2^52: adding it rounds to the nearest integer.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let x = if x < -708.0 { -708.0 } else { x };
    let t = x * std::f64::consts::LOG2_E + MAGIC;
    let n = t - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // 2^n from the low bits of t (n in [-1022, 0]).
    let bits = t.to_bits().wrapping_sub(MAGIC.to_bits()).wrapping_add(1023) << 52;
    p * f64::from_bits(bits)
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

fn check_rows(field: &str, rows: &[Vec<f64>], len: usize, what: &str) -> Result<()> {
    for (i, r) in rows.iter().enumerate() {
        if r.len() != len {
            return Err(Error::invalid(
                field,
                format!("row {i} has {} values, expected {len} ({what})", r.len()),
            ));
        }
        if let Some(j) = r.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                field,
                format!("row {i}, column {j}: value {} is not finite", r[j]),
            ));
        }
    }
    Ok(())
}

/// The GP's sizes against [`crate::limits`]: `M` environments, `E` values
/// each, `W` weights, and the `W` packed `M x M` factors.
fn check_gp_size(m: usize, e: usize, w: usize) -> Result<()> {
    use crate::limits::{check_size, checked_product};
    check_size(
        "envs",
        m,
        crate::limits::MAX_ENVIRONMENTS,
        "MAX_ENVIRONMENTS",
    )?;
    check_size("envs", e, crate::limits::MAX_ENV_DIM, "MAX_ENV_DIM")?;
    check_size("means", w, crate::limits::MAX_WEIGHTS, "MAX_WEIGHTS")?;
    checked_product(
        "envs",
        &[m, m, w],
        crate::limits::MAX_GP_FACTOR_ENTRIES,
        "MAX_GP_FACTOR_ENTRIES (environments^2 x weights)",
    )?;
    Ok(())
}

fn check_vars(rows: &[Vec<f64>]) -> Result<()> {
    for (i, r) in rows.iter().enumerate() {
        if let Some(j) = r.iter().position(|v| *v < 0.0) {
            return Err(Error::invalid(
                "vars",
                format!("row {i}, column {j}: variance {} is negative", r[j]),
            ));
        }
    }
    Ok(())
}

fn floor_vars(rows: &mut [Vec<f64>], floor: f64) {
    for r in rows {
        for v in r.iter_mut() {
            if *v < floor {
                *v = floor;
            }
        }
    }
}

/// Column means of an `M x W` table, summed sequentially in row order.
fn column_means(rows: &[Vec<f64>], w: usize) -> Vec<f64> {
    let mut s = vec![0.0; w];
    for r in rows {
        for (a, v) in s.iter_mut().zip(r) {
            *a += v;
        }
    }
    let m = rows.len() as f64;
    s.iter().map(|a| a / m).collect()
}

/// Whether a pivot `d2 = L_ii^2` is acceptable for a diagonal entry `a_ii`.
#[inline]
fn pivot_ok(d2: f64, a_ii: f64) -> bool {
    d2.is_finite() && d2 > f64::EPSILON * a_ii
}

impl Mapping {
    /// Fit the GPs (paper §4, Eqs. 6–9) to `M` environments `envs` (each of
    /// length `E`), the weight means `means` (`M x W`) and variances `vars`
    /// (`M x W`).
    ///
    /// Validates `M >= 1`, equal environment lengths `E >= 1`, equal weight
    /// lengths `W >= 1`, all values finite, variances `>= 0` (then floored at
    /// `config.var_floor`), and the config. Factorizes `K + Sigma_n` for every
    /// weight (in parallel), adding jitter if needed (see the module docs).
    pub fn fit(
        config: GpConfig,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        mut vars: Vec<Vec<f64>>,
    ) -> Result<Mapping> {
        config.validate()?;
        let m = envs.len();
        if m == 0 {
            return Err(Error::invalid("envs", "need at least one environment"));
        }
        let e = envs[0].len();
        if e == 0 {
            return Err(Error::invalid(
                "envs",
                "environments must have at least one value",
            ));
        }
        check_rows("envs", &envs, e, "as in row 0")?;
        if means.len() != m {
            return Err(Error::invalid(
                "means",
                format!("{} rows for {m} environments", means.len()),
            ));
        }
        let w = means[0].len();
        if w == 0 {
            return Err(Error::invalid("means", "need at least one weight"));
        }
        check_rows("means", &means, w, "as in row 0")?;
        if vars.len() != m {
            return Err(Error::invalid(
                "vars",
                format!("{} rows for {m} environments", vars.len()),
            ));
        }
        check_rows("vars", &vars, w, "one per weight")?;
        check_vars(&vars)?;
        check_gp_size(m, e, w)?;
        floor_vars(&mut vars, config.var_floor);
        Self::build(config, envs, means, vars, 0)
    }

    /// Factorize from scratch with jitter levels starting at `start_level`.
    /// The data are already validated and floored.
    fn build(
        config: GpConfig,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
        start_level: usize,
    ) -> Result<Mapping> {
        let m = envs.len();
        let e = envs[0].len();
        let w = means[0].len();
        let env_flat: Vec<f64> = envs.iter().flatten().copied().collect();
        let prior_mean = column_means(&means, w);
        let prior_var = column_means(&vars, w);

        // K, column-major, lower triangle only (Eq. 8's K_{1:M,1:M}).
        let mut kmat = vec![0.0; m * m];
        kmat.par_chunks_mut(m).enumerate().for_each(|(j, col)| {
            let ej = &env_flat[j * e..(j + 1) * e];
            for (i, c) in col.iter_mut().enumerate().skip(j) {
                *c = kernel(config.alpha, &env_flat[i * e..(i + 1) * e], ej);
            }
        });

        for (level, &jit) in JITTER_LEVELS.iter().enumerate().skip(start_level) {
            let factors: Vec<Option<Packed>> = (0..w)
                .into_par_iter()
                .map(|n| factor_one(&kmat, m, |i| vars[i][n] + jit))
                .collect();
            if factors.iter().any(|f| f.is_none()) {
                continue;
            }
            let gps: Vec<WeightGp> = factors
                .into_par_iter()
                .enumerate()
                .map(|(n, l)| {
                    let l = l.expect("checked above");
                    let mut fy: Vec<f64> = means.iter().map(|r| r[n]).collect();
                    l.forward(&mut fy);
                    let mut f1 = vec![1.0; m];
                    l.forward(&mut f1);
                    WeightGp { l, fy, f1 }
                })
                .collect();
            let map = Mapping {
                config,
                envs,
                means,
                vars,
                env_flat,
                env_dim: e,
                weights: w,
                prior_mean,
                prior_var,
                gps,
                alpha_rows: OnceLock::new(),
                jitter_level: level,
                row_stamp: vec![next_generation(); m],
            };
            // Computed eagerly after a fit or refactorization (queries follow).
            map.alpha_rows();
            return Ok(map);
        }
        Err(Error::Numerical(format!(
            "the GP matrix K + Sigma of {m} environments is not positive definite even with \
             jitter {:e} on the diagonal; the dataset probably holds duplicated environments \
             with (near) zero variances: raise var_floor",
            JITTER_LEVELS[JITTER_LEVELS.len() - 1]
        )))
    }

    /// Forget `alpha_n` after a change; the table is recomputed by the next
    /// [`Mapping::query_mean`] or [`Mapping::query`].
    fn invalidate(&mut self) {
        self.alpha_rows = OnceLock::new();
    }

    /// The `M x W` table of `alpha_n` (Eq. 6 weights), computed on first use
    /// after a change: one back substitution per weight, in parallel.
    ///
    /// The table is computed outside any lock: concurrent first callers may
    /// each compute it (identically) and one result is kept, so calling
    /// this from inside a rayon task can neither deadlock nor re-enter.
    pub(crate) fn alpha_rows(&self) -> &[f64] {
        if let Some(a) = self.alpha_rows.get() {
            return a;
        }
        let w = self.weights;
        let m = self.len();
        let cols: Vec<Vec<f64>> = self
            .gps
            .par_iter()
            .zip(self.prior_mean.par_iter())
            .map(|(gp, &mu)| gp.alpha(mu))
            .collect();
        let mut rows = vec![0.0; m * w];
        for (n, col) in cols.iter().enumerate() {
            for (i, a) in col.iter().enumerate() {
                rows[i * w + n] = *a;
            }
        }
        let _ = self.alpha_rows.set(rows);
        self.alpha_rows.get().expect("just set")
    }

    fn check_env(&self, env: &[f64]) -> Result<()> {
        check_env(self.env_dim, env)
    }

    /// Add one environment with its weight means and variances without
    /// refactorizing (docs/math.md): each factor gets one appended row (a forward
    /// solve, `O(M^2)` per weight), the forward-solved vectors one entry
    /// (`O(M)`), and the prior mean and variance are recomputed. The weights
    /// `alpha_n` of the mean query are not refreshed here: that back
    /// substitution (`O(M^2)` per weight) runs lazily at the next
    /// [`Mapping::query_mean`] or [`Mapping::query`], so a sequence of adds
    /// (or the self-improvement loop, which only calls [`Mapping::infer`])
    /// never pays for it.
    ///
    /// If a new pivot is not positive (numerically), the whole mapping is
    /// refactored with the next jitter level (see the module docs). On error
    /// the mapping is left unchanged.
    pub fn add(&mut self, env: Vec<f64>, mean: Vec<f64>, var: Vec<f64>) -> Result<()> {
        self.check_env(&env)?;
        let m = self.len();
        let e = self.env_dim;
        let alpha = self.config.alpha;
        let knew: Vec<f64> = (0..m)
            .map(|i| kernel(alpha, &self.env_flat[i * e..(i + 1) * e], &env))
            .collect();
        self.add_rows(env, mean, var, |gp, _| {
            let mut l = knew.clone();
            gp.l.forward(&mut l);
            l
        })
    }

    /// [`Mapping::add`] for the environment of an [`Inference`] made on this
    /// mapping, reusing its forward solves `L_n^-1 k_*` as the appended rows
    /// of the factors: the add is then `O(M W)` instead of `O(M^2 W)`. The
    /// result is bit-identical to `add(inference.env().to_vec(), mean, var)`.
    /// If environments were appended since the inference, it is first brought
    /// up to date ([`Mapping::update_inference`]); if the factors changed
    /// otherwise (a truncate below its rows, a refactorization with jitter,
    /// an inference from another mapping), this falls back to
    /// [`Mapping::add`].
    pub fn add_inferred(
        &mut self,
        mut inference: Inference,
        mean: Vec<f64>,
        var: Vec<f64>,
    ) -> Result<()> {
        if !self.extends(&inference) {
            return self.add(inference.env, mean, var);
        }
        if inference.len < self.len() {
            self.update_inference(&mut inference)?;
        }
        let solves = inference.solves;
        self.add_rows(inference.env, mean, var, |_, n| solves[n].clone())
    }

    /// Validate the new row, compute each weight's appended factor row with
    /// `row(gp, n)` (`L_n^-1 k_new`), and append (or refactor with jitter).
    fn add_rows(
        &mut self,
        env: Vec<f64>,
        mean: Vec<f64>,
        mut var: Vec<f64>,
        row: impl Fn(&WeightGp, usize) -> Vec<f64> + Sync,
    ) -> Result<()> {
        self.check_env(&env)?;
        let w = self.weights;
        check_rows("mean", std::slice::from_ref(&mean), w, "one per weight")?;
        check_rows("var", std::slice::from_ref(&var), w, "one per weight")
            .and_then(|_| check_vars(std::slice::from_ref(&var)))
            .map_err(|e| match e {
                Error::Invalid { message, .. } => Error::invalid("var", message),
                other => other,
            })?;
        floor_vars(std::slice::from_mut(&mut var), self.config.var_floor);

        let jit = self.jitter();
        let rows: Vec<Option<(Vec<f64>, f64)>> = self
            .gps
            .par_iter()
            .enumerate()
            .map(|(n, gp)| {
                let l = row(gp, n);
                let a = 1.0 + var[n] + jit;
                let d2 = a - dot(&l, &l);
                pivot_ok(d2, a).then(|| (l, d2.sqrt()))
            })
            .collect();

        if rows.iter().any(|r| r.is_none()) {
            // Refactor everything with the next jitter level.
            let mut envs = self.envs.clone();
            let mut means = self.means.clone();
            let mut vars = self.vars.clone();
            envs.push(env);
            means.push(mean);
            vars.push(var);
            let fresh = Self::build(self.config, envs, means, vars, self.jitter_level + 1)?;
            *self = fresh;
            return Ok(());
        }

        self.env_flat.extend_from_slice(&env);
        self.envs.push(env);
        self.means.push(mean);
        self.vars.push(var);
        self.row_stamp.push(next_generation());
        self.prior_mean = column_means(&self.means, w);
        self.prior_var = column_means(&self.vars, w);
        let ynew = self.means.last().expect("just pushed");
        self.gps
            .par_iter_mut()
            .zip(rows.into_par_iter())
            .enumerate()
            .for_each(|(n, (gp, row))| {
                let (l, d) = row.expect("checked above");
                let fy = (ynew[n] - dot(&l, &gp.fy)) / d;
                let f1 = (1.0 - dot(&l, &gp.f1)) / d;
                gp.fy.push(fy);
                gp.f1.push(f1);
                gp.l.push_row(&l, d);
            });
        self.invalidate();
        Ok(())
    }

    /// Drop every environment after the first `m` (no-op if `m >= len()`).
    ///
    /// The leading block of a Cholesky factor is the factor of the leading
    /// block, so this only shortens the stored factors; the prior mean and
    /// variance are recomputed and `alpha_n` refreshed (one back substitution
    /// per weight, `O(m^2)`). The jitter level is kept.
    ///
    /// # Panics
    /// If `m == 0` (a mapping holds at least one environment).
    #[track_caller]
    pub fn truncate(&mut self, m: usize) {
        assert!(m >= 1, "a mapping must keep at least one environment");
        if m >= self.len() {
            return;
        }
        self.envs.truncate(m);
        self.means.truncate(m);
        self.vars.truncate(m);
        self.env_flat.truncate(m * self.env_dim);
        self.row_stamp.truncate(m);
        self.prior_mean = column_means(&self.means, self.weights);
        self.prior_var = column_means(&self.vars, self.weights);
        for gp in &mut self.gps {
            gp.l.truncate(m);
            gp.fy.truncate(m);
            gp.f1.truncate(m);
        }
        self.invalidate();
    }

    /// The kernel vector `k_*` between `env` and every stored environment.
    fn kstar(&self, env: &[f64]) -> Vec<f64> {
        kstar(self.config.alpha, &self.env_flat, self.env_dim, env)
    }

    /// Posterior means of all weights at `env` (Eq. 6):
    /// `mu_{w_n} + k_*^T (K + Sigma_n)^-1 (y_n - mu_{w_n} 1)`, from the cached
    /// `alpha_n` in `O(M E + M W)`. The first call after an
    /// [`add`](Mapping::add) or [`truncate`](Mapping::truncate) also
    /// computes `alpha_n` (`O(M^2 W)`; see [`Mapping::prepare_queries`]).
    pub fn query_mean(&self, env: &[f64]) -> Result<Vec<f64>> {
        self.check_env(env)?;
        let ks = self.kstar(env);
        Ok(mean_from(&ks, self.alpha_rows(), &self.prior_mean))
    }

    /// Posterior means (Eq. 6) and variances (Eq. 7) of all weights at `env`,
    /// exact: `var_n = k(e,e) + sigma^2_{w_n} - |L_n^-1 k_*|^2` with one
    /// forward substitution per weight (`O(M^2 W)`, parallel across weights).
    /// Variances are clamped at 0 against rounding.
    pub fn query(&self, env: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        self.check_env(env)?;
        let ks = self.kstar(env);
        let mean = mean_from(&ks, self.alpha_rows(), &self.prior_mean);
        let m = self.len();
        let var: Vec<f64> = self
            .gps
            .par_iter()
            .zip(self.prior_var.par_iter())
            .map_init(
                || vec![0.0; m],
                |work, (gp, &s2)| (1.0 + s2 - gp.l.forward_norm_sq(&ks, work)).max(0.0),
            )
            .collect();
        Ok((mean, var))
    }

    /// Exact posterior means (Eq. 6) and variances (Eq. 7) at `env` from one
    /// forward substitution per weight, kept for a following
    /// [`Mapping::add_inferred`] of the same environment (the self-improvement
    /// loop of docs/math.md queries an environment and then adds it).
    ///
    /// With `v_n = L_n^-1 k_*`: `var_n = k(e,e) + sigma^2_{w_n} - |v_n|^2`
    /// (clamped at 0) as in [`Mapping::query`], and the mean is
    /// `mu_{w_n} + v_n^T (L_n^-1 y_n - mu_{w_n} L_n^-1 1)`, which is Eq. 6
    /// (`k_*^T A_n^-1 (y_n - mu 1)` with `A_n^-1 = L_n^-T L_n^-1`) without the
    /// back-substituted `alpha_n`. It agrees with [`Mapping::query`]'s mean up
    /// to rounding (not bit for bit). `O(M^2 W)`, parallel across weights,
    /// bit-identical for any number of threads.
    pub fn infer(&self, env: &[f64]) -> Result<Inference> {
        let mut v = self.infer_many(std::slice::from_ref(&env.to_vec()))?;
        Ok(v.pop().expect("one inference"))
    }

    /// [`Mapping::infer`] for several environments at once: the factors are
    /// streamed from memory once for all of them (the triangular solves are
    /// memory-bound one at a time), so a batch of `B` costs about as much
    /// memory traffic as one inference. Each result is bit-identical to
    /// `infer` of its environment.
    pub fn infer_many(&self, envs: &[Vec<f64>]) -> Result<Vec<Inference>> {
        let mut out = self.start_inferences(envs)?;
        self.advance_inferences(&mut out, usize::MAX);
        for inf in &mut out {
            self.finish(inf);
        }
        Ok(out)
    }

    /// Unfinished inferences for `envs` that cover no environment yet (empty
    /// `mean` and `var`); [`Mapping::advance_inferences`] extends their solves
    /// and [`Mapping::update_inference`] completes them. Lets a caller spread
    /// the `O(M^2 W)` solves of a batch over several steps (the
    /// self-improvement loop overlaps them with PRO runs).
    pub fn start_inferences(&self, envs: &[Vec<f64>]) -> Result<Vec<Inference>> {
        for e in envs {
            self.check_env(e)?;
        }
        Ok(envs
            .iter()
            .map(|e| Inference {
                mean: Vec::new(),
                var: Vec::new(),
                env: e.clone(),
                solves: (0..self.weights)
                    .map(|_| Vec::with_capacity(self.len() + 64))
                    .collect(),
                sq: vec![0.0; self.weights],
                len: 0,
                stamp: 0,
            })
            .collect())
    }

    /// Extend the forward solves of a batch of inferences by up to `rows`
    /// rows of the current factors, streaming each factor row once for the
    /// whole batch (parallel across weights). Inferences that no longer match
    /// the factors (a refactorization happened) restart from row 0. `mean`
    /// and `var` are left as they are; call [`Mapping::update_inference`]
    /// before using them.
    pub fn advance_inferences(&self, infs: &mut [Inference], rows: usize) {
        for inf in infs.iter_mut() {
            if inf.len > 0 && !self.extends(inf) {
                inf.solves.iter_mut().for_each(|v| v.clear());
                inf.sq.iter_mut().for_each(|s| *s = 0.0);
                inf.len = 0;
            }
        }
        let m = self.len();
        // Group by current length (normally one group: a batch started together).
        let mut lens: Vec<usize> = infs.iter().map(|i| i.len).collect();
        lens.sort_unstable();
        lens.dedup();
        for start in lens {
            if start >= m {
                continue;
            }
            let end = start.saturating_add(rows).min(m);
            let group: Vec<usize> = (0..infs.len()).filter(|&k| infs[k].len == start).collect();
            let ks: Vec<Vec<f64>> = group.iter().map(|&k| self.kstar(&infs[k].env)).collect();
            let rhs: Vec<&[f64]> = ks.iter().map(|k| k.as_slice()).collect();
            // Per weight: move the group's solves out, extend, move back.
            let mut per: Vec<(Vec<Vec<f64>>, Vec<f64>)> = (0..self.weights)
                .map(|n| {
                    let vs = group
                        .iter()
                        .map(|&k| std::mem::take(&mut infs[k].solves[n]))
                        .collect();
                    let sq = group.iter().map(|&k| infs[k].sq[n]).collect();
                    (vs, sq)
                })
                .collect();
            self.gps
                .par_iter()
                .zip(per.par_iter_mut())
                .for_each(|(gp, (vs, sq))| gp.l.forward_extend(&rhs, vs, sq, end));
            for (n, (vs, sq)) in per.into_iter().enumerate() {
                for ((&k, v), s) in group.iter().zip(vs).zip(sq) {
                    infs[k].solves[n] = v;
                    infs[k].sq[n] = s;
                }
            }
            for &k in &group {
                infs[k].len = end;
                infs[k].stamp = self.row_stamp[end - 1];
            }
        }
    }

    /// Compute the state [`Mapping::query_mean`] needs now (the `alpha_n`
    /// back substitutions deferred by [`Mapping::add`] and
    /// [`Mapping::truncate`], `O(M^2 W)`), so that the next mean query costs
    /// only `O(M E + M W)`: call it before a real-time loop (e.g. the 1 kHz
    /// virtual guide) after changing the mapping. A no-op when up to date.
    pub fn prepare_queries(&self) {
        self.alpha_rows();
    }

    /// Whether `inf` was solved against the leading rows of the current factors.
    fn extends(&self, inf: &Inference) -> bool {
        inf.solves.len() == self.weights
            && inf.len <= self.len()
            && (inf.len == 0 || self.row_stamp[inf.len - 1] == inf.stamp)
    }

    /// Bring `inf` up to date with this mapping: if environments were appended
    /// since it was made, extend its forward solves by the new rows
    /// (`O(M)` per weight and row) and recompute the mean and variance with
    /// the current prior; if the factors changed otherwise (or `inf` comes
    /// from another mapping), infer afresh. Afterwards `inf` is bit-identical
    /// to `self.infer(inf.env())`.
    pub fn update_inference(&self, inf: &mut Inference) -> Result<()> {
        if !self.extends(inf) {
            *inf = self.infer(&inf.env)?;
            return Ok(());
        }
        let m = self.len();
        if inf.len < m {
            let ks = self.kstar(&inf.env);
            let rhs = [ks.as_slice()];
            let extend = |(gp, (v, s)): (&WeightGp, (&mut Vec<f64>, &mut f64))| {
                let mut sq = [*s];
                gp.l.forward_extend(&rhs, std::slice::from_mut(v), &mut sq, m);
                *s = sq[0];
            };
            if (m - inf.len) * m * self.weights > 1 << 16 {
                self.gps
                    .par_iter()
                    .zip(inf.solves.par_iter_mut().zip(inf.sq.par_iter_mut()))
                    .for_each(extend);
            } else {
                self.gps
                    .iter()
                    .zip(inf.solves.iter_mut().zip(inf.sq.iter_mut()))
                    .for_each(extend);
            }
            inf.len = m;
            inf.stamp = self.row_stamp[m - 1];
        }
        self.finish(inf);
        Ok(())
    }

    /// Mean and variance of an inference from its solves and the current prior.
    fn finish(&self, inf: &mut Inference) {
        inf.mean.clear();
        inf.var.clear();
        for (n, gp) in self.gps.iter().enumerate() {
            let (mu, s2) = (self.prior_mean[n], self.prior_var[n]);
            let mut acc = 0.0;
            for ((vi, fy), f1) in inf.solves[n].iter().zip(&gp.fy).zip(&gp.f1) {
                acc += vi * (fy - mu * f1);
            }
            inf.mean.push(mu + acc);
            inf.var.push((1.0 + s2 - inf.sq[n]).max(0.0));
        }
    }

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

/// Check a query environment: `env_dim` values, all finite.
pub(crate) fn check_env(env_dim: usize, env: &[f64]) -> Result<()> {
    if env.len() != env_dim {
        return Err(Error::invalid(
            "env",
            format!(
                "environment has {} values, the mapping expects {env_dim}",
                env.len()
            ),
        ));
    }
    if let Some(j) = env.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "env",
            format!("value {} at index {j} is not finite", env[j]),
        ));
    }
    if let Some(j) = env
        .iter()
        .position(|v| v.abs() > crate::limits::MAX_ABS_VALUE)
    {
        return Err(Error::invalid(
            "env",
            format!(
                "value {:e} at index {j} is too large (at most {:e}, proguide::limits::MAX_ABS_VALUE)",
                env[j],
                crate::limits::MAX_ABS_VALUE
            ),
        ));
    }
    Ok(())
}

dispatch_wide! {
    /// `k_*` for `env` against `M x E` row-major environments (compiled for
    /// AVX2 where available: the same operations per element, bit-identical).
    pub(crate) fn kstar(alpha: f64, env_flat: &[f64], e: usize, env: &[f64]) -> Vec<f64> = kstar_body;
    features: ["avx2"]
}

#[inline(always)]
fn kstar_body(alpha: f64, env_flat: &[f64], e: usize, env: &[f64]) -> Vec<f64> {
    env_flat
        .chunks_exact(e)
        .map(|row| kernel(alpha, row, env))
        .collect()
}

dispatch_wide! {
    /// `mu_n + sum_m k_m alpha_n[m]` for all `n`, one pass over the `M x W`
    /// table (compiled for AVX2 where available: the same operations in the
    /// same order per weight, no fused multiply-add, bit-identical).
    pub(crate) fn mean_from(ks: &[f64], alpha_rows: &[f64], prior_mean: &[f64]) -> Vec<f64> = mean_from_body;
    features: ["avx2"]
}

#[inline(always)]
fn mean_from_body(ks: &[f64], alpha_rows: &[f64], prior_mean: &[f64]) -> Vec<f64> {
    let w = prior_mean.len();
    let mut acc = vec![0.0; w];
    for (k, row) in ks.iter().zip(alpha_rows.chunks_exact(w)) {
        for (a, r) in acc.iter_mut().zip(row) {
            *a += k * r;
        }
    }
    acc.iter().zip(prior_mean).map(|(a, mu)| mu + a).collect()
}

/// Cholesky factor of `K + diag(noise)` (lower triangle of `kmat`, column
/// major), or `None` if a pivot is numerically non-positive. Sequential.
fn factor_one(kmat: &[f64], m: usize, noise: impl Fn(usize) -> f64) -> Option<Packed> {
    let mut a = Mat::<f64>::from_fn(m, m, |i, j| {
        if i > j {
            kmat[j * m + i]
        } else if i == j {
            kmat[j * m + i] + noise(i)
        } else {
            0.0
        }
    });
    let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(
        m,
        Par::Seq,
        Default::default(),
    ));
    let stack = MemStack::new(&mut mem);
    cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    )
    .ok()?;
    let l = Packed::from_col_major_lower(m, |j| a.col_as_slice(j));
    for i in 0..m {
        let d = l.diag(i);
        if !pivot_ok(d * d, kmat[i * m + i] + noise(i)) {
            return None;
        }
    }
    Some(l)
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
