//! The closed set of objective kinds (docs/formats.md), their validation
//! and their value on one trajectory view.

use super::*;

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
    pub(super) fn single_phase(&self) -> Option<f64> {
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
    pub(super) fn eval(&self, v: &View<'_>, row: usize, full: usize) -> f64 {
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
