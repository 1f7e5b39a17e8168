//! One file per command. Commands share code only through the modules
//! below them (`common`, `runs`, `plot`), never with each other.

pub mod condition;
pub mod fit;
pub mod guide;
pub mod optimize;
pub mod plan;
pub mod plot;
pub mod query;
pub mod relevance;
pub mod reproduce;
pub mod robot;
pub mod sample;
pub mod serve;
pub mod train;
