//! The 7-DoF arm task (paper §5.3, Figs. 2, 9, 10): a KUKA LBR iiwa 14 with
//! its base at the origin of a table (`z = 0`) moves a tool, pointing down,
//! from a fixed start to a target on the table around a cylinder standing on
//! it.
//!
//! - The tool tip is [`TOOL_LENGTH`] (0.225 m: a 0.045 m flange and a 0.18 m
//!   tool) beyond the link-7 frame along its z axis and moves at the fixed
//!   height [`TIP_HEIGHT`] (0.25 m), the tool axis pointing down.
//! - Start `s = (0.45, −0.30)` ([`START`]); the cylinder (radius 0.04 m,
//!   height 0.30 m) at `p = (x_p, y_p)`, the target `g = (x_g, y_g)`, both in
//!   the table region `x ∈ [0.40, 0.70]`, `y ∈ [−0.35, 0.35]` ([`TABLE`]).
//!   The environment vector is `e = (x_p, y_p, x_g, y_g)` ([`ArmEnv`]).
//! - The ProMP is over the tool tip's `(x, y)`, `T = 100`, `N = 10` per DoF.
//! - The objectives (paper §5.3): `o1 = |tau(0) − s| + d`,
//!   `o2 = max(−min_t |tau(t) − p|, −0.2) + d`, `o3 = |tau(T) − g| + d`, with
//!   `d = (1/T) sum_t |tau(t) − tau_direct(t)|` the mean distance to the
//!   direct path from `s` to `g`; `beta = 200`, at most 50 PRO iterations of
//!   100 samples; the GP kernel `alpha = 1`.
//! - The success test ([`ArmTask::check`]): tool-tip start and end errors at
//!   most 0.02 m, tool tip at least 0.10 m from the cylinder's axis at every
//!   step, the inverse kinematics feasible along the whole path within the
//!   joint limits (position error ≤ 1 mm, tool axis within 1° of down), and
//!   no link capsule (between consecutive joint origins, radius 0.07 m; the
//!   tool, radius 0.02 m) intersecting the cylinder. The IK and capsule part
//!   is only run on mean trajectories (the loop's inferences and PRO's
//!   results, the held-out set), never inside PRO.
//!
//! Data: 20 demonstrated environments × 3 simulated kinesthetic
//! demonstrations ([`arm_demonstrations`]), and prior-knowledge ProMPs on a
//! grid of cylinder and target positions ([`prior_grid`]) whose mean is the
//! direct path and whose variance is the demonstrations' average per weight
//! ([`arm_initial_dataset`]).

use crate::demonstrator::Demonstrator;
use crate::error::{check_finite, Error, Result};
use crate::geometry::{Capsule, Cylinder};
use crate::robot::{Chain, IkConfig, IkPath, IkSolver, IkTarget};
use nalgebra::Vector3;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The fixed start `s` of the tool tip on the table (m).
pub const START: [f64; 2] = [0.45, -0.30];
/// Height of the tool tip above the table (m).
pub const TIP_HEIGHT: f64 = 0.25;
/// Tool length beyond the link-7 frame along its z axis (m).
pub const TOOL_LENGTH: f64 = crate::robot::ARM_TOOL_LENGTH;
/// Radius of the cylinder (m).
pub const CYLINDER_RADIUS: f64 = 0.04;
/// Height of the cylinder, standing on the table (m).
pub const CYLINDER_HEIGHT: f64 = 0.30;
/// The table region of the cylinder and the target: `[[x_min, x_max], [y_min, y_max]]` (m).
pub const TABLE: [[f64; 2]; 2] = [[0.40, 0.70], [-0.35, 0.35]];
/// Environments whose cylinder and target are closer than this, or whose
/// cylinder is closer than this to the start, are excluded (m).
pub const MIN_SEPARATION: f64 = 0.10;
/// The clip of `o2`: distances to the cylinder beyond it earn nothing more (m).
pub const CLEARANCE_CLIP: f64 = 0.2;
/// Grid points per coordinate of the prior-knowledge grid.
pub const GRID_POINTS: usize = 7;
/// Demonstrated environments.
pub const DEMO_ENVIRONMENTS: usize = 20;
/// Demonstrations per demonstrated environment.
pub const DEMOS_PER_ENVIRONMENT: usize = 3;
/// A home posture of the iiwa from which the start configuration is solved
/// (elbow up, the tool roughly down over the table).
pub const HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];

/// A home posture of the Franka Panda from which its start configuration is
/// solved (the panda offers the task's table too, for `plan --robot panda`).
pub const PANDA_HOME: [f64; 7] = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785];

