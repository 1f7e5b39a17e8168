//! Objectives and their batched evaluation (docs/formats.md).
//!
//! An objective maps a trajectory (`T x D` positions) to a scalar `o` (lower is
//! better); PRO turns it into a reward `R = exp(-beta o)` (paper §3.2). Every
//! objective may carry additive terms (`o + sum_k weight_k * term_k`, paper §5.1
//! and §5.3). Objectives are evaluated on whole batches of weight vectors:
//! the positions are computed with one matrix product per DoF into a reusable
//! workspace, and only at the phases an objective needs (`start`, `end` and
//! `via_at` need one phase, not the whole trajectory), with no per-sample
//! allocation.

use crate::basis::{phase, Basis};
use crate::error::{check_finite, Error, Result};
use crate::geometry::{WallWithHole, HOLE_HALF_HEIGHT, WALL_HALF_WIDTH};
use crate::simd::{dispatch_wide, reduce_lanes, sum_lanes, LANES};
use serde::{Deserialize, Serialize};

/// The closed set of objective kinds (names are a contract, docs/formats.md).
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// `|tau(0) - p|`.
    Start {
        /// Target point (one coordinate per DoF).
        point: Vec<f64>,
    },
    /// `|tau(T-1) - p|`.
    End {
        /// Target point.
        point: Vec<f64>,
    },
    /// `min_t |tau_dofs(t) - p|`.
    Via {
        /// Target point (one coordinate per listed DoF).
        point: Vec<f64>,
        /// Compared DoFs (all when `None`).
        dofs: Option<Vec<usize>>,
    },
    /// `|tau(z*) - p|` at a fixed phase `z*`.
    ViaAt {
        /// Target point.
        point: Vec<f64>,
        /// Phase `z*` in `[0, 1]`.
        phase: f64,
    },
    /// `-min_t sd(tau(t))`: minus the minimum signed distance to a wall
    /// with a hole (the particle task's obstacle, paper §5.2).
    Walls {
        /// The wall.
        wall: WallWithHole,
    },
    /// `max(-min_t |tau_dofs(t) - p|, -clip)` (paper §5.3 `o_2`).
    Clearance {
        /// Obstacle position.
        point: Vec<f64>,
        /// Clip distance (default 0.2).
        clip: f64,
        /// Compared DoFs (default `[0, 1]`).
        dofs: Vec<usize>,
    },
    /// Sum of step lengths (finite differences).
    Length {
        /// DoFs included (all when `None`).
        dofs: Option<Vec<usize>>,
    },
    /// Mean magnitude of the third finite difference per step (no division by dt).
    Jerk {
        /// DoFs included (all when `None`).
        dofs: Option<Vec<usize>>,
    },
    /// `(1/T) sum_t |tau(t) - tau_direct(t)|`, the straight line from `from` to `to` (paper §5.3 `d`).
    DirectPath {
        /// Start of the direct path.
        from: Vec<f64>,
        /// End of the direct path.
        to: Vec<f64>,
    },
}

