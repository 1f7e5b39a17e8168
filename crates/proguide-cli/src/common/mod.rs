//! What several commands share: output files and formatting, argument
//! values, input checks, progress. Commands import these, never each other.

pub mod args;
pub mod checks;
pub mod curves;
pub mod output;
pub mod progress;
pub mod run_files;
