//! `proguide plot FILE [FILE] [-o out.png] [--svg]`: a figure of any file the
//! command line writes (docs/cli.md); the work is in `view`.

use crate::view::{draw, PlotRequest};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// `proguide plot`
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// The file to draw, or two files of the same kind drawn side by side
    /// (before and after).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Output image (default: the first file with `.png`, or `.svg` with --svg).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Write SVG instead of PNG.
    #[arg(long)]
    pub svg: bool,
    /// A ProMP: overlay the demonstrations it came from (CSV, JSON dataset or
    /// NPY), resampled to its steps over the sample index.
    #[arg(long, value_name = "FILE")]
    pub demos: Option<PathBuf>,
    /// A ProMP, an optimize result or a modes file: also draw K samples.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub samples: usize,
    /// Seed of --samples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A mapping model: also infer every mode at this environment (comma separated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub env: Option<Vec<f64>>,
    /// A plan CSV: the built-in robot whose joint limits are drawn (iiwa14 or panda).
    #[arg(long, default_value = "iiwa14")]
    pub robot: String,
    /// Size of each panel in pixels, WxH (default 480x400; 960x400 for a
    /// relevance heat map).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub panel: Option<(u32, u32)>,
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("expected WxH in pixels (e.g. 480x400), got {s:?}"))?;
    let px = |v: &str| -> std::result::Result<u32, String> {
        let n: u32 = v
            .trim()
            .parse()
            .map_err(|_| format!("expected WxH in pixels (e.g. 480x400), got {s:?}"))?;
        if !(100..=4000).contains(&n) {
            return Err(format!("{n} px is outside 100..=4000"));
        }
        Ok(n)
    };
    Ok((px(w)?, px(h)?))
}

/// `proguide plot`
pub fn plot(a: PlotArgs) -> Result<()> {
    draw(PlotRequest {
        files: a.files,
        out: a.out,
        svg: a.svg,
        demos: a.demos,
        samples: a.samples,
        seed: a.seed,
        env: a.env,
        robot: a.robot,
        panel: a.panel,
    })
}