impl Kind {
    /// The kind's name as written in task files.
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Start { .. } => "start",
            Kind::End { .. } => "end",
            Kind::Via { .. } => "via",
            Kind::ViaAt { .. } => "via_at",
            Kind::Walls { .. } => "walls",
            Kind::Clearance { .. } => "clearance",
            Kind::Length { .. } => "length",
            Kind::Jerk { .. } => "jerk",
            Kind::DirectPath { .. } => "direct_path",
        }
    }

    /// The single phase this kind reads, if it needs only one.
    fn single_phase(&self) -> Option<f64> {
        match self {
            Kind::Start { .. } => Some(0.0),
            Kind::End { .. } => Some(1.0),
            Kind::ViaAt { phase, .. } => Some(*phase),
            _ => None,
        }
    }

    /// Validate parameters against the number of DoFs; `field` prefixes errors.
    pub fn validate(&self, dofs: usize, field: &str) -> Result<()> {
        let point_len = |p: &Vec<f64>, want: usize, what: &str| -> Result<()> {
            if p.len() != want {
                return Err(Error::invalid(
                    format!("{field}.{what}"),
                    format!("expected {want} coordinates, got {}", p.len()),
                ));
            }
            check_finite(&format!("{field}.{what}"), p)
        };
        let check_dofs = |ds: &[usize]| -> Result<()> {
            if ds.is_empty() {
                return Err(Error::invalid(format!("{field}.dofs"), "must not be empty"));
            }
            if let Some(d) = ds.iter().find(|&&d| d >= dofs) {
                return Err(Error::invalid(
                    format!("{field}.dofs"),
                    format!("DoF index {d} out of range (the trajectory has {dofs} DoFs)"),
                ));
            }
            Ok(())
        };
        match self {
            Kind::Start { point } | Kind::End { point } => point_len(point, dofs, "point"),
            Kind::Via { point, dofs: ds } => match ds {
                Some(ds) => {
                    check_dofs(ds)?;
                    point_len(point, ds.len(), "point")
                }
                None => point_len(point, dofs, "point"),
            },
            Kind::ViaAt { point, phase } => {
                if !(phase.is_finite() && (0.0..=1.0).contains(phase)) {
                    return Err(Error::invalid(
                        format!("{field}.phase"),
                        format!("must be in [0, 1], got {phase}"),
                    ));
                }
                point_len(point, dofs, "point")
            }
            Kind::Walls { .. } => {
                if dofs < 2 {
                    return Err(Error::invalid(
                        field,
                        "walls needs a 2-D trajectory (DoFs 0 and 1)",
                    ));
                }
                Ok(())
            }
            Kind::Clearance {
                point,
                clip,
                dofs: ds,
            } => {
                check_dofs(ds)?;
                if !(clip.is_finite() && *clip > 0.0) {
                    return Err(Error::invalid(
                        format!("{field}.clip"),
                        format!("must be positive, got {clip}"),
                    ));
                }
                point_len(point, ds.len(), "point")
            }
            Kind::Length { dofs: ds } | Kind::Jerk { dofs: ds } => match ds {
                Some(ds) => check_dofs(ds),
                None => Ok(()),
            },
            Kind::DirectPath { from, to } => {
                point_len(from, dofs, "from")?;
                point_len(to, dofs, "to")
            }
        }
    }

    /// Evaluate on one trajectory view.
    #[inline]
    fn eval(&self, v: &View<'_>, row: usize, full: usize) -> f64 {
        match self {
            Kind::Start { point } | Kind::End { point } | Kind::ViaAt { point, .. } => {
                dist_all(v, row, point)
            }
            Kind::Via { point, dofs: None } => min_dist2_all(v, full, point).sqrt(),
            Kind::Via {
                point,
                dofs: Some(ds),
            } => {
                let mut best = f64::INFINITY;
                for t in 0..full {
                    best = best.min(dist2_sel(v, t, ds, point));
                }
                best.sqrt()
            }
            Kind::Walls { wall } => {
                let xs = v.plane(0, full);
                let ys = v.plane(1, full);
                -wall.min_signed_distance(xs, ys)
            }
            Kind::Clearance { point, clip, dofs } => {
                let best = if dofs.len() == 2 {
                    min_dist_2d(v.plane(dofs[0], full), v.plane(dofs[1], full), point)
                } else {
                    let mut best = f64::INFINITY;
                    for t in 0..full {
                        best = best.min(dist2_sel(v, t, dofs, point));
                    }
                    best.sqrt()
                };
                (-best).max(-clip)
            }
            Kind::Length { dofs } => {
                let mut total = 0.0;
                for t in 1..full {
                    let mut s = 0.0;
                    for_dofs(v.dofs, dofs, |d| {
                        let x = v.at(t, d) - v.at(t - 1, d);
                        s += x * x;
                    });
                    total += s.sqrt();
                }
                total
            }
            Kind::Jerk { dofs } => {
                if full < 4 {
                    return 0.0;
                }
                let mut total = 0.0;
                for t in 0..full - 3 {
                    let mut s = 0.0;
                    for_dofs(v.dofs, dofs, |d| {
                        let x = v.at(t + 3, d) - 3.0 * v.at(t + 2, d) + 3.0 * v.at(t + 1, d)
                            - v.at(t, d);
                        s += x * x;
                    });
                    total += s.sqrt();
                }
                total / (full - 3) as f64
            }
            Kind::DirectPath { from, to } if v.dofs == 2 => {
                mean_dist_direct_2d(v.plane(0, full), v.plane(1, full), from, to)
            }
            Kind::DirectPath { from, to } => {
                let mut total = 0.0;
                for t in 0..full {
                    let z = phase(t, full);
                    let mut s = 0.0;
                    for d in 0..v.dofs {
                        let x = v.at(t, d) - (from[d] + z * (to[d] - from[d]));
                        s += x * x;
                    }
                    total += s.sqrt();
                }
                total / full as f64
            }
        }
    }
}

dispatch_wide! {
/// `(1/T) sum_t |(xs[t], ys[t]) - (from + z_t (to - from))|` with
/// `z_t = t / (T - 1)`: the 2-D `DirectPath` term. The distances are computed
/// and accumulated 8 lanes at a time (packed square roots, 8 independent
/// partial sums combined by [`sum_lanes`], then the remainder): the same
/// value as the per-step sum up to rounding (a few ulps), and the same bits
/// on every machine and thread count.
fn mean_dist_direct_2d(xs: &[f64], ys: &[f64], from: &[f64], to: &[f64]) -> f64 = direct_2d_body;
    features: ["avx512f", "avx2"]
}

