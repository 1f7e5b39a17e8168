//! Joining a mode to the device when it takes over, by the clear-ahead
//! rule ([`ModeTracker::join`], docs/guide-protocol.md "Modes"): the mode's
//! distribution conditioned on the device and on its end, refused when its
//! mean would lead into one of the task's obstacles.

use super::{ModeTracker, TrackedMode};
use crate::error::{Error, Result};
use crate::guide::{Guide, GuideConfig};
use crate::pose::PoseFrame;
use crate::promp::ProMp;
use serde::Serialize;

/// A point the guide's mean should keep clear of: one of a task's point
/// obstacles ([`crate::task::Task::point_obstacles`]) with the clearance its
/// success test asks of a trajectory (e.g. the arm's cylinder, 0.10 m from
/// its axis in `x, y`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Keepout {
    /// The two position DoFs the obstacle lives in.
    pub dofs: [usize; 2],
    /// Its position in them.
    pub point: [f64; 2],
    /// The distance the mean must keep from it.
    pub clearance: f64,
}

impl Keepout {
    /// The keep-outs of `task` at `env`: its point obstacles with a positive
    /// clearance.
    pub fn of_task(task: &dyn crate::task::Task, env: &[f64]) -> Vec<Keepout> {
        task.point_obstacles(env)
            .into_iter()
            .filter(|(_, c)| c.is_finite() && *c > 0.0)
            .map(|(o, clearance)| Keepout {
                dofs: o.dofs,
                point: o.point,
                clearance,
            })
            .collect()
    }
}

/// Where the end of a mode's distribution goes when it joins the device
/// ([`JoinSettings::end`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum JoinEnd {
    /// Not conditioned: conditioning near the end may drag the end towards
    /// the device.
    Free,
    /// Kept where the mode's mean ends (the default).
    Mode,
    /// On this point (the position DoFs; e.g. the target, when the caller
    /// knows it).
    At(Vec<f64>),
}

/// How a mode's distribution joins the device when it takes over
/// ([`ModeTracker::join`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JoinSettings {
    /// Largest phase at which the distribution is conditioned on the device
    /// (default 0.9: about one basis width before the end, so the end stays
    /// where [`JoinSettings::end`] puts it).
    pub max_phase: f64,
    /// Observation variance of both conditions per position DoF (default
    /// `1e-8`: the mean passes within a fraction of a millimetre).
    pub var: f64,
    /// The end of the distribution (default [`JoinEnd::Mode`]).
    pub end: JoinEnd,
    /// What the joined mean must keep clear of ahead of the device (none by
    /// default: every join is clear).
    pub keepouts: Vec<Keepout>,
    /// Later join phases tried when the closest one is not clear (default
    /// 8), [`JoinSettings::phase_step`] apart, up to
    /// [`JoinSettings::max_phase`].
    pub later_phases: usize,
    /// Their spacing (default 0.05).
    pub phase_step: f64,
}

impl Default for JoinSettings {
    fn default() -> Self {
        JoinSettings {
            max_phase: 0.9,
            var: 1e-8,
            end: JoinEnd::Mode,
            keepouts: Vec::new(),
            later_phases: 8,
            phase_step: 0.05,
        }
    }
}

impl JoinSettings {
    /// Check every field (errors name it).
    pub fn validate(&self) -> Result<()> {
        if !(self.max_phase.is_finite() && (0.0..1.0).contains(&self.max_phase)) {
            return Err(Error::invalid(
                "max_phase",
                format!("must be in [0, 1), got {}", self.max_phase),
            ));
        }
        if !(self.var.is_finite() && self.var > 0.0) {
            return Err(Error::invalid(
                "var",
                format!("must be a positive number, got {}", self.var),
            ));
        }
        if !(self.phase_step.is_finite() && self.phase_step > 0.0) {
            return Err(Error::invalid(
                "phase_step",
                format!("must be a positive number, got {}", self.phase_step),
            ));
        }
        if self.later_phases > 1000 {
            return Err(Error::invalid(
                "later_phases",
                format!("must be at most 1000, got {}", self.later_phases),
            ));
        }
        if let JoinEnd::At(e) = &self.end {
            crate::error::check_finite("end", e)?;
        }
        for k in &self.keepouts {
            if !(k.point.iter().all(|v| v.is_finite()) && k.clearance.is_finite()) {
                return Err(Error::invalid(
                    "keepouts",
                    "a keep-out's point and clearance must be finite",
                ));
            }
        }
        Ok(())
    }
}

