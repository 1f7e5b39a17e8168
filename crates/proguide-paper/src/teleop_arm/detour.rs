//! Mending a guide whose mean leads into the cylinder, off the table or round the target ([`detour`]), and the reference guide ([`reference_guide`]).

use super::*;

/// Settings of the environment-aware bend of a guide ([`detour`],
/// [`TeleopSettings::detour`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetourSettings {
    /// A distribution whose mean, ahead of the tool, passes the cylinder's
    /// axis closer than this is bent, m (the arm task's success test asks
    /// 0.10 m).
    pub trigger: f64,
    /// Distance of a via point placed for the cylinder from its axis, m.
    pub clearance: f64,
    /// The mean must stay in this box, `[x_min, x_max, y_min, y_max]`, m
    /// (default: the table region and 0.05 m round it).
    pub region: [f64; 4],
    /// Most via points added to one distribution.
    pub max_points: usize,
    /// Standard deviation of each via point's observation, m.
    pub sd: f64,
    /// Via points are only placed at phases up to this (the last part of
    /// the mean belongs to the target, which is at least 0.1 m from the
    /// cylinder).
    pub max_phase: f64,
    /// `Some(tol)`: a mean that, ahead of the tool, turns back from the
    /// target by more than `tol` (m) from the closest it has come (a hook
    /// or loop near the end) is straightened towards the target.
    pub backtrack: Option<f64>,
    /// `Some(r)`: the last part of a mean, from a point ahead of the tool
    /// within `r` (m) of the target, whose path to the target is longer than
    /// [`DetourSettings::approach_ratio`] times the straight line (a hook
    /// round the target, an approach from the far side) is straightened
    /// onto that line.
    pub approach_radius: Option<f64>,
    /// Path length over straight distance to the target above which the
    /// approach is straightened.
    pub approach_ratio: f64,
}

impl Default for DetourSettings {
    fn default() -> Self {
        DetourSettings {
            trigger: 0.10,
            clearance: REFERENCE_CLEARANCE,
            region: [
                TABLE_X[0] - 0.05,
                TABLE_X[1] + 0.05,
                TABLE_Y[0] - 0.05,
                TABLE_Y[1] + 0.05,
            ],
            max_points: 4,
            sd: 0.002,
            max_phase: 0.95,
            backtrack: Some(0.02),
            approach_radius: Some(MIN_SEPARATION),
            approach_ratio: 1.5,
        }
    }
}

impl DetourSettings {
    /// Check every setting: distances finite and positive (`trigger` and a
    /// `backtrack` tolerance may be 0), a region with `min < max`,
    /// `approach_ratio` finite and above 1, `max_phase` in `(0, 1]`.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, msg: String| Err(Error::invalid(field, msg));
        for (field, v, zero_ok) in [
            ("trigger", self.trigger, true),
            ("clearance", self.clearance, false),
            ("sd", self.sd, false),
            ("backtrack", self.backtrack.unwrap_or(0.0), true),
            (
                "approach_radius",
                self.approach_radius.unwrap_or(1.0),
                false,
            ),
        ] {
            if !(v.is_finite() && (v > 0.0 || zero_ok && v == 0.0)) {
                return bad(field, format!("must be a finite distance > 0, got {v}"));
            }
        }
        let r = &self.region;
        if !(r.iter().all(|v| v.is_finite()) && r[0] < r[1] && r[2] < r[3]) {
            return bad(
                "region",
                format!("must be [x_min, x_max, y_min, y_max] with min < max, got {r:?}"),
            );
        }
        if !(self.approach_ratio.is_finite() && self.approach_ratio > 1.0) {
            return bad(
                "approach_ratio",
                format!("must be a finite ratio > 1, got {}", self.approach_ratio),
            );
        }
        if !(self.max_phase > 0.0 && self.max_phase <= 1.0) {
            return bad(
                "max_phase",
                format!("must be in (0, 1], got {}", self.max_phase),
            );
        }
        Ok(())
    }
}

