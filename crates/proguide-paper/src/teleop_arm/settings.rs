//! The study's settings ([`TeleopSettings`]) and the operator's plan around the cylinder ([`operator_waypoints`]).

use super::*;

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
    /// its end too. (The path without [`TeleopSettings::track_modes`]; with
    /// it, every mode taking over is joined to the tool and the target by
    /// [`take_mode`].)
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
    /// operator moves into another mode; a mode takes over by the clear-ahead
    /// rule ([`take_mode`], [`proguide::guide::ModeTracker::join`]). `None`:
    /// every guide is the mapping's best-scored mode conditioned on the tool
    /// and the target ([`take_over`]; the `as_inferred` variant).
    pub track_modes: Option<proguide::guide::ModeSelect>,
    /// With [`TeleopSettings::track_modes`]: `Some(m)` withholds (no force)
    /// a guide whose join margin ([`proguide::guide::Joined::margin`]) is
    /// below `m` until another takes over (default `None`: never).
    pub withhold_margin: Option<f64>,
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
            // The arm task's guide lengths (`guide serve --model` uses the
            // same): re-acquisition 0.03 m, end capture 0.05 m.
            guide: GuideConfig::default().with_lengths(proguide::tasks::arm::GUIDE_LENGTHS),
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
            withhold_margin: None,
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
