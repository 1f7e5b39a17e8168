//! The arm task for the loop: the success test (IK, capsules, cylinder) and `Task`.

use super::*;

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
        self.settings.fit.basis_functions()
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

    fn guide_lengths(&self) -> crate::task::GuideLengths {
        super::GUIDE_LENGTHS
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
        self.settings.pro.optim_config()
    }

    fn shape(&self) -> crate::mapping::PrompShape {
        self.settings.fit.shape(vec!["x".into(), "y".into()])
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