/// The side (`+1` left, `-1` right of the line from `from` to `target`) of
/// the shorter way round the cylinder at `cyl`: the side the straight line
/// already passes on (left when the cylinder is right of it).
pub fn shorter_side(from: [f64; 2], cyl: [f64; 2], target: [f64; 2]) -> f64 {
    let d = [target[0] - from[0], target[1] - from[1]];
    let rel = [cyl[0] - from[0], cyl[1] - from[1]];
    if d[0] * rel[1] - d[1] * rel[0] > 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// A mean ending farther than this from the target (m) has its end
/// conditioned onto it by [`detour`] (with [`CONDITION_COV`]).
pub const END_TOLERANCE: f64 = 1e-3;

/// What a via point of [`detour`] mends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Bend {
    Cylinder,
    Region,
    /// The mean turns back from the target after this step (where it was
    /// closest) or winds round it from this step on: the rest is
    /// straightened from here.
    Straighten(usize),
}

pub(crate) fn in_box(p: [f64; 2], b: &[f64; 4]) -> bool {
    (b[0]..=b[1]).contains(&p[0]) && (b[2]..=b[3]).contains(&p[1])
}

/// Bend a trajectory distribution round a cylinder it would lead into, back
/// into the region it must stay in, and straight where it turns back from
/// or winds round the target (docs/teleoperation.md, "Bending the guide
/// round the cylinder"). First a mean ending farther than
/// [`END_TOLERANCE`] from `target` is conditioned to end on it. Then, over
/// the mean at phases in `(from_phase, max_phase]`, the worst violation (in
/// metres) is mended by via-point conditioning (`ProMp::condition`, each
/// point with standard deviation [`DetourSettings::sd`]), then the next, at
/// most [`DetourSettings::max_points`] times:
/// - closer than [`DetourSettings::trigger`] to the cylinder's axis at
///   `cyl`: a via point [`DetourSettings::clearance`] from the axis at that
///   phase, radially outwards through the mean's point when the mean is clear
///   of contact there and that point is in the region, else (and always
///   when the mean is on the axis) square to the line from `from` to
///   `target` on its shorter side ([`shorter_side`]; the other side when
///   that via point lies outside the region);
/// - outside [`DetourSettings::region`]: the mean's point moved onto its edge;
/// - farther from the target by more than [`DetourSettings::backtrack`] than
///   the closest the mean has come: the rest of the mean straightened from
///   that closest point (below);
/// - within [`DetourSettings::approach_radius`] of the target with a path to
///   the end longer than [`DetourSettings::approach_ratio`] times the
///   straight distance (the violation is the excess length): the rest
///   straightened from that point.
///
/// Straightening from a step puts via points on the line from the mean's
/// point there to the target, one every 0.05 of phase (at least three), and
/// the end on the target ([`CONDITION_COV`]).
///
/// `from` and `from_phase` are where the operator is: the start at phase 0,
/// or the tool where a re-inferred guide takes over ([`take_over`]).
/// Returns the distribution and the number of mends, the end's included
/// (0: `p` unchanged).
/// Errors: not a 2-D distribution, or a setting out of range (named).
///
/// Why: the mapping's inputs do not say on which side of the cylinder the
/// tool already is, and the GP can smooth the side switch between
/// neighbouring environments into a mean through the cylinder, or
/// extrapolate a mean off the table (docs/teleoperation.md); the bend uses
/// what the guide knows at run time, the cylinder's and the tool's
/// positions.
pub fn detour(
    p: &ProMp,
    from_phase: f64,
    from: [f64; 2],
    cyl: [f64; 2],
    target: [f64; 2],
    settings: &DetourSettings,
) -> Result<(ProMp, usize)> {
    if p.dofs() != 2 {
        return Err(Error::invalid(
            "guide",
            format!(
                "the detour bends a 2-D (x, y) distribution, got {} DoFs",
                p.dofs()
            ),
        ));
    }
    settings.validate()?;
    let steps = p.steps();
    let sy = settings.sd * settings.sd;
    let cov = [sy, 0.0, 0.0, sy];
    let r = &settings.region;
    let mut out = p.clone();
    let mut cylinder_points = 0;
    // The end belongs on the target: the mapping's mean ends near it, the
    // guide knows where it is.
    let m = out.mean_trajectory();
    let pinned = dist2([m[2 * steps - 2], m[2 * steps - 1]], target) > END_TOLERANCE;
    if pinned {
        out = out.condition(1.0, &target, Some(&CONDITION_COV))?;
    }
    for added in usize::from(pinned)..settings.max_points + usize::from(pinned) {
        let m = out.mean_trajectory();
        // Path length from each step to the end (the approach rule).
        let mut rest = vec![0.0; steps];
        for k in (0..steps - 1).rev() {
            rest[k] = rest[k + 1] + dist2([m[2 * k], m[2 * k + 1]], [m[2 * k + 2], m[2 * k + 3]]);
        }
        // (violation, step, phase, kind)
        let mut worst: Option<(f64, usize, f64, Bend)> = None;
        // The closest the mean has come to the target so far, and where.
        let mut closest: Option<(f64, usize)> = None;
        for k in 0..steps {
            let z = k as f64 / (steps - 1) as f64;
            if z <= from_phase || z > settings.max_phase {
                continue;
            }
            let q = [m[2 * k], m[2 * k + 1]];
            let vc = settings.trigger - dist2(q, cyl);
            let vr = (r[0] - q[0])
                .max(q[0] - r[1])
                .max(r[2] - q[1])
                .max(q[1] - r[3]);
            let dt = dist2(q, target);
            let (dmin, j) = *closest.get_or_insert((dt, k));
            let vb = settings.backtrack.map_or(0.0, |tol| dt - dmin - tol);
            if dt < dmin {
                closest = Some((dt, k));
            }
            let va = settings
                .approach_radius
                .filter(|&radius| dt < radius)
                .map_or(0.0, |_| rest[k] - settings.approach_ratio * dt);
            for (v, kind) in [
                (vc, Bend::Cylinder),
                (vr, Bend::Region),
                (vb, Bend::Straighten(j)),
                (va, Bend::Straighten(k)),
            ] {
                if v > 0.0 && worst.is_none_or(|w| v > w.0) {
                    worst = Some((v, k, z, kind));
                }
            }
        }
        let Some((_, k, z, kind)) = worst else {
            return Ok((out, added));
        };
        if let Bend::Straighten(j) = kind {
            // Via points on the line from step j to the target, one every
            // 0.05 of phase (at least three), and the end on the target.
            let a = [m[2 * j], m[2 * j + 1]];
            let zj = j as f64 / (steps - 1) as f64;
            let n = (((1.0 - zj) / 0.05).ceil() as usize).max(4);
            for c in 1..=n {
                let f = c as f64 / n as f64;
                let y = [a[0] + f * (target[0] - a[0]), a[1] + f * (target[1] - a[1])];
                let c = if c < n { cov } else { CONDITION_COV };
                out = out.condition(zj + f * (1.0 - zj), &y, Some(&c))?;
            }
            continue;
        }
        let q = [m[2 * k], m[2 * k + 1]];
        let via = if kind == Bend::Region {
            [q[0].clamp(r[0], r[1]), q[1].clamp(r[2], r[3])]
        } else {
            // The point `clearance` from the axis in the unit direction `u`.
            let at = |u: [f64; 2]| {
                [
                    cyl[0] + settings.clearance * u[0],
                    cyl[1] + settings.clearance * u[1],
                ]
            };
            let dq = dist2(q, cyl);
            let radial = [(q[0] - cyl[0]) / dq, (q[1] - cyl[1]) / dq];
            let keeps_side = dq >= CYLINDER_RADIUS + TOOL_RADIUS && in_box(at(radial), r);
            let dir = if cylinder_points == 0 && !keeps_side || dq < 1e-6 {
                let d = [target[0] - from[0], target[1] - from[1]];
                let l = d[0].hypot(d[1]).max(1e-12);
                let left = [-d[1] / l, d[0] / l];
                let side = |s: f64| [s * left[0], s * left[1]];
                let s = shorter_side(from, cyl, target);
                if in_box(at(side(s)), r) || !in_box(at(side(-s)), r) {
                    side(s)
                } else {
                    side(-s)
                }
            } else {
                radial
            };
            cylinder_points += 1;
            at(dir)
        };
        out = out.condition(z, &via, Some(&cov))?;
    }
    Ok((out, settings.max_points + usize::from(pinned)))
}

