//! Trials: the operator model's checks and its simulation of a trial.

use super::*;

/// The result of one simulated trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Recorded times, s (every [`TrialConfig::record_every`] steps, and the last step).
    pub times: Vec<f64>,
    /// Recorded poses.
    pub poses: Vec<Pose>,
    /// Whether the object touched an obstacle.
    pub collided: bool,
    /// Time of the first contact, s.
    pub first_collision: Option<f64>,
    /// Time spent in contact, s.
    pub contact_time: f64,
    /// Whether the goal was reached within the time limit.
    pub completed: bool,
    /// When the goal was reached, s.
    pub completion_time: Option<f64>,
    /// Length of the trial, s (the completion time, or the time limit).
    pub duration: f64,
    /// `integral |F_op| dt`, N s.
    pub effort: f64,
    /// `integral |tau_op| dt`, N m s.
    pub torque_effort: f64,
    /// `integral |F_assist| dt`, N s (0 without an assist).
    pub assist_effort: f64,
    /// Largest assist force, N.
    pub max_assist_force: f64,
    /// The operator's per-trial draws.
    pub intent: Intent,
}

impl Trial {
    /// The recorded poses as rows `x, y, z, qw, qx, qy, qz` (the 7-value
    /// pose demonstration format of [`crate::pose::pose_demos`]).
    pub fn pose_rows(&self) -> Vec<Vec<f64>> {
        self.poses.iter().map(|p| p.to_row().to_vec()).collect()
    }
}

pub(super) fn positive(name: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::invalid(
            name,
            format!("must be a positive number, got {v}"),
        ));
    }
    Ok(())
}

pub(super) fn non_negative(name: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(Error::invalid(
            name,
            format!("must be a number >= 0, got {v}"),
        ));
    }
    Ok(())
}

impl OperatorModel {
    /// Check every parameter; errors name it.
    pub fn validate(&self) -> Result<()> {
        let p = &self.perception;
        let v = Vector3::from(p.view_dir);
        if !(v.iter().all(|x| x.is_finite()) && v.norm() > 1e-9) {
            return Err(Error::invalid(
                "perception.view_dir",
                "must be a non-zero finite direction",
            ));
        }
        for (n, x) in [
            ("perception.depth_sd", p.depth_sd),
            ("perception.lateral_sd", p.lateral_sd),
            ("perception.orientation_sd", p.orientation_sd),
            ("perception.noise_sd", p.noise_sd),
            ("perception.noise_orientation_sd", p.noise_orientation_sd),
            ("timing.reaction_delay", self.timing.reaction_delay),
            ("timing.reaction_delay_sd", self.timing.reaction_delay_sd),
            ("timing.min_duration", self.timing.min_duration),
            ("timing.pace_sd", self.timing.pace_sd),
            ("arm.stiffness", self.arm.stiffness),
            ("arm.damping", self.arm.damping),
            ("arm.rot_stiffness", self.arm.rot_stiffness),
            ("arm.rot_damping", self.arm.rot_damping),
            ("arm.correction_gain", self.arm.correction_gain),
            ("arm.feedforward", self.arm.feedforward),
            ("arm.yield_rate", self.arm.yield_rate),
            ("motor.signal_dependent", self.motor.signal_dependent),
            ("motor.floor", self.motor.floor),
            ("motor.rot_floor", self.motor.rot_floor),
            ("motor.tremor", self.motor.tremor),
            ("motor.rot_tremor", self.motor.rot_tremor),
        ] {
            non_negative(n, x)?;
        }
        for (n, x) in [
            ("perception.noise_tau", p.noise_tau),
            ("timing.speed", self.timing.speed),
            ("timing.turn_rate", self.timing.turn_rate),
            ("timing.brake_tau", self.timing.brake_tau),
            ("arm.correction_leak", self.arm.correction_leak),
            ("arm.yield_leak", self.arm.yield_leak),
            ("motor.bandwidth", self.motor.bandwidth),
            ("motor.tremor_hz", self.motor.tremor_hz),
        ] {
            positive(n, x)?;
        }
        let t = &self.timing;
        if !(0.0..1.0).contains(&t.overlap_min) || !(t.overlap_min..1.0).contains(&t.overlap_max) {
            return Err(Error::invalid(
                "timing.overlap_min",
                format!(
                    "need 0 <= overlap_min <= overlap_max < 1, got {} and {}",
                    t.overlap_min, t.overlap_max
                ),
            ));
        }
        Ok(())
    }

