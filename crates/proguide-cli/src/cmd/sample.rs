//! `proguide sample`: trajectories drawn from a ProMP.

use crate::common::checks::check_out;
use anyhow::{bail, Result};
use clap::Args;
use proguide::io::{self, DemoSet};
use std::path::PathBuf;

/// `proguide sample`
#[derive(Args, Debug)]
pub struct SampleArgs {
    /// ProMP JSON.
    pub promp: PathBuf,
    /// Number of trajectories.
    #[arg(long)]
    pub n: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output CSV (long format: demo,t,<dofs>; a pose ProMP gives
    /// demo,t,x,y,z,qw,qx,qy,qz).
    #[arg(short, long)]
    pub out: PathBuf,
}

pub fn sample(a: SampleArgs) -> Result<()> {
    if a.n == 0 {
        bail!("--n: must be at least 1");
    }
    proguide::limits::check_size("--n", a.n, proguide::limits::MAX_SAMPLES, "MAX_SAMPLES")?;
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    proguide::limits::checked_product(
        "--n",
        &[a.n, p.steps(), p.dofs()],
        proguide::limits::MAX_BATCH_VALUES,
        "MAX_BATCH_VALUES (samples x steps x DoFs)",
    )?;
    let mut rng = proguide::rng::stream(a.seed, "cli-sample", 0);
    let trajs = p
        .sample_trajectories(a.n, &mut rng)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.promp.display()))?;
    // A pose ProMP (with its reference orientation) gives quaternions back.
    let frame = match io::read_orientation_ref(&a.promp)? {
        Some(q) if p.dofs() == 6 => Some(proguide::pose::PoseFrame::new(
            proguide::pose::quat_from_wxyz(q)?,
        )),
        Some(_) => bail!(
            "{}: \"orientation_ref\" needs a 6-DoF ProMP (x, y, z, rx, ry, rz), this one has {} DoFs",
            a.promp.display(),
            p.dofs()
        ),
        None => None,
    };
    let (dof_names, demos) = match &frame {
        Some(f) => {
            let demos = trajs
                .iter()
                .map(|t| {
                    let rows = f.pose_rows(t)?;
                    Ok(proguide::Demo {
                        dofs: 7,
                        points: rows.iter().flatten().copied().collect(),
                        times: None,
                    })
                })
                .collect::<proguide::Result<Vec<_>>>()?;
            (io::POSE_QUAT_NAMES.map(String::from).to_vec(), demos)
        }
        None => (
            p.dof_names().to_vec(),
            trajs
                .into_iter()
                .map(|t| proguide::Demo {
                    dofs: p.dofs(),
                    points: t,
                    times: None,
                })
                .collect(),
        ),
    };
    io::write_demos_csv(&a.out, &DemoSet { dof_names, demos })?;
    Ok(())
}
