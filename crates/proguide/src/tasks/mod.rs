//! Task geometry (SPEC §8).
pub mod particle;
pub use particle::{min_signed_distance, ParticleEnv};
