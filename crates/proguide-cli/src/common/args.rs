//! Command-line values shared by several commands.

use anyhow::{bail, Result};
use clap::ValueEnum;
use proguide::mapping::AlphaSetting;
use proguide::tasks::particle::StartLayout;
use proguide::PhaseRule;

/// Phase rule of `fit`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum PhaseArg {
    /// Sample i of n at phase i / (n - 1) (the paper's rule).
    Index,
    /// Samples at their normalized time stamps (t_i - t_0) / (t_{n-1} - t_0).
    Time,
}

impl From<PhaseArg> for PhaseRule {
    fn from(p: PhaseArg) -> Self {
        match p {
            PhaseArg::Index => PhaseRule::Index,
            PhaseArg::Time => PhaseRule::Time,
        }
    }
}

/// Covariance learned by PRO or RWR.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum CovArg {
    /// Diagonal covariance (the paper's PRO).
    Diag,
    /// Full covariance (PRO: the relevance of directions; RWR).
    Full,
}

impl From<CovArg> for proguide::optimizer::CovChoice {
    fn from(c: CovArg) -> Self {
        match c {
            CovArg::Diag => proguide::optimizer::CovChoice::Diag,
            CovArg::Full => proguide::optimizer::CovChoice::Full,
        }
    }
}

/// Apply `--alpha` to a loop configuration: a fixed value replaces
/// `gp.alpha`, `auto` turns on the choice by leave-one-out (default
/// settings; `gp.alpha` stays the start of modes too small to choose for).
pub fn set_alpha(cfg: &mut proguide::selfimprove::LoopConfig, alpha: Option<AlphaSetting>) {
    if let Some(a) = alpha {
        (cfg.gp.alpha, cfg.auto_alpha) = a.split(cfg.gp.alpha);
    }
}

/// The loop's batch size from `--batch`.
pub fn check_batch(b: usize) -> Result<usize> {
    let max = proguide::selfimprove::MAX_BATCH;
    if b == 0 || b > max {
        bail!("--batch: environments per batch must be between 1 and {max}, got {b}");
    }
    Ok(b)
}

/// `--modes`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModesArg {
    /// The paper's single GP.
    #[value(name = "1")]
    One,
    /// One GP per mode of the task (each way past each obstacle).
    All,
}

impl From<ModesArg> for proguide::selfimprove::ModeSetting {
    fn from(m: ModesArg) -> Self {
        match m {
            ModesArg::One => proguide::selfimprove::ModeSetting::Single,
            ModesArg::All => proguide::selfimprove::ModeSetting::Task,
        }
    }
}

/// `--start`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StartArg {
    /// Start fixed at (0.5, 5); environment xc,yc,xg,yg.
    Fixed,
    /// Start drawn with the environment; environment xs,ys,xc,yc,xg,yg.
    Free,
}

impl From<StartArg> for StartLayout {
    fn from(s: StartArg) -> Self {
        match s {
            StartArg::Fixed => StartLayout::Fixed,
            StartArg::Free => StartLayout::Free,
        }
    }
}