/// Names of the environment vector's entries.
pub const ENV_NAMES: [&str; 4] = ["xp", "yp", "xg", "yg"];

/// One environment of the arm task: the cylinder's axis `p = (x_p, y_p)`
/// and the target `g = (x_g, y_g)` on the table; the vector is
/// `e = (x_p, y_p, x_g, y_g)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmEnv {
    /// The cylinder's axis position `p`.
    pub obstacle: [f64; 2],
    /// The target `g`.
    pub goal: [f64; 2],
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl ArmEnv {
    /// `e = (x_p, y_p, x_g, y_g)`.
    pub const fn new(xp: f64, yp: f64, xg: f64, yg: f64) -> Self {
        ArmEnv {
            obstacle: [xp, yp],
            goal: [xg, yg],
        }
    }

    /// Build from `e = (x_p, y_p, x_g, y_g)`. Errors (field `env`) if the
    /// length is not 4 or a value is not finite. The values are not required
    /// to lie on the table.
    pub fn from_slice(e: &[f64]) -> Result<Self> {
        if e.len() != 4 {
            return Err(Error::invalid(
                "env",
                format!(
                    "the arm task needs 4 values [xp, yp, xg, yg], got {}",
                    e.len()
                ),
            ));
        }
        check_finite("env", e)?;
        Ok(ArmEnv::new(e[0], e[1], e[2], e[3]))
    }

    /// The vector `[x_p, y_p, x_g, y_g]`.
    pub fn to_vec(&self) -> Vec<f64> {
        vec![
            self.obstacle[0],
            self.obstacle[1],
            self.goal[0],
            self.goal[1],
        ]
    }

    /// Whether the environment is admissible (the rules of the grid and of
    /// the random environments): cylinder and target at least
    /// [`MIN_SEPARATION`] apart, and the cylinder at least that far from
    /// [`START`] (with a 1e-9 m tolerance, so grid pairs exactly 0.1 m apart
    /// are kept despite rounding).
    pub fn admissible(&self) -> bool {
        let tol = 1e-9;
        dist(self.obstacle, self.goal) >= MIN_SEPARATION - tol
            && dist(self.obstacle, START) >= MIN_SEPARATION - tol
    }

    /// Whether both positions lie in the table region [`TABLE`].
    pub fn on_table(&self) -> bool {
        let inside = |p: [f64; 2]| {
            (TABLE[0][0]..=TABLE[0][1]).contains(&p[0])
                && (TABLE[1][0]..=TABLE[1][1]).contains(&p[1])
        };
        inside(self.obstacle) && inside(self.goal)
    }

    /// Draw an environment uniformly over the table region, rejecting
    /// inadmissible ones ([`ArmEnv::admissible`]). Each attempt consumes four
    /// uniform draws, in the order `x_p, y_p, x_g, y_g`.
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        loop {
            let xp = rng.random_range(TABLE[0][0]..=TABLE[0][1]);
            let yp = rng.random_range(TABLE[1][0]..=TABLE[1][1]);
            let xg = rng.random_range(TABLE[0][0]..=TABLE[0][1]);
            let yg = rng.random_range(TABLE[1][0]..=TABLE[1][1]);
            let e = ArmEnv::new(xp, yp, xg, yg);
            if e.admissible() {
                return e;
            }
        }
    }

    /// The cylinder as a solid ([`Cylinder`]) standing on the table.
    pub fn cylinder(&self) -> Cylinder {
        Cylinder {
            axis: self.obstacle,
            base: 0.0,
            height: CYLINDER_HEIGHT,
            radius: CYLINDER_RADIUS,
        }
    }

    /// The direct path `tau_direct(t) = s + z_t (g − s)`, `z_t = t / (T − 1)`,
    /// as `steps` points.
    pub fn direct_path(&self, steps: usize) -> Vec<[f64; 2]> {
        (0..steps)
            .map(|t| {
                let z = crate::basis::phase(t, steps);
                [
                    START[0] + z * (self.goal[0] - START[0]),
                    START[1] + z * (self.goal[1] - START[1]),
                ]
            })
            .collect()
    }
}

