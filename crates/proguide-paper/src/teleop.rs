//! The teleoperated arm in a changing scene (paper §5.4, Fig. 11): a
//! simulated operator drives the tool tip of a simulated 7-DoF arm through a
//! haptic device around a cylinder to a target, while a scripted second
//! person moves the cylinder or the target; with the guide, the device
//! feels a virtual guide re-inferred from the arm task's GP mapping on every
//! change.
//!
//! # One trial
//! 1. **Scene** (the arm task's numbers): the table region
//!    `x in [0.40, 0.70]`, `y in [-0.35, 0.35]` m, the tool tip starting at
//!    `s = (0.45, -0.30)` at the fixed height 0.25 m, a cylinder (radius
//!    0.04 m, height 0.30 m) at `p`, the target at `g`; the environment of the
//!    mapping is `e = (x_p, y_p, x_g, y_g)`. The first scene of a trial puts
//!    the target anywhere on the table at least [`ScriptSettings::min_reach`]
//!    from the start and the cylinder *in the way*: on the straight line
//!    from the start to the target (a uniform fraction in
//!    [`ScriptSettings::in_way`]) with a normal lateral offset (standard
//!    deviation [`ScriptSettings::lateral_sd`]), kept on the table and at
//!    least 0.1 m from the start and the target (the arm task's exclusions).
//! 2. **The second person** ([`Script`]) makes one to three changes
//!    (uniform), at times drawn uniformly in [`ScriptSettings::window`]
//!    (sorted, at least [`ScriptSettings::min_gap`] apart). Each change moves
//!    the cylinder (probability [`ScriptSettings::cylinder_prob`]) back into
//!    the way of the current target, drawn as in the first scene, or the
//!    target to a new uniform place on the table. The object is moved at
//!    once. A person does not drop a cylinder onto a robot: each change has
//!    a list of candidate positions, drawn in advance, and takes the first
//!    that keeps the cylinder [`ScriptSettings::place_clearance`] from the
//!    tool tip and clear of every link capsule by that much (a target at
//!    least 0.1 m from the cylinder); with none, the change is skipped. Only
//!    this choice depends on the trial's state.
//! 3. **The operator** ([`proguide::teleop`]'s seeded model: perception
//!    errors, reaction delay, minimum-jerk submovements, arm impedance,
//!    motor noise, a mass-damper device) plans from what it *perceives*:
//!    each object's position is misjudged (a landmark error, scale
//!    [`TeleopSettings::cylinder_scale`] for the cylinder and
//!    [`TeleopSettings::target_scale`] for the flat target; depth is judged
//!    worst, along the line of sight of an operator looking at the table
//!    from the front, `view_dir`). Its plan goes straight to the target, or,
//!    when that line passes the cylinder closer than
//!    [`TeleopSettings::intended_clearance`] (from the axis), through one via
//!    point that far from the cylinder's axis, square to the line, on the
//!    shorter side ([`operator_waypoints`]). After a change it takes a
//!    **notice delay** ([`TeleopSettings::notice_delay`], standard deviation
//!    [`TeleopSettings::notice_delay_sd`], at least 0.15 s) to see it, misjudges
//!    the moved object anew, and replans from the seen tool position
//!    ([`proguide::teleop::Intent::replan`]: the movement under way is
//!    stopped, its velocity decaying over about 0.1 s, and the new plan starts
//!    where it comes to rest). Its visual feedback watches
//!    the robot's tool tip, not the device.
//! 4. **Device to robot**: the device position is the commanded tool-tip
//!    position `(x, y)` (1:1, clamped to [`TeleopSettings::workspace`]); the
//!    height is fixed at 0.25 m and the tool points down. At every tick
//!    (1 kHz) the inverse kinematics ([`IkSolver`], tool down, warm-started
//!    from the previous tick) gives the joint reference, its finite
//!    difference the reference velocity, and the arm's computed-torque
//!    controller ([`Executor::step_toward`]) drives the simulated plant (link
//!    masses +10 %, viscous friction 0.5 N m s/rad: the model mismatch of the
//!    arm experiments).
//! 5. **The guide** (guided condition): at the start and after every change
//!    the environment goes to the mapping ([`GuideSource`]), the inferred
//!    ProMP becomes a new [`Guide`] (2-D, the default force law with
//!    re-acquisition, [`REACQUIRE`]), and it
//!    replaces the old one [`TeleopSettings::reinfer_latency`] after the
//!    change (the modelled time of tracking the object and re-inferring; the
//!    measured latency is reported beside it, never used in the simulation,
//!    so results do not depend on the machine). When it takes over it is
//!    conditioned on the tool and the target ([`take_over`]) and (the
//!    default, [`TeleopSettings::detour`]) mended where its mean leads into
//!    the cylinder, off the table or round the target ([`detour`]); the
//!    first guide is mended too.
//!    After a swap the guide's
//!    phase is searched on the whole new mean. The guided operator sees the
//!    guide's tube (as in Fig. 11) and takes its side of the cylinder when it
//!    plans; its via point is still its own misjudged one.
//! 6. **Outcomes**: a *collision* is any tick at which the tool (capsule
//!    radius 0.02 m from the link-7 origin to the tip) or a link capsule
//!    (radius 0.07 m between consecutive joint origins) intersects the
//!    cylinder where it stands then ([`arm_cylinder_distance`]; the tool moves
//!    less than 1 mm per tick, far below the radii, so checking each tick
//!    misses nothing). Contacts are counted, not simulated: the trial goes
//!    on. *Completed*: the tool tip within [`TeleopSettings::goal_tolerance`]
//!    of the current target, slower than [`TeleopSettings::goal_speed`],
//!    before [`TeleopSettings::time_limit`]; *success*: completed without a
//!    collision. *Time*: the completion time.
//!
//! # Determinism
//! Trial `i` reads four seeded streams (`teleop-script`, `teleop-perception`,
//! `teleop-replan`, `teleop-operator`, index `i`), the same in both
//! conditions (a paired comparison: the same scenes, changes, misperceptions,
//! timing and motor noise). Trials run in parallel; the results do not depend
//! on the number of threads.

use proguide::error::{Error, Result};
use proguide::gaussian::{Covariance, Gaussian};
use proguide::geometry::Cylinder;
use proguide::guide::{Guide, GuideConfig, GuideInput, GuideOutput};
use proguide::mapping::MappingModel;
use proguide::pose::Pose;
use proguide::promp::{default_dof_names, ProMp};
use proguide::rng::Rng;
use proguide::robot::{
    joint_vector, tool_offset, Chain, Executor, ExecutorConfig, IkConfig, IkSolver, IkTarget,
    JointState, Plan as JointPlan, ARM_TOOL_LENGTH,
};
use proguide::teleop::{
    Assist, Device, DeviceState, LandmarkError, OperatorModel, Plan, Waypoint, Wrench,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use crate::summary::TrialOutcome;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

use proguide::tasks::arm::{capsule_clearance, TABLE};
pub use proguide::tasks::arm::{
    CYLINDER_HEIGHT, CYLINDER_RADIUS, MIN_SEPARATION, START, TIP_HEIGHT as TOOL_HEIGHT,
};

/// Radius of the link capsules, m (the arm task's).
pub const LINK_RADIUS: f64 = 0.07;
/// Radius of the tool capsule, m (the arm task's).
pub const TOOL_RADIUS: f64 = 0.02;
const TABLE_X: [f64; 2] = TABLE[0];
const TABLE_Y: [f64; 2] = TABLE[1];

/// Where the cylinder and the target are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArmScene {
    /// Cylinder axis `p = (x_p, y_p)`.
    pub cylinder: [f64; 2],
    /// Target `g = (x_g, y_g)`.
    pub target: [f64; 2],
}

impl ArmScene {
    /// The mapping's environment vector `(x_p, y_p, x_g, y_g)`.
    pub fn env(&self) -> [f64; 4] {
        [
            self.cylinder[0],
            self.cylinder[1],
            self.target[0],
            self.target[1],
        ]
    }