#[inline(always)]
fn direct_2d_body(xs: &[f64], ys: &[f64], from: &[f64], to: &[f64]) -> f64 {
    const L: usize = LANES;
    const LANE: [f64; L] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
    let n = xs.len().min(ys.len());
    if n == 0 {
        return f64::NAN;
    }
    let (xs, ys) = (&xs[..n], &ys[..n]);
    let (fx, fy) = (from[0], from[1]);
    let (gx, gy) = (to[0] - fx, to[1] - fy);
    // z_t = t * (1 / (T - 1)): one rounding more than the division, no divide in the loop.
    let step = if n <= 1 { 0.0 } else { 1.0 / (n - 1) as f64 };
    let mut acc = [0.0; L];
    let mut base = 0.0f64; // the chunk's first step as f64, exact
    for (x, y) in xs.chunks_exact(L).zip(ys.chunks_exact(L)) {
        for l in 0..L {
            let z = (base + LANE[l]) * step;
            let dx = x[l] - (fx + z * gx);
            let dy = y[l] - (fy + z * gy);
            acc[l] += (dx * dx + dy * dy).sqrt();
        }
        base += L as f64;
    }
    let mut total = sum_lanes(acc);
    for t in n - n % L..n {
        let z = t as f64 * step;
        let dx = xs[t] - (fx + z * gx);
        let dy = ys[t] - (fy + z * gy);
        total += (dx * dx + dy * dy).sqrt();
    }
    total / n as f64
}

/// `min_t |(xs[t], ys[t]) - p|` without bounds checks in the loop (8 lanes;
/// the comparison form compiles to packed minimum instructions).
#[inline]
fn min_dist_2d(xs: &[f64], ys: &[f64], p: &[f64]) -> f64 {
    const L: usize = LANES;
    let (px, py) = (p[0], p[1]);
    let n = xs.len().min(ys.len());
    let (xs, ys) = (&xs[..n], &ys[..n]);
    let mut best = [f64::INFINITY; L];
    let xc = xs.chunks_exact(L);
    let yc = ys.chunks_exact(L);
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (x, y) in xc.zip(yc) {
        for l in 0..L {
            let dx = x[l] - px;
            let dy = y[l] - py;
            let d = dx * dx + dy * dy;
            best[l] = if d < best[l] { d } else { best[l] };
        }
    }
    // The lanes hold sums of squares (never NaN, never -0.0): any order of
    // the minimum gives the same bits.
    let mut b = reduce_lanes(best, |u, v| if v < u { v } else { u });
    for (x, y) in xr.iter().zip(yr) {
        let dx = x - px;
        let dy = y - py;
        let d = dx * dx + dy * dy;
        b = if d < b { d } else { b };
    }
    b.sqrt()
}

#[inline]
fn for_dofs(n: usize, dofs: &Option<Vec<usize>>, mut f: impl FnMut(usize)) {
    match dofs {
        None => (0..n).for_each(&mut f),
        Some(ds) => ds.iter().copied().for_each(f),
    }
}

#[inline]
fn dist2_all(v: &View<'_>, t: usize, p: &[f64]) -> f64 {
    let mut s = 0.0;
    for (d, pd) in p.iter().enumerate() {
        let x = v.at(t, d) - pd;
        s += x * x;
    }
    s
}

#[inline]
fn dist2_sel(v: &View<'_>, t: usize, ds: &[usize], p: &[f64]) -> f64 {
    let mut s = 0.0;
    for (&d, pd) in ds.iter().zip(p) {
        let x = v.at(t, d) - pd;
        s += x * x;
    }
    s
}

dispatch_wide! {
/// `min_t |tau(t) - p|^2` over the first `full` rows, all DoFs: eight time
/// steps at a time, compiled for the widest vector unit available (the
/// same operations in the same order per time step as [`dist2_all`], so the
/// result is bit-identical to the plain loop).
fn min_dist2_all(v: &View<'_>, full: usize, p: &[f64]) -> f64 = min_dist2_body;
    features: ["avx512f", "avx2"]
}

#[inline(always)]
fn min_dist2_body(v: &View<'_>, full: usize, p: &[f64]) -> f64 {
    const L: usize = LANES;
    let mut acc = [f64::INFINITY; L];
    let mut t = 0;
    while t + L <= full {
        let mut s = [0.0f64; L];
        for (d, pd) in p.iter().enumerate() {
            let off = d * v.stride + t;
            let plane: &[f64; L] = v.data[off..off + L].try_into().expect("8 steps");
            for k in 0..L {
                let x = plane[k] - pd;
                s[k] += x * x;
            }
        }
        for k in 0..L {
            acc[k] = acc[k].min(s[k]);
        }
        t += L;
    }
    let mut best = reduce_lanes(acc, f64::min);
    for t in t..full {
        best = best.min(dist2_all(v, t, p));
    }
    best
}

#[inline]
fn dist_all(v: &View<'_>, t: usize, p: &[f64]) -> f64 {
    dist2_all(v, t, p).sqrt()
}

/// A read-only view of one trajectory inside a batch workspace: DoF `d` at
/// row `t` is `data[d * stride + t]`.
struct View<'a> {
    data: &'a [f64],
    stride: usize,
    dofs: usize,
}

