//! Command-line values shared by several commands.

use clap::ValueEnum;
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
