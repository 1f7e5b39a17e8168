//! A guide over the modes of a multimodal mapping: every mode's
//! distribution for the current environment, and the one the operator is
//! in (docs/guide-protocol.md, "Modes").
//!
//! A multimodal mapping ([`crate::mapping::ModalMapping`]) gives one
//! distribution per way past the obstacles. The guide should pull the
//! operator along the way they are already going, not across the obstacle
//! to another. [`ModeTracker`] keeps the device's recent positions (one
//! every [`ModeSelect::every`] evaluations, the last
//! [`ModeSelect::window`]) and scores each mode by their log-likelihood under
//! that mode's distribution at the phase closest to each position:
//! `sum_k log N(x_k; mu(z_k), Sigma_p(z_k) + s^2 I)` with `s` =
//! [`ModeSelect::obs_sd`]. The tracked mode changes only when another mode's
//! log-likelihood exceeds the current one's by [`ModeSelect::hysteresis`],
//! so that it does not flip back and forth between modes that explain the
//! positions about equally well (at the start, where every mode begins at
//! the same place, the mapping's best-scored mode is kept).
//!
//! The caller conditions the chosen mode's distribution on the device's
//! position when it takes over (a server: at the phase closest to the
//! device; the teleoperation study: on the tool and the target) and builds
//! the guide that acts ([`ModeTracker::take_over`]).

mod join;
mod mapped;
pub use join::{JoinEnd, JoinSettings, Joined, Keepout};
pub use mapped::{env_guide, join_settings, MappedGuide};

use super::{Guide, GuideConfig};
use crate::error::{Error, Result};
use crate::mapping::Mode;
use crate::pose::PoseFrame;
use crate::promp::ProMp;
use serde::Serialize;
use std::collections::VecDeque;

/// Settings of the mode choice ([`ModeTracker`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModeSelect {
    /// Recent positions in the likelihood (default 30).
    pub window: usize,
    /// A position is recorded every this many evaluations (default 10: at
    /// 1 kHz one every 10 ms, so the window spans 0.3 s); the mode choice
    /// runs then too.
    pub every: usize,
    /// Standard deviation added to each mode's position spread, in the
    /// guide's units (default 0.01: 1 cm for the arm): a position a
    /// centimetre off a tight mean is not counted as impossible.
    pub obs_sd: f64,
    /// Log-likelihood margin (over the window) another mode needs over the
    /// current one to take over (default 10: a likelihood ratio of about
    /// 22 000).
    pub hysteresis: f64,
    /// Positions recorded before the choice may change (default 5).
    pub min_positions: usize,
    /// While the acting guide is not clear of the keep-outs
    /// ([`Joined::clear`]), [`ModeTracker::observe`] asks for a new join
    /// every this many evaluations (default 50: every 50 ms at 1 kHz; 0 =
    /// never): the device has moved, and joining a mode from where it is
    /// now may clear what joining from where it was did not.
    pub retry: usize,
}

impl Default for ModeSelect {
    fn default() -> Self {
        ModeSelect {
            window: 30,
            every: 10,
            obs_sd: 0.01,
            hysteresis: 10.0,
            min_positions: 5,
            retry: 50,
        }
    }
}

impl ModeSelect {
    /// Check every field (errors name it).
    pub fn validate(&self) -> Result<()> {
        if self.window == 0 || self.window > 100_000 {
            return Err(Error::invalid(
                "window",
                format!(
                    "must be between 1 and 100000 positions, got {}",
                    self.window
                ),
            ));
        }
        if self.min_positions > self.window {
            return Err(Error::invalid(
                "min_positions",
                format!(
                    "must be at most the window ({}), got {}",
                    self.window, self.min_positions
                ),
            ));
        }
        if self.every == 0 || self.every > 1_000_000 {
            return Err(Error::invalid(
                "every",
                format!(
                    "must be between 1 and 1000000 evaluations, got {}",
                    self.every
                ),
            ));
        }
        if !(self.obs_sd.is_finite() && self.obs_sd > 0.0) {
            return Err(Error::invalid(
                "obs_sd",
                format!("must be a positive number, got {}", self.obs_sd),
            ));
        }
        if self.retry > 1_000_000 {
            return Err(Error::invalid(
                "retry",
                format!(
                    "must be at most 1000000 evaluations (0 = never), got {}",
                    self.retry
                ),
            ));
        }
        if !(self.hysteresis.is_finite() && self.hysteresis >= 0.0) {
            return Err(Error::invalid(
                "hysteresis",
                format!("must be a finite number >= 0, got {}", self.hysteresis),
            ));
        }
        Ok(())
    }
}

