//! Executing a joint path: timing it into a C2 reference, tracking it with a
//! computed-torque controller on a simulated plant that differs from the
//! controller's model, and switching plans mid-execution.
//!
//! - [`Plan`]: the `T` joint waypoints (one per step of a trajectory, e.g. the
//!   IK of a ProMP's Cartesian mean) are interpolated by a natural cubic
//!   spline `Q(u)` over the path parameter `u ∈ [0, 1]` (waypoint `k` at
//!   `u = k / (T − 1)`), and timed by the minimum-jerk scaling
//!   `u = s(t / D) = 10τ³ − 15τ⁴ + 6τ⁵`. Then `q(t) = Q(s)`,
//!   `qd = Q'(s) ṡ`, `qdd = Q''(s) ṡ² + Q'(s) s̈`: C2, with zero velocity and
//!   acceleration at both ends.
//! - [`Executor`]: at each control tick (default 1 kHz) the computed-torque
//!   law `tau = M̂(q) (qdd_ref + K_d (qd_ref − qd) + K_p (q_ref − q)) + ĥ(q, qd)`
//!   (default `K_p = 1600 s⁻²`, `K_d = 80 s⁻¹`: critically damped error
//!   dynamics at 40 rad/s ≈ 6.4 Hz), clamped to the URDF effort limits, drives
//!   a plant whose every link is 10 % heavier than the model (mass and
//!   rotational inertia × 1.1) with viscous joint friction 0.5 N·m·s/rad that
//!   the model does not know. The plant is integrated over each tick with the
//!   torque held (zero-order hold) by classical RK4 (or semi-implicit Euler).
//! - [`Executor::switch_plan`]: a new plan is joined at the current phase
//!   (`t_new = t / D_old · D_new`) through a quintic blend (default 150 ms)
//!   from the current reference state `(q, qd, qdd)` to the new plan's state
//!   at the end of the blend, so the reference stays C2.

use super::chain::Chain;
use super::dynamics::JointVector;
use super::kinematics::Rt;
use super::MAX_DOF;
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

/// The default duration of a plan (s): the arm task's reaching motions take 3 s.
pub const DEFAULT_PLAN_DURATION: f64 = 3.0;

/// The default blend when switching plans mid-execution (s).
pub const DEFAULT_BLEND: f64 = 0.15;

/// The minimum-jerk time scaling `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` on `τ ∈ [0, 1]`
/// (clamped outside) and its first two derivatives with respect to `τ`.
pub fn minimum_jerk(tau: f64) -> (f64, f64, f64) {
    if tau <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau),
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
    )
}

/// Reference joint positions, velocities and accelerations at one instant
/// (padded to [`MAX_DOF`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState {
    /// Positions.
    pub q: JointVector,
    /// Velocities.
    pub qd: JointVector,
    /// Accelerations.
    pub qdd: JointVector,
}

impl JointState {
    /// All zero.
    pub fn zeros() -> JointState {
        JointState {
            q: JointVector::zeros(),
            qd: JointVector::zeros(),
            qdd: JointVector::zeros(),
        }
    }
}

/// A timed joint path: a natural cubic spline through the waypoints under a
/// minimum-jerk time scaling (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    dof: usize,
    steps: usize,
    duration: f64,
    /// Waypoints, `steps x dof` row-major.
    q: Vec<f64>,
    /// Spline second derivatives with respect to `u`, same layout.
    m: Vec<f64>,
}