/// The prior-knowledge grid (paper §5.3): [`GRID_POINTS`] positions per
/// coordinate evenly spaced over the table region (corners included) for the
/// cylinder and for the target, `7⁴ = 2401` combinations, of which the
/// inadmissible ones ([`ArmEnv::admissible`]) are excluded: 1990 remain (the
/// paper had 2004). Order: `x_p`, `y_p`, `x_g`, `y_g`, the last fastest.
pub fn prior_grid() -> Vec<ArmEnv> {
    let axis = |r: [f64; 2]| -> Vec<f64> {
        (0..GRID_POINTS)
            .map(|i| r[0] + (r[1] - r[0]) * i as f64 / (GRID_POINTS - 1) as f64)
            .collect()
    };
    let (xs, ys) = (axis(TABLE[0]), axis(TABLE[1]));
    let mut out = Vec::new();
    for &xp in &xs {
        for &yp in &ys {
            for &xg in &xs {
                for &yg in &ys {
                    let e = ArmEnv::new(xp, yp, xg, yg);
                    if e.admissible() {
                        out.push(e);
                    }
                }
            }
        }
    }
    out
}

/// Settings of the arm task (paper §5.3); every field has the paper's value
/// (or the success test's) as default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmSettings {
    /// Time steps `T` (100).
    pub steps: usize,
    /// Basis functions per DoF `N` (10).
    pub basis: usize,
    /// Reward temperature `beta` (200).
    pub beta: f64,
    /// Samples per objective per PRO iteration (100).
    pub samples: usize,
    /// Maximum PRO iterations (50).
    pub max_iterations: usize,
    /// Relevance samples `S_rel` (100).
    pub relevance_samples: usize,
    /// Relevance perturbation variance `sigma_rel^2` (1e-6 m² per weight:
    /// the weights are positions in metres).
    pub sigma_rel2: f64,
    /// Chance-correlation threshold `z_rel` (0: the paper's Algorithm 1).
    pub z_rel: f64,
    /// Start and end tolerance of the success test (0.02 m).
    pub tolerance: f64,
    /// Smallest tool-tip distance to the cylinder's axis (0.10 m).
    pub min_axis_distance: f64,
    /// Largest IK position error along the path (1e-3 m).
    pub ik_position_tolerance: f64,
    /// Largest angle between the tool axis and the vertical (1°, in degrees).
    pub ik_axis_tolerance_deg: f64,
    /// Radius of the link capsules (0.07 m).
    pub link_radius: f64,
    /// Radius of the tool capsule (0.02 m).
    pub tool_radius: f64,
}

impl Default for ArmSettings {
    fn default() -> Self {
        ArmSettings {
            steps: 100,
            basis: 10,
            beta: 200.0,
            samples: 100,
            max_iterations: 50,
            relevance_samples: 100,
            sigma_rel2: 1e-6,
            z_rel: 0.0,
            tolerance: 0.02,
            min_axis_distance: 0.10,
            ik_position_tolerance: 1e-3,
            ik_axis_tolerance_deg: 1.0,
            link_radius: 0.07,
            tool_radius: 0.02,
        }
    }
}