/// One mode's distribution for an environment, as a multimodal mapping
/// infers and scores it ([`crate::modes::ModalQuery`]).
#[derive(Debug, Clone)]
pub struct ModeCandidate {
    /// The mode.
    pub mode: Mode,
    /// Its name ([`Mode::name`]).
    pub name: String,
    /// The distribution.
    pub promp: ProMp,
    /// Whether its mean passes the task's success test.
    pub solved: bool,
}

/// One mode of a [`ModeTracker`].
#[derive(Debug, Clone)]
pub struct TrackedMode {
    /// The mode.
    pub mode: Mode,
    /// Its name ([`Mode::name`]).
    pub name: String,
    /// The mode's distribution as the mapping inferred it.
    pub promp: ProMp,
    /// Whether its mean passes the task's success test.
    pub solved: bool,
    /// Its guide (unconditioned): what the likelihood is computed with.
    guide: Guide,
    /// Log-likelihood terms of the recorded positions, oldest first.
    terms: VecDeque<f64>,
    /// Their sum.
    sum: f64,
    /// Phase of the last recorded position (for the windowed search).
    prev: Option<f64>,
}

impl TrackedMode {
    /// The mode's (unconditioned) guide.
    pub fn guide(&self) -> &Guide {
        &self.guide
    }

    /// The window's log-likelihood under this mode.
    pub fn log_likelihood(&self) -> f64 {
        self.sum
    }
}

/// Every mode's distribution for one environment and the mode the
/// operator is in (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct ModeTracker {
    select: ModeSelect,
    modes: Vec<TrackedMode>,
    current: usize,
    /// The recorded positions, oldest first (kept across environments).
    history: VecDeque<[f64; 3]>,
    calls: usize,
    /// Whether the last join ([`ModeTracker::join`]) found a clear guide.
    acting_clear: bool,
    /// Evaluations since the last join.
    since_join: usize,
}