    /// The cylinder as a solid.
    pub fn cylinder_solid(&self) -> Cylinder {
        Cylinder {
            axis: self.cylinder,
            base: 0.0,
            height: CYLINDER_HEIGHT,
            radius: CYLINDER_RADIUS,
        }
    }
}

/// Where the guide's distribution comes from: the ProMP (2-D, tool-tip
/// `(x, y)`) for an environment `(x_p, y_p, x_g, y_g)`. The arm task's GP
/// mapping ([`MappingSource`]) in the experiment; any closure in tests.
pub trait GuideSource: Sync {
    /// Infer the distribution for `env`.
    fn infer(&self, env: &[f64]) -> Result<ProMp>;
    /// Every mode's distribution for `env` with its name, the best-scored
    /// first (a source with one mode: [`GuideSource::infer`]'s).
    fn infer_modes(&self, env: &[f64]) -> Result<Vec<proguide::guide::ModeCandidate>> {
        Ok(vec![proguide::guide::ModeCandidate {
            mode: proguide::mapping::Mode::SINGLE,
            name: "single".into(),
            promp: self.infer(env)?,
            solved: true,
        }])
    }
}

impl<F: Fn(&[f64]) -> Result<ProMp> + Sync> GuideSource for F {
    fn infer(&self, env: &[f64]) -> Result<ProMp> {
        self(env)
    }
}

/// A mapping model as a [`GuideSource`]: the GP's posterior means (exact,
/// Eq. 6) and variances of the weights as a diagonal ProMP, of every mode
/// ([`GuideSource::infer_modes`]; [`GuideSource::infer`] gives the best
/// scored one, [`proguide::modes`]). The variances come from the low-rank fast
/// path ([`proguide::mapping::FastPath`], relative trace tolerance
/// [`MappingSource::TOL`]), built once: about 0.1 ms per inference instead
/// of about 100 ms for the exact variances at `M = 2 000`.
#[derive(Debug, Clone)]
pub struct MappingSource {
    shape: proguide::mapping::PrompShape,
    fast: proguide::mapping::ModalFastPath,
    task: proguide::tasks::arm::ArmTask,
    scorer: proguide::modes::Scorer,
    obstacles: Vec<String>,
}

impl MappingSource {
    /// Relative trace tolerance of the fast path's pivoted Cholesky.
    pub const TOL: f64 = 1e-8;

    /// Prepare a trained arm model for inference.
    pub fn new(model: &MappingModel) -> Result<MappingSource> {
        let settings = proguide::tasks::arm::ArmSettings {
            steps: model.shape.steps,
            basis: model.shape.basis.n,
            ..Default::default()
        };
        Ok(MappingSource {
            shape: model.shape.clone(),
            fast: model.mapping.fast_paths(Self::TOL)?,
            task: proguide::tasks::arm::ArmTask::new(settings)?,
            scorer: proguide::modes::Scorer::new(&model.shape, Default::default())?,
            obstacles: model.mapping.obstacles().to_vec(),
        })
    }

    /// Rank of each mode's fast path.
    pub fn ranks(&self) -> Vec<usize> {
        self.fast.modes.iter().map(|(_, f)| f.rank()).collect()
    }

    /// Every mode's distribution for `env`, scored, best first.
    pub fn scored_modes(&self, env: &[f64]) -> Result<Vec<(proguide::modes::ModeScore, ProMp)>> {
        let q = self.fast.query(env)?;
        let cands: Vec<(proguide::mapping::Mode, &[f64], &[f64])> =
            q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
        let scores = self.scorer.score(&self.task, env, &cands)?;
        scores
            .into_iter()
            .map(|sc| {
                let (_, mean, var) = q.iter().find(|x| x.0 == sc.mode).expect("scored mode");
                Ok((sc, self.shape.promp(mean.clone(), var.clone())?))
            })
            .collect()
    }

    /// The task's obstacle names (the modes' names, [`proguide::mapping::Mode::name`]).
    pub fn obstacles(&self) -> &[String] {
        &self.obstacles
    }
}

impl GuideSource for MappingSource {
    fn infer(&self, env: &[f64]) -> Result<ProMp> {
        if let [(_, f)] = self.fast.modes.as_slice() {
            let (mean, var) = f.query(env)?;
            return self.shape.promp(mean, var);
        }
        Ok(self.scored_modes(env)?.swap_remove(0).1)
    }

    fn infer_modes(&self, env: &[f64]) -> Result<Vec<proguide::guide::ModeCandidate>> {
        if self.fast.modes.len() == 1 {
            let (m, _) = &self.fast.modes[0];
            return Ok(vec![proguide::guide::ModeCandidate {
                mode: *m,
                name: m.name(&self.obstacles),
                promp: self.infer(env)?,
                solved: true,
            }]);
        }
        Ok(self
            .scored_modes(env)?
            .into_iter()
            .map(|(s, p)| proguide::guide::ModeCandidate {
                mode: s.mode,
                name: s.mode.name(&self.obstacles),
                promp: p,
                solved: s.solved,
            })
            .collect())
    }
}

/// The second person's script (module docs, items 1 and 2).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(default)]
pub struct ScriptSettings {
    /// Fewest changes per trial.
    pub min_changes: usize,
    /// Most changes per trial.
    pub max_changes: usize,
    /// Times of the changes are uniform in this window, s.
    pub window: [f64; 2],
    /// Smallest time between two changes, s.
    pub min_gap: f64,
    /// Probability that a change moves the cylinder (else the target).
    pub cylinder_prob: f64,
    /// Smallest distance of the target from the start, m.
    pub min_reach: f64,
    /// Range of the fraction of the way from the start to the target at
    /// which the cylinder is put.
    pub in_way: [f64; 2],
    /// Standard deviation of the cylinder's offset across that line, m.
    pub lateral_sd: f64,
    /// Candidate positions drawn per change.
    pub candidates: usize,
    /// The cylinder is put at least this far from the tool tip and from
    /// every link capsule (beyond the contact distance), m.
    pub place_clearance: f64,
}

impl Default for ScriptSettings {
    fn default() -> Self {
        ScriptSettings {
            min_changes: 1,
            max_changes: 3,
            window: [0.4, 1.6],
            min_gap: 0.4,
            cylinder_prob: 0.5,
            min_reach: 0.35,
            in_way: [0.3, 0.75],
            lateral_sd: 0.03,
            candidates: 12,
            place_clearance: 0.20,
        }
    }
}

/// What a change moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Moved {
    /// The cylinder.
    Cylinder,
    /// The target.
    Target,
}

/// One scripted change, drawn before the trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    /// When the object is moved, s.
    pub time: f64,
    /// Which object.
    pub moved: Moved,
    /// Where it may go, in order of preference (module docs, item 2).
    pub candidates: Vec<[f64; 2]>,
}

/// A trial's scene and changes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Script {
    /// The scene at the start.
    pub initial: ArmScene,
    /// The changes, in time order.
    pub changes: Vec<Change>,
}

