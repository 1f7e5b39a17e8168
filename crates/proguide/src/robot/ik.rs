//! Damped-least-squares inverse kinematics with joint limits, a null-space
//! posture term and warm starts along a path.
//!
//! Each iteration linearizes the task at the current configuration and takes
//! the damped least-squares step (Wampler 1986; Nakamura & Hanafusa 1986)
//!
//! `dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e + (I − J⁺ J) k_p (q_posture − q)`,  `J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹`,
//!
//! with an error-dependent damping `λ² = λ₀² + |e|²` (Sugihara 2011: large
//! steps are damped far from the target, the step becomes Gauss–Newton near
//! it), a step-length cap, a backtracking line search on the task error, and
//! the posture term only while it does not slow the task down (a step with
//! it must at least halve the task error, else it is dropped for the rest of
//! the solve: the damped projector leaks a little of it into the task), and
//! a clamping loop for joint limits: a joint whose step would leave its range
//! is moved onto the limit and removed from the next solve (its motion is
//! taken out of the task error), until no joint leaves its range.
//!
//! Two targets: a full pose (position + orientation of the tool frame), or
//! [`IkTarget::ToolDown`]: a position with the tool's z axis pointing along
//! the base's −z, free to turn about that axis. There the orientation rows
//! of the Jacobian are projected onto the plane normal to the tool axis, so
//! turning about the axis is left to the null space.

use super::chain::Chain;
use super::kinematics::{Jacobian, Rt};
use super::MAX_DOF;
use crate::error::{Error, Result};
use nalgebra::{
    Cholesky, Isometry3, Matrix3, Matrix6, Rotation3, SVector, UnitQuaternion, Vector3, Vector6,
};
use serde::{Deserialize, Serialize};

/// What the tool frame should reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkTarget {
    /// Position and full orientation of the tool frame in the base frame.
    Pose(Isometry3<f64>),
    /// Position of the tool frame's origin, with its z axis pointing down
    /// (base −z); rotation about the axis is free.
    ToolDown(Vector3<f64>),
}

impl IkTarget {
    /// The target position.
    pub fn position(&self) -> Vector3<f64> {
        match self {
            IkTarget::Pose(p) => p.translation.vector,
            IkTarget::ToolDown(p) => *p,
        }
    }
}

/// Solver settings; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IkConfig {
    /// Iteration cap per solve (default 200; a warm-started path step needs 2–5).
    pub max_iterations: usize,
    /// Converged when the position error is at most this (m; default 1e-5,
    /// i.e. 10 µm, well under the arm task's 1 mm).
    pub position_tolerance: f64,
    /// ... and the rotation error at most this (rad; default 1e-4 ≈ 0.006°,
    /// well under the arm task's 1°).
    pub rotation_tolerance: f64,
    /// Base damping `λ₀` (default 1e-3), in the units of the task error.
    pub damping: f64,
    /// Weight of the orientation error relative to position (m per rad;
    /// default 0.3, about the size of the forearm).
    pub rotation_weight: f64,
    /// Largest change of any joint per iteration (rad or m; default 0.4).
    pub max_step: f64,
    /// Gain of the null-space posture term per iteration (default 0.1; 0 disables it).
    pub posture_gain: f64,
    /// The posture the null-space term pulls towards; `None` = the middle of
    /// every joint's range (0 for unbounded joints).
    pub posture: Option<Vec<f64>>,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            max_iterations: 200,
            position_tolerance: 1e-5,
            rotation_tolerance: 1e-4,
            damping: 1e-3,
            rotation_weight: 0.3,
            max_step: 0.4,
            posture_gain: 0.1,
            posture: None,
        }
    }
}

/// The outcome of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkReport {
    /// Distance from the tool origin to the target position (m).
    pub position_error: f64,
    /// Orientation error (rad): the angle of `R_target R⁻¹` for a pose
    /// target, the angle between the tool axis and −z for [`IkTarget::ToolDown`].
    pub rotation_error: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Whether both errors are within the tolerances.
    pub converged: bool,
}