impl ArmSettings {
    /// Check every field (errors name it): `steps >= 2`, `basis >= 2`, the
    /// PRO settings, and positive tolerances and radii.
    pub fn validate(&self) -> Result<()> {
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        crate::basis::Basis::new(self.basis, None)?;
        for (name, v) in [
            ("tolerance", self.tolerance),
            ("min_axis_distance", self.min_axis_distance),
            ("ik_position_tolerance", self.ik_position_tolerance),
            ("ik_axis_tolerance_deg", self.ik_axis_tolerance_deg),
            ("link_radius", self.link_radius),
            ("tool_radius", self.tool_radius),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a positive number, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// The demonstration fit settings (`T`, `N`, default width and ridge).
    pub fn fit_config(&self) -> crate::promp::FitConfig {
        crate::promp::FitConfig {
            basis: self.basis,
            steps: self.steps,
            ..Default::default()
        }
    }
}

/// The robot side of the task: the iiwa chain, an IK solver for the tool,
/// and the start configuration (the IK of the start from [`HOME`]).
#[derive(Debug, Clone)]
pub struct ArmRobot {
    ik: IkSolver,
    start_q: Vec<f64>,
}

impl ArmRobot {
    /// The built-in iiwa 14 with the task's tool.
    pub fn iiwa14() -> Result<Self> {
        Self::new(&Chain::iiwa14(), &HOME)
    }

    /// A built-in robot with the task's tool: the iiwa 14 from [`HOME`] or
    /// the panda (tip `panda_link8`) from [`PANDA_HOME`].
    pub fn builtin(robot: crate::robot::BuiltinRobot) -> Result<Self> {
        match robot {
            crate::robot::BuiltinRobot::Iiwa14 => Self::iiwa14(),
            crate::robot::BuiltinRobot::Panda => Self::new(&Chain::panda(), &PANDA_HOME),
        }
    }

    /// Any 7-DoF-or-other chain with the task's tool, the start
    /// configuration solved from `home` (length `dof`). Errors if the start
    /// is not reachable with the tool down.
    pub fn new(chain: &Chain, home: &[f64]) -> Result<Self> {
        chain.check_joint_vector("home", home)?;
        let cfg = IkConfig {
            posture: Some(home.to_vec()),
            ..IkConfig::default()
        };
        let ik = IkSolver::new(chain, crate::robot::tool_offset(TOOL_LENGTH), cfg)?;
        let s = ik.solve(&IkTarget::ToolDown(tip_point(START)), home);
        if !s.report.converged {
            return Err(Error::invalid(
                "robot",
                format!(
                    "the start ({}, {}, {TIP_HEIGHT}) is not reachable with the tool down \
                     (position error {:.2e} m)",
                    START[0], START[1], s.report.position_error
                ),
            ));
        }
        Ok(ArmRobot { ik, start_q: s.q })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        self.ik.chain()
    }

    /// The IK solver (tool frame [`TOOL_LENGTH`] along the flange's z axis).
    pub fn ik(&self) -> &IkSolver {
        &self.ik
    }

    /// The joint configuration with the tool tip at [`START`], tool down.
    pub fn start_q(&self) -> &[f64] {
        &self.start_q
    }

    /// The IK of a tool-tip path in the plane `z = TIP_HEIGHT`, tool down,
    /// warm-started step by step from [`ArmRobot::start_q`] (paper §5.3: the
    /// joint trajectory a plan executes). Steps that fail are reported, not
    /// dropped.
    pub fn path_ik(&self, xy: &[[f64; 2]]) -> IkPath {
        self.ik.solve_tool_down_path(xy, TIP_HEIGHT, &self.start_q)
    }
}

/// The 3-D tool-tip point of a table position.
pub fn tip_point(xy: [f64; 2]) -> Vector3<f64> {
    Vector3::new(xy[0], xy[1], TIP_HEIGHT)
}

/// The outcome of the success test on one path ([`ArmTask::check`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmCheck {
    /// `|tau(0) − s|` (m).
    pub start_error: f64,
    /// `|tau(T−1) − g|` (m).
    pub end_error: f64,
    /// `min_t |tau(t) − p|`: the tool tip's smallest distance to the cylinder's axis (m).
    pub axis_distance: f64,
    /// Whether every IK step met the tolerances within the joint limits.
    pub ik_feasible: bool,
    /// The first IK step that did not, if any.
    pub ik_failed_step: Option<usize>,
    /// Largest IK position error over the solved steps (m).
    pub ik_position_error: f64,
    /// Largest tool-axis angle from the vertical over the solved steps (degrees).
    pub ik_axis_error_deg: f64,
    /// Smallest signed distance between a link or tool capsule and the
    /// cylinder over the solved steps (m; negative: they intersect).
    pub capsule_clearance: f64,
    /// Whether the IK and capsule part was run (the cheap tests passed or it was forced).
    pub kinematics_checked: bool,
}

/// The arm task for the self-improvement loop ([`crate::task::Task`]).
///
/// Metrics: the start and end errors of the tool tip, and as `clearance`
/// the tool's signed distance to the cylinder, `min_t |tau(t) − p| −
/// (r_cylinder + r_tool)` (negative: the tool hits it). The values
/// ([`Task::value_names`](crate::task::Task::value_names)): the IK check (1/0), the largest IK position
/// error, the largest tool-axis angle, the smallest capsule clearance, and
/// whether the kinematics were checked. The kinematic part is only computed
/// when the tool-tip tests pass (a path that fails them fails the success
/// test anyway), unless [`ArmTask::always_check_kinematics`] is set; then a
/// path is counted as a collision when its tool clearance or its capsule
/// clearance is negative ([`arm_collision`]).
#[derive(Debug, Clone)]
pub struct ArmTask {
    /// The settings.
    pub settings: ArmSettings,
    /// The robot.
    pub robot: ArmRobot,
    /// Run the IK and capsule checks on every path (for the held-out
    /// evaluation's collision rate), not only on those passing the tool-tip tests.
    pub always_check_kinematics: bool,
}

/// Indices of [`crate::task::Metrics::values`] for the arm task.
pub mod value {
    /// 1 if the IK was feasible along the whole path, else 0 (NaN: not checked).
    pub const IK_FEASIBLE: usize = 0;
    /// Largest IK position error (m).
    pub const IK_POSITION_ERROR: usize = 1;
    /// Largest tool-axis angle from the vertical (degrees).
    pub const IK_AXIS_ERROR_DEG: usize = 2;
    /// Smallest capsule clearance to the cylinder (m).
    pub const CAPSULE_CLEARANCE: usize = 3;
    /// The tool tip's smallest distance to the cylinder's axis (m).
    pub const AXIS_DISTANCE: usize = 4;
}

/// Whether a path's metrics (from [`ArmTask`]) show a collision: the tool
/// (radius 0.02 m, vertical over the tip) or a link capsule intersects the cylinder.
pub fn arm_collision(m: &crate::task::Metrics) -> bool {
    m.clearance < 0.0
        || m.values
            .get(value::CAPSULE_CLEARANCE)
            .is_some_and(|&c| c < 0.0)
}

impl ArmTask {
    /// The task with the paper's settings on the built-in iiwa 14.
    pub fn new(settings: ArmSettings) -> Result<Self> {
        settings.validate()?;
        Ok(ArmTask {
            settings,
            robot: ArmRobot::iiwa14()?,
            always_check_kinematics: false,
        })
    }

