//! `proguide fit`: a ProMP from demonstrations (paper Eq. 1).

use crate::common::args::PhaseArg;
use crate::common::checks::check_out;
use anyhow::{bail, Result};
use clap::Args;
use proguide::io::{self, DemoSet};
use proguide::{FitConfig, PhaseRule, ProMp};
use std::path::PathBuf;

/// The flag behind a `FitConfig` field.
fn fit_flag(e: proguide::Error) -> anyhow::Error {
    match e {
        proguide::Error::Invalid { field, message } => {
            let flag = match field.as_str() {
                "basis.n" => "--basis",
                "basis.width" => "--width",
                "ridge" => "--ridge",
                "steps" => "--steps",
                "phase" => "--phase",
                _ => return anyhow::anyhow!("{field}: {message}"),
            };
            anyhow::anyhow!("{flag}: {message}")
        }
        other => other.into(),
    }
}

/// `proguide fit`
#[derive(Args, Debug)]
pub struct FitArgs {
    /// Demonstrations: CSV long format (`demo,t,<dofs>`), JSON dataset, or NPY (n_demos, n_steps, n_dofs).
    #[arg(long)]
    pub demos: PathBuf,
    /// Basis functions per DoF (N >= 2).
    #[arg(long, default_value_t = 10)]
    pub basis: usize,
    /// Basis width b in phase units (default 0.7 / (N - 1)).
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<f64>,
    /// Ridge regularization lambda.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true)]
    pub ridge: f64,
    /// Time steps T of the resampled trajectories.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Phase of the samples: `index` (i / (n - 1), the paper's rule) or `time`
    /// (normalized time stamps: the CSV `t` column or a dataset's `times`).
    #[arg(long, value_enum, default_value_t = PhaseArg::Index)]
    pub phase: PhaseArg,
    /// Output ProMP JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// No summary line.
    #[arg(long)]
    pub quiet: bool,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

pub fn fit(a: FitArgs) -> Result<()> {
    let cfg = FitConfig {
        basis: a.basis,
        width: a.width,
        ridge: a.ridge,
        steps: a.steps,
        phase: a.phase.into(),
    };
    cfg.validate().map_err(fit_flag)?;
    check_out(&a.out)?;
    let is_npy = a
        .demos
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if cfg.phase == PhaseRule::Time && is_npy {
        bail!(
            "--phase time: {} is an NPY array, which has no time stamps; use a CSV (its `t` column) \
             or a JSON dataset with \"times\", or --phase index",
            a.demos.display()
        );
    }
    let set: DemoSet = io::read_demos(&a.demos)?;
    if cfg.phase == PhaseRule::Time {
        if let Some(i) = set.demos.iter().position(|d| d.times.is_none()) {
            bail!(
                "--phase time: {}: demonstration {i} has no time stamps (a JSON dataset needs \"times\" beside \"demos\")",
                a.demos.display()
            );
        }
    }
    // Pose demonstrations (x, y, z, qw, qx, qy, qz): a 6-D ProMP over the
    // position and the rotation vector relative to the demonstrations' mean
    // start orientation, which the file records.
    let is_pose = set.dof_names == io::POSE_QUAT_NAMES;
    let (p, q_ref) = if is_pose {
        let (frame, p) = proguide::pose::fit_pose_promp(&set.demos, &cfg)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.demos.display()))?;
        let q = frame.q_ref;
        (p, Some([q.w, q.i, q.j, q.k]))
    } else {
        let p = ProMp::fit(&set.demos, Some(set.dof_names.clone()), &cfg)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.demos.display()))?;
        (p, None)
    };
    io::write_promp_with_ref(&a.out, &p, q_ref)?;
    if a.plot {
        crate::view::plot_beside(&a.out, Some(&a.demos))?;
    }
    if a.quiet {
        return Ok(());
    }
    eprintln!(
        "fitted {} {}demonstrations ({} DoFs, {} basis functions, {} steps) -> {}",
        set.demos.len(),
        if is_pose {
            "pose (orientation as rotation vectors relative to the mean start orientation) "
        } else {
            ""
        },
        p.dofs(),
        p.basis().n(),
        p.steps(),
        a.out.display()
    );
    Ok(())
}
