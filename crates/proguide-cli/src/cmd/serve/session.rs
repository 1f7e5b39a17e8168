//! Guide sessions: the mode a teleoperating client is in.
//!
//! A multimodal model gives one distribution per way round the obstacles;
//! the guide must pull the operator along the way they are going, not
//! across the obstacle to the best-scored one. A [`GuideSession`] keeps,
//! for one client, the modes of the model and environment it last asked
//! about in a [`ModeTracker`] (the device's recent positions choose the
//! mode, with hysteresis; [`super::state::mode_select`]) and the acting guide:
//! the tracked mode's, joined to the device's position when the mode
//! changes by the library's clear-ahead rule ([`ModeTracker::join`]: a mode
//! whose conditioned mean would lead into one of the task's obstacles gives
//! way to one that does not), as `proguide guide serve --model` does. A WebSocket
//! connection is one session; HTTP clients name theirs (`"session"` in
//! `/api/guide`, kept in [`Sessions`]).

use super::error::ApiError;
use super::modes;
use super::state::Served;
use proguide::guide::{Guide, JoinSettings, Keepout, ModeCandidate, ModeTracker};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Most HTTP guide sessions kept; beyond, the longest idle is forgotten.
pub const MAX_SESSIONS: usize = 256;
/// An HTTP guide session idle for longer is forgotten.
pub const SESSION_IDLE: Duration = Duration::from_secs(60);
/// Latest phase at which a mode taking over is conditioned on the device
/// (the end of its mean stays where it was; the device server's value).
pub const SWITCH_MAX_PHASE: f64 = 0.9;
/// Observation variance of that conditioning per position DoF (the
/// device server's `1e-8`: 0.1 mm on the arm).
pub const SWITCH_VAR: f64 = 1e-8;

/// The guide state of one model and environment.
struct Tracking {
    /// The model (a swapped-in model of the same name is another one).
    model: Arc<Served>,
    /// The environment's bits.
    env: Vec<u64>,
    /// The modes and the device's recent positions (multimodal models).
    tracker: Option<ModeTracker>,
    /// How a mode joins the device here (the task's obstacles as keep-outs).
    join: JoinSettings,
    /// The acting guide.
    guide: Guide,
    /// The current mode's name.
    name: String,
    /// Mode changes since the session (re)started.
    switches: u64,
}

/// One client's guide: the model and environment it last asked about,
/// its modes and the one the device is in (see the [module
/// documentation](self)).
#[derive(Default)]
pub struct GuideSession {
    state: Option<Tracking>,
}

/// What [`GuideSession::follow`] answers with.
pub struct Followed<'a> {
    /// The acting guide.
    pub guide: &'a Guide,
    /// The current mode's name.
    pub mode: &'a str,
    /// Mode changes since the session (re)started.
    pub switches: u64,
}

/// How a mode joins the device in `env` of the model `s`: conditioned at
/// most at [`SWITCH_MAX_PHASE`] with [`SWITCH_VAR`], the end kept where the
/// mode ends, the task's point obstacles as keep-outs.
fn join_settings(s: &Served, env: &[f64]) -> JoinSettings {
    JoinSettings {
        max_phase: SWITCH_MAX_PHASE,
        var: SWITCH_VAR,
        keepouts: s
            .scoring
            .as_deref()
            .map(|t| Keepout::of_task(t, env))
            .unwrap_or_default(),
        ..JoinSettings::default()
    }
}

/// The guide of a mode of `tracker` joined to the device at `at` (its
/// current mode's start without one) by the clear-ahead rule, preferring
/// `prefer`; the tracker's current mode becomes the joined one.
fn mode_guide(
    s: &Served,
    tracker: &mut ModeTracker,
    prefer: Option<usize>,
    at: Option<[f64; 3]>,
    join: &JoinSettings,
) -> Result<Guide, ApiError> {
    let x = at.unwrap_or_else(|| {
        tracker.modes()[tracker.current()]
            .guide()
            .mean_position(0.0)
    });
    tracker
        .join(&x, prefer, join, None, &s.guide)
        .map(|j| j.guide)
        .map_err(|e| ApiError::bad(e.to_string()))
}

impl GuideSession {
    /// A new session (no model yet).
    pub fn new() -> GuideSession {
        GuideSession::default()
    }