fn on_table(p: [f64; 2]) -> bool {
    (TABLE_X[0]..=TABLE_X[1]).contains(&p[0]) && (TABLE_Y[0]..=TABLE_Y[1]).contains(&p[1])
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn uniform_table(rng: &mut Rng) -> [f64; 2] {
    [
        rng.random_range(TABLE_X[0]..TABLE_X[1]),
        rng.random_range(TABLE_Y[0]..TABLE_Y[1]),
    ]
}

/// A cylinder position in the way from the start to `target` (module docs,
/// item 1), or `None` after 200 rejected draws.
fn cylinder_in_way(s: &ScriptSettings, target: [f64; 2], rng: &mut Rng) -> Option<[f64; 2]> {
    let d = [target[0] - START[0], target[1] - START[1]];
    let l = d[0].hypot(d[1]);
    let n = [-d[1] / l, d[0] / l];
    for _ in 0..200 {
        let u = rng.random_range(s.in_way[0]..s.in_way[1]);
        let mut z = [0.0];
        proguide::rng::fill_normal(rng, &mut z);
        let off = s.lateral_sd * z[0];
        let p = [
            START[0] + u * d[0] + off * n[0],
            START[1] + u * d[1] + off * n[1],
        ];
        if on_table(p) && dist2(p, START) >= MIN_SEPARATION && dist2(p, target) >= MIN_SEPARATION {
            return Some(p);
        }
    }
    None
}

fn target_far_from_start(s: &ScriptSettings, rng: &mut Rng) -> [f64; 2] {
    loop {
        let g = uniform_table(rng);
        if dist2(g, START) >= s.min_reach {
            return g;
        }
    }
}

/// Draw trial `index`'s script from the stream `(seed, "teleop-script", index)`.
pub fn script(s: &ScriptSettings, seed: u64, index: u64) -> Result<Script> {
    if s.min_changes > s.max_changes
        || !(s.window[0] >= 0.0 && s.window[1] > s.window[0])
        || !(0.0..=1.0).contains(&s.cylinder_prob)
        || s.candidates == 0
        || !(0.0 < s.in_way[0] && s.in_way[0] < s.in_way[1] && s.in_way[1] < 1.0)
    {
        return Err(Error::invalid(
            "script",
            "need min_changes <= max_changes, 0 <= window[0] < window[1], cylinder_prob in [0, 1], \
             candidates >= 1 and 0 < in_way[0] < in_way[1] < 1",
        ));
    }
    let mut rng = proguide::rng::stream(seed, "teleop-script", index);
    let (target, cylinder) = loop {
        let g = target_far_from_start(s, &mut rng);
        if let Some(p) = cylinder_in_way(s, g, &mut rng) {
            break (g, p);
        }
    };
    let initial = ArmScene { cylinder, target };
    let n = rng.random_range(s.min_changes..=s.max_changes);
    let mut times: Vec<f64> = (0..n)
        .map(|_| rng.random_range(s.window[0]..s.window[1]))
        .collect();
    times.sort_by(f64::total_cmp);
    for k in 1..times.len() {
        times[k] = times[k].max(times[k - 1] + s.min_gap);
    }
    // The targets as the script goes (cylinder candidates are in the way of
    // the target of their time, target candidates anywhere far from the start).
    let mut cur_target = target;
    let mut changes = Vec::with_capacity(n);
    for time in times {
        let moved = if rng.random_range(0.0..1.0) < s.cylinder_prob {
            Moved::Cylinder
        } else {
            Moved::Target
        };
        let mut candidates = Vec::with_capacity(s.candidates);
        for _ in 0..s.candidates {
            match moved {
                Moved::Cylinder => {
                    if let Some(p) = cylinder_in_way(s, cur_target, &mut rng) {
                        candidates.push(p);
                    }
                }
                Moved::Target => candidates.push(target_far_from_start(s, &mut rng)),
            }
        }
        if moved == Moved::Target {
            cur_target = candidates[0];
        }
        changes.push(Change {
            time,
            moved,
            candidates,
        });
    }
    Ok(Script { initial, changes })
}

/// The guide's re-acquisition distance in the study ([`GuideConfig::reacquire`]),
/// m: an operator who has cut across a loop or hook of the mean more than
/// this far from it picks the mean up ahead. Without it (seed 0, 100
/// trials, the arm model of `reproduce all`, the guides as inferred) 8
/// guided trials stalled behind such loops, held by the guide 5–7 cm short
/// of the target for the rest of the 12 s; with it 1.
pub const REACQUIRE: f64 = 0.03;

/// Settings of the teleoperated-arm study (defaults: the documented model).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeleopSettings {
    /// Trials per condition.
    pub trials: usize,
    /// The scripted second person.
    pub script: ScriptSettings,
    /// The simulated operator.
    pub operator: OperatorModel,
    /// The device.
    pub device: Device,
    /// The virtual guide.
    pub guide: GuideConfig,
    /// Perception-error scale of the cylinder (1 = the operator model's full errors).
    pub cylinder_scale: f64,
    /// Perception-error scale of the target.
    pub target_scale: f64,
    /// How far from the cylinder's axis the operator means to pass, m.
    pub intended_clearance: f64,
    /// Mean time the operator takes to notice a change and act on it, s.
    pub notice_delay: f64,
    /// Its standard deviation between changes, s.
    pub notice_delay_sd: f64,
    /// Modelled time from a change to the new guide being felt, s.
    pub reinfer_latency: f64,
    /// Condition the re-inferred distribution on the tool's position when it
    /// takes over (at the phase of its mean closest to the tool, at most
    /// [`CONDITION_MAX_PHASE`]) and on the target at its end, so that the new
    /// guide starts where the operator is instead of pulling it straight
    /// across to a mean that may lie on the cylinder's other side, and still
    /// ends at the target; the first guide is conditioned on the target at
    /// its end too.
    pub condition_on_tool: bool,
    /// `Some(d)`: a guide whose mean passes closer than `d` to the (tracked)
    /// cylinder's axis is withheld (no force) until the next change, instead
    /// of pulling the operator into the cylinder. `None` (default): every
    /// inferred guide is used, as in the paper.
    pub withhold_below: Option<f64>,
    /// `Some`: every inferred distribution whose mean, ahead of the tool,
    /// passes the cylinder too closely is bent round it on the tool's
    /// shorter side, and one that leaves the table or winds round the
    /// target is mended ([`detour`]), before it becomes the guide (the
    /// `bend` variant). `None` (default): the mapping's distribution as it is.
    pub detour: Option<DetourSettings>,
    /// `Some` (default): with a multimodal mapping, the guide follows the
    /// mode the operator is in ([`proguide::guide::ModeTracker`]: the
    /// likelihood of the tool's recent positions under each mode, with
    /// hysteresis), at the start, after every change and whenever the
    /// operator moves into another mode; a mode taking over is conditioned
    /// on the tool and the target ([`take_over`]). `None`: every guide is
    /// the mapping's best-scored mode (the `as_inferred` variant).
    pub track_modes: Option<proguide::guide::ModeSelect>,
    /// Also run the variants of the guided condition ([`run_variants`]) in
    /// [`run`].
    pub variants: bool,
    /// Target tolerance of the tool tip, m.
    pub goal_tolerance: f64,
    /// Largest tool-tip speed at the target, m/s.
    pub goal_speed: f64,
    /// Control and simulation step, s.
    pub dt: f64,
    /// Time limit of a trial, s.
    pub time_limit: f64,
    /// Record every this many ticks.
    pub record_every: usize,
    /// The device's position is clamped to this box before it commands the
    /// tool: `[x_min, x_max, y_min, y_max]`, m.
    pub workspace: [f64; 4],
    /// The arm's controller and simulated plant.
    pub executor: ExecutorConfig,
    /// The inverse kinematics at every tick.
    pub ik: IkConfig,
    /// The joint configuration the first IK solve starts from.
    pub home: Vec<f64>,
}

impl TeleopSettings {
    /// These settings with every guide as the mapping infers it (no
    /// [`detour`]; the paper's way): the `as_inferred` variant
    /// ([`run_variants`]).
    pub fn as_inferred(&self) -> TeleopSettings {
        TeleopSettings {
            detour: None,
            track_modes: None,
            ..self.clone()
        }
    }
}

impl Default for TeleopSettings {
    fn default() -> Self {
        let mut operator = OperatorModel::default();
        // From the front of the table, looking down at it towards the robot.
        operator.perception.view_dir = [-0.8, 0.0, -0.6];
        TeleopSettings {
            trials: 100,
            script: ScriptSettings::default(),
            operator,
            device: Device::default(),
            guide: GuideConfig {
                reacquire: REACQUIRE,
                ..GuideConfig::default()
            },
            cylinder_scale: 1.0,
            target_scale: 0.3,
            intended_clearance: 0.10,
            notice_delay: 0.4,
            notice_delay_sd: 0.1,
            reinfer_latency: 0.05,
            condition_on_tool: true,
            withhold_below: None,
            detour: None,
            track_modes: Some(proguide::guide::ModeSelect::default()),
            variants: true,
            goal_tolerance: 0.02,
            goal_speed: 0.05,
            dt: 0.001,
            time_limit: 12.0,
            record_every: 10,
            workspace: [0.30, 0.80, -0.45, 0.45],
            executor: ExecutorConfig::default(),
            ik: IkConfig {
                position_tolerance: 1e-7,
                rotation_tolerance: 1e-6,
                ..IkConfig::default()
            },
            home: vec![0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0],
        }
    }
}

