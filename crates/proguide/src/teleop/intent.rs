//! The operator's intent: misperceived landmarks, submovements and replanning.

use super::*;

/// A landmark's perception error in one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandmarkError {
    /// Shift of the perceived position (world frame), m.
    pub shift: [f64; 3],
    /// Depth component of the shift (along the line of sight), m.
    pub depth: f64,
    /// Rotation vector of the perceived orientation error (world frame), rad.
    pub rotation: [f64; 3],
}

/// One minimum-jerk submovement of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Submovement {
    /// Start time, s.
    pub t0: f64,
    /// Duration, s.
    pub duration: f64,
    /// Displacement.
    pub dp: Vector3<f64>,
    /// Change of the rotation vector (relative to the start orientation).
    pub dr: Vector3<f64>,
    /// The submovement was stopped at this time (a replan): its progress
    /// stays where it was then (`f64::INFINITY`: never stopped).
    pub cut: f64,
}

/// The decay of the velocity a stopped movement had (see [`Intent::replan`]):
/// it adds `v0 tau (1 - exp(-(t - t0) / tau))` to the intended position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brake {
    /// When the movement was stopped, s.
    pub t0: f64,
    /// Its velocity then.
    pub v0: Vector3<f64>,
    /// Time constant, s.
    pub tau: f64,
    /// Stopped in turn by a later replan at this time (`f64::INFINITY`: never).
    pub cut: f64,
}

impl Brake {
    /// Position offset, velocity and acceleration it adds at `t`.
    pub(super) fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        if t <= self.t0 {
            return (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        }
        let held = t > self.cut;
        let e = (-(t.min(self.cut) - self.t0) / self.tau).exp();
        let p = self.v0 * (self.tau * (1.0 - e));
        if held {
            (p, Vector3::zeros(), Vector3::zeros())
        } else {
            (p, self.v0 * e, -self.v0 * (e / self.tau))
        }
    }
}

/// The operator's per-trial draws: its misperceived key poses and its plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Intent {
    /// Perception error of each landmark.
    pub landmarks: Vec<LandmarkError>,
    /// The intended key poses (where the targets seem to be).
    pub waypoints: Vec<Pose>,
    /// The submovements joining them.
    pub submovements: Vec<Submovement>,
    /// Pace factor `P` (durations are multiplied by it).
    pub pace: f64,
    /// Reaction delay, s.
    pub delay: f64,
    /// Velocity decays of stopped movements (replans).
    pub brakes: Vec<Brake>,
    pub(super) start: Pose,
}

/// A seen state and the yield offsets at that step: position, orientation,
/// position offset, orientation offset.
pub(super) type Seen = (Vector3<f64>, Quat, Vector3<f64>, Vector3<f64>);

/// Minimum-jerk progress `s(u)` and its first two derivatives (per unit `u`).
pub(super) fn min_jerk(u: f64) -> (f64, f64, f64) {
    if u <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if u >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let u2 = u * u;
    let u3 = u2 * u;
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) * (1.0 - u),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )
}

/// The intended motion at one time.
#[derive(Debug, Clone, Copy)]
pub(super) struct PlanPoint {
    pub(super) p: Vector3<f64>,
    pub(super) v: Vector3<f64>,
    pub(super) a: Vector3<f64>,
    pub(super) q: Quat,
    pub(super) w: Vector3<f64>,
    pub(super) alpha: Vector3<f64>,
}

impl Intent {
    /// When the last submovement ends, s.
    pub fn end_time(&self) -> f64 {
        self.submovements
            .iter()
            .map(|s| s.t0 + s.duration)
            .fold(0.0, f64::max)
    }

