//! Choosing the kernel parameter `alpha` from the data (paper §6, future
//! work; docs/math.md, "Choosing alpha").
//!
//! The paper sets `alpha` of `k(e_i, e_j) = exp(-alpha |e_i - e_j|^2)` by
//! hand ("trying a few different powers of 10": `1e-3` for the particle, `1`
//! for the arm). Here it is chosen by the GP's closed-form **leave-one-out
//! (LOO) predictive log-likelihood** of the stored weight means (Rasmussen and
//! Williams 2006, §5.4.2), summed over the `W` weights (their GPs share
//! `alpha`), maximized over a logarithmic grid that is refined around its
//! best point.
//!
//! # The LOO predictive density (per weight)
//! With `A = K + Sigma + j I` (`Sigma` the floored stored variances of the
//! weight, Eq. 9; `j` the jitter the mapping would use, normally 0), the
//! stored means `y` centred on their average `ybar`, `y' = y - ybar`,
//! `c = A^-1 y'`, `d = A^-1 1` and `z = diag(A^-1)`:
//!
//! - `var_-i = 1 / z_i`: the predictive variance of entry `i` from the
//!   others, `k(e_i, e_i) + sigma^2_i + j - k_i^T A_-i^-1 k_i`, with the
//!   left-out entry's **own** stored variance as its noise (the noise of that
//!   observation is known);
//! - `mu_-i = y_i - r_i`, `r_i = (c_i + y'_i d_i / (M - 1)) / z_i`: the
//!   posterior mean (Eq. 6) of a mapping refitted on the other `M - 1`
//!   entries, **with its prior mean recomputed as their average**
//!   `(M ybar - y_i) / (M - 1)`, as [`super::Mapping::fit`] would. (For a
//!   constant prior mean `m`, `mu_-i(m) = y_i - [A^-1 (y - m 1)]_i / z_i`;
//!   with `m` the others' average this is the formula above. The centring
//!   keeps `c` free of the cancellation in `A^-1 y - m A^-1 1`.)
//! - with the predictive variances scaled by `s^2` (the GP of covariance
//!   `s^2 A`: the means are unchanged), `log p_i = -1/2 ln(2 pi s^2) +
//!   1/2 ln z_i - r_i^2 z_i / (2 s^2)`. Summed over `i`, the maximum over
//!   `s^2` is at `s^2 = (1/M) sum_i r_i^2 z_i`, where it is
//!   `-M/2 (ln(2 pi) + 1 + ln s^2) + 1/2 sum_i ln z_i` (Rasmussen and
//!   Williams §5.4.2: the signal variance of the LOO objective has a closed
//!   form). The kernel of Eq. 7 has amplitude 1 and the stored variances are
//!   tiny (the loop caps them at the inferred ones), so with `s^2 = 1` the
//!   predictive variances are often 10^7 times too small for the residuals
//!   and the score would reward a large `alpha` only for its larger
//!   variances; the profiled score rates how well `alpha` predicts the means
//!   relative to how it spreads its uncertainty over the entries. A weight
//!   whose means are all equal (`s^2 = 0`) scores 0.
//!
//! The score of `alpha` is the sum over the weights `n` of their profiled
//! LOO log-likelihoods. One Cholesky `A = L L^T` per weight and candidate
//! (`M^3 / 3`), then `L^-1` by a triangular inverse (`M^3 / 3`), whose
//! squared column norms are `z`; `c` and `d` are two products with `L^-1`
//! and its transpose (`O(M^2)`). No other inverse is formed.
//!
//! # Numerics
//! A factorization that fails raises the jitter exactly as the mapping's fit
//! does (`1e-10 * 10^k` up to `1e-4`, one level for all weights), so each
//! candidate is scored with the matrix the mapping would use. In exact
//! arithmetic `var_-i >= sigma^2_i + j`; a candidate for which some computed
//! `var_-i` falls below half of that (the factor is too ill-conditioned for
//! `diag(A^-1)` to be trusted: typically a tiny `alpha` with tiny noise) or
//! is not finite is rejected (`-inf`), as is one that no jitter level
//! rescues.
//!
//! # The grid
//! Candidates lie on the lattice `alpha = 10^(k / 16)`.
//! 1. A **coarse scan** over whole decades `10^lo .. 10^hi`, derived from
//!    the environments' spread: `lo = floor(log10(0.01 / d2_max))` (the
//!    kernel is above 0.99 between any two environments: an almost constant
//!    function) and `hi = ceil(log10(10 / d2_nn))` (below `e^-10` between an
//!    environment and its nearest neighbour: every left-out mean is the
//!    prior's), `d2_max` the largest squared distance between two
//!    environments and `d2_nn` the median squared distance of an environment
//!    to its nearest (distinct) neighbour. While the best decade is an end
//!    of the scan, the scan extends by one decade that way (at most 3 times).
//!    With more than [`AlphaGrid::coarse_max_entries`] entries (default 500)
//!    the coarse scan scores an evenly spaced subsample of that many entries
//!    (each decade then costs `(500 / M)^3` of a full evaluation; the scan
//!    only has to find the right decade, and the refinement below, on all
//!    entries, walks away from it when the subsample was wrong).
//! 2. **Refinement on all entries**: a hill climb in steps of a quarter
//!    decade from the best decade (evaluate both neighbours, move while one
//!    is better), then the same in steps of 1/16 decade
//!    ([`AlphaGrid::refine_levels`] = 2). The result is within a factor
//!    `10^(1/32) = 1.075` of the best lattice point of its neighbourhood.
//!
//! The loop's re-choices ([`KernelTracker`]) skip the coarse scan and only
//! climb from the current `alpha`.
//!
//! # Cost (measured in BENCHMARKS.md, "Kernel selection")
//! One evaluation is `W` Cholesky factorizations and triangular inverses of
//! `M x M` matrices, `2 M^3 / 3` flops each, parallel over the weights
//! (rayon); memory two `M x M` matrices per thread (64 MB at `M = 2000`).
//!
//! # Determinism
//! Per weight the work is sequential with a fixed order; the weights' scores
//! are summed in weight order: the same data give the same choice whatever
//! the number of threads.