    /// The task with `settings` on another robot ([`ArmRobot::builtin`]).
    pub fn with_robot(settings: ArmSettings, robot: ArmRobot) -> Result<Self> {
        settings.validate()?;
        Ok(ArmTask {
            settings,
            robot,
            always_check_kinematics: false,
        })
    }

    /// The basis of this task's ProMPs.
    pub fn basis_functions(&self) -> Result<crate::basis::Basis> {
        crate::basis::Basis::new(self.settings.basis, None)
    }

    /// The success test on a tool-tip path (points in the plane of the tool
    /// tip) in `env`; the kinematic part runs when the tool-tip tests pass or
    /// when `force_kinematics` is set. The IK is warm-started along the path
    /// and stops at the first failing step.
    pub fn check(&self, env: &ArmEnv, path: &[[f64; 2]], force_kinematics: bool) -> ArmCheck {
        let s = &self.settings;
        let n = path.len();
        let mut c = ArmCheck {
            start_error: f64::NAN,
            end_error: f64::NAN,
            axis_distance: f64::NAN,
            ik_feasible: false,
            ik_failed_step: None,
            ik_position_error: f64::NAN,
            ik_axis_error_deg: f64::NAN,
            capsule_clearance: f64::NAN,
            kinematics_checked: false,
        };
        if n == 0 || path.iter().flatten().any(|v| !v.is_finite()) {
            return c;
        }
        c.start_error = dist(path[0], START);
        c.end_error = dist(path[n - 1], env.goal);
        c.axis_distance = path
            .iter()
            .map(|&p| dist(p, env.obstacle))
            .fold(f64::INFINITY, f64::min);
        let cheap = c.start_error <= s.tolerance
            && c.end_error <= s.tolerance
            && c.axis_distance >= s.min_axis_distance;
        if !(cheap || force_kinematics) {
            return c;
        }
        c.kinematics_checked = true;
        let cyl = env.cylinder();
        let ik = self.robot.ik();
        let chain = self.robot.chain();
        let tool = ik.tool();
        let axis_tol = s.ik_axis_tolerance_deg.to_radians();
        let mut q = self.robot.start_q().to_vec();
        let mut out = vec![0.0; q.len()];
        let (mut pos_max, mut axis_max, mut clear_min) = (0.0f64, 0.0f64, f64::INFINITY);
        for (k, &p) in path.iter().enumerate() {
            let r = ik.solve_into(&IkTarget::ToolDown(tip_point(p)), &q, &mut out);
            pos_max = pos_max.max(r.position_error);
            axis_max = axis_max.max(r.rotation_error);
            let ok = r.position_error <= s.ik_position_tolerance
                && r.rotation_error <= axis_tol
                && chain.within_limits(&out, 1e-9);
            q.copy_from_slice(&out);
            clear_min = clear_min.min(capsule_clearance(
                chain,
                &q,
                &tool,
                &cyl,
                s.link_radius,
                s.tool_radius,
            ));
            if !ok {
                c.ik_failed_step = Some(k);
                break;
            }
        }
        c.ik_feasible = c.ik_failed_step.is_none();
        c.ik_position_error = pos_max;
        c.ik_axis_error_deg = axis_max.to_degrees();
        c.capsule_clearance = clear_min;
        c
    }

    /// Whether a check passes the whole success test.
    pub fn passes(&self, c: &ArmCheck) -> bool {
        let s = &self.settings;
        c.start_error <= s.tolerance
            && c.end_error <= s.tolerance
            && c.axis_distance >= s.min_axis_distance
            && c.kinematics_checked
            && c.ik_feasible
            && c.capsule_clearance >= 0.0
    }

