//! What an example needs, in one import: `use proguide::prelude::*;`.
//!
//! The front doors: [`ProMp::params`] (fit, Eq. 1), [`ProMp::condition`]
//! (via points), [`Optimizer`] (PRO, Algorithm 2), [`Trainer`] (the
//! self-improvement loop for a task), [`MappingModel::infer`] (the GP
//! mapping, Eqs. 6–9, one distribution per way round an obstacle), and the
//! types they take and return.

pub use crate::error::{Error, Result};
pub use crate::gaussian::{Covariance, Gaussian};
pub use crate::mapping::{GpConfig, MappingModel, PrompShape};
pub use crate::objective::{CostModel, Kind, Objective, TrajectoryCost};
pub use crate::optimizer::{Algo, OptimConfig, OptimResult, Optimizer};
pub use crate::promp::{Demo, FitConfig, PhaseRule, ProMp};
pub use crate::relevance::RelevanceConfig;
pub use crate::rng::{stream, Rng};
pub use crate::selfimprove::LoopConfig;
pub use crate::task::Task;
pub use crate::trainer::{Trained, Trainer};
pub use crate::Basis;