/// The operator's waypoints (module docs, item 3) from `from` to `target`
/// around the cylinder at `cyl` (all as perceived): the target alone when
/// the straight line passes the cylinder's axis at least `clearance` away
/// (or the cylinder is behind `from` or beyond the target), else a via
/// point `clearance` from the axis, square to the line, on the side `side`
/// (`+1` left of the line from `from` to the target, `-1` right; `None`:
/// the shorter way round, the side the line already passes on).
pub fn operator_waypoints(
    from: [f64; 2],
    cyl: [f64; 2],
    target: [f64; 2],
    clearance: f64,
    side: Option<f64>,
) -> Vec<[f64; 2]> {
    let d = [target[0] - from[0], target[1] - from[1]];
    let l = d[0].hypot(d[1]);
    if l < 1e-9 {
        return vec![target];
    }
    let u = [d[0] / l, d[1] / l];
    let rel = [cyl[0] - from[0], cyl[1] - from[1]];
    let along = rel[0] * u[0] + rel[1] * u[1];
    let cross = u[0] * rel[1] - u[1] * rel[0]; // > 0: the cylinder is left of the line
    if along <= 0.0 || along >= l || cross.abs() >= clearance {
        return vec![target];
    }
    let s = side.unwrap_or_else(|| shorter_side(from, cyl, target));
    let left = [-u[1], u[0]];
    let via = [
        cyl[0] + s * clearance * left[0],
        cyl[1] + s * clearance * left[1],
    ];
    vec![via, target]
}

/// Largest phase at which a re-inferred guide is conditioned on the tool
/// ([`TeleopSettings::condition_on_tool`]). Conditioning closer to the end
/// than about one basis width (10 basis functions) would drag the end of
/// the mean from the target to the tool (both conditions then pull the end
/// half way) and hold the operator short of the target: in the study,
/// without the limit and without conditioning on the target, 5 of 100
/// trials under the reference guide stalled 5–9 cm from it.
pub const CONDITION_MAX_PHASE: f64 = 0.9;

/// Observation covariance of both conditions of a re-inferred guide (row
/// major `2 x 2`, m^2): the mean passes within a fraction of a millimetre.
pub const CONDITION_COV: [f64; 4] = [1e-8, 0.0, 0.0, 1e-8];

/// A re-inferred guide taking over from the tool at `tool` with the target
/// at `target` ([`TeleopSettings::condition_on_tool`]): `p` conditioned on
/// the tool at the phase of `guide` (built from `p`) closest to it, at most
/// [`CONDITION_MAX_PHASE`], and on the target at its end (both with
/// [`CONDITION_COV`]). Returns the conditioned distribution and the phase at
/// which it passes the tool.
pub fn take_over(
    p: &ProMp,
    guide: &Guide,
    tool: [f64; 2],
    target: [f64; 2],
) -> Result<(ProMp, f64)> {
    let z = guide
        .closest_phase(&[tool[0], tool[1], 0.0], None)
        .min(CONDITION_MAX_PHASE);
    let p = p.condition(z, &tool, Some(&CONDITION_COV))?.condition(
        1.0,
        &target,
        Some(&CONDITION_COV),
    )?;
    Ok((p, z))
}

/// The guide that takes over after a change: `p`, inferred for `scene`, and
/// its guide `g`, with the tool at `tool`, conditioned on the tool and the
/// target ([`take_over`], with [`TeleopSettings::condition_on_tool`]) and
/// bent round the cylinder ([`detour`], from the tool, or from the start
/// without the take-over, with [`TeleopSettings::detour`]); the guide is
/// rebuilt when either changed the distribution.
pub fn swap_in(
    settings: &TeleopSettings,
    mut p: ProMp,
    mut g: Guide,
    tool: [f64; 2],
    scene: &ArmScene,
) -> Result<(ProMp, Guide)> {
    let (mut from, mut from_phase) = (START, 0.0);
    let mut rebuild = false;
    if settings.condition_on_tool {
        (p, from_phase) = take_over(&p, &g, tool, scene.target)?;
        from = tool;
        rebuild = true;
    }
    if let Some(d) = &settings.detour {
        let (q, added) = detour(&p, from_phase, from, scene.cylinder, scene.target, d)?;
        p = q;
        rebuild |= added > 0;
    }
    if rebuild {
        g = Guide::new(&p, None, &settings.guide)?;
    }
    Ok((p, g))
}

/// Smallest distance from the cylinder's axis, ahead of the tool, of a
/// mode's conditioned mean for that mode to take over (the arm task's
/// success clearance, m).
pub const MODE_CLEARANCE: f64 = proguide::tasks::arm::MIN_SEPARATION;

/// The guide of the mode that takes over from the tool at `tool` in
/// `scene` ([`TeleopSettings::track_modes`]): the tracker's mode (the one
/// the operator is in) when its distribution, conditioned on the tool and
/// the target ([`swap_in`]), keeps [`MODE_CLEARANCE`] from the cylinder's
/// axis ahead of the tool; else the first other mode whose mean passes the
/// task's success test, in the mapping's score order, that does; else the
/// tracker's. Makes the chosen mode the
/// tracker's current one. Returns the mode's index, the conditioned
/// distribution and its guide.
pub fn take_mode(
    settings: &TeleopSettings,
    tracker: &mut proguide::guide::ModeTracker,
    tool: [f64; 2],
    scene: &ArmScene,
) -> Result<(usize, ProMp, Guide)> {
    let cur = tracker.current();
    let order = std::iter::once(cur)
        .chain((0..tracker.modes().len()).filter(|&k| k != cur && tracker.modes()[k].solved));
    let mut first = None;
    for k in order {
        let m = &tracker.modes()[k];
        let (p, g) = swap_in(settings, m.promp.clone(), m.guide().clone(), tool, scene)?;
        let z = g.closest_phase(&[tool[0], tool[1], 0.0], None);
        let mean = p.mean_trajectory();
        let steps = mean.len() / 2;
        let from = (z * (steps - 1) as f64).floor() as usize;
        let clear = mean
            .chunks_exact(2)
            .skip(from)
            .map(|q| dist2([q[0], q[1]], scene.cylinder))
            .fold(f64::INFINITY, f64::min);
        if clear >= MODE_CLEARANCE {
            tracker.take_over(k)?;
            return Ok((k, p, g));
        }
        first.get_or_insert((k, p, g));
    }
    let (k, p, g) = first.expect("at least one mode");
    tracker.take_over(k)?;
    Ok((k, p, g))
}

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
enum Bend {
    Cylinder,
    Region,
    /// The mean turns back from the target after this step (where it was
    /// closest) or winds round it from this step on: the rest is
    /// straightened from here.
    Straighten(usize),
}

fn in_box(p: [f64; 2], b: &[f64; 4]) -> bool {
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
    if p.dofs != 2 {
        return Err(Error::invalid(
            "guide",
            format!(
                "the detour bends a 2-D (x, y) distribution, got {} DoFs",
                p.dofs
            ),
        ));
    }
    settings.validate()?;
    let steps = p.steps;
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

/// Signed distance between the arm at `q` and the cylinder, negative when
/// they intersect: the arm task's capsules (module docs, item 6;
/// [`proguide::tasks::arm::capsule_clearance`]).
pub fn arm_cylinder_distance(chain: &Chain, q: &[f64], tool_length: f64, c: &Cylinder) -> f64 {
    capsule_clearance(
        chain,
        q,
        &tool_offset(tool_length),
        c,
        LINK_RADIUS,
        TOOL_RADIUS,
    )
}

/// A guide that can be replaced mid-trial (an [`Assist`]).
struct LiveGuide {
    guide: Option<Guide>,
    prev: Option<f64>,
    out: GuideOutput,
    active: bool,
}

impl Assist for LiveGuide {
    fn reset(&mut self) {
        self.prev = None;
    }

    fn wrench(&mut self, s: &DeviceState) -> Result<Wrench> {
        let Some(g) = &self.guide else {
            self.active = false;
            return Ok(Wrench::default());
        };
        let p = s.pose.position;
        let input = GuideInput {
            position: [p.x, p.y, 0.0],
            orientation: None,
            velocity: Some([s.velocity.x, s.velocity.y, 0.0]),
            angular_velocity: None,
            prev_phase: self.prev,
        };
        g.eval_into(&input, &mut self.out)?;
        self.prev = Some(self.out.phase);
        self.active = true;
        Ok(Wrench {
            force: Vector3::new(self.out.force[0], self.out.force[1], 0.0),
            torque: Vector3::zeros(),
        })
    }
}

/// A scene change as it happened in a trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChangeRecord {
    /// When the object was moved, s.
    pub time: f64,
    /// Which object.
    pub moved: Moved,
    /// The scene after the change.
    pub scene: ArmScene,
    /// When the operator noticed it and replanned, s (`None`: the trial ended first).
    pub noticed: Option<f64>,
    /// When the new guide took over, s (guided trials).
    pub guide_swapped: Option<f64>,
    /// Whether no candidate position was free and the change was skipped.
    pub skipped: bool,
}