    /// Draw the operator's per-trial intent for a plan (module docs, items 1
    /// and 2): landmark errors (landmark by landmark: depth, two lateral
    /// offsets, three rotation components), the pace, the reaction delay,
    /// then one overlap per transition between submovements.
    pub fn intent(&self, plan: &Plan, rng: &mut Rng) -> Result<Intent> {
        self.validate()?;
        if plan.waypoints.is_empty() {
            return Err(Error::invalid(
                "plan.waypoints",
                "the plan has no waypoints",
            ));
        }
        if let Some(w) = plan
            .waypoints
            .iter()
            .find(|w| w.landmark >= plan.landmark_scales.len())
        {
            return Err(Error::invalid(
                "plan.waypoints",
                format!(
                    "landmark {} out of range ({} landmarks)",
                    w.landmark,
                    plan.landmark_scales.len()
                ),
            ));
        }
        for (i, &s) in plan.landmark_scales.iter().enumerate() {
            non_negative(&format!("plan.landmark_scales[{i}]"), s)?;
        }
        let landmarks: Vec<LandmarkError> = plan
            .landmark_scales
            .iter()
            .map(|&s| self.perception.landmark_error(s, rng))
            .collect();
        let mut z2 = [0.0; 2];
        fill_normal(rng, &mut z2);
        let t = &self.timing;
        let pace = (t.pace_sd * z2[0]).exp();
        let delay = (t.reaction_delay + t.reaction_delay_sd * z2[1]).max(0.05);
        let start = plan.start;
        let waypoints: Vec<Pose> = plan
            .waypoints
            .iter()
            .map(|w| {
                let e = &landmarks[w.landmark];
                Pose {
                    position: w.pose.position + Vector3::from(e.shift),
                    orientation: pose::exp(&Vector3::from(e.rotation)) * w.pose.orientation,
                }
            })
            .collect();
        let mut subs = Vec::with_capacity(waypoints.len());
        let mut prev_p = start.position;
        let mut prev_r = Vector3::zeros();
        let mut t0 = delay;
        for (k, w) in waypoints.iter().enumerate() {
            let r = pose::rotvec_near(&(start.orientation.inverse() * w.orientation), &prev_r);
            let dp = w.position - prev_p;
            let dr = r - prev_r;
            let duration = pace
                * t.min_duration
                    .max(dp.norm() / t.speed)
                    .max(dr.norm() / t.turn_rate);
            if k > 0 {
                let prev: &Submovement = subs.last().expect("a previous submovement");
                let o = if t.overlap_max > t.overlap_min {
                    rng.random_range(t.overlap_min..t.overlap_max)
                } else {
                    t.overlap_min
                };
                t0 = prev.t0 + prev.duration * (1.0 - o);
            }
            subs.push(Submovement {
                t0,
                duration: duration.max(1e-3),
                dp,
                dr,
                cut: f64::INFINITY,
            });
            prev_p = w.position;
            prev_r = r;
        }
        Ok(Intent {
            landmarks,
            waypoints,
            submovements: subs,
            pace,
            delay,
            brakes: Vec::new(),
            start,
        })
    }