    /// Change the plan at time `t` (an obstacle or the target moved and
    /// the operator has noticed): the submovements that have not started by
    /// `t` are dropped; those under way are stopped (their progress is held
    /// where it is and the velocity they had decays with the time constant
    /// [`Timing::brake_tau`], a [`Brake`]: position and velocity stay
    /// continuous); new submovements go from where that motion comes to
    /// rest through `waypoints`, the first starting at `t` and each next one
    /// overlapping its predecessor as in the original plan (one overlap
    /// drawn from `rng` per transition), with the trial's pace. Stopping
    /// rather than superposing (as Flash and Henis 1991 found for a target
    /// that jumps) is the choice for an obstacle moved into the way: going
    /// on towards the old aim could run into it. Errors: no waypoints, a
    /// non-finite pose or time, a non-positive `brake_tau`.
    pub fn replan(
        &mut self,
        t: f64,
        waypoints: &[Pose],
        timing: &Timing,
        rng: &mut Rng,
    ) -> Result<()> {
        if waypoints.is_empty() {
            return Err(Error::invalid("replan.waypoints", "no waypoints"));
        }
        positive("timing.brake_tau", timing.brake_tau)?;
        if !t.is_finite()
            || waypoints
                .iter()
                .any(|w| !w.position.iter().all(|v| v.is_finite()))
        {
            return Err(Error::invalid(
                "replan",
                "the time and the waypoints must be finite",
            ));
        }
        let started = self.submovements.iter().take_while(|s| s.t0 <= t).count();
        self.submovements.truncate(started);
        self.waypoints.truncate(started);
        // Stop what is under way; its velocity goes into one new brake.
        let mut v0 = Vector3::zeros();
        for s in &mut self.submovements {
            if t < s.t0 + s.duration && t < s.cut {
                let (_, dx, _) = min_jerk((t - s.t0) / s.duration);
                v0 += s.dp * (dx / s.duration);
                s.cut = t;
            }
        }
        for b in &mut self.brakes {
            if t < b.cut {
                v0 += b.at(t).1;
                b.cut = t;
            }
        }
        self.brakes.push(Brake {
            t0: t,
            v0,
            tau: timing.brake_tau,
            cut: f64::INFINITY,
        });
        let mut prev_p = self.rest_position();
        let mut prev_r = self.submovements.iter().fold(Vector3::zeros(), |r, s| {
            r + s.dr * min_jerk((s.cut.min(s.t0 + s.duration) - s.t0) / s.duration).0
        });
        let mut t0 = t;
        for (k, w) in waypoints.iter().enumerate() {
            let r = pose::rotvec_near(&(self.start.orientation.inverse() * w.orientation), &prev_r);
            let dp = w.position - prev_p;
            let dr = r - prev_r;
            let duration = self.pace
                * timing
                    .min_duration
                    .max(dp.norm() / timing.speed)
                    .max(dr.norm() / timing.turn_rate);
            if k > 0 {
                let prev: &Submovement = self.submovements.last().expect("a previous submovement");
                let o = if timing.overlap_max > timing.overlap_min {
                    rng.random_range(timing.overlap_min..timing.overlap_max)
                } else {
                    timing.overlap_min
                };
                t0 = prev.t0 + prev.duration * (1.0 - o);
            }
            self.submovements.push(Submovement {
                t0,
                duration: duration.max(1e-3),
                dp,
                dr,
                cut: f64::INFINITY,
            });
            self.waypoints.push(*w);
            prev_p = w.position;
            prev_r = r;
        }
        Ok(())
    }

    /// Where the intended motion comes to rest: the start plus every
    /// submovement's (held or full) displacement plus every brake's.
    pub fn rest_position(&self) -> Vector3<f64> {
        let mut p = self.start.position;
        for s in &self.submovements {
            let end = s.cut.min(s.t0 + s.duration);
            p += s.dp * min_jerk((end - s.t0) / s.duration).0;
        }
        for b in &self.brakes {
            let e = if b.cut.is_finite() {
                (-(b.cut - b.t0) / b.tau).exp()
            } else {
                0.0
            };
            p += b.v0 * (b.tau * (1.0 - e));
        }
        p
    }

    /// The intended pose at time `t`.
    pub fn pose_at(&self, t: f64) -> Pose {
        let pp = self.at(t);
        Pose {
            position: pp.p,
            orientation: pp.q,
        }
    }

    pub(super) fn at(&self, t: f64) -> PlanPoint {
        let mut p = self.start.position;
        let mut v = Vector3::zeros();
        let mut a = Vector3::zeros();
        let mut r = Vector3::zeros();
        let mut dr = Vector3::zeros();
        let mut ddr = Vector3::zeros();
        for s in &self.submovements {
            let (x, dx, ddx) = if t > s.cut {
                (min_jerk((s.cut - s.t0) / s.duration).0, 0.0, 0.0)
            } else {
                min_jerk((t - s.t0) / s.duration)
            };
            p += s.dp * x;
            v += s.dp * (dx / s.duration);
            a += s.dp * (ddx / (s.duration * s.duration));
            r += s.dr * x;
            dr += s.dr * (dx / s.duration);
            ddr += s.dr * (ddx / (s.duration * s.duration));
        }
        for b in &self.brakes {
            let (bp, bv, ba) = b.at(t);
            p += bp;
            v += bv;
            a += ba;
        }
        let q = self.start.orientation * pose::exp(&r);
        let rot = q.to_rotation_matrix();
        let j = pose::right_jacobian(&r);
        PlanPoint {
            p,
            v,
            a,
            q,
            w: rot * (j * dr),
            alpha: rot * (j * ddr),
        }
    }
}
