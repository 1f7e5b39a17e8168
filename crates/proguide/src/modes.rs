//! Choosing among the modes of a multimodal mapping
//! ([`crate::mapping::ModalMapping`], docs/math.md "Modes").
//!
//! A query infers every mode; [`Scorer`] ranks them with the task:
//!
//! 1. **solved**: the task's success test ([`Task::solved`]) on the mode's
//!    inferred mean trajectory: a mode whose mean passes it ranks above any
//!    that does not;
//! 2. **cost**: the sum of the task's objectives ([`Task::objectives`],
//!    additive terms included) averaged over the mean trajectory and
//!    [`ScoreSettings::samples`] samples of the mode's distribution
//!    (`w = mu + sqrt(var) z` with the same fixed standard-normal draws `z`
//!    for every mode and environment, so the comparison is paired and
//!    deterministic); lower is better; a non-finite cost ranks last;
//! 3. ties: the lower [`Mode`].
//!
//! The success test comes first because the objectives are what PRO
//! trades off, not a feasibility check: on the arm, a mean through the
//! cylinder can cost less than a detour (the detour's distance to the
//! direct path outweighs its clearance term).

use crate::error::Result;
use crate::mapping::{ModalFastPath, ModalMapping, Mode, PrompShape};
use crate::promp::trajectory_from_design;
use crate::task::{Metrics, Task};
use serde::Serialize;

/// Settings of [`Scorer`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ScoreSettings {
    /// Samples of each mode's distribution in the cost (besides its mean),
    /// default 4.
    pub samples: usize,
}

impl Default for ScoreSettings {
    fn default() -> Self {
        ScoreSettings { samples: 4 }
    }
}

/// One mode's score at one environment (see the [module documentation](self)).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeScore {
    /// The mode.
    pub mode: Mode,
    /// Whether its mean trajectory passes the task's success test.
    pub solved: bool,
    /// Mean of the objectives' sum over the mean trajectory and the samples.
    pub cost: f64,
    /// The task's metrics of the mean trajectory.
    #[serde(skip)]
    pub metrics: Metrics,
}

impl ModeScore {
    /// Whether `self` ranks above `other` (solved first, then lower cost,
    /// then the lower mode).
    pub fn better_than(&self, other: &ModeScore) -> bool {
        rank(self, other) == std::cmp::Ordering::Less
    }
}

fn finite_or_inf(c: f64) -> f64 {
    if c.is_finite() {
        c
    } else {
        f64::INFINITY
    }
}

/// The order of [`Scorer::score`]: best first.
pub fn rank(a: &ModeScore, b: &ModeScore) -> std::cmp::Ordering {
    b.solved
        .cmp(&a.solved)
        .then(finite_or_inf(a.cost).total_cmp(&finite_or_inf(b.cost)))
        .then(a.mode.cmp(&b.mode))
}

/// Whether two scores are within `ratio` of each other in reward: both
/// solved or both not, and `exp(-beta (cost_b - cost_a)) >= ratio` (PRO's
/// reward temperature sets what a cost difference means). Used by the
/// self-improvement loop to run PRO from both of the two best modes.
pub fn within_margin(a: &ModeScore, b: &ModeScore, beta: f64, ratio: f64) -> bool {
    if a.solved != b.solved {
        return false;
    }
    let d = (finite_or_inf(b.cost) - finite_or_inf(a.cost)).abs();
    d.is_finite() && (-beta * d).exp() >= ratio
}

/// Ranks the modes of a task's multimodal mapping at an environment (see
/// the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct Scorer {
    design: Vec<f64>,
    steps: usize,
    n: usize,
    dofs: usize,
    /// `samples x W` standard-normal draws, the same for every query.
    noise: Vec<Vec<f64>>,
}

impl Scorer {
    /// A scorer for ProMPs of `shape`.
    pub fn new(shape: &PrompShape, settings: ScoreSettings) -> Result<Self> {
        shape.validate()?;
        let w = shape.weights();
        let noise = (0..settings.samples)
            .map(|k| {
                let mut z = vec![0.0; w];
                crate::rng::fill_normal(&mut crate::rng::stream(0, "mode-score", k as u64), &mut z);
                z
            })
            .collect();
        Ok(Scorer {
            design: shape.basis.design(shape.steps),
            steps: shape.steps,
            n: shape.basis.n,
            dofs: shape.dofs,
            noise,
        })
    }