impl Plan {
    /// Time `waypoints` (at least 2, each of the same length `1..=MAX_DOF`,
    /// finite) over `duration` seconds.
    pub fn new(waypoints: &[Vec<f64>], duration: f64) -> Result<Plan> {
        if waypoints.len() < 2 {
            return Err(Error::invalid(
                "plan.waypoints",
                format!("need at least 2 waypoints, got {}", waypoints.len()),
            ));
        }
        let dof = waypoints[0].len();
        if dof == 0 || dof > MAX_DOF {
            return Err(Error::invalid(
                "plan.waypoints",
                format!("waypoints must have 1 to {MAX_DOF} joints, got {dof}"),
            ));
        }
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(Error::invalid(
                "plan.duration",
                format!("must be positive and finite, got {duration}"),
            ));
        }
        let steps = waypoints.len();
        let mut q = Vec::with_capacity(steps * dof);
        for (k, w) in waypoints.iter().enumerate() {
            if w.len() != dof {
                return Err(Error::invalid(
                    "plan.waypoints",
                    format!("waypoint {k} has {} joints, waypoint 0 has {dof}", w.len()),
                ));
            }
            crate::error::check_finite(&format!("plan.waypoints[{k}]"), w)?;
            q.extend_from_slice(w);
        }
        let h = 1.0 / (steps - 1) as f64;
        let mut m = vec![0.0; steps * dof];
        if steps > 2 {
            // Natural spline: M_0 = M_{T-1} = 0 and, inside,
            // M_{k-1} + 4 M_k + M_{k+1} = 6 (y_{k+1} - 2 y_k + y_{k-1}) / h² (Thomas algorithm).
            let inner = steps - 2;
            let mut c = vec![0.0; inner];
            let mut d = vec![0.0; inner];
            for j in 0..dof {
                let y = |k: usize| q[k * dof + j];
                for i in 0..inner {
                    let k = i + 1;
                    let rhs = 6.0 * (y(k + 1) - 2.0 * y(k) + y(k - 1)) / (h * h);
                    if i == 0 {
                        c[i] = 1.0 / 4.0;
                        d[i] = rhs / 4.0;
                    } else {
                        let den = 4.0 - c[i - 1];
                        c[i] = 1.0 / den;
                        d[i] = (rhs - d[i - 1]) / den;
                    }
                }
                let mut next = 0.0;
                for i in (0..inner).rev() {
                    let v = d[i] - c[i] * next;
                    m[(i + 1) * dof + j] = v;
                    next = v;
                }
            }
        }
        Ok(Plan {
            dof,
            steps,
            duration,
            q,
            m,
        })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Number of waypoints.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Waypoint `k`.
    pub fn waypoint(&self, k: usize) -> &[f64] {
        &self.q[k * self.dof..(k + 1) * self.dof]
    }

    /// The reference at time `t` (held at the ends outside `[0, duration]`).
    pub fn sample(&self, t: f64) -> JointState {
        let (s, sd, sdd) = minimum_jerk(t / self.duration);
        let (sd, sdd) = (sd / self.duration, sdd / (self.duration * self.duration));
        let h = 1.0 / (self.steps - 1) as f64;
        let k = ((s / h).floor() as usize).min(self.steps - 2);
        let b = (s - k as f64 * h) / h;
        let a = 1.0 - b;
        let mut out = JointState::zeros();
        let d = self.dof;
        for j in 0..d {
            let (y0, y1) = (self.q[k * d + j], self.q[(k + 1) * d + j]);
            let (m0, m1) = (self.m[k * d + j], self.m[(k + 1) * d + j]);
            let y = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
            let dy = (y1 - y0) / h - (3.0 * a * a - 1.0) / 6.0 * h * m0
                + (3.0 * b * b - 1.0) / 6.0 * h * m1;
            let ddy = a * m0 + b * m1;
            out.q[j] = y;
            out.qd[j] = dy * sd;
            out.qdd[j] = ddy * sd * sd + dy * sdd;
        }
        out
    }
}

/// How the plant is integrated over one control tick (torque held constant).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// `qd += dt qdd(q, qd); q += dt qd` (symplectic Euler; one dynamics call).
    SemiImplicitEuler,
    /// Classical fourth-order Runge–Kutta (four dynamics calls).
    Rk4,
}