    /// The metrics of a check (see the type's documentation).
    pub fn metrics_of(&self, c: &ArmCheck) -> crate::task::Metrics {
        let k = |v: f64| if c.kinematics_checked { v } else { f64::NAN };
        crate::task::Metrics {
            start_error: c.start_error,
            end_error: c.end_error,
            clearance: c.axis_distance - CYLINDER_RADIUS - self.settings.tool_radius,
            values: vec![
                k(if c.ik_feasible { 1.0 } else { 0.0 }),
                k(c.ik_position_error),
                k(c.ik_axis_error_deg),
                k(c.capsule_clearance),
                c.axis_distance,
            ],
        }
    }

    /// The three objectives of environment `env` (paper §5.3), each with the
    /// additive term `d` (the mean distance to the direct path):
    /// `start(s) + d`, `clearance(p, 0.2) + d`, `end(g) + d`.
    pub fn objectives_of(env: &ArmEnv) -> Vec<crate::objective::Objective> {
        use crate::objective::{Kind, Objective, Term};
        let d = || Term {
            weight: 1.0,
            kind: Kind::DirectPath {
                from: START.to_vec(),
                to: env.goal.to_vec(),
            },
        };
        let with_d = |kind: Kind, name: &str| Objective {
            name: name.to_string(),
            kind,
            add: vec![d()],
        };
        vec![
            with_d(
                Kind::Start {
                    point: START.to_vec(),
                },
                "o1",
            ),
            with_d(
                Kind::Clearance {
                    point: env.obstacle.to_vec(),
                    clip: CLEARANCE_CLIP,
                    dofs: vec![0, 1],
                },
                "o2",
            ),
            with_d(
                Kind::End {
                    point: env.goal.to_vec(),
                },
                "o3",
            ),
        ]
    }
}

/// Smallest signed distance between the arm's capsules at `q` and a
/// cylinder: one capsule of radius `link_radius` per segment between
/// consecutive joint origins (base origin, joint origins, link-7 origin),
/// and the tool from the link-7 origin to the tool tip with radius `tool_radius`.
pub fn capsule_clearance(
    chain: &Chain,
    q: &[f64],
    tool: &nalgebra::Isometry3<f64>,
    cyl: &Cylinder,
    link_radius: f64,
    tool_radius: f64,
) -> f64 {
    let origins = chain.joint_origins(q);
    let mut best = f64::INFINITY;
    for (a, b) in origins.segments() {
        // A segment entirely above the cylinder by more than the radius cannot touch it.
        if a.z.min(b.z) > cyl.base + cyl.height + link_radius {
            continue;
        }
        let c = Capsule {
            a,
            b,
            radius: link_radius,
        };
        best = best.min(c.cylinder_distance(cyl));
    }
    let pts = origins.as_slice();
    let flange = pts[pts.len() - 1];
    let tip = chain.tool_pose(q, tool).translation.vector;
    let t = Capsule {
        a: flange,
        b: tip,
        radius: tool_radius,
    };
    best.min(t.cylinder_distance(cyl))
}

impl crate::task::Task for ArmTask {
    fn name(&self) -> &str {
        "arm"
    }

    fn env_dim(&self) -> usize {
        4
    }

    fn sample_env(&self, rng: &mut crate::rng::Rng) -> Vec<f64> {
        ArmEnv::sample(rng).to_vec()
    }

    fn objectives(&self, env: &[f64]) -> Result<Vec<crate::objective::Objective>> {
        Ok(ArmTask::objectives_of(&ArmEnv::from_slice(env)?))
    }

    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> crate::task::Metrics {
        let Ok(e) = ArmEnv::from_slice(env) else {
            return crate::task::Metrics::nan();
        };
        let path: Vec<[f64; 2]> = mean_traj.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
        let c = self.check(&e, &path, self.always_check_kinematics);
        self.metrics_of(&c)
    }

    fn solved(&self, m: &crate::task::Metrics) -> bool {
        let s = &self.settings;
        m.start_error <= s.tolerance
            && m.end_error <= s.tolerance
            && m.values
                .get(value::AXIS_DISTANCE)
                .is_some_and(|&d| d >= s.min_axis_distance)
            && m.values.get(value::IK_FEASIBLE) == Some(&1.0)
            && m.values
                .get(value::CAPSULE_CLEARANCE)
                .is_some_and(|&c| c >= 0.0)
    }

    fn optim_config(&self) -> crate::optimizer::OptimConfig {
        let s = &self.settings;
        crate::optimizer::OptimConfig {
            beta: s.beta,
            samples: s.samples,
            relevance: crate::relevance::RelevanceConfig {
                samples: s.relevance_samples,
                sigma2: s.sigma_rel2,
                z_rel: s.z_rel,
            },
            max_iterations: s.max_iterations,
            trace_mean: false,
            ..Default::default()
        }
    }