    /// The mean trajectory (`T x D` row-major) of weights `w`.
    pub fn trajectory(&self, w: &[f64]) -> Vec<f64> {
        trajectory_from_design(&self.design, self.steps, self.n, self.dofs, w)
    }

    /// Score every candidate `(mode, mean, var)` at `env` and sort them,
    /// best first ([`rank`]).
    pub fn score(
        &self,
        task: &dyn Task,
        env: &[f64],
        candidates: &[(Mode, &[f64], &[f64])],
    ) -> Result<Vec<ModeScore>> {
        let objectives = task.objectives(env)?;
        let cost_of = |traj: &[f64]| -> f64 {
            objectives
                .iter()
                .map(|o| o.eval_trajectory(traj, self.dofs))
                .sum()
        };
        let mut out: Vec<ModeScore> = candidates
            .iter()
            .map(|&(mode, mean, var)| {
                let traj = self.trajectory(mean);
                let metrics = task.metrics(env, &traj);
                let solved = task.solved(&metrics);
                let mut cost = cost_of(&traj);
                let mut w = vec![0.0; mean.len()];
                for z in &self.noise {
                    for (((wi, m), v), zi) in w.iter_mut().zip(mean).zip(var).zip(z) {
                        *wi = m + v.max(0.0).sqrt() * zi;
                    }
                    cost += cost_of(&self.trajectory(&w));
                }
                ModeScore {
                    mode,
                    solved,
                    cost: cost / (1 + self.noise.len()) as f64,
                    metrics,
                }
            })
            .collect();
        out.sort_by(rank);
        Ok(out)
    }

    /// The sum of the task's objectives on one trajectory at `env`.
    pub fn cost(&self, task: &dyn Task, env: &[f64], traj: &[f64]) -> Result<f64> {
        Ok(task
            .objectives(env)?
            .iter()
            .map(|o| o.eval_trajectory(traj, self.dofs))
            .sum())
    }
}

/// A start distribution's mean bent into `mode` (the loop's
/// [`crate::selfimprove::LoopConfig::mode_start`]), or `None` when it
/// already passes every obstacle ([`Task::point_obstacles`]) at its
/// required clearance on the mode's side. For each obstacle it violates
/// (closer than its clearance `c`, or on the other side than `mode` says),
/// the distribution `N(mean, diag(var))` is conditioned (paper §3.1,
/// Paraschos et al.) at the phase of the mean's closest approach onto a via
/// point `factor * c` from the obstacle, square to the mean's start-to-end
/// direction on the mode's side (observation standard deviation 5 % of
/// `c` in the obstacle's two DoFs, the other DoFs free). An obstacle with
/// no positive clearance is left as it is.
#[allow(clippy::too_many_arguments)]
pub fn bend_into_mode(
    task: &dyn Task,
    shape: &PrompShape,
    env: &[f64],
    mode: Mode,
    mean: &[f64],
    var: &[f64],
    factor: f64,
) -> Option<Vec<f64>> {
    let obstacles = task.point_obstacles(env);
    if obstacles.is_empty() {
        return None;
    }
    let mut p = shape.promp(mean.to_vec(), var.to_vec()).ok()?;
    let d = shape.dofs;
    let mut changed = false;
    for (i, (o, c)) in obstacles.into_iter().enumerate() {
        // An obstacle the success test asks no clearance of (a task file's
        // clearance objective without a negative success_max) is not bent
        // around: there is no distance to put the via point at.
        if !(c > 0.0 && c.is_finite()) {
            continue;
        }
        let traj = p.mean_trajectory();
        let steps = traj.len() / d;
        let [a, b] = o.dofs;
        if steps < 2 || a >= d || b >= d {
            continue;
        }
        let at = |t: usize| [traj[t * d + a], traj[t * d + b]];
        let (s, e) = (at(0), at(steps - 1));
        let dir = [e[0] - s[0], e[1] - s[1]];
        let l = dir[0].hypot(dir[1]);
        if !(l > 1e-12) {
            continue;
        }
        let n = [-dir[1] / l, dir[0] / l];
        let (mut best, mut tb) = (f64::INFINITY, 0);
        for t in 0..steps {
            let q = at(t);
            let r = (q[0] - o.point[0]).hypot(q[1] - o.point[1]);
            if r < best {
                best = r;
                tb = t;
            }
        }
        let want_left = mode.left_of(i);
        if best >= c && crate::task::side_of(&traj, d, &o) == want_left {
            continue;
        }
        let sign = if want_left { 1.0 } else { -1.0 };
        let mut y: Vec<f64> = traj[tb * d..(tb + 1) * d].to_vec();
        y[a] = o.point[0] + sign * factor * c * n[0];
        y[b] = o.point[1] + sign * factor * c * n[1];
        let sd = 0.05 * c;
        let mut cov = vec![0.0; d * d];
        for k in 0..d {
            cov[k * d + k] = if k == a || k == b { sd * sd } else { 1e12 };
        }
        if let Ok(q) = p.condition(crate::basis::phase(tb, steps), &y, Some(&cov)) {
            p = q;
            changed = true;
        }
    }
    changed.then(|| p.weights.mean.clone())
}