/// A mode joined to the device ([`ModeTracker::join`]): its conditioned
/// distribution and guide.
#[derive(Debug, Clone)]
pub struct Joined {
    /// Index of the mode in the tracker.
    pub mode: usize,
    /// Phase at which the distribution was conditioned on the device.
    pub phase: f64,
    /// Smallest distance of the joined mean, from that phase on, to a
    /// keep-out, minus the keep-out's clearance (`+inf` without keep-outs):
    /// negative when the guide would lead into an obstacle.
    pub margin: f64,
    /// The conditioned distribution.
    pub promp: ProMp,
    /// Its guide.
    pub guide: Guide,
}

impl Joined {
    /// Whether the joined mean keeps every keep-out's clearance ahead.
    pub fn clear(&self) -> bool {
        self.margin >= 0.0
    }
}

/// `p` conditioned on the device at `x` (position DoFs) at phase `z` and
/// on its end as `end` says.
fn join_at(mode: &TrackedMode, x: &[f64; 3], z: f64, join: &JoinSettings) -> Result<ProMp> {
    let p = mode.guide.positions();
    let d = mode.promp.dofs;
    let cov: Vec<f64> = (0..d * d)
        .map(|k| {
            let (i, j) = (k / d, k % d);
            match (i == j, i < p) {
                (true, true) => join.var,
                // DoFs beyond the positions (orientations) are left free.
                (true, false) => 1e6,
                _ => 0.0,
            }
        })
        .collect();
    let mut y = mode.promp.mean_trajectory_at(z);
    y[..p].copy_from_slice(&x[..p]);
    let q = mode.promp.condition(z, &y, Some(&cov))?;
    let end: Option<Vec<f64>> = match &join.end {
        JoinEnd::Free => None,
        JoinEnd::Mode => Some(mode.promp.mean_trajectory_at(1.0)),
        JoinEnd::At(e) => {
            let mut y = q.mean_trajectory_at(1.0);
            if e.len() != p {
                return Err(Error::dimension("end", p, e.len(), "position values"));
            }
            y[..p].copy_from_slice(e);
            Some(y)
        }
    };
    match end {
        Some(y) => q.condition(1.0, &y, Some(&cov)),
        None => Ok(q),
    }
}

/// Smallest distance, from phase `z` on, of `p`'s mean to a keep-out minus
/// its clearance.
fn margin_ahead(p: &ProMp, z: f64, keepouts: &[Keepout]) -> f64 {
    if keepouts.is_empty() {
        return f64::INFINITY;
    }
    let d = p.dofs;
    let traj = p.mean_trajectory();
    let steps = traj.len() / d;
    let from = ((z * (steps.saturating_sub(1)) as f64).floor() as usize).min(steps - 1);
    let mut m = f64::INFINITY;
    for row in traj.chunks_exact(d).skip(from) {
        for k in keepouts {
            let [a, b] = k.dofs;
            if a >= d || b >= d {
                continue;
            }
            let r = (row[a] - k.point[0]).hypot(row[b] - k.point[1]);
            m = m.min(r - k.clearance);
        }
    }
    m
}

