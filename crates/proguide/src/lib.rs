//! # proguide
//!
//! Trajectory distributions (Probabilistic Movement Primitives), the PRO
//! policy-search algorithm (Pearson-correlation relevance weighted policy
//! optimization) with RWR and RWPO baselines, and Gaussian-process mappings
//! from environments to trajectory distributions, after Ewerton et al. 2019,
//! "Learning Trajectory Distributions for Assisted Teleoperation and Path
//! Planning" (Frontiers in Robotics and AI 6:89).
//!
//! ```
//! use proguide::objective::{Kind, Objective, TrajectoryCost};
//! use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
//! use proguide::{Demo, FitConfig, ProMp};
//!
//! // Three demonstrations of a 2-D reaching movement that end near (1, 1).
//! let demos: Vec<Demo> = [0.9, 1.0, 1.1]
//!     .iter()
//!     .map(|&a| {
//!         let rows: Vec<Vec<f64>> = (0..50)
//!             .map(|i| { let s = i as f64 / 49.0; vec![s, a * s * s] })
//!             .collect();
//!         Demo::from_rows(&rows).unwrap()
//!     })
//!     .collect();
//! let promp = ProMp::fit(&demos, None, &FitConfig::default())?;
//!
//! // Condition on a via point (Paraschos et al.): y = 0.5 at phase 0.5.
//! let via = promp.condition(0.5, &[0.5, 0.5], None)?;
//! let a = via.basis.activations(0.5);
//! let y: f64 = (0..10).map(|i| a[i] * via.weights.mean[10 + i]).sum();
//! assert!((y - 0.5).abs() < 1e-3);
//!
//! // Optimize the end point with PRO (paper Algorithm 2).
//! let cost = TrajectoryCost::new(
//!     &promp.basis, promp.steps, 2,
//!     vec![Objective::new(Kind::End { point: vec![1.0, 1.2] })],
//! )?;
//! let cfg = OptimConfig { beta: 50.0, relevance: proguide::relevance::RelevanceConfig {
//!     sigma2: 1e-4, ..Default::default() }, ..OptimConfig::default() };
//! let mut rng = proguide::rng::stream(0, "doc", 0);
//! let r = optimize(&cost, &promp.weights, Algo::Pro, &cfg, &mut rng, &mut NoObserver)?;
//! let end = cost.evaluate_all(&r.distribution.mean)[0];
//! assert!(end < 0.02, "end error {end}");
//! # Ok::<(), proguide::Error>(())
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: it is true for NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod basis;
pub mod demonstrator;
pub mod error;
pub mod gaussian;
pub mod geometry;
pub mod guide;
pub mod io;
pub mod limits;
pub mod linalg;
pub mod mapping;
pub mod modes;
pub mod objective;
pub mod optimizer;
pub mod pose;
pub mod prelude;
pub mod promp;
pub mod relevance;
pub mod rng;
pub mod robot;
pub mod selfimprove;
pub mod settings;
mod simd;
pub mod task;
pub mod tasks;
pub mod teleop;
pub mod trainer;

pub use basis::Basis;
pub use error::{Error, Location, Result};
pub use gaussian::{Covariance, Gaussian};
pub use mapping::{FastPath, GpConfig, Mapping, MappingModel, PrompShape};
pub use objective::{CostModel, Kind, Objective, TrajectoryCost};
pub use optimizer::{optimize, Algo, OptimConfig, OptimResult, Optimizer};
pub use promp::{Demo, FitConfig, PhaseRule, ProMp};
pub use trainer::{Trained, Trainer};
