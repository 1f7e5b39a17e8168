//! File formats (SPEC §6) and atomic writes (SPEC §11).

pub mod atomic;
pub use atomic::write_atomic;
