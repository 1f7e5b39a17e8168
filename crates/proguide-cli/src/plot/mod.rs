//! Plotting: a small data-in, PNG-out layer over `plotters`.
//!
//! The API takes plain slices and vectors, never the library's types, so the
//! commands that reproduce the paper's figures only convert their data into
//! [`Panel`]s and call [`render_png`]. A figure is a grid of panels (rows x
//! cols) with an optional figure title; each panel is a cartesian plot that can
//! hold, drawn in this order: filled rectangles (walls), filled bands (±2σ
//! tubes of trajectory distributions, lo/hi bands of curves), a grouped bar
//! chart, line/point/dashed series, reference lines and labelled markers, and
//! a legend.
//!
//! Text uses the embedded DejaVu Sans font (registered once, never a system
//! font). Non-finite values (NaN, ±inf) are skipped everywhere; a NaN inside a
//! series breaks the polyline, which is also how many sample trajectories can
//! share one [`Series`] (see [`Series::many`]).

// Not every item is used by every command build; keep the API whole.
#![allow(dead_code)]

pub mod arm;
mod axes;
pub mod beam;
pub mod declared;
mod elements;
pub mod fig3;
pub mod fig4;
pub mod files;
mod panel;
pub mod particle;
mod render;
pub mod teleop;
#[cfg(test)]
mod tests;
mod text;
pub mod trajectories;

use axes::*;
use elements::finite_pairs;
pub use elements::{
    Band, BandShape, BarGroup, Bars, LegendPos, Marker, MarkerShape, Orientation, Panel, Rect,
    RefLine, Rgb, Series, Style,
};
use panel::*;
#[cfg(test)]
use render::title_height;
use render::DrawResult;
use render::Fonts;
#[allow(unused_imports)] // render_svg and render_rgb complete the API (tests use them)
pub use render::{render_png, render_rgb, render_svg};

/// One method's distribution on one held-out environment, inferred by the
/// caller (plots draw data; they do not query mappings).
pub struct HeldOutDraw {
    /// The inferred ProMP (the best mode's).
    pub promp: proguide::ProMp,
    /// Trajectories sampled from it (`T x D` each; empty if none are drawn).
    pub samples: Vec<Vec<f64>>,
}
use text::*;

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{bail, Context};
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