impl View<'_> {
    #[inline]
    fn at(&self, t: usize, d: usize) -> f64 {
        self.data[d * self.stride + t]
    }
    #[inline]
    fn plane(&self, d: usize, len: usize) -> &[f64] {
        &self.data[d * self.stride..d * self.stride + len]
    }
}

/// An additive term `weight * kind`.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// Positive weight.
    pub weight: f64,
    /// The term's kind.
    pub kind: Kind,
}

/// A named objective with optional additive terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Unique name (keys the traces).
    pub name: String,
    /// The main term.
    pub kind: Kind,
    /// Additive terms.
    pub add: Vec<Term>,
}

impl Objective {
    /// An objective without additive terms, named after its kind.
    pub fn new(kind: Kind) -> Self {
        Objective {
            name: kind.name().to_string(),
            kind,
            add: Vec::new(),
        }
    }

    /// Evaluate on one trajectory (row-major `T x D`). Convenience for tests and
    /// reporting; the optimizers use [`TrajectoryCost`].
    pub fn eval_trajectory(&self, traj: &[f64], dofs: usize) -> f64 {
        let steps = traj.len() / dofs;
        let mut planes = vec![0.0; traj.len() + 3 * dofs];
        let stride = steps + 3;
        for t in 0..steps {
            for d in 0..dofs {
                planes[d * stride + t] = traj[t * dofs + d];
            }
        }
        // Single-phase kinds read the trajectory at their phase; append those rows.
        let mut extra = steps;
        let mut rows = Vec::new();
        for k in std::iter::once(&self.kind).chain(self.add.iter().map(|t| &t.kind)) {
            let row = match k.single_phase() {
                Some(z) => {
                    let pos = (z * (steps - 1) as f64).round() as usize;
                    if (z * (steps - 1) as f64 - pos as f64).abs() < 1e-12 {
                        pos
                    } else {
                        // Linear interpolation between grid steps.
                        let u = z * (steps - 1) as f64;
                        let i0 = (u.floor() as usize).min(steps - 2);
                        let a = u - i0 as f64;
                        for d in 0..dofs {
                            planes[d * stride + extra] =
                                (1.0 - a) * traj[i0 * dofs + d] + a * traj[(i0 + 1) * dofs + d];
                        }
                        extra += 1;
                        extra - 1
                    }
                }
                None => 0,
            };
            rows.push(row);
        }
        let v = View {
            data: &planes,
            stride,
            dofs,
        };
        let mut o = self.kind.eval(&v, rows[0], steps);
        for (t, &row) in self.add.iter().zip(&rows[1..]) {
            o += t.weight * t.kind.eval(&v, row, steps);
        }
        o
    }
}

/// Assign unique names: the kind's name, or `kind_k` when a kind repeats
/// (docs/formats.md). Explicit names are kept and must be unique.
pub fn assign_names(kinds: Vec<(Option<String>, Kind, Vec<Term>)>) -> Result<Vec<Objective>> {
    let mut counts = std::collections::HashMap::new();
    for (name, kind, _) in &kinds {
        if name.is_none() {
            *counts.entry(kind.name()).or_insert(0usize) += 1;
        }
    }
    let mut seen = std::collections::HashMap::<&'static str, usize>::new();
    let mut out: Vec<Objective> = Vec::new();
    for (name, kind, add) in kinds {
        let name = match name {
            Some(n) => n,
            None => {
                let k = kind.name();
                if counts[k] > 1 {
                    let i = seen.entry(k).or_insert(0);
                    *i += 1;
                    format!("{k}_{i}")
                } else {
                    k.to_string()
                }
            }
        };
        if out.iter().any(|o| o.name == name) {
            return Err(Error::invalid(
                "objective.name",
                format!("objective name {name:?} is used twice"),
            ));
        }
        out.push(Objective { name, kind, add });
    }
    Ok(out)
}

/// Something that evaluates objectives on batches of weight vectors: the
/// interface the optimizers ([`crate::optimizer`]) drive.
pub trait CostModel: Sync {
    /// Length of a weight vector.
    fn dim(&self) -> usize;
    /// Objective names, in the order they are optimized.
    fn objective_names(&self) -> Vec<String>;
    /// Evaluate objective `k` on `out.len()` weight vectors (`samples` row-major
    /// `out.len() x dim`); `workspace` is scratch the implementation may resize.
    fn evaluate(&self, k: usize, samples: &[f64], out: &mut [f64], workspace: &mut Vec<f64>);
    /// `(blocks, block_len)`: how the weight vector splits into DoFs of `N`
    /// basis weights (used by RWPO's per-index relevance). Default: one block.
    fn blocks(&self) -> (usize, usize) {
        (1, self.dim())
    }
    /// How many `f64` values evaluating one sample needs in the workspace
    /// (checked against the batch limits before a batch is allocated).
    /// Default: [`CostModel::dim`].
    fn values_per_sample(&self) -> usize {
        self.dim()
    }
}

