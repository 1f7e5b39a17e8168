//! The robot side of a trial: the arm's distance to the cylinder, the replaceable guide, and IK, controller and plant.

use super::*;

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
pub(crate) struct LiveGuide {
    pub(crate) guide: Option<Guide>,
    pub(crate) prev: Option<f64>,
    pub(crate) out: GuideOutput,
    pub(crate) active: bool,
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

/// The robot side of a trial: IK, controller and plant.
pub(crate) struct Slave {
    pub(crate) chain: Chain,
    pub(crate) ik: IkSolver,
    pub(crate) ex: Executor,
    pub(crate) q_ref: Vec<f64>,
    pub(crate) qd_ref: Vec<f64>,
    pub(crate) workspace: [f64; 4],
    pub(crate) dt: f64,
}

impl Slave {
    pub(crate) fn new(settings: &TeleopSettings, chain: &Chain) -> Result<Slave> {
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
    pub(crate) fn tick(&mut self, device: &Vector3<f64>) -> Result<(Vector3<f64>, f64)> {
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

    pub(crate) fn tool(&self) -> Vector3<f64> {
        self.chain
            .tool_pose(self.ex.q(), &self.ik.tool())
            .translation
            .vector
    }
}