use super::{
    check_gp_size, check_rows, check_vars, floor_vars, kernel, pivot_ok, GpConfig, ModalMapping,
    Mode, JITTER_LEVELS,
};
use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::triangular_inverse::invert_lower_triangular;
use faer::{Mat, Par};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// Lattice points per decade (`alpha = 10^(k / LATTICE)`).
const LATTICE: i64 = 16;
/// Extra decades the coarse scan may add at either end.
const MAX_EXTEND: i64 = 3;
/// Decades the lattice may reach at most (`10^-30 .. 10^30`).
const MAX_DECADE: i64 = 30;
/// Environments used for the spread statistics at most (an evenly spaced
/// subsample above it).
const SPREAD_MAX_ENTRIES: usize = 2000;

/// How the kernel parameter `alpha` is set: a fixed value or chosen from the
/// data. Written as a number or the string `"auto"` in JSON and TOML, and on
/// the command line (`--alpha 1e-3`, `--alpha auto`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlphaSetting {
    /// `alpha` as given (`> 0`, finite).
    Fixed(f64),
    /// Chosen by leave-one-out ([`select_alpha`]; in the loop,
    /// [`KernelTracker`]).
    Auto,
}

impl AlphaSetting {
    /// Parse `"auto"` or a positive finite number; errors name the field `alpha`.
    pub fn parse(s: &str) -> Result<AlphaSetting> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(AlphaSetting::Auto);
        }
        match t.parse::<f64>() {
            Ok(a) => AlphaSetting::Fixed(a).validated(),
            Err(_) => Err(Error::invalid(
                "alpha",
                format!("expected a positive number or \"auto\", got {s:?}"),
            )),
        }
    }

    /// Check a fixed value: positive and finite.
    pub fn validated(self) -> Result<AlphaSetting> {
        if let AlphaSetting::Fixed(a) = self {
            if !(a.is_finite() && a > 0.0) {
                return Err(Error::invalid(
                    "alpha",
                    format!(
                        "kernel parameter must be a positive finite number or \"auto\", got {a}"
                    ),
                ));
            }
        }
        Ok(self)
    }

    /// The fixed value, if any.
    pub fn fixed(&self) -> Option<f64> {
        match self {
            AlphaSetting::Fixed(a) => Some(*a),
            AlphaSetting::Auto => None,
        }
    }

    /// The GP's `alpha` and the automatic choice's settings: `(a, None)` for
    /// `Fixed(a)`, `(default, Some(KernelSelection::default()))` for `Auto`
    /// (`default` is then only used by modes too small to choose for, see
    /// [`KernelTracker`]).
    pub fn split(self, default: f64) -> (f64, Option<KernelSelection>) {
        match self {
            AlphaSetting::Fixed(a) => (a, None),
            AlphaSetting::Auto => (default, Some(KernelSelection::default())),
        }
    }
}

impl std::fmt::Display for AlphaSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AlphaSetting::Fixed(a) => write!(f, "{a}"),
            AlphaSetting::Auto => f.write_str("auto"),
        }
    }
}

impl std::str::FromStr for AlphaSetting {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        AlphaSetting::parse(s)
    }
}

impl Serialize for AlphaSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            AlphaSetting::Fixed(a) => s.serialize_f64(*a),
            AlphaSetting::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for AlphaSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = AlphaSetting;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a positive number or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<Self::Value, E> {
                AlphaSetting::Fixed(v)
                    .validated()
                    .map_err(|e| E::custom(message_of(e)))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<Self::Value, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Self::Value, E> {
                self.visit_f64(v as f64)
            }
            fn visit_str<E: serde::de::Error>(
                self,
                v: &str,
            ) -> std::result::Result<Self::Value, E> {
                if v == "auto" {
                    Ok(AlphaSetting::Auto)
                } else {
                    Err(E::custom(format!(
                        "alpha: expected a positive number or \"auto\", got {v:?}"
                    )))
                }
            }
        }
        d.deserialize_any(V)
    }
}

fn message_of(e: Error) -> String {
    match e {
        Error::Invalid { field, message } => format!("{field}: {message}"),
        other => other.to_string(),
    }
}