/// A guide the trial used, for the figures: its mean and standard deviation
/// per step (`T x 2`), and when it took over.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GuideRecord {
    /// When it took over, s.
    pub from: f64,
    /// The scene it was inferred for.
    pub scene: ArmScene,
    /// Mean `(x, y)` per step.
    pub mean: Vec<[f64; 2]>,
    /// Standard deviation `(x, y)` per step.
    pub sd: Vec<[f64; 2]>,
}

/// One recorded sample of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Device position `(x, y)`.
    pub device: [f64; 2],
    /// Tool-tip position of the robot `(x, y, z)`.
    pub tool: [f64; 3],
    /// The operator's intended position `(x, y)` (its plan, without corrections).
    pub intended: [f64; 2],
    /// Signed distance of the arm to the cylinder, m.
    pub clearance: f64,
    /// Guide force `(x, y)`, N (0 unguided).
    pub guide_force: [f64; 2],
}

/// The result of one teleoperated trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeleopTrial {
    /// Trial index.
    pub index: usize,
    /// Whether the guide was on.
    pub guided: bool,
    /// The scene at the start.
    pub initial: ArmScene,
    /// The scene changes.
    pub changes: Vec<ChangeRecord>,
    /// The guides used (guided trials), in order.
    pub guides: Vec<GuideRecord>,
    /// Samples every [`TeleopSettings::record_every`] ticks.
    pub samples: Vec<Sample>,
    /// Whether the arm touched the cylinder.
    pub collided: bool,
    /// When it first did, s.
    pub first_collision: Option<f64>,
    /// Whether that first contact came after a change of the scene.
    pub collision_after_change: bool,
    /// Smallest signed distance of the arm to the cylinder, m.
    pub min_clearance: f64,
    /// Whether the target was reached.
    pub completed: bool,
    /// Completed without a collision.
    pub success: bool,
    /// When the target was reached, s.
    pub completion_time: Option<f64>,
    /// Length of the trial, s.
    pub duration: f64,
    /// Operator effort `integral |F_op| dt`, N s.
    pub effort: f64,
    /// Guide effort `integral |F_guide| dt`, N s.
    pub guide_effort: f64,
    /// Largest distance between the commanded and the robot's tool tip, m.
    pub max_tracking_error: f64,
    /// RMS of that distance, m.
    pub rms_tracking_error: f64,
    /// Largest IK position error of a tick, m.
    pub max_ik_error: f64,
    /// Measured wall-clock latency of each re-inference (GP inference plus
    /// guide rebuild) after a change, ms (guided trials; never used in the
    /// simulation).
    pub reinfer_ms: Vec<f64>,
    /// The operator's misperception of the first scene's cylinder (depth, m).
    pub cylinder_depth_error: f64,
    /// Times the guide moved to another mode within a scene (the operator
    /// went the other way round, [`TeleopSettings::track_modes`]).
    pub mode_switches: usize,
}

/// The robot side of a trial: IK, controller and plant.
struct Slave {
    chain: Chain,
    ik: IkSolver,
    ex: Executor,
    q_ref: Vec<f64>,
    qd_ref: Vec<f64>,
    workspace: [f64; 4],
    dt: f64,
}

impl Slave {
    fn new(settings: &TeleopSettings, chain: &Chain) -> Result<Slave> {
        let ik = IkSolver::new(chain, tool_offset(ARM_TOOL_LENGTH), settings.ik.clone())?;
        let target = IkTarget::ToolDown(Vector3::new(START[0], START[1], TOOL_HEIGHT));
        let mut q = ik.solve(&target, &settings.home).q;
        // Let the posture term settle at the start.
        for _ in 0..20 {
            q = ik.solve(&target, &q).q;
        }
        let r = ik.solve(&target, &q);
        if !r.report.converged {
            return Err(Error::Numerical(format!(
                "the start is not reachable with the tool down (error {} m)",
                r.report.position_error
            )));
        }
        let q = r.q;
        let plan = JointPlan::new(&[q.clone(), q.clone()], 1.0)?;
        let ex = Executor::new(chain, plan, ik.tool(), settings.executor.clone())?;
        Ok(Slave {
            chain: chain.clone(),
            ik,
            ex,
            qd_ref: vec![0.0; q.len()],
            q_ref: q,
            workspace: settings.workspace,
            dt: 1.0 / settings.executor.rate_hz,
        })
    }

    /// Command the tool tip towards the device position; one control tick.
    /// Returns the commanded position and the IK error.
    fn tick(&mut self, device: &Vector3<f64>) -> Result<(Vector3<f64>, f64)> {
        let w = &self.workspace;
        let cmd = Vector3::new(
            device.x.clamp(w[0], w[1]),
            device.y.clamp(w[2], w[3]),
            TOOL_HEIGHT,
        );
        let n = self.q_ref.len();
        let mut q = [0.0; proguide::robot::MAX_DOF];
        let rep = self
            .ik
            .solve_into(&IkTarget::ToolDown(cmd), &self.q_ref, &mut q[..n]);
        let mut qd = [0.0; proguide::robot::MAX_DOF];
        let mut qdd = [0.0; proguide::robot::MAX_DOF];
        for i in 0..n {
            qd[i] = (q[i] - self.q_ref[i]) / self.dt;
            qdd[i] = (qd[i] - self.qd_ref[i]) / self.dt;
        }
        // The finite-difference acceleration is noisy; feed forward only
        // a bounded share of it.
        for v in qdd.iter_mut() {
            *v = v.clamp(-20.0, 20.0);
        }
        let r = JointState {
            q: joint_vector(&q[..n]),
            qd: joint_vector(&qd[..n]),
            qdd: joint_vector(&qdd[..n]),
        };
        self.ex.step_toward(&r)?;
        self.q_ref.copy_from_slice(&q[..n]);
        self.qd_ref.copy_from_slice(&qd[..n]);
        Ok((cmd, rep.position_error))
    }

    fn tool(&self) -> Vector3<f64> {
        self.chain
            .tool_pose(self.ex.q(), &self.ik.tool())
            .translation
            .vector
    }
}

fn pose_at(p: [f64; 2]) -> Pose {
    Pose::new([p[0], p[1], TOOL_HEIGHT], UnitQuaternion::identity())
}

fn shifted(p: [f64; 2], e: &LandmarkError) -> [f64; 2] {
    [p[0] + e.shift[0], p[1] + e.shift[1]]
}

/// Whether a guide with the recorded mean `rec` may be used with the
/// cylinder at `cyl` ([`TeleopSettings::withhold_below`]).
fn usable(settings: &TeleopSettings, rec: &GuideRecord, cyl: [f64; 2]) -> bool {
    settings
        .withhold_below
        .is_none_or(|d| rec.mean.iter().all(|&q| dist2(q, cyl) >= d))
}

/// The guide record of a ProMP.
fn guide_record(from: f64, scene: ArmScene, promp: &ProMp) -> GuideRecord {
    let m = promp.mean_trajectory();
    let s = promp.std_trajectory();
    GuideRecord {
        from,
        scene,
        mean: m.chunks(2).map(|r| [r[0], r[1]]).collect(),
        sd: s.chunks(2).map(|r| [r[0], r[1]]).collect(),
    }
}

