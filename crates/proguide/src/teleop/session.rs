//! A stepped session: the operator and device advanced one step at a time.

use super::*;

/// Running totals of a [`Session`]: the operator's effort and the assist's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Efforts {
    /// `integral |F_op| dt`, N s.
    pub effort: f64,
    /// `integral |tau_op| dt`, N m s.
    pub torque_effort: f64,
    /// `integral |F_assist| dt`, N s.
    pub assist_effort: f64,
    /// Largest assist force, N.
    pub max_assist_force: f64,
}

/// One trial of the simulated operator, stepped by the caller (see
/// [`OperatorModel::session`]): the operator, its plan and the device, at
/// step `k` (time `k dt`).
#[derive(Debug, Clone)]
pub struct Session {
    pub(super) model: OperatorModel,
    pub(super) device: Device,
    pub(super) dt: f64,
    pub(super) phases: [f64; 6],
    pub(super) noise: [f64; 18],
    pub(super) a_perc: f64,
    pub(super) b_perc: f64,
    pub(super) a_mot: f64,
    pub(super) b_mot: f64,
    pub(super) delay_steps: usize,
    /// Ring buffer of seen states and yield offsets (module docs, item 3).
    pub(super) hist: Vec<Seen>,
    pub(super) head: usize,
    pub(super) k: usize,
    pub(super) x: Vector3<f64>,
    pub(super) q: Quat,
    pub(super) v: Vector3<f64>,
    pub(super) w: Vector3<f64>,
    pub(super) c: Vector3<f64>,
    pub(super) cr: Vector3<f64>,
    pub(super) yp: Vector3<f64>,
    pub(super) yr: Vector3<f64>,
    pub(super) felt: Wrench,
    pub(super) last_force: Vector3<f64>,
    pub(super) efforts: Efforts,
    pub(super) intent: Intent,
}