/// Per-objective evaluation plan: the phases at which positions are computed.
#[derive(Debug, Clone)]
struct Plan {
    /// Design rows (`P x N`, row-major).
    design: Vec<f64>,
    /// Number of rows `P`.
    rows: usize,
    /// Number of leading rows forming the full grid (0 if not needed).
    full: usize,
    /// Row read by each term (main first) that reads a single phase.
    term_rows: Vec<usize>,
}

/// Objectives on trajectories of a ProMP basis: the [`CostModel`] used for
/// trajectory optimization.
#[derive(Debug, Clone)]
pub struct TrajectoryCost {
    basis: Basis,
    steps: usize,
    dofs: usize,
    objectives: Vec<Objective>,
    plans: Vec<Plan>,
}

impl TrajectoryCost {
    /// Compile objectives for a basis, number of steps and DoFs (validates them).
    pub fn new(
        basis: &Basis,
        steps: usize,
        dofs: usize,
        objectives: Vec<Objective>,
    ) -> Result<Self> {
        if objectives.is_empty() {
            return Err(Error::invalid("objective", "no objectives given"));
        }
        crate::limits::check_promp_shape(dofs, basis.n, steps, false)?;
        basis.validate()?;
        if steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {steps}"),
            ));
        }
        basis.check_design(steps)?;
        let n = basis.n;
        let grid = basis.design(steps);
        let mut plans = Vec::new();
        for (i, o) in objectives.iter().enumerate() {
            let field = format!("objective[{i}] ({})", o.name);
            o.kind.validate(dofs, &field)?;
            for (j, t) in o.add.iter().enumerate() {
                t.kind.validate(dofs, &format!("{field}.add[{j}]"))?;
                if !(t.weight.is_finite()
                    && t.weight > 0.0
                    && t.weight <= crate::limits::MAX_ABS_VALUE)
                {
                    return Err(Error::invalid(
                        format!("{field}.add[{j}].weight"),
                        format!("must be positive, got {}", t.weight),
                    ));
                }
            }
            let kinds: Vec<&Kind> = std::iter::once(&o.kind)
                .chain(o.add.iter().map(|t| &t.kind))
                .collect();
            let needs_full = kinds.iter().any(|k| k.single_phase().is_none());
            let mut design = if needs_full { grid.clone() } else { Vec::new() };
            let full = if needs_full { steps } else { 0 };
            let mut rows = full;
            let mut term_rows = Vec::new();
            for k in &kinds {
                match k.single_phase() {
                    Some(z) => {
                        // Reuse a grid row when the phase is on the grid.
                        let u = z * (steps - 1) as f64;
                        if needs_full && (u - u.round()).abs() < 1e-12 {
                            term_rows.push(u.round() as usize);
                        } else {
                            design.extend(basis.activations(z));
                            term_rows.push(rows);
                            rows += 1;
                        }
                    }
                    None => term_rows.push(0),
                }
            }
            debug_assert_eq!(design.len(), rows * n);
            plans.push(Plan {
                design,
                rows,
                full,
                term_rows,
            });
        }
        Ok(TrajectoryCost {
            basis: basis.clone(),
            steps,
            dofs,
            objectives,
            plans,
        })
    }

    /// The objectives.
    pub fn objectives(&self) -> &[Objective] {
        &self.objectives
    }

    /// Number of DoFs.
    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// Number of time steps.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The basis.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// Evaluate every objective on one weight vector.
    pub fn evaluate_all(&self, w: &[f64]) -> Vec<f64> {
        let mut ws = Vec::new();
        let mut out = [0.0];
        (0..self.objectives.len())
            .map(|k| {
                self.evaluate(k, w, &mut out, &mut ws);
                out[0]
            })
            .collect()
    }
}

impl CostModel for TrajectoryCost {
    fn dim(&self) -> usize {
        self.dofs * self.basis.n
    }

    fn objective_names(&self) -> Vec<String> {
        self.objectives.iter().map(|o| o.name.clone()).collect()
    }

    fn blocks(&self) -> (usize, usize) {
        (self.dofs, self.basis.n)
    }

    fn values_per_sample(&self) -> usize {
        let rows = self.plans.iter().map(|p| p.rows).max().unwrap_or(0);
        self.dofs.saturating_mul(rows)
    }