/// Simulate trial `index` without (`guided = false`) or with the guide
/// (module docs). `chain` is the robot (the built-in iiwa14 in the study).
pub fn simulate_trial(
    settings: &TeleopSettings,
    chain: &Chain,
    source: &dyn GuideSource,
    seed: u64,
    index: usize,
    guided: bool,
) -> Result<TeleopTrial> {
    let i = index as u64;
    let script = script(&settings.script, seed, i)?;
    let mut perc_rng = proguide::rng::stream(seed, "teleop-perception", i);
    let mut replan_rng = proguide::rng::stream(seed, "teleop-replan", i);
    let mut op_rng = proguide::rng::stream(seed, "teleop-operator", i);
    let pc = &settings.operator.perception;
    // Misperceptions: the first cylinder and target, then one per change,
    // and the notice delays, all drawn up front (the same in both conditions).
    let mut cyl_err = pc.landmark_error(settings.cylinder_scale, &mut perc_rng);
    let mut tgt_err = pc.landmark_error(settings.target_scale, &mut perc_rng);
    let cylinder_depth_error = cyl_err.depth;
    let change_errs: Vec<(LandmarkError, f64)> = script
        .changes
        .iter()
        .map(|c| {
            let s = match c.moved {
                Moved::Cylinder => settings.cylinder_scale,
                Moved::Target => settings.target_scale,
            };
            let e = pc.landmark_error(s, &mut perc_rng);
            let mut z = [0.0];
            proguide::rng::fill_normal(&mut perc_rng, &mut z);
            let d = (settings.notice_delay + settings.notice_delay_sd * z[0]).max(0.15);
            (e, d)
        })
        .collect();
    let mut scene = script.initial;
    let clearance = settings.intended_clearance;

    // The guide for the first scene.
    let mut live = LiveGuide {
        guide: None,
        prev: None,
        out: GuideOutput::default(),
        active: false,
    };
    let mut guides = Vec::new();
    let mut tracker: Option<proguide::guide::ModeTracker> = None;
    let mut mode_switches = 0usize;
    if guided {
        let alts = source.infer_modes(&scene.env())?;
        let mut p = match &settings.track_modes {
            Some(sel) => {
                let mut tr = proguide::guide::ModeTracker::new(alts, None, &settings.guide, *sel, [])?;
                // At the start the tool is where every mode begins: the
                // mapping's best-scored mode, unless its mean leads into
                // the cylinder and another's does not.
                let ts = TeleopSettings {
                    condition_on_tool: false,
                    detour: None,
                    ..settings.clone()
                };
                let (_, p, _) = take_mode(&ts, &mut tr, START, &scene)?;
                tracker = Some(tr);
                p
            }
            None => alts.into_iter().next().expect("at least one mode").promp,
        };
        if settings.condition_on_tool {
            // The target is known from the start: the first guide ends on
            // it, as every guide that takes over later does ([`take_over`]).
            p = p.condition(1.0, &scene.target, Some(&CONDITION_COV))?;
        }
        if let Some(d) = &settings.detour {
            p = detour(&p, 0.0, START, scene.cylinder, scene.target, d)?.0;
        }
        let rec = guide_record(0.0, scene, &p);
        live.guide = usable(settings, &rec, scene.cylinder)
            .then(|| Guide::new(&p, None, &settings.guide))
            .transpose()?;
        guides.push(rec);
    }
    let side = |live: &LiveGuide, from: [f64; 2], cyl: [f64; 2], tgt: [f64; 2]| -> Option<f64> {
        live.guide
            .as_ref()
            .filter(|_| guided)
            .map(|g| guide_side(g, from, cyl, tgt))
    };
    let pc_cyl = shifted(scene.cylinder, &cyl_err);
    let pc_tgt = shifted(scene.target, &tgt_err);
    let wps = operator_waypoints(
        START,
        pc_cyl,
        pc_tgt,
        clearance,
        side(&live, START, scene.cylinder, scene.target),
    );
    let plan = Plan {
        start: pose_at(START),
        waypoints: wps
            .iter()
            .map(|&p| Waypoint {
                pose: pose_at(p),
                landmark: 0,
            })
            .collect(),
        landmark_scales: vec![0.0],
    };
    let mut session =
        settings
            .operator
            .session(&plan, &settings.device, settings.dt, &mut op_rng)?;
    let mut slave = Slave::new(settings, chain)?;

    let dt = settings.dt;
    let steps = (settings.time_limit / dt).ceil() as usize;
    let mut next_change = 0usize;
    // Pending: (time, change index) of guide swaps and operator notices.
    type Alts = Vec<proguide::guide::ModeCandidate>;
    let mut pending_swap: Vec<(f64, usize, Alts, f64)> = Vec::new();
    let mut pending_notice: Vec<(f64, usize)> = Vec::new();
    let mut changes: Vec<ChangeRecord> = Vec::new();
    let mut reinfer_ms = Vec::new();
    let mut samples = Vec::new();
    let mut collided = false;
    let mut first_collision = None;
    let mut collision_after_change = false;
    let mut min_clearance = f64::INFINITY;
    let mut completion_time = None;
    let mut duration = settings.time_limit;
    let (mut max_track, mut sum_track, mut max_ik) = (0.0f64, 0.0f64, 0.0f64);
    let mut tool_prev = slave.tool();
    let mut cyl_solid = scene.cylinder_solid();
    for k in 0..steps {
        let t = k as f64 * dt;
        // The second person.
        while next_change < script.changes.len() && script.changes[next_change].time <= t {
            let c = &script.changes[next_change];
            let tool = slave.tool();
            let q = slave.ex.q().to_vec();
            let pick = c.candidates.iter().copied().find(|&p| match c.moved {
                Moved::Cylinder => {
                    let cy = ArmScene {
                        cylinder: p,
                        ..scene
                    }
                    .cylinder_solid();
                    dist2(p, scene.target) >= MIN_SEPARATION
                        && dist2(p, [tool.x, tool.y]) >= settings.script.place_clearance
                        && arm_cylinder_distance(chain, &q, ARM_TOOL_LENGTH, &cy)
                            >= settings.script.place_clearance
                }
                Moved::Target => dist2(p, scene.cylinder) >= MIN_SEPARATION,
            });
            let skipped = pick.is_none();
            if let Some(p) = pick {
                match c.moved {
                    Moved::Cylinder => scene.cylinder = p,
                    Moved::Target => scene.target = p,
                }
                cyl_solid = scene.cylinder_solid();
                pending_notice.push((t + change_errs[next_change].1, next_change));
                if guided {
                    let t0 = Instant::now();
                    let alts = source.infer_modes(&scene.env())?;
                    let el = t0.elapsed().as_secs_f64() * 1e3;
                    pending_swap.push((t + settings.reinfer_latency, next_change, alts, el));
                }
            }
            changes.push(ChangeRecord {
                time: t,
                moved: c.moved,
                scene,
                noticed: None,
                guide_swapped: None,
                skipped,
            });
            next_change += 1;
        }
        // The new guide takes over.
        while let Some(pos) = pending_swap.iter().position(|s| s.0 <= t) {
            let (_, ci, alts, el) = pending_swap.remove(pos);
            let sc = changes[ci].scene;
            let t0 = Instant::now();
            let tool = slave.tool();
            let (p, g) = match &settings.track_modes {
                Some(sel) => {
                    let history: Vec<[f64; 3]> = tracker
                        .as_ref()
                        .map(|t| t.history().collect())
                        .unwrap_or_default();
                    let mut tr =
                        proguide::guide::ModeTracker::new(alts, None, &settings.guide, *sel, history)?;
                    let (_, p, g) = take_mode(settings, &mut tr, [tool.x, tool.y], &sc)?;
                    tracker = Some(tr);
                    (p, g)
                }
                None => {
                    let p = alts.into_iter().next().expect("at least one mode").promp;
                    let g = Guide::new(&p, None, &settings.guide)?;
                    swap_in(settings, p, g, [tool.x, tool.y], &sc)?
                }
            };
            reinfer_ms.push(el + t0.elapsed().as_secs_f64() * 1e3);
            let rec = guide_record(t, sc, &p);
            live.guide = usable(settings, &rec, sc.cylinder).then_some(g);
            live.prev = None;
            changes[ci].guide_swapped = Some(t);
            guides.push(rec);
        }
        // The operator notices a change and replans.
        while let Some(pos) = pending_notice.iter().position(|s| s.0 <= t) {
            let (_, ci) = pending_notice.remove(pos);
            let e = change_errs[ci].0;
            match changes[ci].moved {
                Moved::Cylinder => cyl_err = e,
                Moved::Target => tgt_err = e,
            }
            changes[ci].noticed = Some(t);
            let tool = slave.tool();
            let from = [tool.x, tool.y];
            let pc_cyl = shifted(scene.cylinder, &cyl_err);
            let pc_tgt = shifted(scene.target, &tgt_err);
            let wps = operator_waypoints(
                from,
                pc_cyl,
                pc_tgt,
                clearance,
                side(&live, from, scene.cylinder, scene.target),
            );
            let poses: Vec<Pose> = wps.iter().map(|&p| pose_at(p)).collect();
            session.replan(&poses, &mut replan_rng)?;
        }
        // Operator and device, watching the robot's tool.
        let tool = slave.tool();
        let seen = Pose::new([tool.x, tool.y, tool.z], UnitQuaternion::identity());
        let assist: Option<&mut dyn Assist> = if guided { Some(&mut live) } else { None };
        session.step(Some(seen), assist, &mut op_rng)?;
        // The robot follows the device.
        let dev = session.pose().position;
        let (cmd, ik_err) = slave.tick(&dev)?;
        max_ik = max_ik.max(ik_err);
        let tool = slave.tool();
        if let Some(tr) = tracker.as_mut().filter(|_| guided) {
            if let Some(next) = tr.observe(&[tool.x, tool.y, 0.0]) {
                let before = tr.current();
                tr.take_over(next)?;
                let (chosen, p, g) = take_mode(settings, tr, [tool.x, tool.y], &scene)?;
                if chosen != before {
                    let rec = guide_record(t, scene, &p);
                    live.guide = usable(settings, &rec, scene.cylinder).then_some(g);
                    live.prev = None;
                    guides.push(rec);
                    mode_switches += 1;
                }
            }
        }
        let track = (tool - cmd).norm();
        max_track = max_track.max(track);
        sum_track += track * track;
        let t_new = (k + 1) as f64 * dt;
        let clear = arm_cylinder_distance(chain, slave.ex.q(), ARM_TOOL_LENGTH, &cyl_solid);
        min_clearance = min_clearance.min(clear);
        if clear < 0.0 && !collided {
            collided = true;
            first_collision = Some(t_new);
            collision_after_change = changes.iter().any(|c| !c.skipped);
        }
        let speed = (tool - tool_prev).norm() / dt;
        tool_prev = tool;
        let reached = (tool.x - scene.target[0]).hypot(tool.y - scene.target[1])
            <= settings.goal_tolerance
            && speed <= settings.goal_speed;
        let last = k + 1 == steps || reached;
        if (k + 1) % settings.record_every == 0 || last || k == 0 {
            let intended = session.intent().pose_at(t_new).position;
            let f = if guided && live.active {
                [live.out.force[0], live.out.force[1]]
            } else {
                [0.0, 0.0]
            };
            samples.push(Sample {
                t: t_new,
                device: [dev.x, dev.y],
                tool: [tool.x, tool.y, tool.z],
                intended: [intended.x, intended.y],
                clearance: clear,
                guide_force: f,
            });
        }
        if reached {
            completion_time = Some(t_new);
            duration = t_new;
            break;
        }
    }
    let ticks = (duration / dt).round().max(1.0);
    let e = session.efforts();
    Ok(TeleopTrial {
        index,
        guided,
        initial: script.initial,
        changes,
        guides,
        samples,
        collided,
        first_collision,
        collision_after_change,
        min_clearance,
        completed: completion_time.is_some(),
        success: completion_time.is_some() && !collided,
        completion_time,
        duration,
        effort: e.effort,
        guide_effort: e.assist_effort,
        max_tracking_error: max_track,
        rms_tracking_error: (sum_track / ticks).sqrt(),
        max_ik_error: max_ik,
        reinfer_ms,
        cylinder_depth_error,
        mode_switches,
    })
}

