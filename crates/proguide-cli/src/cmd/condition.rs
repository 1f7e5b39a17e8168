//! `proguide condition`: a ProMP conditioned on a via point.

use crate::common::checks::check_out;
use anyhow::{bail, Result};
use clap::Args;
use proguide::io;
use std::path::PathBuf;

/// `proguide condition`
#[derive(Args, Debug)]
pub struct ConditionArgs {
    /// ProMP JSON.
    pub promp: PathBuf,
    /// Phase z* in [0, 1].
    #[arg(long, allow_hyphen_values = true)]
    pub phase: f64,
    /// Via point, one coordinate per DoF: X,Y[,...].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub point: Vec<f64>,
    /// Observation variance (isotropic), default 1e-6.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true)]
    pub var: f64,
    /// Output ProMP JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

pub fn condition(a: ConditionArgs) -> Result<()> {
    if !(a.var.is_finite() && a.var > 0.0 && a.var <= proguide::limits::MAX_ABS_VALUE) {
        bail!(
            "--var: must be a positive number of at most 1e100, got {}",
            a.var
        );
    }
    if let Some(v) = a
        .point
        .iter()
        .find(|v| proguide::limits::check_value(**v).is_err())
    {
        bail!(
            "--point: {}",
            proguide::limits::check_value(*v).unwrap_err()
        );
    }
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    let d = p.dofs();
    let sy: Vec<f64> = (0..d * d)
        .map(|k| if k / d == k % d { a.var } else { 0.0 })
        .collect();
    let c = p
        .condition(a.phase, &a.point, Some(&sy))
        .map_err(|e| match e {
            proguide::Error::Invalid { .. } => anyhow::anyhow!("--{e}"),
            other => anyhow::anyhow!("{}: {other}", a.promp.display()),
        })?;
    io::write_promp(&a.out, &c)?;
    if a.plot {
        crate::view::plot_beside(&a.out, None)?;
    }
    Ok(())
}