/// A mode of a trained mapping, for summaries (`summary.json`): its name,
/// its bits, how many entries its GP held before and after the loop, and on
/// how many held-out environments it was the chosen mode.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ModeInfo {
    /// The mode's name ([`Mode::name`]).
    pub name: String,
    /// Its bits (bit `i` set: obstacle `i` passed on the left; 0 for the
    /// single mode).
    #[serde(default)]
    pub mode: u32,
    /// Entries of its GP before the loop (from the demonstrations).
    #[serde(default)]
    pub initial_entries: usize,
    /// Entries of its GP after the loop.
    pub entries: usize,
    /// Held-out environments for which it was the chosen (best-scoring)
    /// mode.
    #[serde(default)]
    pub held_out: usize,
}

/// The modes of a trained `mapping` with their entry counts, those of the
/// `initial` mapping (the loop's baseline: the demonstrations only) and how
/// often each is among `held_out_modes` (the chosen mode per held-out
/// environment).
pub fn mode_infos(
    mapping: &ModalMapping,
    initial: &ModalMapping,
    held_out_modes: &[Mode],
) -> Vec<ModeInfo> {
    mapping
        .modes()
        .iter()
        .map(|(m, g)| ModeInfo {
            name: mapping.mode_name(*m),
            mode: m.0,
            initial_entries: initial.get(*m).map_or(0, |g| g.len()),
            entries: g.len(),
            held_out: held_out_modes.iter().filter(|h| *h == m).count(),
        })
        .collect()
}

/// One mode's inference at an environment with its score ([`ModalQuery`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alternative {
    /// The mode and its score.
    pub score: ModeScore,
    /// The mode's name ([`Mode::name`]).
    pub name: String,
    /// Posterior weight means (Eq. 6).
    pub mean: Vec<f64>,
    /// Posterior weight variances (Eq. 7; exact or from the fast path).
    pub var: Vec<f64>,
}

impl Alternative {
    /// The mode.
    pub fn mode(&self) -> Mode {
        self.score.mode
    }
}

enum Source<'m> {
    Exact(&'m ModalMapping),
    Fast(ModalFastPath),
}

/// Every mode of a multimodal mapping inferred at an environment and
/// scored with the task (see the [module documentation](self)): what
/// `query`, `plan`, the held-out evaluation and the served guide use.
pub struct ModalQuery<'a> {
    task: &'a dyn Task,
    scorer: Scorer,
    source: Source<'a>,
    shape: PrompShape,
    obstacles: Vec<String>,
}

impl std::fmt::Debug for ModalQuery<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModalQuery")
            .field("task", &self.task.name())
            .field("scorer", &self.scorer)
            .field("fast", &matches!(self.source, Source::Fast(_)))
            .finish_non_exhaustive()
    }
}

impl<'a> ModalQuery<'a> {
    /// Exact inference (Eqs. 6–7, `O(M^2 W)` per mode for the variances).
    pub fn exact(
        task: &'a dyn Task,
        mapping: &'a ModalMapping,
        shape: &PrompShape,
        settings: ScoreSettings,
    ) -> Result<Self> {
        Ok(ModalQuery {
            task,
            scorer: Scorer::new(shape, settings)?,
            source: Source::Exact(mapping),
            shape: shape.clone(),
            obstacles: mapping.obstacles().to_vec(),
        })
    }