    fn evaluate(&self, k: usize, samples: &[f64], out: &mut [f64], workspace: &mut Vec<f64>) {
        let plan = &self.plans[k];
        let obj = &self.objectives[k];
        let s = out.len();
        let n = self.basis.n;
        let w = self.dim();
        let p = plan.rows;
        assert_eq!(samples.len(), s * w, "sample batch has the wrong size");
        // Only grow: objectives of different sizes share the workspace, and
        // every entry used is overwritten by the products below.
        if workspace.len() < self.dofs * s * p {
            workspace.resize(self.dofs * s * p, 0.0);
        }
        let phi = faer::MatRef::from_row_major_slice(&plan.design, p, n);
        for d in 0..self.dofs {
            let dst = faer::MatMut::from_column_major_slice_mut(
                &mut workspace[d * s * p..(d + 1) * s * p],
                p,
                s,
            );
            let rhs = faer::MatRef::from_column_major_slice_with_stride(&samples[d * n..], n, s, w);
            faer::linalg::matmul::matmul(dst, faer::Accum::Replace, phi, rhs, 1.0, faer::Par::Seq);
        }
        for (i, o) in out.iter_mut().enumerate() {
            // Sample i of DoF d occupies workspace[d*s*p + i*p .. + p]; a view
            // with stride s*p starting at i*p addresses all DoFs.
            let v = View {
                data: &workspace[i * p..],
                stride: s * p,
                dofs: self.dofs,
            };
            let mut val = obj.kind.eval(&v, plan.term_rows[0], plan.full);
            for (t, &row) in obj.add.iter().zip(&plan.term_rows[1..]) {
                val += t.weight * t.kind.eval(&v, row, plan.full);
            }
            *o = val;
        }
    }
}

/// An objective as written in a task file (TOML `[[objective]]` table or JSON).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveSpec {
    /// Kind name (docs/formats.md table).
    pub kind: String,
    /// Optional unique name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// `point` parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
    /// `dofs` parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dofs: Option<Vec<usize>>,
    /// `phase` parameter (`via_at`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<f64>,
    /// `clip` parameter (`clearance`, default 0.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip: Option<f64>,
    /// `from` parameter (`direct_path`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<Vec<f64>>,
    /// `to` parameter (`direct_path`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<Vec<f64>>,
    /// Environment `[x_c, y_c, x_g, y_g]` (`walls`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<Vec<f64>>,
    /// Weight (only for additive terms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight: Option<f64>,
    /// Additive terms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub add: Vec<ObjectiveSpec>,
}

impl ObjectiveSpec {
    /// The wall of a `walls` objective: `env = [x_c, y_c, x_g, y_g]` (the
    /// particle task's environment; only the hole center is used), with the
    /// particle task's half sizes [`WALL_HALF_WIDTH`] and
    /// [`HOLE_HALF_HEIGHT`].
    fn wall(&self, field: &str) -> Result<WallWithHole> {
        let env = self.env.as_ref().ok_or_else(|| {
            Error::invalid(
                format!("{field}.env"),
                "objective kind \"walls\" needs `env`",
            )
        })?;
        if env.len() != 4 {
            return Err(Error::invalid(
                format!("{field}.env"),
                format!(
                    "the walls objective needs 4 values [xc, yc, xg, yg], got {}",
                    env.len()
                ),
            ));
        }
        check_finite(&format!("{field}.env"), env)?;
        Ok(WallWithHole {
            xc: env[0],
            yc: env[1],
            half_width: WALL_HALF_WIDTH,
            hole_half_height: HOLE_HALF_HEIGHT,
        })
    }

    /// Turn a spec into a kind; `field` names it in errors.
    pub fn to_kind(&self, field: &str) -> Result<Kind> {
        let need = |v: &Option<Vec<f64>>, what: &str| -> Result<Vec<f64>> {
            v.clone().ok_or_else(|| {
                Error::invalid(
                    format!("{field}.{what}"),
                    format!("objective kind {:?} needs `{what}`", self.kind),
                )
            })
        };
        Ok(match self.kind.as_str() {
            "start" => Kind::Start { point: need(&self.point, "point")? },
            "end" => Kind::End { point: need(&self.point, "point")? },
            "via" => Kind::Via {
                point: need(&self.point, "point")?,
                dofs: self.dofs.clone(),
            },
            "via_at" => Kind::ViaAt {
                point: need(&self.point, "point")?,
                phase: self.phase.ok_or_else(|| {
                    Error::invalid(format!("{field}.phase"), "objective kind \"via_at\" needs `phase`")
                })?,
            },
            "walls" => Kind::Walls {
                wall: self.wall(field)?,
            },
            "clearance" => Kind::Clearance {
                point: need(&self.point, "point")?,
                clip: self.clip.unwrap_or(0.2),
                dofs: self.dofs.clone().unwrap_or_else(|| vec![0, 1]),
            },
            "length" => Kind::Length { dofs: self.dofs.clone() },
            "jerk" => Kind::Jerk { dofs: self.dofs.clone() },
            "direct_path" => Kind::DirectPath {
                from: need(&self.from, "from")?,
                to: need(&self.to, "to")?,
            },
            other => {
                return Err(Error::invalid(
                    format!("{field}.kind"),
                    format!(
                        "unknown objective kind {other:?} (known: start, end, via, via_at, walls, clearance, length, jerk, direct_path)"
                    ),
                ))
            }
        })
    }
}