    fn shape(&self) -> crate::mapping::PrompShape {
        crate::mapping::PrompShape {
            dofs: 2,
            dof_names: vec!["x".into(), "y".into()],
            basis: self
                .basis_functions()
                .unwrap_or_else(|_| crate::basis::Basis::new(2, None).expect("2 basis functions")),
            steps: self.settings.steps,
        }
    }

    /// The name `arm` and the environment's names and ranges (the table).
    fn task_info(&self) -> Option<crate::mapping::TaskInfo> {
        Some(crate::mapping::TaskInfo {
            name: "arm".into(),
            layout: None,
            env_names: ENV_NAMES.iter().map(|s| s.to_string()).collect(),
            env_ranges: vec![TABLE[0], TABLE[1], TABLE[0], TABLE[1]],
            source: None,
        })
    }

    /// One obstacle, the cylinder: a path passes it on the left or the right.
    fn obstacles(&self) -> Vec<String> {
        vec!["cylinder".into()]
    }

    /// The side the tool-tip path passes the cylinder's axis on
    /// ([`crate::task::side_of`]).
    fn mode(&self, env: &[f64], traj: &[f64]) -> crate::mapping::Mode {
        let Ok(e) = ArmEnv::from_slice(env) else {
            return crate::mapping::Mode::SINGLE;
        };
        crate::task::modes_of(
            traj,
            2,
            &[crate::task::PointObstacle {
                dofs: [0, 1],
                point: e.obstacle,
            }],
        )
    }

    fn point_obstacles(&self, env: &[f64]) -> Vec<(crate::task::PointObstacle, f64)> {
        let Ok(e) = ArmEnv::from_slice(env) else {
            return Vec::new();
        };
        vec![(
            crate::task::PointObstacle {
                dofs: [0, 1],
                point: e.obstacle,
            },
            self.settings.min_axis_distance,
        )]
    }

    /// Closer to the cylinder's axis than the success test's
    /// `min_axis_distance` (0.10 m).
    fn through_obstacle(&self, env: &[f64], traj: &[f64]) -> bool {
        let Ok(e) = ArmEnv::from_slice(env) else {
            return false;
        };
        traj.chunks_exact(2)
            .any(|p| dist([p[0], p[1]], e.obstacle) < self.settings.min_axis_distance)
    }

