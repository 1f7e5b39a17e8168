//! # proguide
//!
//! Trajectory distributions (Probabilistic Movement Primitives), the PRO
//! policy-search algorithm (Pearson-correlation relevance weighted policy
//! optimization) with RWR and RWPO baselines, and Gaussian-process mappings
//! from environments to trajectory distributions, after Ewerton et al. 2019,
//! "Learning Trajectory Distributions for Assisted Teleoperation and Path
//! Planning" (Frontiers in Robotics and AI 6:89).
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: it is true for NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod basis;
pub mod demonstrator;
pub mod error;
pub mod experiments;
pub mod gaussian;
pub mod io;
pub mod linalg;
pub mod mapping;
pub mod objective;
pub mod optimizer;
pub mod promp;
pub mod relevance;
pub mod rng;
pub mod rwpo;
pub mod selfimprove;
pub mod tasks;

pub use basis::Basis;
pub use error::{Error, Result};
pub use gaussian::{Covariance, Gaussian};
pub use mapping::{FastPath, GpConfig, Mapping, MappingModel, PrompShape};
pub use objective::{CostModel, Kind, Objective, TrajectoryCost};
pub use optimizer::{optimize, Algo, OptimConfig, OptimResult};
pub use promp::{Demo, FitConfig, ProMp};