/// The candidate grid of [`select_alpha`] (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlphaGrid {
    /// The coarse scan's decades `[lo, hi]` (`alpha = 10^lo .. 10^hi`);
    /// `None` (the default): derived from the environments' spread.
    pub decades: Option<[i32; 2]>,
    /// Refinement levels after the coarse scan, each a hill climb with a
    /// quarter of the previous step (default 2: quarter decades, then
    /// sixteenths; at most 2).
    pub refine_levels: u32,
    /// Entries the coarse scan scores at most: above it, an evenly spaced
    /// subsample of this many (default 500, at least 2).
    pub coarse_max_entries: usize,
}

impl Default for AlphaGrid {
    fn default() -> Self {
        AlphaGrid {
            decades: None,
            refine_levels: 2,
            coarse_max_entries: 500,
        }
    }
}

impl AlphaGrid {
    /// Check the fields (errors name them).
    pub fn validate(&self) -> Result<()> {
        if self.refine_levels > 2 {
            return Err(Error::invalid(
                "grid.refine_levels",
                format!(
                    "at most 2 (steps of 1/4 and 1/16 decade), got {}",
                    self.refine_levels
                ),
            ));
        }
        if self.coarse_max_entries < 2 {
            return Err(Error::invalid(
                "grid.coarse_max_entries",
                format!("at least 2, got {}", self.coarse_max_entries),
            ));
        }
        if let Some([lo, hi]) = self.decades {
            let max = MAX_DECADE as i32;
            if lo > hi || lo < -max || hi > max {
                return Err(Error::invalid(
                    "grid.decades",
                    format!("need lo <= hi within [-{max}, {max}], got [{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

/// Settings of the automatic choice of `alpha` in the self-improvement loop
/// ([`KernelTracker`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KernelSelection {
    /// Re-choose a mode's `alpha` after this many entries were added to (or
    /// replaced in) that mode since its last choice (default 200; 0: choose
    /// only at the start).
    pub every: usize,
    /// Fewest entries a mode needs for a choice (default 10); smaller modes
    /// keep the `alpha` they were created with.
    pub min_entries: usize,
    /// The candidate grid.
    pub grid: AlphaGrid,
}

/// Default of [`KernelSelection::every`].
pub const DEFAULT_RECHOOSE_EVERY: usize = 200;

impl Default for KernelSelection {
    fn default() -> Self {
        KernelSelection {
            every: DEFAULT_RECHOOSE_EVERY,
            min_entries: 10,
            grid: AlphaGrid::default(),
        }
    }
}

impl KernelSelection {
    /// Check the fields: `min_entries >= 2` and the grid.
    pub fn validate(&self) -> Result<()> {
        if self.min_entries < 2 {
            return Err(Error::invalid(
                "min_entries",
                format!(
                    "leave-one-out needs at least 2 entries, got {}",
                    self.min_entries
                ),
            ));
        }
        self.grid.validate()
    }
}

/// The result of [`select_alpha`] / [`refine_alpha`].
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The chosen `alpha`.
    pub alpha: f64,
    /// Its LOO log-likelihood, summed over entries and weights.
    pub loo_log_likelihood: f64,
    /// Every candidate scored on all entries, in evaluation order:
    /// `(alpha, LOO log-likelihood)`, `-inf` for a rejected candidate.
    pub tried: Vec<(f64, f64)>,
    /// The coarse scan's candidates when it scored a subsample (empty when
    /// it scored all entries: they are then in `tried`).
    pub coarse: Vec<(f64, f64)>,
    /// Entries the coarse scan scored (`M` unless subsampled; 0 for
    /// [`refine_alpha`], which has no coarse scan).
    pub coarse_entries: usize,
}

/// LOO predictions of every stored entry ([`loo_predictions`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LooPredictions {
    /// The score: the LOO log-likelihood with each weight's variance scale
    /// profiled out, summed over the weights.
    pub log_likelihood: f64,
    /// `mu_-i` per entry and weight (`M x W`).
    pub mean: Vec<Vec<f64>>,
    /// `var_-i` per entry and weight (`M x W`), the left-out entry's own
    /// noise included (as the refitted mapping predicts it, before `scale`).
    pub var: Vec<Vec<f64>>,
    /// Per weight, the variance scale `s^2_n = (1/M) sum_i r_i^2 / var_-i`
    /// that the score profiles out (0 for a weight whose means are all equal).
    pub scale: Vec<f64>,
    /// The jitter added to the diagonals (0 normally).
    pub jitter: f64,
}

/// Validated, floored data of a selection (columns per weight).
struct Data {
    m: usize,
    e: usize,
    env_flat: Vec<f64>,
    /// `y_n` per weight.
    y: Vec<Vec<f64>>,
    /// floored `sigma^2_n` per weight.
    s: Vec<Vec<f64>>,
}

impl Data {
    fn new(
        envs: &[Vec<f64>],
        means: &[Vec<f64>],
        vars: &[Vec<f64>],
        var_floor: f64,
    ) -> Result<Data> {
        GpConfig {
            alpha: 1.0,
            var_floor,
        }
        .validate()?;
        let m = envs.len();
        if m < 2 {
            return Err(Error::invalid(
                "envs",
                format!("leave-one-out needs at least 2 environments, got {m}"),
            ));
        }
        let e = envs[0].len();
        if e == 0 {
            return Err(Error::invalid(
                "envs",
                "environments must have at least one value",
            ));
        }
        check_rows("envs", envs, e, "as in row 0")?;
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
        check_rows("means", means, w, "as in row 0")?;
        if vars.len() != m {
            return Err(Error::invalid(
                "vars",
                format!("{} rows for {m} environments", vars.len()),
            ));
        }
        check_rows("vars", vars, w, "one per weight")?;
        check_vars(vars)?;
        check_gp_size(m, e, w)?;
        let mut v = vars.to_vec();
        floor_vars(&mut v, var_floor);
        Ok(Data {
            m,
            e,
            env_flat: envs.iter().flatten().copied().collect(),
            y: (0..w)
                .map(|n| means.iter().map(|r| r[n]).collect())
                .collect(),
            s: (0..w).map(|n| v.iter().map(|r| r[n]).collect()).collect(),
        })
    }

    fn env(&self, i: usize) -> &[f64] {
        &self.env_flat[i * self.e..(i + 1) * self.e]
    }

    /// The entries at `idx`, in that order.
    fn subset(&self, idx: &[usize]) -> Data {
        Data {
            m: idx.len(),
            e: self.e,
            env_flat: idx.iter().flat_map(|&i| self.env(i).to_vec()).collect(),
            y: self
                .y
                .iter()
                .map(|c| idx.iter().map(|&i| c[i]).collect())
                .collect(),
            s: self
                .s
                .iter()
                .map(|c| idx.iter().map(|&i| c[i]).collect())
                .collect(),
        }
    }

    /// `K` for `alpha`, column-major, lower triangle (as the mapping's fit).
    fn kmat(&self, alpha: f64) -> Vec<f64> {
        let (m, e) = (self.m, self.e);
        let mut k = vec![0.0; m * m];
        k.par_chunks_mut(m).enumerate().for_each(|(j, col)| {
            let ej = &self.env_flat[j * e..(j + 1) * e];
            for (i, c) in col.iter_mut().enumerate().skip(j) {
                *c = kernel(alpha, &self.env_flat[i * e..(i + 1) * e], ej);
            }
        });
        k
    }
}

/// `M` evenly spaced indices out of `m` (all when `m <= n`).
fn spread_indices(m: usize, n: usize) -> Vec<usize> {
    if m <= n {
        (0..m).collect()
    } else {
        (0..n).map(|j| j * m / n).collect()
    }
}

/// One weight's LOO: `None` if the factorization fails at this jitter
/// (`Err(())`: the candidate is numerically unreliable).
type WeightLoo = std::result::Result<Option<(f64, Option<Prediction>)>, ()>;

/// One weight's LOO means, variances (unscaled) and the scale `s^2`.
type Prediction = (Vec<f64>, Vec<f64>, f64);

fn loo_weight(kmat: &[f64], m: usize, y: &[f64], s: &[f64], jit: f64, predict: bool) -> WeightLoo {
    let diag = |i: usize| kmat[i * m + i] + s[i] + jit;
    let mut a = Mat::<f64>::from_fn(m, m, |i, j| {
        if i > j {
            kmat[j * m + i]
        } else if i == j {
            diag(i)
        } else {
            0.0
        }
    });
    let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(
        m,
        Par::Seq,
        Default::default(),
    ));
    if cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .is_err()
    {
        return Ok(None);
    }
    for i in 0..m {
        let d = a[(i, i)];
        if !pivot_ok(d * d, diag(i)) {
            return Ok(None);
        }
    }
    // L^-1 (lower triangle; the strict upper stays 0).
    let mut li = Mat::<f64>::zeros(m, m);
    invert_lower_triangular(li.as_mut(), a.as_ref(), Par::Seq);
    drop(a);
    let ybar = y.iter().sum::<f64>() / m as f64;
    let yc: Vec<f64> = y.iter().map(|v| v - ybar).collect();
    // u = L^-1 y', v = L^-1 1 (column sweeps).
    let mut u = vec![0.0; m];
    let mut v = vec![0.0; m];
    for j in 0..m {
        let col = &li.col_as_slice(j)[j..];
        let (yj, uj) = (yc[j], 1.0);
        for ((ui, vi), l) in u[j..].iter_mut().zip(&mut v[j..]).zip(col) {
            *ui += l * yj;
            *vi += l * uj;
        }
    }
    // c = L^-T u, d = L^-T v, z = squared column norms of L^-1.
    let (mut sum_lz, mut sum_q) = (0.0, 0.0);
    let mut pred = predict.then(|| (Vec::with_capacity(m), Vec::with_capacity(m)));
    let scale = 1.0 / (m as f64 - 1.0);
    for j in 0..m {
        let col = &li.col_as_slice(j)[j..];
        let (mut c, mut d, mut z) = (0.0, 0.0, 0.0);
        for ((l, ui), vi) in col.iter().zip(&u[j..]).zip(&v[j..]) {
            c += l * ui;
            d += l * vi;
            z += l * l;
        }
        let var = 1.0 / z;
        if !(var.is_finite() && z > 0.0 && var >= 0.5 * (s[j] + jit)) {
            return Err(());
        }
        let r = (c + yc[j] * d * scale) / z;
        sum_lz += z.ln();
        sum_q += r * r * z;
        if let Some((mu, vv)) = pred.as_mut() {
            mu.push(y[j] - r);
            vv.push(var);
        }
    }
    // The scale s^2 of the predictive variances that maximizes the LOO
    // log-likelihood, in closed form (module docs); a weight whose means are
    // all equal (every residual exactly 0) says nothing about alpha.
    let mf = m as f64;
    let s2 = sum_q / mf;
    let ll = if s2 > 0.0 {
        -0.5 * mf * ((2.0 * std::f64::consts::PI).ln() + 1.0 + s2.ln()) + 0.5 * sum_lz
    } else {
        0.0
    };
    if !ll.is_finite() {
        return Err(());
    }
    Ok(Some((ll, pred.map(|(mu, v)| (mu, v, s2)))))
}

/// Score `alpha` on `data`: `Some((log-likelihood, predictions, jitter))`,
/// `None` when rejected (see the module docs).
#[allow(clippy::type_complexity)]
fn score(data: &Data, alpha: f64, predict: bool) -> Option<(f64, Vec<Option<Prediction>>, f64)> {
    let m = data.m;
    let kmat = data.kmat(alpha);
    for &jit in JITTER_LEVELS.iter() {
        let per: Vec<WeightLoo> = data
            .y
            .par_iter()
            .zip(data.s.par_iter())
            .map(|(y, s)| loo_weight(&kmat, m, y, s, jit, predict))
            .collect();
        if per.iter().any(|p| p.is_err()) {
            return None;
        }
        if per.iter().any(|p| matches!(p, Ok(None))) {
            continue;
        }
        let mut total = 0.0;
        let mut preds = Vec::with_capacity(per.len());
        for p in per {
            let (ll, pr) = p.expect("checked").expect("checked");
            total += ll;
            preds.push(pr);
        }
        return Some((total, preds, jit));
    }
    None
}

/// The LOO log-likelihood of the stored means for one `alpha`, summed over
/// entries and weights (see the [module docs](self)): `-inf` when the
/// candidate is rejected as numerically unreliable or no jitter level makes
/// `K + Sigma` positive definite. Validation as [`super::Mapping::fit`], plus
/// `M >= 2`; `vars` are floored at `var_floor` first.
pub fn loo_log_likelihood(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    alpha: f64,
    var_floor: f64,
) -> Result<f64> {
    GpConfig { alpha, var_floor }.validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    Ok(score(&data, alpha, false).map_or(f64::NEG_INFINITY, |s| s.0))
}

/// The LOO predictive means and variances of every entry and weight for one
/// `alpha` (what [`loo_log_likelihood`] scores). Errors with
/// [`Error::Numerical`] when the candidate is rejected.
pub fn loo_predictions(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    alpha: f64,
    var_floor: f64,
) -> Result<LooPredictions> {
    GpConfig { alpha, var_floor }.validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    let (ll, preds, jitter) = score(&data, alpha, true).ok_or_else(|| {
        Error::Numerical(format!(
            "leave-one-out at alpha = {alpha:e}: K + Sigma is too ill-conditioned for diag(A^-1) \
             (or not positive definite with any jitter)"
        ))
    })?;
    let m = data.m;
    let w = preds.len();
    let mut mean = vec![vec![0.0; w]; m];
    let mut var = vec![vec![0.0; w]; m];
    let mut scale = vec![0.0; w];
    for (n, p) in preds.into_iter().enumerate() {
        let (mu, v, s2) = p.expect("predictions requested");
        scale[n] = s2;
        for i in 0..m {
            mean[i][n] = mu[i];
            var[i][n] = v[i];
        }
    }
    Ok(LooPredictions {
        log_likelihood: ll,
        mean,
        var,
        scale,
        jitter,
    })
}

/// `10^(k / LATTICE)`.
fn lattice_alpha(k: i64) -> f64 {
    10f64.powf(k as f64 / LATTICE as f64)
}

/// The nearest lattice index of `alpha`.
fn lattice_index(alpha: f64) -> i64 {
    (alpha.log10() * LATTICE as f64).round() as i64
}

/// The coarse decades from the environments' spread (module docs).
fn spread_decades(data: &Data) -> [i64; 2] {
    let idx = spread_indices(data.m, SPREAD_MAX_ENTRIES);
    let n = idx.len();
    let mut d2_max = 0.0f64;
    let mut nn = vec![f64::INFINITY; n];
    for a in 0..n {
        for b in a + 1..n {
            let d2: f64 = data
                .env(idx[a])
                .iter()
                .zip(data.env(idx[b]))
                .map(|(x, y)| (x - y) * (x - y))
                .sum();
            d2_max = d2_max.max(d2);
            if d2 > 0.0 {
                nn[a] = nn[a].min(d2);
                nn[b] = nn[b].min(d2);
            }
        }
    }
    if !(d2_max > 0.0 && d2_max.is_finite()) {
        return [-2, 2];
    }
    let mut finite: Vec<f64> = nn.into_iter().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let d2_nn = finite[finite.len() / 2];
    let lo = (0.01 / d2_max).log10().floor() as i64;
    let hi = (10.0 / d2_nn).log10().ceil() as i64;
    let clamp = |v: i64| v.clamp(-MAX_DECADE, MAX_DECADE);
    [clamp(lo), clamp(hi.max(lo))]
}

/// Scores by lattice index, evaluated on demand (all on one dataset).
struct Scores<'a> {
    data: &'a Data,
    cache: BTreeMap<i64, f64>,
    tried: Vec<(f64, f64)>,
    bounds: [i64; 2],
}

impl<'a> Scores<'a> {
    fn new(data: &'a Data, bounds: [i64; 2]) -> Self {
        Scores {
            data,
            cache: BTreeMap::new(),
            tried: Vec::new(),
            bounds,
        }
    }

    fn get(&mut self, k: i64) -> f64 {
        if let Some(v) = self.cache.get(&k) {
            return *v;
        }
        let a = lattice_alpha(k);
        let v = score(self.data, a, false).map_or(f64::NEG_INFINITY, |s| s.0);
        self.cache.insert(k, v);
        self.tried.push((a, v));
        v
    }

    /// Hill climb in steps of `step` lattice units from `k`: score both
    /// neighbours, move to the better one if it beats `k`, then keep moving
    /// that way while the score improves. Returns the last point.
    fn climb(&mut self, mut k: i64, step: i64) -> i64 {
        let mut best = self.get(k);
        let inside = |j: i64, b: [i64; 2]| j >= b[0] && j <= b[1];
        let mut dir = 0i64;
        let mut top = best;
        for d in [1i64, -1] {
            let j = k + d * step;
            if inside(j, self.bounds) {
                let v = self.get(j);
                if v > top {
                    top = v;
                    dir = d;
                }
            }
        }
        if dir == 0 {
            return k;
        }
        k += dir * step;
        best = top;
        loop {
            let j = k + dir * step;
            if !inside(j, self.bounds) {
                return k;
            }
            let v = self.get(j);
            if v > best {
                best = v;
                k = j;
            } else {
                return k;
            }
        }
    }
}

/// Steps (lattice units) of the refinement levels.
fn refine_steps(levels: u32) -> Vec<i64> {
    [LATTICE / 4, 1].into_iter().take(levels as usize).collect()
}

/// Choose `alpha` for the GPs of `envs` (`M x E`), `means` and `vars`
/// (`M x W`; variances floored at `var_floor`) by the LOO log-likelihood of
/// the stored means over the grid `grid` (see the [module docs](self)).
/// Validation as [`super::Mapping::fit`], plus `M >= 2`; errors with
/// [`Error::Numerical`] if every candidate is rejected.
pub fn select_alpha(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    var_floor: f64,
    grid: &AlphaGrid,
) -> Result<Selection> {
    grid.validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    let [lo, hi] = match grid.decades {
        Some([lo, hi]) => [lo as i64, hi as i64],
        None => spread_decades(&data),
    };
    let bounds = [
        ((lo - MAX_EXTEND).max(-MAX_DECADE)) * LATTICE,
        ((hi + MAX_EXTEND).min(MAX_DECADE)) * LATTICE,
    ];
    // The coarse scan, on a subsample above coarse_max_entries.
    let sub = (data.m > grid.coarse_max_entries)
        .then(|| data.subset(&spread_indices(data.m, grid.coarse_max_entries)));
    let coarse_data = sub.as_ref().unwrap_or(&data);
    let mut coarse = Scores::new(coarse_data, bounds);
    let (mut a, mut b) = (lo, hi);
    for dec in a..=b {
        coarse.get(dec * LATTICE);
    }
    let best_of = |s: &Scores<'_>, a: i64, b: i64| -> (i64, f64) {
        (a..=b)
            .map(|d| (d, s.cache[&(d * LATTICE)]))
            .fold(
                (a, f64::NEG_INFINITY),
                |acc, x| if x.1 > acc.1 { x } else { acc },
            )
    };
    let mut ext = 0;
    loop {
        let (d, v) = best_of(&coarse, a, b);
        if v == f64::NEG_INFINITY || ext >= MAX_EXTEND {
            break;
        }
        if d == a && a > -MAX_DECADE {
            a -= 1;
            coarse.get(a * LATTICE);
        } else if d == b && b < MAX_DECADE {
            b += 1;
            coarse.get(b * LATTICE);
        } else {
            break;
        }
        ext += 1;
    }
    let (d0, v0) = best_of(&coarse, a, b);
    if v0 == f64::NEG_INFINITY && sub.is_none() {
        return Err(no_candidate(&coarse.tried));
    }
    let coarse_entries = coarse_data.m;
    let (coarse_tried, coarse_cache) = (coarse.tried, coarse.cache);
    let mut full = Scores::new(&data, bounds);
    if sub.is_none() {
        full.cache = coarse_cache;
        full.tried = coarse_tried.clone();
    }
    let mut k = d0 * LATTICE;
    for step in refine_steps(grid.refine_levels) {
        k = full.climb(k, step);
    }
    finish(
        full,
        k,
        if sub.is_some() {
            coarse_tried
        } else {
            Vec::new()
        },
        coarse_entries,
    )
}

/// Re-choose `alpha` near `from` (the loop's re-choice): the refinement
/// climbs of [`select_alpha`] on all entries, starting at the lattice point
/// nearest `from`, within the decades of the environments' spread extended
/// by 3 (or `grid.decades`, extended likewise, and always including `from`).
pub fn refine_alpha(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    var_floor: f64,
    grid: &AlphaGrid,
    from: f64,
) -> Result<Selection> {
    grid.validate()?;
    GpConfig {
        alpha: from,
        var_floor,
    }
    .validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    let [lo, hi] = match grid.decades {
        Some([lo, hi]) => [lo as i64, hi as i64],
        None => spread_decades(&data),
    };
    let start = lattice_index(from).clamp(-MAX_DECADE * LATTICE, MAX_DECADE * LATTICE);
    let bounds = [
        ((lo - MAX_EXTEND).max(-MAX_DECADE) * LATTICE).min(start),
        ((hi + MAX_EXTEND).min(MAX_DECADE) * LATTICE).max(start),
    ];
    let mut full = Scores::new(&data, bounds);
    let mut k = start;
    let steps = match grid.refine_levels {
        0 => vec![LATTICE],
        l => refine_steps(l),
    };
    for step in steps {
        k = full.climb(k, step);
    }
    finish(full, k, Vec::new(), 0)
}

fn no_candidate(tried: &[(f64, f64)]) -> Error {
    Error::Numerical(format!(
        "kernel selection: every candidate alpha ({}) was rejected: K + Sigma is not positive \
         definite with any jitter or too ill-conditioned for leave-one-out; raise var_floor",
        tried
            .iter()
            .map(|(a, _)| format!("{a:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

fn finish(
    mut s: Scores<'_>,
    k: i64,
    coarse: Vec<(f64, f64)>,
    coarse_entries: usize,
) -> Result<Selection> {
    let v = s.get(k);
    if v == f64::NEG_INFINITY {
        return Err(no_candidate(&s.tried));
    }
    Ok(Selection {
        alpha: lattice_alpha(k),
        loo_log_likelihood: v,
        tried: s.tried,
        coarse,
        coarse_entries,
    })
}

/// The self-improvement loop's initial mapping: [`ModalMapping::fit`] with
/// `config` when `auto` is `None`, else [`KernelTracker::fit`] (each mode's
/// `alpha` chosen from its entries) and the tracker for the loop's re-choices.
pub fn fit_modal(
    auto: Option<&KernelSelection>,
    config: GpConfig,
    obstacles: Vec<String>,
    envs: Vec<Vec<f64>>,
    means: Vec<Vec<f64>>,
    vars: Vec<Vec<f64>>,
    modes: Vec<Mode>,
) -> Result<(ModalMapping, Option<KernelTracker>)> {
    match auto {
        None => Ok((
            ModalMapping::fit(config, obstacles, envs, means, vars, modes)?,
            None,
        )),
        Some(s) => {
            let (m, t) = KernelTracker::fit(s, config, obstacles, envs, means, vars, modes)?;
            Ok((m, Some(t)))
        }
    }
}

/// One choice of `alpha` for one mode in the loop (the `alpha_history` of
/// `summary.json`, docs/formats.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlphaRecord {
    /// The mode's name ([`Mode::name`]; `"single"` without obstacles).
    pub mode: String,
    /// The loop iteration after which it was chosen (`None`: at the start,
    /// from the initial entries).
    pub iteration: Option<usize>,
    /// The mode's entries at the time.
    pub entries: usize,
    /// The chosen `alpha`.
    pub alpha: f64,
    /// The `alpha` before (`None` at the start).
    pub previous: Option<f64>,
    /// The LOO log-likelihood of the choice (summed over entries and weights).
    pub loo_log_likelihood: f64,
    /// Candidates scored on all entries.
    pub evaluations: usize,
    /// Wall-clock seconds of the choice and the refit (not deterministic).
    pub seconds: f64,
}

/// What the loop's automatic choice did (the `alpha_chosen`,
/// `alpha_history` and `alpha_selection_seconds` keys of `summary.json`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KernelReport {
    /// The final `alpha` of each mode of the final mapping, by mode name.
    pub alpha_chosen: BTreeMap<String, f64>,
    /// Every choice, in order.
    pub alpha_history: Vec<AlphaRecord>,
    /// Total wall-clock seconds of the choices and refits.
    pub alpha_selection_seconds: f64,
}

/// The automatic choice of `alpha` inside the self-improvement loop, per
/// mode (docs/math.md, "Choosing alpha"):
///
/// - at the start ([`KernelTracker::fit`]), every mode with at least
///   [`KernelSelection::min_entries`] initial entries gets its own
///   [`select_alpha`] choice; smaller modes, and modes created later by the
///   loop, start from the `alpha` of the mode with the most entries (the
///   configured `alpha` when no mode is large enough);
/// - after every [`KernelSelection::every`] entries added to or replaced in a
///   mode ([`KernelTracker::changed`]), its `alpha` is re-chosen with
///   [`refine_alpha`] from the current value (a full [`select_alpha`] for a
///   mode never chosen) and, if it changed, that mode's GP is refitted
///   ([`ModalMapping::refit_mode`]). A refit gives the factors new row
///   stamps, so inferences made before it are recomputed when next brought
///   up to date ([`super::Mapping::update_inference`], [`super::Mapping::add_inferred`]).
///
/// Everything is deterministic: the same entries in the same order give the
/// same choices.
#[derive(Debug, Clone)]
pub struct KernelTracker {
    settings: KernelSelection,
    var_floor: f64,
    /// Entries added or replaced per mode since its last choice.
    since: BTreeMap<Mode, usize>,
    /// Modes whose alpha was chosen at least once.
    chosen: Vec<Mode>,
    history: Vec<AlphaRecord>,
    seconds: f64,
}

impl KernelTracker {
    /// Fit the modal mapping of [`ModalMapping::fit`] with each mode's
    /// `alpha` chosen from its entries (see the type docs); `config.alpha`
    /// is the fallback for modes too small to choose for.
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        settings: &KernelSelection,
        config: GpConfig,
        obstacles: Vec<String>,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
        modes: Vec<Mode>,
    ) -> Result<(ModalMapping, KernelTracker)> {
        settings.validate()?;
        config.validate()?;
        let t = Instant::now();
        if modes.len() != envs.len() {
            return Err(Error::invalid(
                "modes",
                format!("{} modes for {} environments", modes.len(), envs.len()),
            ));
        }
        let mut keys: Vec<Mode> = modes.clone();
        keys.sort_unstable();
        keys.dedup();
        let mut tracker = KernelTracker {
            settings: settings.clone(),
            var_floor: config.var_floor,
            since: BTreeMap::new(),
            chosen: Vec::new(),
            history: Vec::new(),
            seconds: 0.0,
        };
        let mut alphas: BTreeMap<Mode, f64> = BTreeMap::new();
        let mut largest: Option<(usize, Mode)> = None;
        for &mode in &keys {
            let idx: Vec<usize> = (0..modes.len()).filter(|&i| modes[i] == mode).collect();
            if idx.len() > largest.map_or(0, |l| l.0) {
                largest = Some((idx.len(), mode));
            }
            if idx.len() < settings.min_entries {
                continue;
            }
            let tm = Instant::now();
            let pick = |t: &Vec<Vec<f64>>| -> Vec<Vec<f64>> {
                idx.iter().map(|&i| t[i].clone()).collect()
            };
            let sel = select_alpha(
                &pick(&envs),
                &pick(&means),
                &pick(&vars),
                config.var_floor,
                &settings.grid,
            )?;
            alphas.insert(mode, sel.alpha);
            tracker.chosen.push(mode);
            tracker.history.push(AlphaRecord {
                mode: mode.name(&obstacles),
                iteration: None,
                entries: idx.len(),
                alpha: sel.alpha,
                previous: None,
                loo_log_likelihood: sel.loo_log_likelihood,
                evaluations: sel.tried.len(),
                seconds: tm.elapsed().as_secs_f64(),
            });
        }
        let fallback = largest
            .and_then(|(_, m)| alphas.get(&m).copied())
            .unwrap_or(config.alpha);
        let default = GpConfig {
            alpha: fallback,
            ..config
        };
        let mapping = ModalMapping::fit_per_mode(
            |m| GpConfig {
                alpha: alphas.get(&m).copied().unwrap_or(fallback),
                ..config
            },
            default,
            obstacles,
            envs,
            means,
            vars,
            modes,
        )?;
        tracker.seconds = t.elapsed().as_secs_f64();
        Ok((mapping, tracker))
    }

    /// Record that one entry of `mode` was added or replaced after loop
    /// iteration `iteration`; re-choose and refit that mode when it is due
    /// (see the type docs).
    pub fn changed(
        &mut self,
        mapping: &mut ModalMapping,
        mode: Mode,
        iteration: usize,
    ) -> Result<()> {
        let every = self.settings.every;
        let count = self.since.entry(mode).or_insert(0);
        *count += 1;
        if every == 0 || *count < every {
            return Ok(());
        }
        let Some(gp) = mapping.get(mode) else {
            return Ok(());
        };
        if gp.len() < self.settings.min_entries {
            return Ok(());
        }
        *count = 0;
        let t = Instant::now();
        let current = gp.config().alpha;
        let sel = if self.chosen.contains(&mode) {
            refine_alpha(
                gp.envs(),
                gp.means(),
                gp.vars(),
                self.var_floor,
                &self.settings.grid,
                current,
            )?
        } else {
            self.chosen.push(mode);
            select_alpha(
                gp.envs(),
                gp.means(),
                gp.vars(),
                self.var_floor,
                &self.settings.grid,
            )?
        };
        let entries = gp.len();
        if sel.alpha != current {
            mapping.refit_mode(
                mode,
                GpConfig {
                    alpha: sel.alpha,
                    var_floor: self.var_floor,
                },
            )?;
        }
        // Modes created from now on start from the largest mode's alpha.
        if let Some((_, g)) = mapping.modes().iter().max_by_key(|(_, g)| g.len()) {
            let c = *g.config();
            mapping.set_new_mode_config(c);
        }
        let seconds = t.elapsed().as_secs_f64();
        self.seconds += seconds;
        self.history.push(AlphaRecord {
            mode: mapping.mode_name(mode),
            iteration: Some(iteration),
            entries,
            alpha: sel.alpha,
            previous: Some(current),
            loo_log_likelihood: sel.loo_log_likelihood,
            evaluations: sel.tried.len(),
            seconds,
        });
        Ok(())
    }

    /// The choices so far.
    pub fn history(&self) -> &[AlphaRecord] {
        &self.history
    }

    /// The report for `summary.json`: the final `alpha` of each mode of
    /// `mapping` and the history.
    pub fn report(&self, mapping: &ModalMapping) -> KernelReport {
        KernelReport {
            alpha_chosen: mapping
                .modes()
                .iter()
                .map(|(m, g)| (mapping.mode_name(*m), g.config().alpha))
                .collect(),
            alpha_history: self.history.clone(),
            alpha_selection_seconds: self.seconds,
        }
    }
}
