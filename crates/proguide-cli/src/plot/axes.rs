//! Data extents, tick placement and the axis type.

use super::*;

/// Extent of finite values.
#[derive(Clone, Copy)]
pub(crate) struct Extent {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
}

impl Extent {
    pub(crate) fn new() -> Extent {
        Extent {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }
    pub(crate) fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.lo > self.hi
    }
    /// The range with a 5 % margin on both sides (or fixed-up user range).
    pub(crate) fn padded(self) -> (f64, f64) {
        if self.is_empty() {
            return (0.0, 1.0);
        }
        let span = self.hi - self.lo;
        if span <= 0.0 || !span.is_finite() {
            let d = (self.lo.abs() * 0.05).max(0.5);
            return (self.lo - d, self.hi + d);
        }
        (self.lo - 0.05 * span, self.hi + 0.05 * span)
    }
}

/// Makes a user-given range usable: finite, ordered, non-empty.
pub(crate) fn fix_range((a, b): (f64, f64)) -> Option<(f64, f64)> {
    if !a.is_finite() || !b.is_finite() {
        return None;
    }
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    if hi - lo <= 0.0 {
        let d = (lo.abs() * 0.05).max(0.5);
        return Some((lo - d, hi + d));
    }
    Some((lo, hi))
}

pub(crate) fn data_extents(panel: &Panel) -> (Extent, Extent) {
    let mut ex = Extent::new();
    let mut ey = Extent::new();
    for s in &panel.series {
        for (x, y) in s.xs.iter().zip(&s.ys) {
            if x.is_finite() && y.is_finite() {
                ex.add(*x);
                ey.add(*y);
            }
        }
    }
    for b in &panel.bands {
        match &b.shape {
            BandShape::Curve { xs, lo, hi } => {
                for ((x, l), h) in xs.iter().zip(lo).zip(hi) {
                    if x.is_finite() && l.is_finite() && h.is_finite() {
                        ex.add(*x);
                        ey.add(*l);
                        ey.add(*h);
                    }
                }
            }
            BandShape::Polygon { xs, ys } => {
                for (x, y) in xs.iter().zip(ys) {
                    if x.is_finite() && y.is_finite() {
                        ex.add(*x);
                        ey.add(*y);
                    }
                }
            }
            BandShape::Strip { upper, lower } => {
                for (x, y) in upper.iter().chain(lower) {
                    if x.is_finite() && y.is_finite() {
                        ex.add(*x);
                        ey.add(*y);
                    }
                }
            }
        }
    }
    for r in &panel.rects {
        if [r.x0, r.y0, r.x1, r.y1].iter().all(|v| v.is_finite()) {
            ex.add(r.x0);
            ex.add(r.x1);
            ey.add(r.y0);
            ey.add(r.y1);
        }
    }
    for m in &panel.markers {
        if m.x.is_finite() && m.y.is_finite() {
            ex.add(m.x);
            ey.add(m.y);
        }
    }
    for l in &panel.ref_lines {
        match l.orientation {
            Orientation::Vertical => ex.add(l.value),
            Orientation::Horizontal => ey.add(l.value),
        }
    }
    (ex, ey)
}

/// "Nice" tick positions in `[lo, hi]`, at most about `max_ticks`, and the
/// number of decimals to print them with.
pub(crate) fn nice_ticks(lo: f64, hi: f64, max_ticks: usize) -> (Vec<f64>, usize) {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return (vec![lo], 2);
    }
    let raw = span / max_ticks.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let mut step = mag * 10.0;
    let mut frac_digit = 0;
    for (m, extra) in [(1.0, 0), (2.0, 0), (2.5, 1), (5.0, 0), (10.0, 0)] {
        if m * mag >= raw {
            step = m * mag;
            frac_digit = extra;
            break;
        }
    }
    // 2.5 x 10^k needs one more decimal than 10^k, none from k = 1 on (25, not 25.0).
    let decimals = ((-step.log10().floor() + frac_digit as f64).max(0.0) as usize).min(12);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks = (first..=last)
        .take(200)
        .map(|i| {
            let v = i as f64 * step;
            if v.abs() < step * 1e-9 {
                0.0
            } else {
                v
            }
        })
        .collect();
    (ticks, decimals)
}

pub(crate) fn fmt_tick(v: f64, decimals: usize) -> String {
    if v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A linear f64 axis with precomputed tick positions (no minor grid).
pub(crate) struct Axis {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) ticks: Vec<f64>,
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let f = (value - self.lo) / (self.hi - self.lo);
        let px = limit.0 as f64 + f * (limit.1 - limit.0) as f64;
        // `as` saturates (NaN -> 0); clamp far-away points so that lines
        // towards them keep their direction without overflowing.
        px.clamp(-1e6, 1e6).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

pub(crate) const MARGIN: u32 = 8;
pub(crate) const MARGIN_RIGHT: u32 = 22;

/// A point in data coordinates.
pub(crate) type Pt = (f64, f64);