    /// Exact means with the variances of each mode's low-rank fast path
    /// (relative trace tolerance `tol`, [`crate::mapping::FastPath`]): for
    /// high-rate use.
    pub fn fast(
        task: &'a dyn Task,
        mapping: &ModalMapping,
        shape: &PrompShape,
        settings: ScoreSettings,
        tol: f64,
    ) -> Result<Self> {
        Ok(ModalQuery {
            task,
            scorer: Scorer::new(shape, settings)?,
            source: Source::Fast(mapping.fast_paths(tol)?),
            shape: shape.clone(),
            obstacles: mapping.obstacles().to_vec(),
        })
    }

    /// The scorer.
    pub fn scorer(&self) -> &Scorer {
        &self.scorer
    }

    /// The task.
    pub fn task(&self) -> &'a dyn Task {
        self.task
    }

    /// The sum of the task's objectives on one trajectory at `env`.
    pub fn cost(&self, env: &[f64], traj: &[f64]) -> Result<f64> {
        self.scorer.cost(self.task, env, traj)
    }

    /// The ProMP shape.
    pub fn shape(&self) -> &PrompShape {
        &self.shape
    }

    /// Every mode's inference at `env`, scored, best first.
    pub fn alternatives(&self, env: &[f64]) -> Result<Vec<Alternative>> {
        let q = match &self.source {
            Source::Exact(m) => m.query(env)?,
            Source::Fast(f) => f.query(env)?,
        };
        let cands: Vec<(Mode, &[f64], &[f64])> =
            q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
        let scores = self.scorer.score(self.task, env, &cands)?;
        Ok(scores
            .into_iter()
            .map(|score| {
                let (_, mean, var) = q
                    .iter()
                    .find(|(m, _, _)| *m == score.mode)
                    .expect("a scored mode was queried");
                Alternative {
                    name: score.mode.name(&self.obstacles),
                    mean: mean.clone(),
                    var: var.clone(),
                    score,
                }
            })
            .collect())
    }

    /// The best mode's inference at `env`.
    pub fn best(&self, env: &[f64]) -> Result<Alternative> {
        Ok(self.alternatives(env)?.swap_remove(0))
    }

    /// An alternative as a ProMP (diagonal weight distribution).
    pub fn promp(&self, alt: &Alternative) -> Result<crate::promp::ProMp> {
        self.shape.promp(alt.mean.clone(), alt.var.clone())
    }
}

/// The ProMP of the best mode a mapping infers at `env` (exact inference,
/// Eqs. 6–7; with one mode, that mode's without scoring).
pub fn best_promp(
    task: &dyn Task,
    mapping: &ModalMapping,
    shape: &PrompShape,
    env: &[f64],
) -> Result<crate::promp::ProMp> {
    if let Some(single) = mapping.as_single() {
        let (mean, var) = single.query(env)?;
        return shape.promp(mean, var);
    }
    let q = ModalQuery::exact(task, mapping, shape, ScoreSettings::default())?;
    let best = q.best(env)?;
    q.promp(&best)
}

impl crate::mapping::MappingModel {
    /// The guide lengths of the task the model records
    /// ([`Task::guide_lengths`]); both off when it records none or one that
    /// cannot be rebuilt.
    pub fn guide_lengths(&self) -> crate::task::GuideLengths {
        self.task
            .as_ref()
            .and_then(|info| crate::tasks::from_info(info, &self.shape).ok().flatten())
            .map(|t| t.guide_lengths())
            .unwrap_or_default()
    }

    /// The task the model records, rebuilt to score its modes
    /// ([`crate::tasks::from_info`]); `None` for a model of one mode (no
    /// scoring needed). Errors when a multimodal model records no task that
    /// can be rebuilt.
    pub fn scoring_task(&self) -> Result<Option<Box<dyn Task>>> {
        if self.mapping.as_single().is_some() {
            return Ok(None);
        }
        let info = self.task.as_ref().ok_or_else(|| {
            crate::Error::invalid(
                "task",
                "the model has several modes but records no task to score them with",
            )
        })?;
        match crate::tasks::from_info(info, &self.shape)? {
            Some(t) => Ok(Some(t)),
            None => Err(crate::Error::invalid(
                "task",
                format!(
                    "the model has several modes, but its task {:?} cannot be rebuilt to score them",
                    info.name
                ),
            )),
        }
    }

