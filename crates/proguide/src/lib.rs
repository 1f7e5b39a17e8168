//! # proguide
//!
//! Trajectory distributions (Probabilistic Movement Primitives), the PRO
//! policy-search algorithm (Pearson-correlation relevance weighted policy
//! optimization) with RWR and RWPO baselines, and Gaussian-process mappings
//! from environments to trajectory distributions, after Ewerton et al. 2019,
//! "Learning Trajectory Distributions for Assisted Teleoperation and Path
//! Planning" (Frontiers in Robotics and AI 6:89).
#![warn(missing_docs)]

pub mod basis;
pub mod error;
pub mod io;

pub use basis::Basis;
pub use error::{Error, Result};
pub mod gaussian;
pub mod linalg;
pub mod promp;
pub mod rng;

pub use gaussian::{Covariance, Gaussian};
pub use promp::{Demo, FitConfig, ProMp};
pub mod objective;
pub mod tasks;
pub mod relevance;
pub mod optimizer;
pub mod rwpo;
pub mod experiments;
