//! Size and magnitude limits, in one place.
//!
//! Every size read from a file or a command line (a number of DoFs, basis
//! functions, steps, samples, iterations, a declared array shape, a file's
//! length) is checked against these limits **before** anything of that size
//! is allocated, so a malformed or hostile input gets a clear error naming
//! the limit instead of an out-of-memory abort. The limits are far above
//! what the paper's experiments use (2–7 DoFs, 10 basis functions, 100–200
//! steps, 100–200 samples, 1000 environments).
//!
//! Values read from files are also bounded in magnitude by
//! [`MAX_ABS_VALUE`]: squares and sums of squares of such values (distances,
//! variances, correlations) stay finite, so a value like `1e308`, which is a
//! finite `f64` but overflows as soon as it is squared, is refused where it is
//! read, with its file and line or field.

use crate::error::{Error, Result};

/// Largest number of DoFs `D` of a demonstration set or a ProMP.
pub const MAX_DOFS: usize = 1024;
/// Largest number of basis functions `N` per DoF.
pub const MAX_BASIS: usize = 1000;
/// Largest number of time steps `T` of a ProMP (and of a demonstration after resampling).
pub const MAX_STEPS: usize = 100_000;
/// Largest design matrix `T x N` (entries): 80 MB of `f64`.
pub const MAX_DESIGN_ENTRIES: usize = 10_000_000;
/// Largest number of weights `W = D * N` of a ProMP with a diagonal covariance.
pub const MAX_WEIGHTS: usize = 100_000;
/// Largest number of weights `W = D * N` of a ProMP with a full covariance
/// (`W x W` entries: 32 MB, and one eigendecomposition of that size).
pub const MAX_FULL_COV_WEIGHTS: usize = 2048;
/// Largest number of samples in one batch: `sample --n`, the optimizer's `S`
/// and the relevance samples `S_rel`.
pub const MAX_SAMPLES: usize = 100_000;
/// Largest number of `f64` values one batch of samples may hold (samples x
/// weights, or samples x steps x DoFs for trajectories): 400 MB.
pub const MAX_BATCH_VALUES: usize = 50_000_000;
/// Largest number of iterations of one optimization (`max_iterations`, `--iterations`).
pub const MAX_ITERATIONS: usize = 1_000_000;
/// Largest number of iterations of the self-improvement loop (each solved
/// environment is added to the GP, whose memory grows as `M^2`).
pub const MAX_LOOP_ITERATIONS: usize = 10_000;
/// Largest number of environments `M` of a GP mapping.
pub const MAX_ENVIRONMENTS: usize = 20_000;
/// Largest `M^2 x W` of a GP mapping (`M` environments, `W` weights): one
/// `M x M` factor per weight, 8 GB of `f64` at the limit (the particle model,
/// `M` about 1000 and `W = 20`, has 2 * 10^7).
pub const MAX_GP_FACTOR_ENTRIES: usize = 1_000_000_000;
/// Largest environment vector length `E`.
pub const MAX_ENV_DIM: usize = 10_000;
/// Largest size of a file read by a parser (CSV, JSON, NPY, TOML): 256 MiB.
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;
/// Largest NPY header (the Python dict after the magic string and length).
/// NumPy itself refuses headers longer than 10 000 bytes by default.
pub const MAX_NPY_HEADER_BYTES: usize = 65_536;
/// Largest magnitude of a number read from a file (coordinates, times,
/// weights, variances, environment values, objective parameters).
pub const MAX_ABS_VALUE: f64 = 1e100;

/// Check `value <= max` for a size; the error names the field and the limit.
pub fn check_size(field: &str, value: usize, max: usize, limit: &str) -> Result<()> {
    if value > max {
        return Err(Error::invalid(
            field,
            format!("{value} is above the limit of {max} (proguide::limits::{limit})"),
        ));
    }
    Ok(())
}

/// `a * b`, or an error naming the field if it overflows or exceeds `max`.
pub fn checked_product(field: &str, factors: &[usize], max: usize, limit: &str) -> Result<usize> {
    let mut p: usize = 1;
    for &f in factors {
        p = p.checked_mul(f).ok_or_else(|| {
            Error::invalid(
                field,
                format!(
                    "the size {} overflows (limit {max}, proguide::limits::{limit})",
                    factors
                        .iter()
                        .map(|f| f.to_string())
                        .collect::<Vec<_>>()
                        .join(" x ")
                ),
            )
        })?;
    }
    if p > max {
        return Err(Error::invalid(
            field,
            format!(
                "the size {} = {p} is above the limit of {max} (proguide::limits::{limit})",
                factors
                    .iter()
                    .map(|f| f.to_string())
                    .collect::<Vec<_>>()
                    .join(" x ")
            ),
        ));
    }
    Ok(p)
}

/// Check that a ProMP shape (`dofs`, basis functions, steps) is within the
/// limits, and, with `full_cov`, that its `W x W` covariance is too. Nothing
/// of these sizes is allocated before this check passes.
pub fn check_promp_shape(dofs: usize, basis: usize, steps: usize, full_cov: bool) -> Result<()> {
    check_size("dofs", dofs, MAX_DOFS, "MAX_DOFS")?;
    check_size("basis.n", basis, MAX_BASIS, "MAX_BASIS")?;
    check_size("steps", steps, MAX_STEPS, "MAX_STEPS")?;
    checked_product(
        "steps",
        &[steps, basis],
        MAX_DESIGN_ENTRIES,
        "MAX_DESIGN_ENTRIES (steps x basis functions)",
    )?;
    let w = checked_product(
        "dofs",
        &[dofs, basis],
        MAX_WEIGHTS,
        "MAX_WEIGHTS (dofs x basis functions)",
    )?;
    if full_cov {
        check_size(
            "cov",
            w,
            MAX_FULL_COV_WEIGHTS,
            "MAX_FULL_COV_WEIGHTS (weights of a full covariance, dofs x basis functions)",
        )?;
    }
    Ok(())
}

/// Check that a value read from a file is within [`MAX_ABS_VALUE`] (and
/// finite); `Err` holds the message to attach to the location.
pub fn check_value(v: f64) -> std::result::Result<(), String> {
    if !v.is_finite() {
        return Err(format!(
            "value {v} is not finite (NaN and infinity are not allowed)"
        ));
    }
    if v.abs() > MAX_ABS_VALUE {
        return Err(format!(
            "value {v:e} is too large: numbers must be at most {MAX_ABS_VALUE:e} in magnitude \
             (proguide::limits::MAX_ABS_VALUE), so that squares and sums stay finite"
        ));
    }
    Ok(())
}

/// [`check_value`] over a slice; the error names `field[i]`.
pub fn check_values(field: &str, values: &[f64]) -> Result<()> {
    for (i, &v) in values.iter().enumerate() {
        check_value(v).map_err(|m| Error::invalid(format!("{field}[{i}]"), m))?;
    }
    Ok(())
}
