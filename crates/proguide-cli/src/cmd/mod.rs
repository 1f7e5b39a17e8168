//! Commands in files of their own.

pub mod plot;