/// Trials `0..n` of one condition, in parallel (the result does not depend
/// on the number of threads).
pub fn run_trials(
    settings: &TeleopSettings,
    chain: &Chain,
    source: &dyn GuideSource,
    seed: u64,
    n: usize,
    guided: bool,
) -> Result<Vec<TeleopTrial>> {
    (0..n)
        .into_par_iter()
        .map(|i| simulate_trial(settings, chain, source, seed, i, guided))
        .collect()
}

/// The teleoperated arm's own numbers of a condition (beside the shared
/// ones of [`ConditionSummary`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmCondition {
    /// Mean of the trials' smallest signed distance to the cylinder, m.
    pub min_clearance_mean: f64,
    /// Of the collisions, the fraction that came after a scene change.
    pub collisions_after_change: f64,
    /// Largest commanded-to-actual tool-tip distance over all trials, m.
    pub max_tracking_error_m: f64,
    /// Mean of the trials' RMS tracking error, m.
    pub rms_tracking_error_m: f64,
    /// Largest IK position error of any tick, m.
    pub max_ik_error_m: f64,
}

/// Rates and means of one condition: a collision is the arm touching the
/// cylinder, success is reaching the target without one.
pub type ConditionSummary = crate::summary::ConditionSummary<ArmCondition>;

impl TrialOutcome for TeleopTrial {
    fn collided(&self) -> bool {
        self.collided
    }
    fn completed(&self) -> bool {
        self.completed
    }
    fn succeeded(&self) -> bool {
        self.success
    }
    fn completion_time(&self) -> Option<f64> {
        self.completion_time
    }
    fn effort(&self) -> f64 {
        self.effort
    }
    fn guide_effort(&self) -> f64 {
        self.guide_effort
    }
}

/// Summarize trials.
pub fn summarize(trials: &[TeleopTrial]) -> ConditionSummary {
    let n = trials.len().max(1) as f64;
    let mean = |f: &dyn Fn(&TeleopTrial) -> f64| trials.iter().map(f).sum::<f64>() / n;
    let coll = trials.iter().filter(|t| t.collided).count();
    let extra = ArmCondition {
        min_clearance_mean: mean(&|t| t.min_clearance),
        collisions_after_change: if coll == 0 {
            0.0
        } else {
            trials.iter().filter(|t| t.collision_after_change).count() as f64 / coll as f64
        },
        max_tracking_error_m: trials
            .iter()
            .map(|t| t.max_tracking_error)
            .fold(0.0, f64::max),
        rms_tracking_error_m: mean(&|t| t.rms_tracking_error),
        max_ik_error_m: trials.iter().map(|t| t.max_ik_error).fold(0.0, f64::max),
    };
    crate::summary::summarize_condition(trials, extra)
}

/// Measured re-inference latency (GP inference plus guide rebuild), ms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Latency {
    /// Re-inferences timed.
    pub count: usize,
    /// Median, ms.
    pub median: f64,
    /// Mean, ms.
    pub mean: f64,
    /// 95th percentile, ms.
    pub p95: f64,
    /// Largest, ms.
    pub max: f64,
}

impl Latency {
    /// Statistics of the timings.
    pub fn of(v: &[f64]) -> Latency {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let at = |q: f64| {
            if n == 0 {
                f64::NAN
            } else {
                s[((q * (n - 1) as f64).round() as usize).min(n - 1)]
            }
        };
        Latency {
            count: n,
            median: crate::summary::median(&s),
            mean: if n == 0 {
                f64::NAN
            } else {
                s.iter().sum::<f64>() / n as f64
            },
            p95: at(0.95),
            max: at(1.0),
        }
    }
}