    fn value_names(&self) -> Vec<String> {
        [
            "ik_feasible",
            "ik_position_error",
            "ik_axis_error_deg",
            "capsule_clearance",
            "axis_distance",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }
}

/// The simulated kinesthetic demonstrator of the arm task: the particle
/// demonstrator's model (docs/tasks.md) in metres over a table about 0.3 × 0.7 m:
/// waypoints missed by 1.5 cm (5 % of the table's short side), start and
/// goal by 5 mm, 1 mm tremor, a time warp, 80–300 samples.
pub fn arm_demonstrator() -> Demonstrator {
    Demonstrator {
        waypoint_sd: 0.015,
        endpoint_sd: 0.005,
        tremor_sd: 0.001,
        warp: 0.2,
        min_samples: 80,
        max_samples: 300,
        via_speed: 0.5,
    }
}

/// How far from the cylinder's axis the demonstrator aims when it goes
/// around it (m), before its noise.
pub const DEMO_DETOUR: f64 = 0.15;

/// The demonstrator's waypoints for `env`: from [`START`] to the goal, and,
/// when the straight line passes within [`DEMO_DETOUR`] of the cylinder's
/// axis, a waypoint beside the cylinder on the shorter side (the side of the
/// straight line), [`DEMO_DETOUR`] from the axis.
pub fn demo_waypoints(env: &ArmEnv) -> Vec<[f64; 2]> {
    let (s, g, p) = (START, env.goal, env.obstacle);
    let d = [g[0] - s[0], g[1] - s[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let u = (((p[0] - s[0]) * d[0] + (p[1] - s[1]) * d[1]) / len2).clamp(0.0, 1.0);
    let foot = [s[0] + u * d[0], s[1] + u * d[1]];
    let off = [foot[0] - p[0], foot[1] - p[1]];
    let l = off[0].hypot(off[1]);
    if l >= DEMO_DETOUR {
        return vec![s, g];
    }
    // The unit normal from the axis towards the line (the shorter way round);
    // a cylinder exactly on the line is passed on the left of s -> g.
    let n = if l > 1e-9 {
        [off[0] / l, off[1] / l]
    } else {
        let dl = len2.sqrt();
        [-d[1] / dl, d[0] / dl]
    };
    vec![s, [p[0] + DEMO_DETOUR * n[0], p[1] + DEMO_DETOUR * n[1]], g]
}

/// The raw arm demonstration set: per environment, its demonstrations as tool-tip points.
pub type ArmDemoSet = Vec<(ArmEnv, Vec<Vec<[f64; 2]>>)>;

/// `n_envs` environments ([`ArmEnv::sample`]) with `per_env` demonstrations
/// each ([`arm_demonstrator`] through [`demo_waypoints`]). Draws, in order:
/// the environment, then each demonstration's draws. Deterministic given the RNG.
pub fn arm_demonstrations(rng: &mut impl Rng, n_envs: usize, per_env: usize) -> ArmDemoSet {
    let demo = arm_demonstrator();
    (0..n_envs)
        .map(|_| {
            let env = ArmEnv::sample(rng);
            let wp = demo_waypoints(&env);
            let demos = (0..per_env).map(|_| demo.demonstrate(&wp, rng)).collect();
            (env, demos)
        })
        .collect()
}

/// `(envs, means, vars, demos, grid_size)`: the GP's initial dataset
/// (demonstrated environments first, then the grid), the raw
/// demonstrations and the number of grid entries.
pub type ArmInitialDataset = (
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    ArmDemoSet,
    usize,
);

/// Per-environment weight statistics of demonstrations plus the
/// prior-knowledge grid (paper §5.3): each grid environment's mean is the
/// weights of its direct path, its variance the average over the
/// demonstrated environments of their per-weight variances.
pub fn dataset_with_prior(
    demo_stats: crate::selfimprove::Dataset,
    fit: &crate::promp::FitConfig,
) -> Result<(crate::selfimprove::Dataset, usize)> {
    let (mut envs, mut means, mut vars) = demo_stats;
    if vars.is_empty() {
        return Err(Error::invalid(
            "environments",
            "no demonstrated environments",
        ));
    }
    let w = vars[0].len();
    let mut avg = vec![0.0; w];
    for v in &vars {
        for (a, x) in avg.iter_mut().zip(v) {
            *a += x / vars.len() as f64;
        }
    }
    let fitter = crate::promp::WeightFitter::new(fit)?;
    let grid = prior_grid();
    let n = grid.len();
    for e in grid {
        let demo = crate::promp::Demo::from_points2(&e.direct_path(fit.steps));
        means.push(fitter.weights(&demo)?);
        vars.push(avg.clone());
        envs.push(e.to_vec());
    }
    Ok(((envs, means, vars), n))
}

/// The arm task's initial dataset: [`DEMO_ENVIRONMENTS`] × [`DEMOS_PER_ENVIRONMENT`]
/// demonstrations from `arm_demonstrations(&mut stream(seed, "arm-demos", 0), 20, 3)`,
/// reduced to per-environment weight means and variances, followed by the
/// prior grid ([`dataset_with_prior`]).
pub fn arm_initial_dataset(seed: u64, fit: &crate::promp::FitConfig) -> Result<ArmInitialDataset> {
    let demos = arm_demonstrations(
        &mut crate::rng::stream(seed, "arm-demos", 0),
        DEMO_ENVIRONMENTS,
        DEMOS_PER_ENVIRONMENT,
    );
    let tagged: Vec<(Vec<f64>, Vec<crate::promp::Demo>)> = demos
        .iter()
        .map(|(e, ds)| {
            (
                e.to_vec(),
                ds.iter()
                    .map(|d| crate::promp::Demo::from_points2(d))
                    .collect(),
            )
        })
        .collect();
    let stats = crate::promp::environment_statistics(&tagged, fit)?;
    let mut ds: crate::selfimprove::Dataset = (Vec::new(), Vec::new(), Vec::new());
    for (e, m, v) in stats {
        ds.0.push(e);
        ds.1.push(m);
        ds.2.push(v);
    }
    let ((envs, means, vars), n) = dataset_with_prior(ds, fit)?;
    Ok((envs, means, vars, demos, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_count() {
        assert_eq!(prior_grid().len(), 1990);
    }

    #[test]
    fn start_is_reachable_and_direct_path_feasible() {
        let task = ArmTask::new(ArmSettings::default()).unwrap();
        let env = ArmEnv::new(0.65, 0.2, 0.55, 0.30);
        let path = env.direct_path(100);
        let c = task.check(&env, &path, false);
        assert!(task.passes(&c), "{c:?}");
    }
}