impl Integrator {
    /// Advance `(q, qd)` by `dt` under torque `tau` and viscous friction
    /// `viscous` (N·m·s/rad per joint, opposing `qd`).
    pub fn step(
        self,
        chain: &Chain,
        viscous: f64,
        tau: &[f64],
        dt: f64,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<()> {
        let n = chain.dof();
        let accel = |q: &[f64], qd: &[f64], out: &mut [f64]| -> Result<()> {
            let mut t = [0.0; MAX_DOF];
            for i in 0..n {
                t[i] = tau[i] - viscous * qd[i];
            }
            chain.forward_dynamics(q, qd, &t[..n], out)
        };
        match self {
            Integrator::SemiImplicitEuler => {
                let mut a = [0.0; MAX_DOF];
                accel(q, qd, &mut a[..n])?;
                for i in 0..n {
                    qd[i] += dt * a[i];
                    q[i] += dt * qd[i];
                }
            }
            Integrator::Rk4 => {
                let mut k = [[0.0; MAX_DOF]; 4]; // accelerations
                let mut v = [[0.0; MAX_DOF]; 4]; // velocities
                let mut qs = [0.0; MAX_DOF];
                let mut vs = [0.0; MAX_DOF];
                v[0][..n].copy_from_slice(qd);
                accel(q, qd, &mut k[0][..n])?;
                for stage in 1..4 {
                    let c = if stage == 3 { dt } else { 0.5 * dt };
                    for i in 0..n {
                        qs[i] = q[i] + c * v[stage - 1][i];
                        vs[i] = qd[i] + c * k[stage - 1][i];
                    }
                    v[stage][..n].copy_from_slice(&vs[..n]);
                    let (head, tail) = k.split_at_mut(stage);
                    let _ = head;
                    accel(&qs[..n], &vs[..n], &mut tail[0][..n])?;
                }
                for i in 0..n {
                    q[i] += dt / 6.0 * (v[0][i] + 2.0 * v[1][i] + 2.0 * v[2][i] + v[3][i]);
                    qd[i] += dt / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
                }
            }
        }
        Ok(())
    }
}

/// Controller and simulated-plant settings (see the module documentation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExecutorConfig {
    /// Control and simulation rate (Hz; default 1000).
    pub rate_hz: f64,
    /// Position gain `K_p` (s⁻²; default 1600).
    pub kp: f64,
    /// Velocity gain `K_d` (s⁻¹; default 80).
    pub kd: f64,
    /// Clamp the commanded torques to the URDF effort limits (default true).
    pub saturate_effort: bool,
    /// The plant's inertial parameters relative to the model's (default 1.1).
    pub plant_mass_scale: f64,
    /// The plant's viscous joint friction (N·m·s/rad; default 0.5).
    pub plant_viscous_friction: f64,
    /// How the plant is integrated (default RK4).
    pub integrator: Integrator,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        ExecutorConfig {
            rate_hz: 1000.0,
            kp: 1600.0,
            kd: 80.0,
            saturate_effort: true,
            plant_mass_scale: 1.1,
            plant_viscous_friction: 0.5,
            integrator: Integrator::Rk4,
        }
    }
}

