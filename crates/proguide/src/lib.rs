//! # proguide
//!
//! Trajectory distributions (Probabilistic Movement Primitives), the PRO
//! policy-search algorithm (Pearson-correlation relevance weighted policy
//! optimization) with RWR and RWPO baselines, and Gaussian-process mappings
//! from environments to trajectory distributions, after Ewerton et al. 2019,
//! "Learning Trajectory Distributions for Assisted Teleoperation and Path
//! Planning" (Frontiers in Robotics and AI 6:89).
//!
//! The front doors, in one import (`proguide::prelude`): fit a ProMP
//! (Eq. 1), condition it, optimize it with PRO (Algorithm 2), and train a
//! mapping from environments to ProMPs for a task (the GP of Eqs. 6-9 with
//! the self-improvement loop, one GP per way round an obstacle).
//!
//! ```
//! use proguide::prelude::*;
//! use proguide::tasks::particle::ParticleTask;
//!
//! // Three demonstrations of a 2-D reaching movement that end near (1, 1).
//! let demos = [0.9, 1.0, 1.1]
//!     .iter()
//!     .map(|&a| {
//!         let rows: Vec<Vec<f64>> = (0..50)
//!             .map(|i| { let s = i as f64 / 49.0; vec![s, a * s * s] })
//!             .collect();
//!         Demo::from_rows(&rows)
//!     })
//!     .collect::<Result<Vec<_>>>()?;
//! let promp = ProMp::params().basis(10).fit(&demos)?;
//!
//! // Condition on a via point (Paraschos et al.): y = 0.5 at phase 0.5.
//! let via = promp.condition(0.5, &[0.5, 0.5], None)?;
//! let y = via.mean_trajectory_at(0.5)[1];
//! assert!((y - 0.5).abs() < 1e-3);
//!
//! // Optimize the end point with PRO.
//! let cost = TrajectoryCost::new(
//!     promp.basis(), promp.steps(), 2,
//!     vec![Objective::new(Kind::End { point: vec![1.0, 1.2] })],
//! )?;
//! let pro = Optimizer::pro()
//!     .beta(50.0)
//!     .relevance(RelevanceConfig { sigma2: 1e-4, ..Default::default() });
//! let r = pro.run(&cost, promp.weights(), &mut stream(0, "doc", 0))?;
//! assert!(cost.evaluate_all(&r.distribution.mean)[0] < 0.02);
//!
//! // A mapping for a task (here the particle through a hole in a wall,
//! // from simulated demonstrations), then the ProMP of a new environment.
//! let task = ParticleTask::default();
//! let init = task.initial_dataset(0)?;
//! let cfg = LoopConfig { iterations: 3, held_out: 5, ..LoopConfig::default() };
//! let model = Trainer::new(&task).config(cfg).fit(init)?.model;
//! let here = model.infer(&[5.0, 5.0, 9.0, 5.0])?;
//! assert_eq!((here.dofs(), here.steps()), (2, task.fit_config().steps));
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
pub(crate) mod linalg;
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