/// `log N(x; m, S + s^2 I)` over the first `p` coordinates.
fn log_normal(x: &[f64; 3], m: &[f64; 3], s: &[[f64; 3]; 3], p: usize, obs: f64) -> f64 {
    let mut a = [[0.0f64; 3]; 3];
    for i in 0..p {
        for j in 0..p {
            a[i][j] = s[i][j] + if i == j { obs * obs } else { 0.0 };
        }
    }
    let e = [x[0] - m[0], x[1] - m[1], x[2] - m[2]];
    // Cholesky of the p x p block (positive definite: obs > 0).
    let mut l = [[0.0f64; 3]; 3];
    for i in 0..p {
        for j in 0..=i {
            let mut v = a[i][j];
            for (lik, ljk) in l[i][..j].iter().zip(&l[j][..j]) {
                v -= lik * ljk;
            }
            l[i][j] = if i == j {
                v.max(1e-300).sqrt()
            } else {
                v / l[j][j]
            };
        }
    }
    let mut y = [0.0f64; 3];
    let mut logdet = 0.0;
    for i in 0..p {
        let mut v = e[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v / l[i][i];
        logdet += 2.0 * l[i][i].ln();
    }
    let q: f64 = y[..p].iter().map(|v| v * v).sum();
    -0.5 * (q + logdet + p as f64 * (2.0 * std::f64::consts::PI).ln())
}

impl ModeTracker {
    /// Track the modes `alternatives` (the mapping's best-scored first), with the guide settings `config` and
    /// the reference orientation `frame` of 6-D guides. `history` holds
    /// positions recorded before (e.g. under the previous environment's
    /// tracker, [`ModeTracker::history`]): the initial mode is the first
    /// alternative unless another explains them better by the hysteresis.
    pub fn new(
        alternatives: Vec<ModeCandidate>,
        frame: Option<PoseFrame>,
        config: &GuideConfig,
        select: ModeSelect,
        history: impl IntoIterator<Item = [f64; 3]>,
    ) -> Result<ModeTracker> {
        select.validate()?;
        if alternatives.is_empty() {
            return Err(Error::invalid("modes", "need at least one mode"));
        }
        let modes = alternatives
            .into_iter()
            .map(|c| {
                Ok(TrackedMode {
                    guide: Guide::new(&c.promp, frame, config)?,
                    mode: c.mode,
                    name: c.name,
                    promp: c.promp,
                    solved: c.solved,
                    terms: VecDeque::with_capacity(select.window),
                    sum: 0.0,
                    prev: None,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let mut t = ModeTracker {
            select,
            modes,
            current: 0,
            history: VecDeque::with_capacity(select.window),
            calls: 0,
            acting_clear: true,
            since_join: 0,
        };
        let hist: Vec<[f64; 3]> = history.into_iter().collect();
        let skip = hist.len().saturating_sub(select.window);
        for x in &hist[skip..] {
            t.record(x);
        }
        t.current = t.leader(0);
        Ok(t)
    }

    /// The modes, in the order given.
    pub fn modes(&self) -> &[TrackedMode] {
        &self.modes
    }

    /// Index of the mode the operator is taken to be in.
    pub fn current(&self) -> usize {
        self.current
    }

    /// The recorded positions, oldest first.
    pub fn history(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.history.iter().copied()
    }

    /// The mode that leads `from` by more than the hysteresis, else `from`.
    fn leader(&self, from: usize) -> usize {
        let cur = self.modes[from].sum;
        let (mut best, mut val) = (from, cur);
        for (k, m) in self.modes.iter().enumerate() {
            if m.sum > val {
                best = k;
                val = m.sum;
            }
        }
        if best != from
            && self.history.len() >= self.select.min_positions
            && val - cur > self.select.hysteresis
        {
            best
        } else {
            from
        }
    }

    /// Record one position (each mode's likelihood term at its closest phase).
    fn record(&mut self, x: &[f64; 3]) {
        if self.history.len() == self.select.window {
            self.history.pop_front();
        }
        self.history.push_back(*x);
        for m in &mut self.modes {
            let p = m.guide.positions();
            let z = m.guide.closest_phase(x, m.prev);
            m.prev = Some(z);
            let term = log_normal(
                x,
                &m.guide.mean_position(z),
                &m.guide.position_covariance(z),
                p,
                self.select.obs_sd,
            );
            if m.terms.len() == self.select.window {
                if let Some(old) = m.terms.pop_front() {
                    m.sum -= old;
                }
            }
            m.terms.push_back(term);
            m.sum += term;
        }
        // Re-sum now and then so rounding does not accumulate.
        if self.calls.is_multiple_of(64 * self.select.every) {
            for m in &mut self.modes {
                m.sum = m.terms.iter().sum();
            }
        }
    }

    /// Note one device position (call once per guide evaluation): every
    /// [`ModeSelect::every`] calls it is recorded and the mode choice runs.
    /// Returns the index of a mode that should take over, if the operator
    /// has moved into another mode, or the current mode when the acting
    /// guide is not clear of its keep-outs and a retry is due
    /// ([`ModeSelect::retry`]); then call [`ModeTracker::join`] preferring
    /// it (or [`ModeTracker::take_over`] to switch without the rule).
    /// Non-finite positions are ignored.
    pub fn observe(&mut self, x: &[f64; 3]) -> Option<usize> {
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        self.calls += 1;
        self.since_join += 1;
        let retry =
            !self.acting_clear && self.select.retry > 0 && self.since_join >= self.select.retry;
        if !self.calls.is_multiple_of(self.select.every) {
            if retry {
                // Not clear: ask for a new join of the current mode from
                // here (the caller calls [`ModeTracker::join`]).
                self.since_join = 0;
                return Some(self.current);
            }
            return None;
        }
        self.record(x);
        let next = self.leader(self.current);
        if next != self.current || retry {
            self.since_join = 0;
            return Some(next);
        }
        None
    }

    /// Whether the last [`ModeTracker::join`] found a guide clear of its
    /// keep-outs (true before any join).
    pub fn acting_clear(&self) -> bool {
        self.acting_clear
    }

    /// Say whether the guide the caller serves is clear (e.g. it kept an
    /// earlier clear guide instead of a join that was not):
    /// [`ModeTracker::observe`] asks for retries only while it is not.
    pub fn set_acting_clear(&mut self, clear: bool) {
        self.acting_clear = clear;
    }

    /// Take over the positions `other` recorded (the same environment's
    /// tracker, e.g. a copy that went to another thread): its history and
    /// likelihood sums, when its modes are the same.
    pub fn adopt_history(&mut self, other: &ModeTracker) -> Result<()> {
        if other.modes.len() != self.modes.len() {
            return Err(Error::invalid("modes", "the trackers' modes differ"));
        }
        self.history = other.history.clone();
        self.calls = other.calls;
        for (m, o) in self.modes.iter_mut().zip(&other.modes) {
            m.terms = o.terms.clone();
            m.sum = o.sum;
            m.prev = o.prev;
        }
        Ok(())
    }

    /// Make mode `k` the current one (the caller builds its acting guide,
    /// e.g. conditioned on the device's position).
    pub fn take_over(&mut self, k: usize) -> Result<()> {
        if k >= self.modes.len() {
            return Err(Error::invalid(
                "mode",
                format!("mode {k} does not exist ({} modes)", self.modes.len()),
            ));
        }
        self.current = k;
        Ok(())
    }
}

/// The acting guide of a mode taking over from a device at `x`: the mode's
/// distribution conditioned on `x` at the phase of its mean closest to it
/// (at most `max_phase`, so the end of the mean stays where it was), with
/// observation variance `var` per position DoF, then its guide.
pub fn conditioned_guide(
    mode: &TrackedMode,
    x: &[f64; 3],
    max_phase: f64,
    var: f64,
    frame: Option<PoseFrame>,
    config: &GuideConfig,
) -> Result<(ProMp, Guide)> {
    let p = mode.guide.positions();
    let z = mode.guide.closest_phase(x, None).min(max_phase);
    let d = mode.promp.dofs;
    let mut y = mode.promp.mean_trajectory_at(z);
    y[..p].copy_from_slice(&x[..p]);
    let mut cov = vec![0.0; d * d];
    for k in 0..d {
        // DoFs beyond the positions (orientations) are left free.
        cov[k * d + k] = if k < p { var } else { 1e6 };
    }
    let promp = mode.promp.condition(z, &y, Some(&cov))?;
    let guide = Guide::new(&promp, frame, config)?;
    Ok((promp, guide))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gaussian::{Covariance, Gaussian};

    /// A 2-D line from (0, y) to (1, y) with 1 cm standard deviation.
    fn line(y: f64) -> ProMp {
        let basis = crate::basis::Basis::new(10, None).unwrap();
        let mut mean = basis.centers.clone();
        mean.extend(std::iter::repeat_n(y, 10));
        ProMp::new(
            basis,
            100,
            vec!["x".into(), "y".into()],
            Gaussian::new(mean, Covariance::Diag(vec![1e-4; 20])).unwrap(),
        )
        .unwrap()
    }

    fn tracker(history: Vec<[f64; 3]>) -> ModeTracker {
        let cands = [(0, -0.1), (1, 0.1)]
            .into_iter()
            .map(|(m, y)| ModeCandidate {
                mode: Mode(m),
                name: format!("m{m}"),
                promp: line(y),
                solved: true,
            })
            .collect();
        let select = ModeSelect {
            every: 1,
            ..ModeSelect::default()
        };
        ModeTracker::new(cands, None, &GuideConfig::default(), select, history).unwrap()
    }

    #[test]
    fn the_mode_follows_clear_evidence_once_and_ignores_ambiguity() {
        // Starts on the first (best-scored) mode without a history.
        let mut t = tracker(Vec::new());
        assert_eq!(t.current(), 0);
        // Positions half way between the modes, wobbling by 1 mm across the
        // middle: never a switch (hysteresis).
        for k in 0..200 {
            let y = if k % 2 == 0 { 0.001 } else { -0.001 };
            assert_eq!(t.observe(&[k as f64 / 200.0, y, 0.0]), None, "step {k}");
        }
        // Positions on the second mode's line: it takes over, once.
        let mut switches = Vec::new();
        for k in 0..100 {
            if let Some(m) = t.observe(&[k as f64 / 100.0, 0.1, 0.0]) {
                t.take_over(m).unwrap();
                switches.push((k, m));
            }
        }
        assert_eq!(switches.len(), 1, "{switches:?}");
        assert_eq!(switches[0].1, 1);
        // A few positions are enough, not the whole window.
        assert!(switches[0].0 < 10, "{switches:?}");
        // A history on the second line picks it from the start.
        let h: Vec<[f64; 3]> = (0..20).map(|k| [k as f64 / 40.0, 0.1, 0.0]).collect();
        assert_eq!(tracker(h).current(), 1);
        // Non-finite positions are ignored.
        assert_eq!(t.observe(&[f64::NAN, 0.0, 0.0]), None);
        assert!(ModeSelect {
            obs_sd: 0.0,
            ..ModeSelect::default()
        }
        .validate()
        .unwrap_err()
        .to_string()
        .contains("obs_sd"));
    }
}