impl ExecutorConfig {
    /// Check every field.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        pos("executor.rate_hz", self.rate_hz)?;
        pos("executor.plant_mass_scale", self.plant_mass_scale)?;
        for (name, v) in [
            ("executor.kp", self.kp),
            ("executor.kd", self.kd),
            (
                "executor.plant_viscous_friction",
                self.plant_viscous_friction,
            ),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(Error::invalid(
                    name,
                    format!("must be >= 0 and finite, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// Everything recorded at each control tick (flat arrays, `ticks x dof` row-major).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Joints per row.
    pub dof: usize,
    /// Time of each tick (s), at the start of the tick.
    pub t: Vec<f64>,
    /// Measured (plant) joint positions.
    pub q: Vec<f64>,
    /// Measured joint velocities.
    pub qd: Vec<f64>,
    /// Reference joint positions.
    pub q_ref: Vec<f64>,
    /// Commanded torques.
    pub tau: Vec<f64>,
    /// Tool-tip position of the plant (base frame).
    pub tool: Vec<Vector3<f64>>,
    /// Tool-tip position of the reference configuration.
    pub tool_ref: Vec<Vector3<f64>>,
}

/// Tool-tip tracking statistics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Tracking {
    /// Root mean square of `|tool − tool_ref|` over the ticks (m).
    pub rms: f64,
    /// Largest `|tool − tool_ref|` (m).
    pub max: f64,
    /// Largest `|tau_i| / effort_i` commanded (1 = at the limit).
    pub peak_effort_ratio: f64,
}

impl Trace {
    /// Number of ticks.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    fn row(v: &[f64], dof: usize, k: usize) -> &[f64] {
        &v[k * dof..(k + 1) * dof]
    }

    /// Measured positions at tick `k`.
    pub fn q_at(&self, k: usize) -> &[f64] {
        Self::row(&self.q, self.dof, k)
    }

    /// Measured velocities at tick `k`.
    pub fn qd_at(&self, k: usize) -> &[f64] {
        Self::row(&self.qd, self.dof, k)
    }

    /// Reference positions at tick `k`.
    pub fn q_ref_at(&self, k: usize) -> &[f64] {
        Self::row(&self.q_ref, self.dof, k)
    }

    /// Commanded torques at tick `k`.
    pub fn tau_at(&self, k: usize) -> &[f64] {
        Self::row(&self.tau, self.dof, k)
    }

    /// Tool-tip tracking error at tick `k` (m).
    pub fn tool_error(&self, k: usize) -> f64 {
        (self.tool[k] - self.tool_ref[k]).norm()
    }

    /// RMS and maximum tool-tip error, and the peak torque relative to the
    /// effort limits of `chain`.
    pub fn tracking(&self, chain: &Chain) -> Tracking {
        let n = self.len().max(1) as f64;
        let mut sum = 0.0;
        let mut max = 0.0f64;
        for k in 0..self.len() {
            let e = self.tool_error(k);
            sum += e * e;
            max = max.max(e);
        }
        let mut peak = 0.0f64;
        for k in 0..self.len() {
            for (t, j) in self.tau_at(k).iter().zip(chain.joints()) {
                peak = peak.max(t.abs() / j.limits.effort);
            }
        }
        Tracking {
            rms: (sum / n).sqrt(),
            max,
            peak_effort_ratio: peak,
        }
    }
}

/// A quintic from one joint state to another over `duration`, per joint.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Blend {
    start: f64,
    duration: f64,
    coef: [[f64; 6]; MAX_DOF],
}

impl Blend {
    fn new(start: f64, duration: f64, from: &JointState, to: &JointState, dof: usize) -> Blend {
        let mut coef = [[0.0; 6]; MAX_DOF];
        let t = duration;
        for (j, c) in coef.iter_mut().enumerate().take(dof) {
            let (p0, v0, a0) = (from.q[j], from.qd[j], from.qdd[j]);
            let (p1, v1, a1) = (to.q[j], to.qd[j], to.qdd[j]);
            *c = [
                p0,
                v0,
                0.5 * a0,
                (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t * t)
                    / (2.0 * t.powi(3)),
                (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t * t)
                    / (2.0 * t.powi(4)),
                (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * t + (a1 - a0) * t * t) / (2.0 * t.powi(5)),
            ];
        }
        Blend {
            start,
            duration,
            coef,
        }
    }

    fn sample(&self, time: f64, dof: usize) -> JointState {
        let x = (time - self.start).clamp(0.0, self.duration);
        let mut out = JointState::zeros();
        for (j, c) in self.coef.iter().enumerate().take(dof) {
            out.q[j] = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * c[5]))));
            out.qd[j] =
                c[1] + x * (2.0 * c[2] + x * (3.0 * c[3] + x * (4.0 * c[4] + x * 5.0 * c[5])));
            out.qdd[j] = 2.0 * c[2] + x * (6.0 * c[3] + x * (12.0 * c[4] + x * 20.0 * c[5]));
        }
        out
    }
}