impl ModeTracker {
    /// The acting guide for a device at `x`, by the *clear-ahead* rule: the
    /// modes are tried in the order `prefer` (e.g. the mode
    /// [`ModeTracker::observe`] returned), the current mode, then the others
    /// in the order given (the mapping's score order), those whose mean
    /// passes the task's success test first. Each is conditioned on `x` at
    /// the phase of its mean closest to `x` (at most
    /// [`JoinSettings::max_phase`]) and on its end ([`JoinSettings::end`]);
    /// the first whose conditioned mean keeps every keep-out's clearance
    /// from that phase on is taken. When none does from its closest phase,
    /// later join phases are tried the same way
    /// ([`JoinSettings::later_phases`]): joining the mode further along can
    /// skip a stretch that, pulled to the device, would cross the obstacle.
    /// When no join is clear, the one with the largest margin is taken and
    /// [`Joined::clear`] says so (the caller may withhold it; the tracker
    /// asks for a retry every [`ModeSelect::retry`](super::ModeSelect::retry) evaluations).
    ///
    /// The chosen mode becomes the current one. What it costs: one or two
    /// rank-`D` conditionings (Eq. 5) and one mean trajectory per try, and
    /// one guide build; it runs when a mode takes over, not in the 1 kHz
    /// force loop.
    pub fn join(
        &mut self,
        x: &[f64; 3],
        prefer: Option<usize>,
        join: &JoinSettings,
        frame: Option<PoseFrame>,
        config: &GuideConfig,
    ) -> Result<Joined> {
        join.validate()?;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("position", "contains a non-finite value"));
        }
        let n = self.modes.len();
        let mut order: Vec<usize> = Vec::with_capacity(n + 2);
        for k in prefer
            .into_iter()
            .chain(std::iter::once(self.current))
            .chain((0..n).filter(|&k| self.modes[k].solved))
            .chain((0..n).filter(|&k| !self.modes[k].solved))
        {
            if k < n && !order.contains(&k) {
                order.push(k);
            }
        }
        let mut best: Option<(usize, f64, f64, ProMp)> = None;
        let mut chosen = None;
        'rounds: for round in 0..=join.later_phases {
            for &k in &order {
                let m = &self.modes[k];
                let z0 = m.guide.closest_phase(x, None).min(join.max_phase);
                let z = z0 + round as f64 * join.phase_step;
                if round > 0 && z > join.max_phase + 1e-12 {
                    continue;
                }
                let p = join_at(m, x, z, join)?;
                let margin = margin_ahead(&p, z, &join.keepouts);
                if margin >= 0.0 {
                    chosen = Some((k, z, margin, p));
                    break 'rounds;
                }
                if best.as_ref().is_none_or(|b| margin > b.2) {
                    best = Some((k, z, margin, p));
                }
            }
        }
        let (mode, phase, margin, promp) =
            chosen.or(best).expect("at least one mode and one round");
        let guide = Guide::new(&promp, frame, config)?;
        self.current = mode;
        self.acting_clear = margin >= 0.0;
        self.since_join = 0;
        Ok(Joined {
            mode,
            phase,
            margin,
            promp,
            guide,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gaussian::{Covariance, Gaussian};
    use crate::guide::{ModeCandidate, ModeSelect};
    use crate::mapping::Mode;

    /// A 2-D reach from (0, 0) to (1, 0) round an obstacle at (0.5, 0) on
    /// the left (`side = 1`, `y > 0`) or the right (`side = -1`): the
    /// weights of `y` a bump of 0.18 at x = 0.5, 5 mm standard deviation.
    fn round(side: f64) -> ProMp {
        let basis = crate::basis::Basis::new(10, None).unwrap();
        let mut mean = basis.centers.clone();
        let ys: Vec<f64> = basis
            .centers
            .iter()
            .map(|c| side * 0.18 * (-((c - 0.5) / 0.2).powi(2)).exp())
            .collect();
        mean.extend(ys);
        ProMp::new(
            basis,
            100,
            vec!["x".into(), "y".into()],
            Gaussian::new(mean, Covariance::Diag(vec![2.5e-5; 20])).unwrap(),
        )
        .unwrap()
    }

    fn round_tracker() -> ModeTracker {
        let cands = [(1, 1.0), (0, -1.0)]
            .into_iter()
            .map(|(m, side)| ModeCandidate {
                mode: Mode(m),
                name: format!("m{m}"),
                promp: round(side),
                solved: true,
            })
            .collect();
        ModeTracker::new(
            cands,
            None,
            &GuideConfig::default(),
            ModeSelect::default(),
            [],
        )
        .unwrap()
    }

    fn obstacle() -> JoinSettings {
        JoinSettings {
            keepouts: vec![Keepout {
                dofs: [0, 1],
                point: [0.5, 0.0],
                clearance: 0.1,
            }],
            ..JoinSettings::default()
        }
    }

    /// The joined mean's `y` where it passes the obstacle's `x`.
    fn y_at_obstacle(p: &ProMp) -> f64 {
        let m = p.mean_trajectory();
        m.chunks_exact(2)
            .min_by(|a, b| (a[0] - 0.5).abs().total_cmp(&(b[0] - 0.5).abs()))
            .unwrap()[1]
    }

    #[test]
    fn the_join_gives_way_to_the_mode_whose_conditioned_mean_clears_the_obstacle() {
        let join = obstacle();
        let t = round_tracker();
        // Unconditioned, both modes clear the obstacle (their bumps pass
        // 0.15 m from it), and the tracker starts on the first (left) one.
        for m in t.modes() {
            let margin = margin_ahead(&m.promp, 0.0, &join.keepouts);
            assert!(margin > 0.04 && margin < 0.08, "{margin}");
        }
        assert_eq!(t.current(), 0);
        // The device is right of the obstacle, before it. The left mode,
        // conditioned on the device, is dragged across the obstacle: its
        // mean crosses the keep-out ahead of the device.
        let x = [0.36, -0.13, 0.0];
        let left = &t.modes()[0];
        let z = left.guide().closest_phase(&x, None);
        let dragged = join_at(left, &x, z, &join).unwrap();
        let m = margin_ahead(&dragged, z, &join.keepouts);
        assert!(m < -0.02, "the left mode joined from the right: margin {m}");
        // The rule takes the right mode instead, its mean passing the
        // obstacle on the device's side, clear.
        let mut t = round_tracker();
        let j = t
            .join(&x, None, &join, None, &GuideConfig::default())
            .unwrap();
        assert_eq!(j.mode, 1);
        assert_eq!(t.current(), 1);
        assert!(j.clear() && j.margin > 0.03, "{}", j.margin);
        assert!(
            y_at_obstacle(&j.promp) < -0.13,
            "{}",
            y_at_obstacle(&j.promp)
        );
        // The joined mean passes the device and ends where the mode ends.
        let at = j.promp.mean_trajectory_at(j.phase);
        assert!((at[0] - x[0]).hypot(at[1] - x[1]) < 1e-3, "{at:?}");
        let end = j.promp.mean_trajectory_at(1.0);
        let own = t.modes()[1].promp.mean_trajectory_at(1.0);
        assert!(
            (end[0] - own[0]).hypot(end[1] - own[1]) < 1e-3,
            "{end:?} {own:?}"
        );
        // Its guide pulls a device that strays towards the obstacle back
        // out, to the right (y < 0).
        let f = j
            .guide
            .eval(&crate::guide::GuideInput::at(&[0.5, -0.1]).unwrap())
            .unwrap();
        assert!(f.force()[1] < -1.0, "{:?}", f.force());
        // Without keep-outs every join is clear: the tracker's mode stays.
        let mut t = round_tracker();
        let j = t
            .join(
                &x,
                None,
                &JoinSettings::default(),
                None,
                &GuideConfig::default(),
            )
            .unwrap();
        assert_eq!(j.mode, 0);
        assert_eq!(j.margin, f64::INFINITY);
    }

    #[test]
    fn the_served_guide_stays_on_the_devices_side_of_the_obstacle() {
        let join = obstacle();
        for (y, mode, sign) in [(0.13, 0, 1.0), (-0.13, 1, -1.0)] {
            // Preferring the other side does not drag the device across.
            for prefer in [None, Some(0), Some(1)] {
                let mut t = round_tracker();
                let j = t
                    .join(
                        &[0.36, y, 0.0],
                        prefer,
                        &join,
                        None,
                        &GuideConfig::default(),
                    )
                    .unwrap();
                assert_eq!(j.mode, mode, "device at y = {y}, prefer {prefer:?}");
                let yo = y_at_obstacle(&j.promp);
                assert!(
                    sign * yo > 0.13,
                    "device at y = {y}: the mean passes at {yo}"
                );
            }
        }
        // A device past the obstacle on its left: the left mode joined
        // there is clear (ahead of the device, the obstacle is behind).
        let mut t = round_tracker();
        let j = t
            .join(
                &[0.7, 0.05, 0.0],
                Some(1),
                &join,
                None,
                &GuideConfig::default(),
            )
            .unwrap();
        assert!(j.clear(), "{}", j.margin);
    }

    #[test]
    fn no_clear_join_is_reported_and_retried() {
        // The obstacle on the straight line between both modes' ends:
        // every mode, joined from right on it, leads through it.
        let join = JoinSettings {
            keepouts: vec![Keepout {
                dofs: [0, 1],
                point: [0.5, 0.0],
                clearance: 0.3,
            }],
            ..JoinSettings::default()
        };
        let mut t = round_tracker();
        let j = t
            .join(&[0.3, 0.0, 0.0], None, &join, None, &GuideConfig::default())
            .unwrap();
        assert!(!j.clear() && !t.acting_clear(), "{}", j.margin);
        // The tracker asks for a retry of its current mode every `retry`
        // evaluations while the acting guide is not clear.
        let retry = ModeSelect::default().retry;
        let asks: Vec<usize> = (1..=3 * retry)
            .filter(|_| t.observe(&[0.3, 0.0, 0.0]).is_some())
            .collect();
        assert_eq!(asks, vec![retry, 2 * retry, 3 * retry]);
        assert!(asks.iter().all(|_| t.current() == j.mode));
        // Once the caller serves a clear guide, no more asks.
        t.set_acting_clear(true);
        assert!((0..3 * retry).all(|_| t.observe(&[0.3, 0.0, 0.0]).is_none()));
        // Bad settings are errors naming the field.
        let bad = JoinSettings {
            max_phase: 1.0,
            ..JoinSettings::default()
        };
        let e = t
            .join(&[0.3, 0.0, 0.0], None, &bad, None, &GuideConfig::default())
            .unwrap_err();
        assert!(e.to_string().contains("max_phase"), "{e}");
    }
}