/// One solve's configuration and report.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// The joint configuration (within the limits).
    pub q: Vec<f64>,
    /// Errors and convergence.
    pub report: IkReport,
}

/// A path solved step by step, each step seeded from the previous solution.
#[derive(Clone, Debug, PartialEq)]
pub struct IkPath {
    /// One configuration per target.
    pub q: Vec<Vec<f64>>,
    /// One report per target.
    pub reports: Vec<IkReport>,
}

impl IkPath {
    /// Whether every step converged.
    pub fn all_converged(&self) -> bool {
        self.reports.iter().all(|r| r.converged)
    }

    /// The largest position error along the path (m).
    pub fn max_position_error(&self) -> f64 {
        self.reports
            .iter()
            .map(|r| r.position_error)
            .fold(0.0, f64::max)
    }

    /// The largest rotation error along the path (rad).
    pub fn max_rotation_error(&self) -> f64 {
        self.reports
            .iter()
            .map(|r| r.rotation_error)
            .fold(0.0, f64::max)
    }
}

/// An inverse-kinematics solver for one chain and tool.
#[derive(Clone, Debug)]
pub struct IkSolver {
    chain: Chain,
    tool: Rt,
    cfg: IkConfig,
    posture: [f64; MAX_DOF],
    lower: [f64; MAX_DOF],
    upper: [f64; MAX_DOF],
}

type JointVec = SVector<f64, MAX_DOF>;

/// Task error (position, weighted orientation) and its Jacobian at one configuration.
struct Linearization {
    e: Vector6<f64>,
    j: Jacobian,
    position_error: f64,
    rotation_error: f64,
}