impl Session {
    /// Time of the current state, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.k
    }

    /// The device's pose.
    pub fn pose(&self) -> Pose {
        Pose {
            position: self.x,
            orientation: self.q,
        }
    }

    /// The device's state (what an [`Assist`] reads).
    pub fn state(&self) -> DeviceState {
        DeviceState {
            time: self.time(),
            pose: self.pose(),
            velocity: self.v,
            angular_velocity: self.w,
        }
    }

    /// The operator's plan so far (with any replanned submovements).
    pub fn intent(&self) -> &Intent {
        &self.intent
    }

    /// The operator's force at the last step (after motor noise), N.
    pub fn operator_force(&self) -> Vector3<f64> {
        self.last_force
    }

    /// The wrench the assist applied at the last step.
    pub fn assist_wrench(&self) -> Wrench {
        self.felt
    }

    /// Efforts so far.
    pub fn efforts(&self) -> Efforts {
        self.efforts
    }

    /// The operator changes its plan now (module docs of [`Intent::replan`]):
    /// from where its started submovements lead, through `waypoints`.
    /// Draws one overlap per transition between the new submovements from `rng`.
    pub fn replan(&mut self, waypoints: &[Pose], rng: &mut Rng) -> Result<()> {
        let t = self.time();
        self.intent.replan(t, waypoints, &self.model.timing, rng)
    }

    /// Advance by one step `dt` (module docs, items 3 to 6). `seen` is the
    /// true pose of what the operator watches (its perception noise is added
    /// here); `None` = the device itself (the moved object follows it
    /// exactly). A teleoperated robot passes the pose of its tool, mapped
    /// into the device's coordinates. The assist reads the device's state
    /// before the step.
    pub fn step<'a>(
        &mut self,
        seen: Option<Pose>,
        assist: Option<&mut (dyn Assist + 'a)>,
        rng: &mut Rng,
    ) -> Result<()> {
        let arm = &self.model.arm;
        let mn = &self.model.motor;
        let pc = &self.model.perception;
        let device = &self.device;
        let dt = self.dt;
        let t = self.time();
        let noise = &mut self.noise;
        let (sp, sq) = match seen {
            Some(p) => (p.position, p.orientation),
            None => (self.x, self.q),
        };
        // Seen state now (true state plus perception noise) into the history.
        let seen_p = sp + Vector3::new(noise[0], noise[1], noise[2]) * pc.noise_sd;
        let seen_q =
            pose::exp(&(Vector3::new(noise[3], noise[4], noise[5]) * pc.noise_orientation_sd)) * sq;
        // Yielding to the felt assist moves the intended path.
        self.yp += (self.felt.force * (arm.yield_rate / arm.stiffness.max(1e-12))
            - self.yp / arm.yield_leak)
            * dt;
        self.yr += (self.felt.torque * (arm.yield_rate / arm.rot_stiffness.max(1e-12))
            - self.yr / arm.yield_leak)
            * dt;
        let hist_len = self.hist.len();
        self.hist[self.head] = (seen_p, seen_q, self.yp, self.yr);
        self.head = (self.head + 1) % hist_len;
        // The oldest entry is the state seen `delay_steps` steps ago.
        let (old_p, old_q, old_yp, old_yr) = self.hist[self.head];
        let t_old = (t - self.delay_steps as f64 * dt).max(0.0);
        let plan_old = self.intent.at(t_old);
        let plan_now = self.intent.at(t);
        // Visual correction (leaky integral of the delayed seen error
        // from the intended path).
        let e = plan_old.p + old_yp - old_p;
        let er = pose::log(&(pose::exp(&old_yr) * plan_old.q * old_q.inverse()));
        self.c += (e * arm.correction_gain - self.c / arm.correction_leak) * dt;
        self.cr += (er * arm.correction_gain - self.cr / arm.correction_leak) * dt;
        let x_eq = plan_now.p + self.yp + self.c;
        let q_eq = pose::exp(&(self.cr + self.yr)) * plan_now.q;
        let (x, q, v, w) = (self.x, self.q, self.v, self.w);
        // Arm impedance plus feed-forward.
        let mut f = (x_eq - x) * arm.stiffness
            + (plan_now.v - v) * arm.damping
            + (plan_now.a * device.mass + plan_now.v * device.damping) * arm.feedforward;
        let mut tau = pose::log(&(q_eq * q.inverse())) * arm.rot_stiffness
            + (plan_now.w - w) * arm.rot_damping
            + (plan_now.alpha * device.inertia + plan_now.w * device.rot_damping) * arm.feedforward;
        // Motor noise and tremor.
        let fm = f.norm();
        let tm = tau.norm();
        for i in 0..3 {
            let tr = (2.0 * PI * mn.tremor_hz * t + self.phases[i]).sin();
            let trr = (2.0 * PI * mn.tremor_hz * t + self.phases[3 + i]).sin();
            f[i] +=
                mn.signal_dependent * fm * noise[6 + i] + mn.floor * noise[9 + i] + mn.tremor * tr;
            tau[i] += mn.signal_dependent * tm * noise[12 + i]
                + mn.rot_floor * noise[15 + i]
                + mn.rot_tremor * trr;
        }
        // The assist reads the current device state.
        let state = DeviceState {
            time: t,
            pose: Pose {
                position: x,
                orientation: q,
            },
            velocity: v,
            angular_velocity: w,
        };
        let wr = match assist {
            Some(a) => a.wrench(&state)?,
            None => Wrench::default(),
        };
        self.felt = wr;
        self.last_force = f;
        // Device dynamics (semi-implicit Euler).
        self.v += (f + wr.force - v * device.damping) * (dt / device.mass);
        self.x += self.v * dt;
        self.w += (tau + wr.torque - w * device.rot_damping) * (dt / device.inertia);
        self.q = pose::exp(&(self.w * dt)) * q;
        let ef = &mut self.efforts;
        ef.effort += f.norm() * dt;
        ef.torque_effort += tau.norm() * dt;
        let fa = wr.force.norm();
        ef.assist_effort += fa * dt;
        ef.max_assist_force = ef.max_assist_force.max(fa);
        // Noise processes.
        let mut z = [0.0f64; 18];
        fill_normal(rng, &mut z);
        for i in 0..6 {
            noise[i] = self.a_perc * noise[i] + self.b_perc * z[i];
        }
        for i in 6..18 {
            noise[i] = self.a_mot * noise[i] + self.b_mot * z[i];
        }
        if !(self.x.iter().all(|u| u.is_finite()) && self.w.iter().all(|u| u.is_finite())) {
            return Err(Error::Numerical(format!(
                "the simulated device state became non-finite at t = {t} s"
            )));
        }
        self.k += 1;
        Ok(())
    }
}
