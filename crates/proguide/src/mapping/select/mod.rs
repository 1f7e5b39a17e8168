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
//!    `10^(1/32) = 1.075` of the best lattice point of its neighbourhood:
//!    the **peak**.
//! 3. **The one-standard-error rule** ([`AlphaRule::OneStandardError`], the
//!    default): the choice is the smallest `alpha` (the smoothest mapping)
//!    whose score is within one standard error of the peak's, found by
//!    walking down from the peak in quarter decades while the score stays
//!    within it, then in sixteenths. The standard error is `sqrt(M)` times
//!    the sample standard deviation of the entries' terms
//!    `l_i = sum_n log p_i` (the score is `sum_i l_i`). Candidates closer
//!    than that are not told apart by the data (Hastie, Tibshirani and
//!    Friedman, *The Elements of Statistical Learning*, §7.10); in the loop,
//!    where the stored PRO solutions carry the imprint of the mapping they
//!    started from, the peak drifts to rough kernels and the rule keeps the
//!    mapping smooth (docs/math.md has the measurements).
//!    [`AlphaRule::Best`] returns the peak.
//!
//! The loop's re-choices ([`KernelTracker`]) skip the coarse scan: they
//! climb from the current `alpha` to the peak and apply the rule.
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

mod loo;
mod search;
mod tracker;

pub use self::loo::*;
pub use self::search::*;
pub use self::tracker::*;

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
    /// Which candidate is chosen once the best is found (default
    /// [`AlphaRule::OneStandardError`]).
    pub rule: AlphaRule,
}

impl Default for AlphaGrid {
    fn default() -> Self {
        AlphaGrid {
            decades: None,
            refine_levels: 2,
            coarse_max_entries: 500,
            rule: AlphaRule::default(),
        }
    }
}

/// Which `alpha` the search returns ([`AlphaGrid::rule`]; module docs,
/// "The one-standard-error rule").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaRule {
    /// The lattice point of the highest LOO log-likelihood.
    Best,
    /// The smallest `alpha` (the smoothest mapping) whose LOO
    /// log-likelihood is within one standard error of the best's (the
    /// cross-validation "one-standard-error rule").
    #[default]
    OneStandardError,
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
    /// The lattice point of the highest LOO log-likelihood found (equal to
    /// `alpha` with [`AlphaRule::Best`]).
    pub peak_alpha: f64,
    /// Its LOO log-likelihood.
    pub peak_log_likelihood: f64,
    /// The standard error of the peak's LOO log-likelihood over the entries
    /// (`sqrt(M)` times the standard deviation of the entries' terms).
    pub std_error: f64,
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
