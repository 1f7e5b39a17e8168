//! The training runs of the built-in tasks and of declared tasks, shared by
//! `train` and `reproduce`: the loop with a progress bar, then every file,
//! figure and report a run writes.

pub mod arm;
pub mod declared;
pub mod particle;