/// Executes plans with a computed-torque controller on a simulated,
/// mismatched plant (see the module documentation).
#[derive(Clone, Debug)]
pub struct Executor {
    model: Chain,
    plant: Chain,
    cfg: ExecutorConfig,
    tool: Rt,
    dt: f64,
    plan: Plan,
    plan_time: f64,
    blend: Option<Blend>,
    /// Ticks since the start; the time is `ticks * dt` (no accumulated rounding).
    ticks: usize,
    /// The plan time at tick `plan_tick`, when the current plan was joined.
    plan_time0: f64,
    plan_tick: usize,
    time: f64,
    q: JointVector,
    qd: JointVector,
    trace: Trace,
}

impl Executor {
    /// Start executing `plan` on `model` (the controller's model; the plant is
    /// derived from it by `cfg`), at rest at the plan's first waypoint.
    /// `tool` is the tool frame in the tip frame whose origin is recorded.
    pub fn new(
        model: &Chain,
        plan: Plan,
        tool: Isometry3<f64>,
        cfg: ExecutorConfig,
    ) -> Result<Executor> {
        cfg.validate()?;
        Self::check_plan(model, &plan)?;
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..model.dof()].copy_from_slice(plan.waypoint(0));
        let expected_ticks = (plan.duration() * cfg.rate_hz).ceil() as usize + 1;
        let n = model.dof();
        let trace = Trace {
            dof: n,
            t: Vec::with_capacity(expected_ticks),
            q: Vec::with_capacity(expected_ticks * n),
            qd: Vec::with_capacity(expected_ticks * n),
            q_ref: Vec::with_capacity(expected_ticks * n),
            tau: Vec::with_capacity(expected_ticks * n),
            tool: Vec::with_capacity(expected_ticks),
            tool_ref: Vec::with_capacity(expected_ticks),
        };
        Ok(Executor {
            plant: model.with_inertia_scale(cfg.plant_mass_scale),
            model: model.clone(),
            dt: 1.0 / cfg.rate_hz,
            cfg,
            tool: Rt::from_iso(&tool),
            plan,
            plan_time: 0.0,
            blend: None,
            ticks: 0,
            plan_time0: 0.0,
            plan_tick: 0,
            time: 0.0,
            q,
            qd: JointVector::zeros(),
            trace,
        })
    }

    fn check_plan(model: &Chain, plan: &Plan) -> Result<()> {
        if plan.dof() != model.dof() {
            return Err(Error::invalid(
                "plan",
                format!(
                    "the plan has {} joints, the robot {}",
                    plan.dof(),
                    model.dof()
                ),
            ));
        }
        Ok(())
    }

    /// Set the plant's state (e.g. to start away from the reference).
    #[track_caller]
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.model.assert_len("q", q);
        self.model.assert_len("qd", qd);
        self.q.as_mut_slice()[..q.len()].copy_from_slice(q);
        self.qd.as_mut_slice()[..qd.len()].copy_from_slice(qd);
    }

    /// The plant's joint positions.
    pub fn q(&self) -> &[f64] {
        &self.q.as_slice()[..self.model.dof()]
    }

    /// The plant's joint velocities.
    pub fn qd(&self) -> &[f64] {
        &self.qd.as_slice()[..self.model.dof()]
    }

    /// Time since the start (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Time along the current plan (s).
    pub fn plan_time(&self) -> f64 {
        self.plan_time
    }

    /// The current plan's phase `t / D` in `[0, 1]`.
    pub fn phase(&self) -> f64 {
        (self.plan_time / self.plan.duration()).min(1.0)
    }

    /// The plan being executed.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The control period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The record so far.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// The record, consuming the executor.
    pub fn into_trace(self) -> Trace {
        self.trace
    }

    /// Whether the plan (and any blend) has finished.
    pub fn done(&self) -> bool {
        self.plan_time >= self.plan.duration() - 1e-12
            && self
                .blend
                .is_none_or(|b| self.time >= b.start + b.duration - 1e-12)
    }

    /// The reference at the current time.
    pub fn reference(&self) -> JointState {
        match &self.blend {
            Some(b) if self.time < b.start + b.duration => b.sample(self.time, self.model.dof()),
            _ => self.plan.sample(self.plan_time),
        }
    }

    /// Continue on `plan` from the current phase, blending from the current
    /// reference onto it over `blend_s` seconds (0 switches at once).
    pub fn switch_plan(&mut self, plan: Plan, blend_s: f64) -> Result<()> {
        Self::check_plan(&self.model, &plan)?;
        if !(blend_s >= 0.0 && blend_s.is_finite()) {
            return Err(Error::invalid(
                "blend",
                format!("must be >= 0 and finite, got {blend_s}"),
            ));
        }
        let from = self.reference();
        let phase = self.phase();
        self.plan = plan;
        self.plan_time = phase * self.plan.duration();
        self.plan_time0 = self.plan_time;
        self.plan_tick = self.ticks;
        self.blend = if blend_s > 0.0 {
            let to = self.plan.sample(self.plan_time + blend_s);
            Some(Blend::new(self.time, blend_s, &from, &to, self.model.dof()))
        } else {
            None
        };
        Ok(())
    }

    /// One control tick: compute the torque at the current state, record, and
    /// advance the plant by one period.
    pub fn step(&mut self) -> Result<()> {
        let r = self.reference();
        self.step_toward(&r)
    }

    /// One control tick towards a reference given by the caller instead of
    /// the plan (a streamed reference, e.g. the inverse kinematics of a
    /// teleoperation device's pose at every tick): the same computed-torque
    /// law, record and plant step as [`Executor::step`]; the plan's clock
    /// advances as usual but the plan is not read.
    pub fn step_toward(&mut self, r: &JointState) -> Result<()> {
        let n = self.model.dof();
        let q = &self.q.as_slice()[..n];
        let qd = &self.qd.as_slice()[..n];
        let m = self.model.mass_matrix(q);
        let mut h = [0.0; MAX_DOF];
        self.model.bias_forces(q, qd, &mut h[..n]);
        let mut a = JointVector::zeros();
        for i in 0..n {
            a[i] = r.qdd[i] + self.cfg.kd * (r.qd[i] - qd[i]) + self.cfg.kp * (r.q[i] - q[i]);
        }
        let ma = m * a;
        let mut tau = [0.0; MAX_DOF];
        for i in 0..n {
            tau[i] = ma[i] + h[i];
            if self.cfg.saturate_effort {
                let e = self.model.joints()[i].limits.effort;
                tau[i] = tau[i].clamp(-e, e);
            }
        }
        let tool = self.model.frames(q).tip_rt().mul(&self.tool).p;
        let tool_ref = self
            .model
            .frames(&r.q.as_slice()[..n])
            .tip_rt()
            .mul(&self.tool)
            .p;
        let tr = &mut self.trace;
        tr.t.push(self.time);
        tr.q.extend_from_slice(q);
        tr.qd.extend_from_slice(qd);
        tr.q_ref.extend_from_slice(&r.q.as_slice()[..n]);
        tr.tau.extend_from_slice(&tau[..n]);
        tr.tool.push(tool);
        tr.tool_ref.push(tool_ref);
        let (qm, qdm) = (
            &mut self.q.as_mut_slice()[..n],
            &mut self.qd.as_mut_slice()[..n],
        );
        self.cfg.integrator.step(
            &self.plant,
            self.cfg.plant_viscous_friction,
            &tau[..n],
            self.dt,
            qm,
            qdm,
        )?;
        self.ticks += 1;
        self.time = self.ticks as f64 * self.dt;
        self.plan_time = (self.plan_time0 + (self.ticks - self.plan_tick) as f64 * self.dt)
            .min(self.plan.duration());
        Ok(())
    }

    /// Step until the plan has finished; returns the trace so far.
    pub fn run_to_end(&mut self) -> Result<&Trace> {
        while !self.done() {
            self.step()?;
        }
        Ok(&self.trace)
    }

    /// Step for `seconds` more (rounded to whole ticks).
    pub fn run_for(&mut self, seconds: f64) -> Result<&Trace> {
        let ticks = (seconds / self.dt).round().max(0.0) as usize;
        for _ in 0..ticks {
            self.step()?;
        }
        Ok(&self.trace)
    }
}
