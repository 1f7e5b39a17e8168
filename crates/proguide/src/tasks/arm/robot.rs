//! The robot side of the arm task: the iiwa chain, its IK and the tool-tip point.

use super::*;

/// The robot side of the task: the iiwa chain, an IK solver for the tool,
/// and the start configuration (the IK of the start from [`HOME`]).
#[derive(Debug, Clone)]
pub struct ArmRobot {
    pub(super) ik: IkSolver,
    pub(super) start_q: Vec<f64>,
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