/// The study's summary (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct TeleopSummary {
    /// Trials per condition.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// Without the guide.
    pub unguided: ConditionSummary,
    /// With the guide.
    pub guided: ConditionSummary,
    /// Guided collision rate over unguided (NaN when the unguided rate is 0).
    pub collision_rate_ratio: f64,
    /// Measured re-inference latency after each change (guided trials).
    pub reinfer_ms: Latency,
    /// Scene changes of the guided trials scheduled before each trial ended,
    /// made or skipped (both conditions schedule the same ones).
    pub changes: usize,
    /// Of them, cylinder moves (made or skipped).
    pub cylinder_moves: usize,
    /// Changes skipped because no candidate position was free.
    pub skipped_changes: usize,
    /// Variants of the guided condition on the same trials
    /// ([`run_variants`]; empty unless [`TeleopSettings::variants`]).
    pub variants: Vec<TeleopVariant>,
    /// Seconds of the whole study.
    pub seconds: f64,
    /// The settings.
    pub settings: TeleopSettings,
}

/// One variant of the guided condition, run on the same trials (scenes,
/// changes, misperceptions and noise) as the study.
#[derive(Debug, Clone, Serialize)]
pub struct TeleopVariant {
    /// Short name (`as_inferred`, `as_inferred_withhold_0.06`, `reference_guide`, `reference_guide_withhold_0.06`).
    pub name: String,
    /// What differs from the study's guided condition.
    pub description: String,
    /// The guided trials' rates.
    pub guided: ConditionSummary,
    /// Their collision rate over the unguided one (NaN when that is 0).
    pub collision_rate_ratio: f64,
}

/// The withholding distance of the `*_withhold_0.06` variants: the tool
/// (radius 0.02 m) touches the cylinder (radius 0.04 m) closer than this, m.
pub const WITHHOLD_VARIANT: f64 = 0.06;

fn ratio(guided: f64, unguided: f64) -> f64 {
    if unguided > 0.0 {
        guided / unguided
    } else {
        f64::NAN
    }
}

/// The variants of the guided condition, each on the study's trials, all
/// with the guides as they come from their source (no [`detour`]):
/// - `as_inferred`: every guide from `source` as the mapping infers it
///   (the paper's way, [`TeleopSettings::as_inferred`]);
/// - `as_inferred_withhold_0.06`: those guides withheld when their mean
///   passes the cylinder's axis closer than [`WITHHOLD_VARIANT`]
///   ([`TeleopSettings::withhold_below`]);
/// - `reference_guide`: the guide from [`reference_guide`] instead of
///   `source` (what the guide does when the distribution is right for the
///   environment);
/// - `reference_guide_withhold_0.06`: both.
///
/// `unguided` is the study's unguided condition.
pub fn run_variants(
    settings: &TeleopSettings,
    chain: &Chain,
    source: &dyn GuideSource,
    seed: u64,
    unguided: &ConditionSummary,
) -> Result<Vec<TeleopVariant>> {
    let plain = settings.as_inferred();
    let withheld = TeleopSettings {
        withhold_below: Some(WITHHOLD_VARIANT),
        ..plain.clone()
    };
    let inferred = "every guide the mapping's best-scored mode as it infers it, without tracking the operator's mode or the bend (with a single-GP mapping, the paper's way)";
    let withhold = format!(
        "guides whose mean passes the cylinder's axis closer than {WITHHOLD_VARIANT} m are withheld until the next change"
    );
    let reference = format!(
        "the guide from a hand-built distribution instead of the mapping, without the bend: a smooth detour {REFERENCE_CLEARANCE} m from the cylinder's axis on the shorter side of the line from the start, standard deviation {REFERENCE_SD} m per weight"
    );
    let bent = TeleopSettings {
        detour: Some(DetourSettings::default()),
        ..settings.clone()
    };
    let runs: [(&str, String, &TeleopSettings, &dyn GuideSource); 5] = [
        (
            "bend",
            "the study's guide (the operator's mode, conditioned on the tool), bent at run time where its mean ahead of the tool passes within 0.10 m of the cylinder, leaves the table or winds round the target".to_string(),
            &bent,
            source,
        ),
        ("as_inferred", inferred.to_string(), &plain, source),
        (
            "as_inferred_withhold_0.06",
            format!("{inferred}; {withhold}"),
            &withheld,
            source,
        ),
        (
            "reference_guide",
            reference.clone(),
            &plain,
            &reference_guide,
        ),
        (
            "reference_guide_withhold_0.06",
            format!("{reference}; {withhold}"),
            &withheld,
            &reference_guide,
        ),
    ];
    runs.into_iter()
        .map(|(name, description, s, src)| {
            let g = summarize(&run_trials(s, chain, src, seed, s.trials, true)?);
            Ok(TeleopVariant {
                name: name.into(),
                description,
                collision_rate_ratio: ratio(g.collision_rate, unguided.collision_rate),
                guided: g,
            })
        })
        .collect()
}

/// The study: both conditions' trials and the summary.
#[derive(Debug, Clone)]
pub struct TeleopOutput {
    /// Trials without the guide.
    pub unguided: Vec<TeleopTrial>,
    /// Trials with the guide.
    pub guided: Vec<TeleopTrial>,
    /// The summary.
    pub summary: TeleopSummary,
}

/// Run the study: [`TeleopSettings::trials`] trials without and with the
/// guide from `source`, on the built-in iiwa14.
pub fn run(settings: &TeleopSettings, source: &dyn GuideSource, seed: u64) -> Result<TeleopOutput> {
    let t0 = Instant::now();
    let chain = Chain::iiwa14();
    let unguided = run_trials(settings, &chain, source, seed, settings.trials, false)?;
    let guided = run_trials(settings, &chain, source, seed, settings.trials, true)?;
    let u = summarize(&unguided);
    let g = summarize(&guided);
    let lat: Vec<f64> = guided.iter().flat_map(|t| t.reinfer_ms.clone()).collect();
    let changes: usize = guided.iter().map(|t| t.changes.len()).sum();
    let cylinder_moves = guided
        .iter()
        .flat_map(|t| &t.changes)
        .filter(|c| c.moved == Moved::Cylinder)
        .count();
    let skipped_changes = guided
        .iter()
        .flat_map(|t| &t.changes)
        .filter(|c| c.skipped)
        .count();
    let variants = if settings.variants {
        run_variants(settings, &chain, source, seed, &u)?
    } else {
        Vec::new()
    };
    let summary = TeleopSummary {
        trials: settings.trials,
        seed,
        collision_rate_ratio: ratio(g.collision_rate, u.collision_rate),
        unguided: u,
        guided: g,
        reinfer_ms: Latency::of(&lat),
        changes,
        cylinder_moves,
        skipped_changes,
        variants,
        seconds: t0.elapsed().as_secs_f64(),
        settings: settings.clone(),
    };
    Ok(TeleopOutput {
        unguided,
        guided,
        summary,
    })
}

/// A mapping for the guide when no trained arm model is at hand: the arm
/// task's initial dataset (20 demonstrated environments and the prior grid,
/// [`proguide::tasks::arm::arm_initial_dataset`]) improved by `iterations`
/// environments of the self-improvement loop (GP `alpha = 1`, 10 held-out
/// environments). Returns the model and the loop's held-out success rate.
pub fn train_mapping(seed: u64, iterations: usize) -> Result<(MappingModel, f64, f64)> {
    use proguide::selfimprove::{run_loop, LoopConfig, NoLoopObserver, Task};
    use proguide::tasks::arm::{arm_initial_dataset, ArmSettings, ArmTask};
    let task = ArmTask::new(ArmSettings::default())?;
    let (envs, means, vars, _, _) = arm_initial_dataset(seed, &task.settings.fit_config())?;
    let mut cfg = LoopConfig {
        iterations,
        seed,
        held_out: 10,
        ..LoopConfig::default()
    };
    cfg.gp.alpha = 1.0;
    let r = run_loop(&task, (envs, means, vars), &cfg, &mut NoLoopObserver)?;
    let model = MappingModel::new(task.shape(), r.mapping)?;
    Ok((model, r.gpr_pro.success_rate, r.seconds))
}