    fn build(
        s: &Arc<Served>,
        env: &[f64],
        key: Vec<u64>,
        history: Vec<[f64; 3]>,
        at: Option<[f64; 3]>,
        switches: u64,
    ) -> Result<Tracking, ApiError> {
        let mut modes = modes::modes_for(s, env, false)?;
        if modes.len() == 1 {
            let m = modes.swap_remove(0);
            let guide =
                Guide::new(&m.promp, None, &s.guide).map_err(|e| ApiError::bad(e.to_string()))?;
            return Ok(Tracking {
                model: s.clone(),
                env: key,
                tracker: None,
                join: JoinSettings::default(),
                guide,
                name: m.name,
                switches,
            });
        }
        let cands = modes
            .into_iter()
            .map(|m| ModeCandidate {
                mode: m.mode,
                name: m.name,
                promp: m.promp,
                solved: m.solved.unwrap_or(false),
            })
            .collect();
        let at = at.filter(|_| !history.is_empty());
        let mut tracker = ModeTracker::new(cands, None, &s.guide, s.select, history)
            .map_err(|e| ApiError::bad(e.to_string()))?;
        let join = join_settings(s, env);
        let guide = mode_guide(s, &mut tracker, None, at, &join)?;
        let name = tracker.modes()[tracker.current()].name.clone();
        Ok(Tracking {
            model: s.clone(),
            env: key,
            tracker: Some(tracker),
            join,
            guide,
            name,
            switches,
        })
    }

    /// The guide for the device at `pos` in `env` of the model `s`, the
    /// operator's master device at `master` (the same as `pos` for a
    /// device held in the hand). A new model, or `reset`, starts over: no
    /// recorded positions, the best-scored mode. A new environment of the
    /// same model infers and scores its modes and keeps the recorded
    /// positions (they choose the initial mode; its guide is conditioned on
    /// `pos`). Then `master` is recorded; when another mode explains the
    /// recent positions better by the hysteresis, it takes over, its
    /// distribution conditioned on `pos` (where the guide acts).
    pub fn follow(
        &mut self,
        s: &Arc<Served>,
        env: &[f64],
        pos: &[f64; 3],
        master: &[f64; 3],
        reset: bool,
    ) -> Result<Followed<'_>, ApiError> {
        let key: Vec<u64> = env.iter().map(|x| x.to_bits()).collect();
        let keep = !reset
            && self
                .state
                .as_ref()
                .is_some_and(|t| Arc::ptr_eq(&t.model, s));
        if !(keep && self.state.as_ref().is_some_and(|t| t.env == key)) {
            let (history, switches) = match (&self.state, keep) {
                (Some(t), true) => (
                    t.tracker
                        .as_ref()
                        .map(|tr| tr.history().collect())
                        .unwrap_or_default(),
                    t.switches,
                ),
                _ => (Vec::new(), 0),
            };
            // A failed build leaves no state: the next request starts over.
            self.state = None;
            self.state = Some(Self::build(s, env, key, history, Some(*pos), switches)?);
        }
        let t = self.state.as_mut().expect("built above");
        if let Some(tr) = &mut t.tracker {
            if let Some(k) = tr.observe(master) {
                // The clear-ahead rule may keep the current mode. A failed
                // conditioning keeps the acting guide; the next recorded
                // position asks again.
                let before = tr.current();
                let mut next = tr.clone();
                if let Ok(g) = mode_guide(s, &mut next, Some(k), Some(*pos), &t.join) {
                    *tr = next;
                    t.guide = g;
                    if tr.current() != before {
                        t.name = tr.modes()[tr.current()].name.clone();
                        t.switches += 1;
                    }
                }
            }
        }
        Ok(Followed {
            guide: &t.guide,
            mode: &t.name,
            switches: t.switches,
        })
    }
}

/// The HTTP clients' guide sessions by name.
#[derive(Default)]
pub struct Sessions {
    /// By name: the session and when it was last used.
    table: Mutex<HashMap<String, (SharedSession, Instant)>>,
}

/// A guide session shared between the requests naming it.
pub type SharedSession = Arc<Mutex<GuideSession>>;

impl Sessions {
    /// The session called `id` (created when new): a name of 1 to 64
    /// letters, digits, `-` or `_`. Sessions idle for [`SESSION_IDLE`] are
    /// forgotten; at most [`MAX_SESSIONS`] are kept (the longest idle goes).
    pub fn get(&self, id: &str) -> Result<SharedSession, ApiError> {
        if id.is_empty()
            || id.len() > 64
            || !id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(ApiError::bad(format!(
                "session: {id:?} is not a session name (1 to 64 letters, digits, '-' and '_')"
            )));
        }
        let now = Instant::now();
        let mut t = self.table.lock().expect("sessions lock");
        if let Some((s, at)) = t.get_mut(id) {
            *at = now;
            return Ok(s.clone());
        }
        t.retain(|_, (_, at)| now.duration_since(*at) <= SESSION_IDLE);
        if t.len() >= MAX_SESSIONS {
            if let Some(oldest) = t
                .iter()
                .min_by_key(|(_, (_, at))| *at)
                .map(|(k, _)| k.clone())
            {
                t.remove(&oldest);
            }
        }
        let s = Arc::new(Mutex::new(GuideSession::new()));
        t.insert(id.to_string(), (s.clone(), now));
        Ok(s)
    }
}