    /// Simulate one trial (module docs). `assist`, if any, is reset first.
    /// Errors: invalid parameters, a plan with no waypoints, an assist that
    /// fails.
    pub fn simulate(
        &self,
        plan: &Plan,
        device: &Device,
        scene: &dyn Scene,
        mut assist: Option<&mut dyn Assist>,
        cfg: &TrialConfig,
        rng: &mut Rng,
    ) -> Result<Trial> {
        positive("time_limit", cfg.time_limit)?;
        if cfg.record_every == 0 {
            return Err(Error::invalid("record_every", "must be at least 1"));
        }
        let mut session = self.session(plan, device, cfg.dt, rng)?;
        let dt = cfg.dt;
        if let Some(a) = assist.as_deref_mut() {
            a.reset();
        }
        let steps = (cfg.time_limit / dt).ceil() as usize;
        let mut times = vec![0.0];
        let mut poses = vec![plan.start];
        let mut collided = false;
        let mut first_collision = None;
        let mut contact_time = 0.0;
        let mut completion_time = None;
        let mut duration = cfg.time_limit;
        if scene.collides(&plan.start) {
            collided = true;
            first_collision = Some(0.0);
        }
        let mut prev = plan.start;
        for k in 0..steps {
            session.step(None, assist.as_deref_mut(), rng)?;
            let now = session.pose();
            let t_new = (k + 1) as f64 * dt;
            if scene.collides_between(&prev, &now) {
                if !collided {
                    collided = true;
                    first_collision = Some(t_new);
                }
                contact_time += dt;
            }
            prev = now;
            let done = completion_time.is_none() && cfg.goal.reached(&now, session.v.norm());
            if done {
                completion_time = Some(t_new);
            }
            let last = k + 1 == steps || (done && cfg.stop_at_goal);
            if (k + 1) % cfg.record_every == 0 || last {
                times.push(t_new);
                poses.push(now);
            }
            if done && cfg.stop_at_goal {
                duration = t_new;
                break;
            }
        }
        let e = session.efforts();
        Ok(Trial {
            times,
            poses,
            collided,
            first_collision,
            contact_time,
            completed: completion_time.is_some(),
            completion_time,
            duration,
            effort: e.effort,
            torque_effort: e.torque_effort,
            assist_effort: e.assist_effort,
            max_assist_force: e.max_assist_force,
            intent: session.intent,
        })
    }

    /// Start a trial that the caller steps ([`Session::step`]): for tasks
    /// that co-simulate something with the operator (a teleoperated robot,
    /// a scene that changes and a plan that follows it,
    /// [`Session::replan`]). Draws, in this order, the plan's intent
    /// ([`OperatorModel::intent`]), the tremor phases and the initial noise
    /// states; each step then draws 18 normal numbers.
    /// [`OperatorModel::simulate`] is this loop with a scene test and a goal.
    pub fn session(&self, plan: &Plan, device: &Device, dt: f64, rng: &mut Rng) -> Result<Session> {
        for (n, x) in [
            ("device.mass", device.mass),
            ("device.inertia", device.inertia),
            ("dt", dt),
        ] {
            positive(n, x)?;
        }
        non_negative("device.damping", device.damping)?;
        non_negative("device.rot_damping", device.rot_damping)?;
        let intent = self.intent(plan, rng)?;
        let pc = &self.perception;
        let mn = &self.motor;
        let mut phases = [0.0; 6];
        for ph in &mut phases {
            *ph = rng.random_range(0.0..2.0 * PI);
        }
        let mut noise = [0.0f64; 18];
        fill_normal(rng, &mut noise);
        let a_perc = (-dt / pc.noise_tau).exp();
        let b_perc = (1.0 - a_perc * a_perc).sqrt();
        let tau_m = 1.0 / (2.0 * PI * mn.bandwidth);
        let a_mot = (-dt / tau_m).exp();
        let b_mot = (1.0 - a_mot * a_mot).sqrt();
        let delay_steps = (intent.delay / dt).round() as usize;
        let zero = Vector3::zeros();
        Ok(Session {
            model: *self,
            device: *device,
            dt,
            phases,
            noise,
            a_perc,
            b_perc,
            a_mot,
            b_mot,
            delay_steps,
            hist: vec![(plan.start.position, plan.start.orientation, zero, zero); delay_steps + 1],
            head: 0,
            k: 0,
            x: plan.start.position,
            q: plan.start.orientation,
            v: zero,
            w: zero,
            c: zero,
            cr: zero,
            yp: zero,
            yr: zero,
            felt: Wrench::default(),
            last_force: zero,
            efforts: Efforts::default(),
            intent,
        })
    }
}