impl IkSolver {
    /// A solver for `chain` with the tool frame `tool` (in the tip frame).
    pub fn new(chain: &Chain, tool: Isometry3<f64>, cfg: IkConfig) -> Result<IkSolver> {
        let positive = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        positive("ik.position_tolerance", cfg.position_tolerance)?;
        positive("ik.rotation_tolerance", cfg.rotation_tolerance)?;
        positive("ik.damping", cfg.damping)?;
        positive("ik.rotation_weight", cfg.rotation_weight)?;
        positive("ik.max_step", cfg.max_step)?;
        if !(cfg.posture_gain >= 0.0 && cfg.posture_gain <= 1.0) {
            return Err(Error::invalid(
                "ik.posture_gain",
                format!("must be in [0, 1], got {}", cfg.posture_gain),
            ));
        }
        if cfg.max_iterations == 0 {
            return Err(Error::invalid("ik.max_iterations", "must be at least 1"));
        }
        let n = chain.dof();
        let mut posture = [0.0; MAX_DOF];
        let mut lower = [0.0; MAX_DOF];
        let mut upper = [0.0; MAX_DOF];
        for (i, j) in chain.joints().iter().enumerate() {
            lower[i] = j.limits.lower;
            upper[i] = j.limits.upper;
            posture[i] = j.limits.middle();
        }
        if let Some(p) = &cfg.posture {
            chain.check_joint_vector("ik.posture", p)?;
            posture[..n].copy_from_slice(p);
        }
        Ok(IkSolver {
            chain: chain.clone(),
            tool: Rt::from_iso(&tool),
            cfg,
            posture,
            lower,
            upper,
        })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The tool frame in the tip frame.
    pub fn tool(&self) -> Isometry3<f64> {
        self.tool.to_iso()
    }

    /// The settings.
    pub fn config(&self) -> &IkConfig {
        &self.cfg
    }

    fn linearize(&self, q: &[f64], target: &IkTarget) -> Linearization {
        let (t, mut j) = self.chain.tool_rt_and_jacobian(q, &self.tool);
        let w = self.cfg.rotation_weight;
        let (dp, rot, rotation_error) = match target {
            IkTarget::Pose(p) => {
                let rt = p.rotation.to_rotation_matrix().into_inner();
                // The quaternion's log is accurate for tiny angles (atan2),
                // unlike the rotation matrix's (acos of the trace).
                let err = Rotation3::from_matrix_unchecked(rt * t.r.transpose());
                let v = UnitQuaternion::from_rotation_matrix(&err).scaled_axis();
                (p.translation.vector - t.p, v, v.norm())
            }
            IkTarget::ToolDown(p) => {
                let z: Vector3<f64> = t.r.column(2).into();
                let d = Vector3::new(0.0, 0.0, -1.0);
                let c = z.cross(&d);
                let s = c.norm();
                let angle = s.atan2(z.dot(&d));
                let axis = if s > 1e-12 {
                    c / s
                } else if angle > 1.0 {
                    // Pointing straight up: any axis normal to z will do.
                    let a = if z.x.abs() < 0.9 {
                        Vector3::x()
                    } else {
                        Vector3::y()
                    };
                    a.cross(&z).normalize()
                } else {
                    Vector3::zeros()
                };
                // Rotation about the tool axis does not move it: project it out.
                let proj = Matrix3::identity() - z * z.transpose();
                let jw = proj * j.fixed_view::<3, MAX_DOF>(3, 0);
                j.fixed_view_mut::<3, MAX_DOF>(3, 0).copy_from(&jw);
                (*p - t.p, axis * angle, angle)
            }
        };
        let mut e = Vector6::zeros();
        e.fixed_rows_mut::<3>(0).copy_from(&dp);
        e.fixed_rows_mut::<3>(3).copy_from(&(rot * w));
        let jw = j.fixed_view::<3, MAX_DOF>(3, 0) * w;
        j.fixed_view_mut::<3, MAX_DOF>(3, 0).copy_from(&jw);
        Linearization {
            e,
            j,
            position_error: dp.norm(),
            rotation_error,
        }
    }

    fn converged(&self, l: &Linearization) -> bool {
        l.position_error <= self.cfg.position_tolerance
            && l.rotation_error <= self.cfg.rotation_tolerance
    }

    /// The clamped damped least-squares step at one linearization.
    fn step(&self, q: &[f64], l: &Linearization, posture: bool) -> JointVec {
        let n = q.len();
        let lambda2 = self.cfg.damping * self.cfg.damping + l.e.norm_squared();
        let mut free = [true; MAX_DOF];
        let mut fixed_dq = JointVec::zeros();
        let mut dq = JointVec::zeros();
        for _pass in 0..=n {
            // Jacobian of the free joints; the residual left by the fixed ones.
            let mut j = l.j;
            for i in 0..MAX_DOF {
                if i >= n || !free[i] {
                    j.column_mut(i).fill(0.0);
                }
            }
            let e = l.e - l.j * fixed_dq;
            let a: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * lambda2;
            let Some(chol) = Cholesky::new(a) else {
                return JointVec::zeros();
            };
            dq = j.transpose() * chol.solve(&e);
            if posture && self.cfg.posture_gain > 0.0 {
                let mut z = JointVec::zeros();
                for i in 0..n {
                    if free[i] {
                        z[i] = self.cfg.posture_gain * (self.posture[i] - q[i]);
                    }
                }
                // (I - J⁺ J) z
                dq += z - j.transpose() * chol.solve(&(j * z));
            }
            // Cap the step length of the free joints.
            let mut biggest = 0.0f64;
            for i in 0..n {
                biggest = biggest.max(dq[i].abs());
            }
            if biggest > self.cfg.max_step {
                dq *= self.cfg.max_step / biggest;
            }
            // Clamp: fix joints whose step would leave their range.
            let mut changed = false;
            for i in 0..n {
                if !free[i] {
                    continue;
                }
                let target = q[i] + dq[i];
                if target < self.lower[i] || target > self.upper[i] {
                    let bound = if target < self.lower[i] {
                        self.lower[i]
                    } else {
                        self.upper[i]
                    };
                    free[i] = false;
                    fixed_dq[i] = bound - q[i];
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for i in 0..n {
            if !free[i] {
                dq[i] = fixed_dq[i];
            }
        }
        dq
    }

    fn task_norm(&self, l: &Linearization) -> f64 {
        l.e.norm()
    }

    /// Solve for `target` starting from `seed` (clamped into the limits),
    /// writing the configuration into `q` (length `dof`). No heap allocation.
    #[track_caller]
    pub fn solve_into(&self, target: &IkTarget, seed: &[f64], q: &mut [f64]) -> IkReport {
        let n = self.chain.dof();
        self.chain.assert_len("seed", seed);
        self.chain.assert_len("q", q);
        q.copy_from_slice(seed);
        self.chain.clamp_to_limits(q);
        let mut l = self.linearize(q, target);
        let mut trial = [0.0; MAX_DOF];
        let mut it = 0;
        let mut posture = self.cfg.posture_gain > 0.0;
        while it < self.cfg.max_iterations && !self.converged(&l) {
            it += 1;
            let before = self.task_norm(&l);
            let take = |dq: &JointVec, alpha: f64, trial: &mut [f64; MAX_DOF]| {
                for i in 0..n {
                    trial[i] = (q[i] + alpha * dq[i]).clamp(self.lower[i], self.upper[i]);
                }
                self.linearize(&trial[..n], target)
            };
            // With the posture term first: accept when the task error at
            // least halves (or converges). The damped projector lets a little
            // of the posture motion leak into the task, which would stall the
            // last digits, so otherwise drop the posture for this solve.
            let mut accepted = None;
            if posture {
                let lt = take(&self.step(q, &l, true), 1.0, &mut trial);
                if self.converged(&lt) || self.task_norm(&lt) <= 0.5 * before {
                    accepted = Some(lt);
                } else {
                    posture = false;
                }
            }
            if accepted.is_none() {
                // Backtracking: the first step (halving up to 6 times) that
                // does not increase the task error, else the smallest one.
                let dq = self.step(q, &l, false);
                let mut alpha = 1.0;
                for _ in 0..7 {
                    let lt = take(&dq, alpha, &mut trial);
                    if self.task_norm(&lt) <= before * (1.0 + 1e-12) || alpha < 0.02 {
                        accepted = Some(lt);
                        break;
                    }
                    alpha *= 0.5;
                }
            }
            q.copy_from_slice(&trial[..n]);
            l = accepted.expect("the last backtracking step is always taken");
        }
        IkReport {
            position_error: l.position_error,
            rotation_error: l.rotation_error,
            iterations: it,
            converged: self.converged(&l),
        }
    }

    /// Solve for `target` starting from `seed`.
    #[track_caller]
    pub fn solve(&self, target: &IkTarget, seed: &[f64]) -> IkSolution {
        let mut q = vec![0.0; self.chain.dof()];
        let report = self.solve_into(target, seed, &mut q);
        IkSolution { q, report }
    }

    /// Solve a sequence of targets, each seeded from the previous solution
    /// (the first from `seed`). Steps that do not converge are reported, not
    /// dropped; the next step starts from their best configuration.
    #[track_caller]
    pub fn solve_path(&self, targets: &[IkTarget], seed: &[f64]) -> IkPath {
        self.chain.assert_len("seed", seed);
        let n = self.chain.dof();
        let mut q = Vec::with_capacity(targets.len());
        let mut reports = Vec::with_capacity(targets.len());
        let mut prev = seed.to_vec();
        for t in targets {
            let mut out = vec![0.0; n];
            reports.push(self.solve_into(t, &prev, &mut out));
            prev.copy_from_slice(&out);
            q.push(out);
        }
        IkPath { q, reports }
    }

    /// Tool-down targets along a planar path at height `z` (the arm task's
    /// Cartesian `(x, y)` paths), solved with warm starts from `seed`.
    #[track_caller]
    pub fn solve_tool_down_path(&self, xy: &[[f64; 2]], z: f64, seed: &[f64]) -> IkPath {
        let targets: Vec<IkTarget> = xy
            .iter()
            .map(|p| IkTarget::ToolDown(Vector3::new(p[0], p[1], z)))
            .collect();
        self.solve_path(&targets, seed)
    }
}
