//! One file per command. Commands share code only through the modules
//! below them (`common`, `runs`, `plot`), never with each other.

pub mod condition;
pub mod fit;
pub mod guide;
pub mod optimize;
pub mod plot;
pub mod relevance;
pub mod robot;
pub mod sample;
