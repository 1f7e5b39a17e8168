//! The guide of a mapping model at an environment, following the operator's
//! mode, evaluated in the caller's loop ([`MappedGuide`]); and the two steps
//! it shares with `guide serve --model` ([`env_guide`], [`join_settings`]).

use super::{JoinSettings, Joined, Keepout, ModeCandidate, ModeSelect, ModeTracker};
use crate::error::{Error, Result};
use crate::guide::{Guide, GuideConfig, GuideInput, GuideOutput};
use crate::mapping::MappingModel;
use crate::pose::PoseFrame;
use crate::task::Task;
use std::sync::Arc;

/// The join settings of a mode taking over at `env`
/// ([`ModeTracker::join`]): conditioned at most at phase 0.9 with 0.1 mm
/// observation standard deviation, the end kept where the mode ends, and
/// the model's task's point obstacles as keep-outs (none for a model
/// without a task).
pub fn join_settings(task: Option<&dyn Task>, env: &[f64]) -> JoinSettings {
    JoinSettings {
        keepouts: task.map(|t| Keepout::of_task(t, env)).unwrap_or_default(),
        ..JoinSettings::default()
    }
}

/// The guide for `env` and, when the model has several modes, its tracker
/// (initial mode from `history`, joined to its last position, or to the
/// mode's start without one, by the clear-ahead rule) and join settings.
/// `task` is the model's scoring task ([`MappingModel::scoring_task`]),
/// passed in so that a caller building many guides rebuilds it once.
pub fn env_guide(
    model: &MappingModel,
    task: Option<&dyn Task>,
    env: &[f64],
    frame: Option<PoseFrame>,
    config: &GuideConfig,
    select: ModeSelect,
    history: Vec<[f64; 3]>,
) -> Result<(Guide, Option<(ModeTracker, JoinSettings)>)> {
    let mut modes = model.infer_all(env)?;
    if modes.len() == 1 {
        let p = modes.swap_remove(0).promp;
        return Ok((Guide::new(&p, frame, config)?, None));
    }
    let cands = modes
        .into_iter()
        .map(|m| ModeCandidate {
            mode: m.mode(),
            solved: m.score.solved,
            promp: m.promp,
            name: m.name,
        })
        .collect::<Vec<_>>();
    let last = history.last().copied();
    let mut t = ModeTracker::new(cands, frame, config, select, history)?;
    let join = join_settings(task, env);
    let at = last.unwrap_or_else(|| t.modes()[t.current()].guide().mean_position(0.0));
    let g = t.join(&at, None, &join, frame, config)?.guide;
    Ok((g, Some((t, join))))
}

/// A virtual guide from a mapping model at an environment, evaluated in the
/// caller's loop: what `guide serve --model` serves, without the socket.
/// With a multimodal model it follows the mode the device is in
/// ([`ModeTracker`]: the likelihood of its recent positions under each
/// mode, with hysteresis) and a mode takes over by the clear-ahead rule
/// ([`ModeTracker::join`]). A switch is made inside the [`MappedGuide::eval`]
/// call whose position asks for it (one or two conditionings and a guide
/// build, a fraction of a millisecond for the arm) and acts from the next
/// call on; the server does the same work on a worker thread.
pub struct MappedGuide {
    model: Arc<MappingModel>,
    task: Option<Box<dyn Task>>,
    frame: Option<PoseFrame>,
    config: GuideConfig,
    select: ModeSelect,
    guide: Guide,
    tracker: Option<ModeTracker>,
    join: JoinSettings,
    last: Option<[f64; 3]>,
    switches: usize,
}

impl std::fmt::Debug for MappedGuide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MappedGuide")
            .field("modes", &self.mode_names())
            .field("current", &self.current_mode())
            .field("switches", &self.switches)
            .finish()
    }
}

impl MappedGuide {
    /// The guide of `model` at `env` (the force law `config`, the mode
    /// choice `select`; `frame` for a pose model's orientations). The model
    /// is shared, not copied (an arm model's GP state is some 200 MB).
    pub fn new(
        model: Arc<MappingModel>,
        env: &[f64],
        frame: Option<PoseFrame>,
        config: GuideConfig,
        select: ModeSelect,
    ) -> Result<MappedGuide> {
        config.validate()?;
        select.validate()?;
        let task = model.scoring_task()?;
        let (guide, t) = env_guide(
            &model,
            task.as_deref(),
            env,
            frame,
            &config,
            select,
            Vec::new(),
        )?;
        let (tracker, join) = match t {
            Some((t, j)) => (Some(t), j),
            None => (None, JoinSettings::default()),
        };
        Ok(MappedGuide {
            model,
            task,
            frame,
            config,
            select,
            guide,
            tracker,
            join,
            last: None,
            switches: 0,
        })
    }

    /// A new environment (an obstacle or the target moved): every mode is
    /// inferred again, the tracker keeps the device's recent positions and
    /// the mode they are in takes over, joined to the last position.
    pub fn set_env(&mut self, env: &[f64]) -> Result<()> {
        let history: Vec<[f64; 3]> = match &self.tracker {
            Some(t) => t.history().collect(),
            None => self.last.into_iter().collect(),
        };
        let (guide, t) = env_guide(
            &self.model,
            self.task.as_deref(),
            env,
            self.frame,
            &self.config,
            self.select,
            history,
        )?;
        self.guide = guide;
        match t {
            Some((t, j)) => {
                self.tracker = Some(t);
                self.join = j;
            }
            None => self.tracker = None,
        }
        Ok(())
    }

    /// The force (and torque) at the device's state: the acting guide's
    /// [`Guide::eval`]. Then the position goes to the tracker; when it asks
    /// for another mode (or for a retry of a join that was not clear), that
    /// mode is joined here and acts from the next call.
    pub fn eval(&mut self, input: &GuideInput) -> Result<GuideOutput> {
        let x = input.position;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("position", "contains a non-finite value"));
        }
        let out = self.guide.eval(input)?;
        self.last = Some(x);
        if let Some(t) = &mut self.tracker {
            if let Some(k) = t.observe(&x) {
                let before = t.current();
                let j: Joined = t.join(&x, Some(k), &self.join, self.frame, &self.config)?;
                if j.mode != before {
                    self.switches += 1;
                }
                self.guide = j.guide;
            }
        }
        Ok(out)
    }

    /// The acting guide.
    pub fn guide(&self) -> &Guide {
        &self.guide
    }

    /// The tracker of a multimodal model (None with one mode).
    pub fn tracker(&self) -> Option<&ModeTracker> {
        self.tracker.as_ref()
    }

    /// The modes' names, in the mapping's score order at the current
    /// environment (one mode: its name in the model).
    pub fn mode_names(&self) -> Vec<String> {
        match &self.tracker {
            Some(t) => t.modes().iter().map(|m| m.name.clone()).collect(),
            None => vec![self.single_name()],
        }
    }

    /// The name of the mode that acts.
    pub fn current_mode(&self) -> String {
        match &self.tracker {
            Some(t) => t.modes()[t.current()].name.clone(),
            None => self.single_name(),
        }
    }

    fn single_name(&self) -> String {
        let m = &self.model.mapping;
        m.modes()
            .first()
            .map(|(mode, _)| m.mode_name(*mode))
            .unwrap_or_else(|| "single".into())
    }

    /// How many times another mode took over.
    pub fn switches(&self) -> usize {
        self.switches
    }

    /// The mapping's environment dimension.
    pub fn env_dim(&self) -> usize {
        self.model.mapping.env_dim()
    }
}
