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
pub mod mapping;

pub use basis::Basis;
pub use error::{Error, Result};
pub use mapping::{FastPath, GpConfig, Mapping, MappingModel, PrompShape};