/// Distance of [`reference_guide`]'s detour from the cylinder's axis, m.
pub const REFERENCE_CLEARANCE: f64 = 0.13;

/// Standard deviation of [`reference_guide`]'s weights, m.
pub const REFERENCE_SD: f64 = 0.01;

/// A reference guide distribution for `env = (x_p, y_p, x_g, y_g)`: a
/// smooth path from [`START`] around the cylinder, [`REFERENCE_CLEARANCE`]
/// from its axis on the shorter side ([`operator_waypoints`] with the true
/// positions), to the target, fitted with the arm task's basis (10 per DoF,
/// 100 steps), every weight with standard deviation [`REFERENCE_SD`]. What a
/// mapping that is always right would give: the study's `reference_guide`
/// variant separates the guide's effect from the mapping's errors.
pub fn reference_guide(env: &[f64]) -> Result<ProMp> {
    use proguide::promp::{Demo, FitConfig, WeightFitter};
    if env.len() != 4 {
        return Err(Error::invalid(
            "env",
            format!("expected (x_p, y_p, x_g, y_g), got {} values", env.len()),
        ));
    }
    let (p, g) = ([env[0], env[1]], [env[2], env[3]]);
    let mut pts = vec![START];
    pts.extend(operator_waypoints(START, p, g, REFERENCE_CLEARANCE, None));
    // Piecewise linear through the points at 100 equally spaced arc lengths;
    // the ProMP's fit smooths the corners.
    let mut lens = vec![0.0];
    for w in pts.windows(2) {
        lens.push(lens[lens.len() - 1] + dist2(w[0], w[1]));
    }
    let total = lens[lens.len() - 1];
    const STEPS: usize = 100;
    let traj: Vec<[f64; 2]> = (0..STEPS)
        .map(|k| {
            let at = total * k as f64 / (STEPS - 1) as f64;
            let j = (1..lens.len())
                .find(|&j| lens[j] >= at)
                .unwrap_or(lens.len() - 1);
            let u = ((at - lens[j - 1]) / (lens[j] - lens[j - 1]).max(1e-12)).clamp(0.0, 1.0);
            let (a, b) = (pts[j - 1], pts[j]);
            [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
        })
        .collect();
    let fitter = WeightFitter::new(&FitConfig {
        basis: 10,
        steps: STEPS,
        ..FitConfig::default()
    })?;
    let w = fitter.weights(&Demo::from_points2(&traj))?;
    let n = w.len();
    ProMp::new(
        fitter.basis().clone(),
        STEPS,
        default_dof_names(2),
        Gaussian::new(w, Covariance::Diag(vec![REFERENCE_SD * REFERENCE_SD; n]))?,
    )
}

/// The side (`+1` left, `-1` right of the line from `from` to `target`) on
/// which a guide's mean passes the cylinder: the side of the mean's point
/// closest to the cylinder's axis.
pub fn guide_side(guide: &Guide, from: [f64; 2], cyl: [f64; 2], target: [f64; 2]) -> f64 {
    let z = guide.closest_phase(&[cyl[0], cyl[1], 0.0], None);
    let m = guide.mean_position(z);
    let d = [target[0] - from[0], target[1] - from[1]];
    let rel = [m[0] - cyl[0], m[1] - cyl[1]];
    if d[0] * rel[1] - d[1] * rel[0] >= 0.0 {
        1.0
    } else {
        -1.0
    }
}
