//! Task geometry and task-specific synthetic demonstration sets (SPEC §8).
//!
//! - [`arm`]: the 7-DoF arm reaching around a cylinder (paper §5.3).
//! - [`fig4`]: the unit-square "trajectory through a window" task (SPEC §8.1).
//! - [`particle`]: the point particle and the moving wall with a hole (SPEC §8.3).
//! - [`beam`]: the beam through a window in a wall (paper §5.1).
//! - [`declared`]: a user's task declared in a TOML file.

pub mod arm;
pub mod beam;
pub mod declared;
pub mod fig4;
pub mod particle;

pub use particle::{min_signed_distance, ParticleEnv};
