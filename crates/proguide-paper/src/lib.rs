//! # proguide-paper
//!
//! The studies of Ewerton et al. 2019, "Learning Trajectory Distributions
//! for Assisted Teleoperation and Path Planning", reproduced with the
//! `proguide` library: Fig. 3 (preserving irrelevant variance), Fig. 4 (PRO
//! against RWR and RWPO on the window task), the beam through a window
//! with its teleoperation study (§5.1) and the teleoperated arm in a
//! changing scene (§5.4). The studies compute results; `proguide
//! reproduce` writes the files, plots and reports around them.
//!
//! The particle and arm experiments (§5.2, §5.3) are the library's
//! training of its built-in tasks ([`proguide::trainer`]), which `proguide
//! train` offers as well. This crate is not published.
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: it is true for NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod beam;
pub mod fig3;
pub mod fig4;
pub mod summary;
pub mod teleop_arm;
