//! `proguide reproduce fig3|fig4|particle|arm|beam|teleop|all`: the paper's experiments written to
//! `<out-dir>/<experiment>/`: `summary.json`, CSVs, PNG plots and
//! `report.md`, each folder written as a unit.

mod beam;
mod fig3;
mod fig4;
mod teleop;

use anyhow::Result;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// Which experiment.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Experiment {
    /// Fig. 3: preserving irrelevant variance.
    Fig3,
    /// Fig. 4: a trajectory through a window; PRO vs RWR vs RWPO.
    Fig4,
    /// The point particle and the moving wall (Figs. 7-8): GP + PRO self-improvement.
    Particle,
    /// A beam through a window (§5.1, Fig. 6) and an assisted teleoperation study.
    Beam,
    /// The 7-DoF arm around a cylinder (§5.3, Figs. 9-10): refinement loop, execution, switching.
    Arm,
    /// The teleoperated arm in a changing scene (§5.4, Fig. 11): guided vs unguided.
    Teleop,
    /// Every experiment above.
    All,
}

/// `proguide reproduce`
#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Experiment to run.
    #[arg(value_enum)]
    pub experiment: Experiment,
    /// Output folder (one subfolder per experiment).
    #[arg(long, default_value = "results")]
    pub out_dir: PathBuf,
    /// Shorter runs where an experiment offers them (particle: 200 instead of 1000 iterations; arm: 400 inferences, 20 switching trials;
    /// beam: 30 instead of 100 study trials, no variants; teleop: 20 instead of 100 trials).
    #[arg(long)]
    pub quick: bool,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Particle experiment only: `fixed` start (written to `particle/`) or
    /// `free` start (the authors' layout, written to `particle_free/`).
    /// `all` runs both.
    #[arg(long, value_enum)]
    pub start: Option<crate::common::args::StartArg>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Teleop only: trials per condition (overrides the default and `--quick`; for tests).
    #[arg(long, hide = true)]
    pub trials: Option<usize>,
    /// `all` (default): one GP per way past each obstacle (the arm: each side
    /// of the cylinder); `1`: the paper's single GP.
    #[arg(long, value_enum, default_value_t = crate::common::args::ModesArg::All)]
    pub modes: crate::common::args::ModesArg,
    /// Particle and arm only: the GP kernel's `alpha` (default: the paper's,
    /// 1e-3 for the particle, 1 for the arm) or `auto` (chosen per mode by
    /// leave-one-out; docs/math.md). With `all` only `auto` is accepted.
    #[arg(long, value_name = "A|auto", value_parser = crate::common::output::parse_alpha, allow_hyphen_values = true)]
    pub alpha: Option<proguide::mapping::AlphaSetting>,
    /// Particle and arm: environments per batch of the loop (default 1, the
    /// paper's loop; see `train --batch`).
    #[arg(long, default_value_t = 1, value_name = "B")]
    pub batch: usize,
}

pub fn run(a: ReproduceArgs) -> Result<()> {
    crate::common::output::set_quiet(a.quiet);
    match (a.alpha, a.experiment) {
        (None, _) | (Some(_), Experiment::Particle | Experiment::Arm) => {}
        (Some(proguide::mapping::AlphaSetting::Auto), Experiment::All) => {}
        (Some(_), Experiment::All) => anyhow::bail!(
            "--alpha: with `all` only `auto` is accepted (a fixed value would be the particle's and the arm's at once)"
        ),
        (Some(_), _) => anyhow::bail!("--alpha: only for `reproduce particle`, `arm` or `all`"),
    }
    let t0 = std::time::Instant::now();
    crate::common::args::check_batch(a.batch)?;
    let all = a.experiment == Experiment::All;
    if all || a.experiment == Experiment::Fig3 {
        fig3::run(&a.out_dir.join("fig3"))?;
    }
    if all || a.experiment == Experiment::Fig4 {
        fig4::run(&a.out_dir.join("fig4"), a.seed)?;
    }
    if a.start.is_some() && a.experiment != Experiment::Particle {
        anyhow::bail!("--start: only for `reproduce particle` (`all` runs both layouts)");
    }
    use crate::common::args::StartArg;
    let layouts: Vec<StartArg> = match (all, a.experiment, a.start) {
        (true, _, _) => vec![StartArg::Fixed, StartArg::Free],
        (_, Experiment::Particle, s) => vec![s.unwrap_or(StartArg::Fixed)],
        _ => vec![],
    };
    for s in layouts {
        let sub = match s {
            StartArg::Fixed => "particle",
            StartArg::Free => "particle_free",
        };
        crate::runs::particle::reproduce(
            &a.out_dir.join(sub),
            s.into(),
            a.seed,
            a.quick,
            a.quiet,
            a.alpha,
            a.batch,
        )?;
    }
    if all || a.experiment == Experiment::Arm {
        crate::runs::arm::reproduce(
            &a.out_dir.join("arm"),
            a.seed,
            a.quick,
            a.quiet,
            a.modes.into(),
            a.alpha,
            a.batch,
        )?;
    }
    if all || a.experiment == Experiment::Beam {
        beam::run(&a.out_dir.join("beam"), a.seed, a.quick)?;
    }
    if all || a.experiment == Experiment::Teleop {
        teleop::run(&a.out_dir.join("teleop"), a.seed, a.quick, a.trials)?;
    }
    crate::common::output::note(format!(
        "done in {:.1} s; results in {}",
        t0.elapsed().as_secs_f64(),
        a.out_dir.display()
    ));
    Ok(())
}