/// Build named objectives from specs (validating kinds, terms and weights).
pub fn objectives_from_specs(specs: &[ObjectiveSpec]) -> Result<Vec<Objective>> {
    let mut items = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let field = format!("objective[{i}]");
        if s.weight.is_some() {
            return Err(Error::invalid(
                format!("{field}.weight"),
                "`weight` is only allowed on additive terms (under `add`)",
            ));
        }
        let kind = s.to_kind(&field)?;
        let mut add = Vec::new();
        for (j, a) in s.add.iter().enumerate() {
            let f = format!("{field}.add[{j}]");
            if !a.add.is_empty() {
                return Err(Error::invalid(
                    f,
                    "additive terms cannot have terms of their own",
                ));
            }
            let weight = a.weight.ok_or_else(|| {
                Error::invalid(format!("{f}.weight"), "an additive term needs a `weight`")
            })?;
            add.push(Term {
                weight,
                kind: a.to_kind(&f)?,
            });
        }
        items.push((s.name.clone(), kind, add));
    }
    assign_names(items)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(steps: usize) -> Vec<f64> {
        (0..steps)
            .flat_map(|t| {
                let z = t as f64 / (steps - 1) as f64;
                [z, 2.0 * z]
            })
            .collect()
    }

    #[test]
    fn single_trajectory_values() {
        let tr = straight(11);
        let o = |k: Kind| Objective::new(k).eval_trajectory(&tr, 2);
        assert!(
            (o(Kind::Start {
                point: vec![0.0, 1.0]
            }) - 1.0)
                .abs()
                < 1e-12
        );
        assert!(
            (o(Kind::End {
                point: vec![1.0, 2.0]
            }))
            .abs()
                < 1e-12
        );
        // Closest grid point to (0.5, 0) on the line (z, 2z): min over grid.
        let via = o(Kind::Via {
            point: vec![0.5, 0.0],
            dofs: None,
        });
        let best = (0..11)
            .map(|t| {
                let z = t as f64 / 10.0;
                ((z - 0.5).powi(2) + (2.0 * z).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((via - best).abs() < 1e-12);
        let via_y = o(Kind::Via {
            point: vec![1.0],
            dofs: Some(vec![1]),
        });
        assert!(via_y.abs() < 1e-12); // y = 1 at z = 0.5, a grid point
        let len = o(Kind::Length { dofs: None });
        assert!((len - 5f64.sqrt()).abs() < 1e-12);
        assert!(o(Kind::Jerk { dofs: None }).abs() < 1e-12);
        let d = o(Kind::DirectPath {
            from: vec![0.0, 0.0],
            to: vec![1.0, 2.0],
        });
        assert!(d.abs() < 1e-12);
        let c = o(Kind::Clearance {
            point: vec![0.0, 0.0],
            clip: 0.2,
            dofs: vec![0, 1],
        });
        assert!((c - 0.0).abs() < 1e-12); // passes through the point: -0
        let c2 = o(Kind::Clearance {
            point: vec![5.0, 5.0],
            clip: 0.2,
            dofs: vec![0, 1],
        });
        assert!((c2 + 0.2).abs() < 1e-12); // far away: clipped
        let va = o(Kind::ViaAt {
            point: vec![0.25, 0.5],
            phase: 0.25,
        });
        assert!(va.abs() < 1e-12); // interpolated between grid steps
    }

    #[test]
    fn direct_path_2d_matches_the_per_step_sum() {
        // The packed 2-D loop against the definition, summed step by step,
        // for lengths around the 8-lane chunk: equal up to a few ulps.
        let (from, to) = ([0.45, -0.30], [0.61, 0.27]);
        for steps in [1usize, 2, 7, 8, 9, 16, 100, 101] {
            let tr: Vec<f64> = (0..steps)
                .flat_map(|t| {
                    let a = t as f64 * 0.37;
                    [
                        0.5 + 0.1 * a.sin(),
                        -0.2 + 0.05 * a.cos() + 0.003 * t as f64,
                    ]
                })
                .collect();
            let got = Objective::new(Kind::DirectPath {
                from: from.to_vec(),
                to: to.to_vec(),
            })
            .eval_trajectory(&tr, 2);
            let mut total = 0.0;
            for t in 0..steps {
                let z = crate::basis::phase(t, steps);
                let dx = tr[2 * t] - (from[0] + z * (to[0] - from[0]));
                let dy = tr[2 * t + 1] - (from[1] + z * (to[1] - from[1]));
                total += (dx * dx + dy * dy).sqrt();
            }
            let want = total / steps as f64;
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want,
                "steps {steps}: {got} vs {want}"
            );
            assert!(want > 0.0);
        }
    }

    #[test]
    fn jerk_of_cubic_is_constant() {
        // x = t^3 (in steps): third difference = 6 everywhere.
        let tr: Vec<f64> = (0..10).map(|t| (t as f64).powi(3)).collect();
        let j = Objective::new(Kind::Jerk { dofs: None }).eval_trajectory(&tr, 1);
        assert!((j - 6.0).abs() < 1e-9);
    }

    #[test]
    fn batched_matches_single() {
        let basis = Basis::new(6, None).unwrap();
        let steps = 30;
        let objs = objectives_from_specs(&[
            ObjectiveSpec {
                kind: "start".into(),
                point: Some(vec![0.1, 0.2]),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "via".into(),
                point: Some(vec![0.5, 0.5]),
                add: vec![ObjectiveSpec {
                    kind: "length".into(),
                    weight: Some(0.1),
                    ..Default::default()
                }],
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "via_at".into(),
                point: Some(vec![0.3, 0.3]),
                phase: Some(0.37),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "end".into(),
                point: Some(vec![0.9, 0.9]),
                ..Default::default()
            },
        ])
        .unwrap();
        let cost = TrajectoryCost::new(&basis, steps, 2, objs.clone()).unwrap();
        let mut rng = crate::rng::stream(1, "t", 0);
        let s = 7;
        let mut w = vec![0.0; s * 12];
        crate::rng::fill_normal(&mut rng, &mut w);
        let phi = basis.design(steps);
        let mut ws = Vec::new();
        for (k, o) in objs.iter().enumerate() {
            let mut out = vec![0.0; s];
            cost.evaluate(k, &w, &mut out, &mut ws);
            for i in 0..s {
                let tr = crate::promp::trajectory_from_design(
                    &phi,
                    steps,
                    6,
                    2,
                    &w[i * 12..(i + 1) * 12],
                );
                let single = if k == 2 {
                    // via_at at an off-grid phase: exact basis evaluation.
                    let a = basis.activations(0.37);
                    let x: f64 = (0..6).map(|j| a[j] * w[i * 12 + j]).sum();
                    let y: f64 = (0..6).map(|j| a[j] * w[i * 12 + 6 + j]).sum();
                    ((x - 0.3).powi(2) + (y - 0.3).powi(2)).sqrt()
                } else {
                    o.eval_trajectory(&tr, 2)
                };
                assert!(
                    (out[i] - single).abs() < 1e-12,
                    "objective {k} sample {i}: {} vs {single}",
                    out[i]
                );
            }
        }
    }

    #[test]
    fn spec_errors_name_the_field() {
        let e = objectives_from_specs(&[ObjectiveSpec {
            kind: "teleport".into(),
            ..Default::default()
        }])
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("objective[0].kind") && e.contains("teleport"),
            "{e}"
        );
        let e = objectives_from_specs(&[ObjectiveSpec {
            kind: "start".into(),
            ..Default::default()
        }])
        .unwrap_err()
        .to_string();
        assert!(e.contains("objective[0].point"), "{e}");
        let objs = objectives_from_specs(&[ObjectiveSpec {
            kind: "start".into(),
            point: Some(vec![0.0]),
            ..Default::default()
        }])
        .unwrap();
        let basis = Basis::new(4, None).unwrap();
        let e = TrajectoryCost::new(&basis, 10, 2, objs)
            .unwrap_err()
            .to_string();
        assert!(e.contains("point") && e.contains("expected 2"), "{e}");
        let neg = objectives_from_specs(&[ObjectiveSpec {
            kind: "start".into(),
            point: Some(vec![0.0, 0.0]),
            add: vec![ObjectiveSpec {
                kind: "length".into(),
                weight: Some(-1.0),
                ..Default::default()
            }],
            ..Default::default()
        }])
        .unwrap();
        assert!(TrajectoryCost::new(&basis, 10, 2, neg).is_err());
    }

    #[test]
    fn repeated_kinds_get_numbered_names() {
        let objs = objectives_from_specs(&[
            ObjectiveSpec {
                kind: "via".into(),
                point: Some(vec![0.0, 0.0]),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "via".into(),
                point: Some(vec![1.0, 0.0]),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "end".into(),
                point: Some(vec![1.0, 1.0]),
                ..Default::default()
            },
        ])
        .unwrap();
        let names: Vec<_> = objs.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["via_1", "via_2", "end"]);
    }
}