    fn check_query_env(&self, env: &[f64]) -> Result<()> {
        let e = self.mapping.env_dim();
        if env.len() != e {
            return Err(crate::Error::dimension(
                "env",
                e,
                env.len(),
                "environment values",
            ));
        }
        crate::error::check_finite("env", env)
    }

    /// Every mode's exact inference at `env` (Eqs. 6–7), scored with the
    /// model's task and sorted best first ([`ModalQuery`]). A model of one
    /// mode gives that mode, unscored (`solved = false`, `cost = NaN`).
    pub fn alternatives(&self, env: &[f64]) -> Result<Vec<Alternative>> {
        let task = self.scoring_task()?;
        self.alternatives_with(task.as_deref(), env)
    }

    /// [`MappingModel::alternatives`] with the scoring task given (what
    /// [`MappingModel::scoring_task`] returns, built once by a caller that
    /// queries many times; `None` for a model of one mode).
    ///
    /// [`MappingModel::alternatives`]: crate::mapping::MappingModel::alternatives
    /// [`MappingModel::scoring_task`]: crate::mapping::MappingModel::scoring_task
    pub fn alternatives_with(
        &self,
        task: Option<&dyn Task>,
        env: &[f64],
    ) -> Result<Vec<Alternative>> {
        self.check_query_env(env)?;
        if self.mapping.as_single().is_none() && task.is_none() {
            return Err(crate::Error::invalid(
                "task",
                "the model has several modes: give the task to score them",
            ));
        }
        match task.filter(|_| self.mapping.as_single().is_none()) {
            None => {
                let (mode, single) = &self.mapping.modes()[0];
                let (mean, var) = single.query(env)?;
                Ok(vec![Alternative {
                    score: ModeScore {
                        mode: *mode,
                        solved: false,
                        cost: f64::NAN,
                        metrics: Metrics::nan(),
                    },
                    name: self.mapping.mode_name(*mode),
                    mean,
                    var,
                }])
            }
            Some(task) => {
                ModalQuery::exact(task, &self.mapping, &self.shape, ScoreSettings::default())?
                    .alternatives(env)
            }
        }
    }

    /// The ProMP the model infers for `env`: the exact GP posterior mean
    /// (Eq. 6) and variance (Eq. 7) of every weight as a diagonal
    /// distribution, of the best mode when there are several.
    pub fn infer(&self, env: &[f64]) -> Result<crate::promp::ProMp> {
        let best = self.alternatives(env)?.swap_remove(0);
        self.shape.promp(best.mean, best.var)
    }

    /// Every mode's ProMP for `env`, best first: [`MappingModel::infer`]
    /// for each mode, with its score (exact inference, Eqs. 6–7). A model of
    /// one mode gives that mode, unscored (`solved = false`, `cost = NaN`).
    ///
    /// [`MappingModel::infer`]: crate::mapping::MappingModel::infer
    pub fn infer_all(&self, env: &[f64]) -> Result<Vec<InferredMode>> {
        self.alternatives(env)?
            .into_iter()
            .map(|a| {
                Ok(InferredMode {
                    promp: self.shape.promp(a.mean, a.var)?,
                    score: a.score,
                    name: a.name,
                })
            })
            .collect()
    }
}

/// One mode's ProMP for an environment, with its score
/// ([`crate::mapping::MappingModel::infer_all`]).
#[derive(Debug, Clone)]
pub struct InferredMode {
    /// The mode, whether its mean solves the task, its cost.
    pub score: ModeScore,
    /// The mode's name ([`Mode::name`]).
    pub name: String,
    /// Its distribution (the GP posterior of Eqs. 6–7, diagonal).
    pub promp: crate::promp::ProMp,
}

impl InferredMode {
    /// The mode.
    pub fn mode(&self) -> Mode {
        self.score.mode
    }
}
