//! Rigid-body dynamics after Featherstone, *Rigid Body Dynamics Algorithms*
//! (2008): the recursive Newton–Euler algorithm (RNEA, §5.3) for inverse
//! dynamics, the composite-rigid-body algorithm (CRBA, §6.2) for the joint-space
//! mass matrix, and forward dynamics `qdd = M⁻¹ (tau − h)` by Cholesky.
//!
//! Spatial quantities are kept as pairs of 3-vectors in each body's own frame:
//! motion `(ω, v)` (angular first, `v` the velocity of the body frame's
//! origin) and force `(n, f)` (moment about the origin, then force). A body's
//! spatial inertia is `(m, h = m c, I_o)` with `I_o` the rotational inertia
//! about the frame origin; then `I (ω, v) = (I_o ω + h × v, m v + ω × h)`.
//! Gravity enters as a base acceleration `−g` (Featherstone's trick). URDF
//! damping and friction are not modelled; every buffer lives on the stack.

use super::chain::{Chain, JointData};
use super::kinematics::{local_transform, Rt};
use super::MAX_DOF;
use crate::error::{Error, Result};
use nalgebra::{Cholesky, Matrix3, SMatrix, SVector, Vector3};

/// The joint-space mass matrix, padded to [`MAX_DOF`]: the top-left
/// `dof x dof` block is `M(q)`, the rest of the diagonal is 1 and the rest
/// zero (so the padded matrix stays positive definite).
pub type MassMatrix = SMatrix<f64, MAX_DOF, MAX_DOF>;

/// A joint-space vector padded to [`MAX_DOF`] (entries past `dof` are zero).
pub type JointVector = SVector<f64, MAX_DOF>;

/// Copy a slice into a padded joint vector.
pub fn joint_vector(v: &[f64]) -> JointVector {
    let mut out = JointVector::zeros();
    out.as_mut_slice()[..v.len()].copy_from_slice(v);
    out
}

#[inline]
fn inertia_times(
    d: &JointData,
    w: &Vector3<f64>,
    v: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    (d.io * w + d.h.cross(v), v * d.mass + w.cross(&d.h))
}

/// A composite spatial inertia `(m, h, I_o)` in one body frame.
#[derive(Clone, Copy)]
struct Composite {
    m: f64,
    h: Vector3<f64>,
    io: Matrix3<f64>,
}

impl Composite {
    /// Express in the parent frame, given the child's pose `(r, p)` in it.
    #[inline]
    fn in_parent(self, x: &Rt) -> Composite {
        let rh = x.r * self.h;
        let p = x.p;
        let pp = p.norm_squared();
        let io = x.r * self.io * x.r.transpose()
            + (Matrix3::identity() * pp - p * p.transpose()) * self.m
            + Matrix3::identity() * (2.0 * rh.dot(&p))
            - rh * p.transpose()
            - p * rh.transpose();
        Composite {
            m: self.m,
            h: rh + p * self.m,
            io,
        }
    }

    /// The spatial force `I S` for joint motion subspace `S`.
    #[inline]
    fn times_subspace(&self, axis: &Vector3<f64>, prismatic: bool) -> (Vector3<f64>, Vector3<f64>) {
        if prismatic {
            (self.h.cross(axis), axis * self.m)
        } else {
            (self.io * axis, axis.cross(&self.h))
        }
    }
}

/// `S^T f` for joint `d`.
#[inline]
fn project(d: &JointData, n: &Vector3<f64>, f: &Vector3<f64>) -> f64 {
    if d.prismatic {
        d.axis.dot(f)
    } else {
        d.axis.dot(n)
    }
}

/// Transform a spatial force from a child frame to its parent.
#[inline]
fn force_to_parent(x: &Rt, n: &Vector3<f64>, f: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let fp = x.r * f;
    (x.r * n + x.p.cross(&fp), fp)
}

impl Chain {
    fn local_transforms(&self, q: &[f64]) -> [Rt; MAX_DOF] {
        let mut xs = [Rt::IDENTITY; MAX_DOF];
        for i in 0..q.len() {
            xs[i] = local_transform(&self.data[i], q[i]);
        }
        xs
    }

    /// Inverse dynamics by RNEA: the joint torques (forces for prismatic
    /// joints) `tau = M(q) qdd + h(q, qd)` that produce `qdd` at `(q, qd)`
    /// under [`Chain::gravity`]. Writes `tau` (all slices of length `dof`).
    #[track_caller]
    pub fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) {
        self.assert_len("q", q);
        self.assert_len("qd", qd);
        self.assert_len("qdd", qdd);
        self.assert_len("tau", tau);
        self.rnea_impl(q, qd, Some(qdd), tau);
    }

    /// Bias forces `h(q, qd)`: Coriolis, centrifugal and gravity torques (RNEA with `qdd = 0`).
    #[track_caller]
    pub fn bias_forces(&self, q: &[f64], qd: &[f64], h: &mut [f64]) {
        self.assert_len("q", q);
        self.assert_len("qd", qd);
        self.assert_len("h", h);
        self.rnea_impl(q, qd, None, h);
    }

    /// Gravity torques `g(q)` (RNEA with `qd = qdd = 0`).
    #[track_caller]
    pub fn gravity_torques(&self, q: &[f64], g: &mut [f64]) {
        self.assert_len("q", q);
        self.assert_len("g", g);
        let zero = [0.0; MAX_DOF];
        self.rnea_impl(q, &zero[..q.len()], None, g);
    }

    fn rnea_impl(&self, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, tau: &mut [f64]) {
        let n = q.len();
        let xs = self.local_transforms(q);
        let mut fw = [Vector3::zeros(); MAX_DOF];
        let mut ff = [Vector3::zeros(); MAX_DOF];
        let (mut w, mut v) = (Vector3::zeros(), Vector3::zeros());
        let (mut aw, mut av) = (Vector3::zeros(), -self.gravity);
        for i in 0..n {
            let d = &self.data[i];
            let x = &xs[i];
            let rt = x.r.transpose();
            // Motion transform parent -> child: (w, v) -> (R^T w, R^T (v + w x p)).
            let wi = rt * w;
            let vi = rt * (v + w.cross(&x.p));
            let awi = rt * aw;
            let avi = rt * (av + aw.cross(&x.p));
            let (sw, sv) = if d.prismatic {
                (Vector3::zeros(), d.axis)
            } else {
                (d.axis, Vector3::zeros())
            };
            let wi = wi + sw * qd[i];
            let vi = vi + sv * qd[i];
            let qddi = qdd.map_or(0.0, |a| a[i]);
            // a_i = X a_parent + S qdd + v_i x (S qd)
            let awi = awi + sw * qddi + wi.cross(&sw) * qd[i];
            let avi = avi + sv * qddi + (wi.cross(&sv) + vi.cross(&sw)) * qd[i];
            // f_i = I a_i + v_i x* (I v_i)
            let (n_a, f_a) = inertia_times(d, &awi, &avi);
            let (n_v, f_v) = inertia_times(d, &wi, &vi);
            fw[i] = n_a + wi.cross(&n_v) + vi.cross(&f_v);
            ff[i] = f_a + wi.cross(&f_v);
            w = wi;
            v = vi;
            aw = awi;
            av = avi;
        }
        for i in (0..n).rev() {
            tau[i] = project(&self.data[i], &fw[i], &ff[i]);
            if i > 0 {
                let (np, fp) = force_to_parent(&xs[i], &fw[i], &ff[i]);
                fw[i - 1] += np;
                ff[i - 1] += fp;
            }
        }
    }

    /// The joint-space mass matrix `M(q)` by CRBA (see [`MassMatrix`] for the padding).
    #[track_caller]
    pub fn mass_matrix(&self, q: &[f64]) -> MassMatrix {
        self.assert_len("q", q);
        let n = q.len();
        let xs = self.local_transforms(q);
        let mut ic = [Composite {
            m: 0.0,
            h: Vector3::zeros(),
            io: Matrix3::zeros(),
        }; MAX_DOF];
        for (c, d) in ic.iter_mut().zip(&self.data).take(n) {
            *c = Composite {
                m: d.mass,
                h: d.h,
                io: d.io,
            };
        }
        for i in (1..n).rev() {
            let c = ic[i].in_parent(&xs[i]);
            ic[i - 1].m += c.m;
            ic[i - 1].h += c.h;
            ic[i - 1].io += c.io;
        }
        let mut m = MassMatrix::identity();
        for i in 0..n {
            let d = &self.data[i];
            let (mut fn_, mut ff) = ic[i].times_subspace(&d.axis, d.prismatic);
            m[(i, i)] = project(d, &fn_, &ff);
            let mut j = i;
            while j > 0 {
                (fn_, ff) = force_to_parent(&xs[j], &fn_, &ff);
                j -= 1;
                let v = project(&self.data[j], &fn_, &ff);
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m
    }

    /// Forward dynamics: the accelerations `qdd = M(q)⁻¹ (tau − h(q, qd))`
    /// (Cholesky of the CRBA mass matrix). Errors if `M` is not positive
    /// definite (a massless body at the end of the chain, say).
    #[track_caller]
    pub fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) -> Result<()> {
        self.assert_len("tau", tau);
        self.assert_len("qdd", qdd);
        let m = self.mass_matrix(q);
        let mut h = [0.0; MAX_DOF];
        self.bias_forces(q, qd, &mut h[..q.len()]);
        let mut rhs = JointVector::zeros();
        for i in 0..q.len() {
            rhs[i] = tau[i] - h[i];
        }
        let chol = Cholesky::new(m).ok_or_else(|| {
            Error::not_positive_definite(format!("{}: the mass matrix", self.name()))
        })?;
        let a = chol.solve(&rhs);
        qdd.copy_from_slice(&a.as_slice()[..q.len()]);
        Ok(())
    }

    /// Kinetic energy `½ qdᵀ M(q) qd` (J).
    #[track_caller]
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        self.assert_len("qd", qd);
        let m = self.mass_matrix(q);
        let v = joint_vector(qd);
        0.5 * v.dot(&(m * v))
    }

    /// Potential energy `−Σ m_i gᵀ c_i` of the moving bodies (J; zero at the base origin).
    #[track_caller]
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let f = self.frames(q);
        let mut first_moment = Vector3::zeros();
        for i in 0..q.len() {
            let d = &self.data[i];
            let pose = f.body_rt(i);
            first_moment += pose.r * d.h + pose.p * d.mass;
        }
        -self.gravity.dot(&first_moment)
    }

    /// Total mass of the moving bodies (kg).
    pub fn moving_mass(&self) -> f64 {
        self.data[..self.dof()].iter().map(|d| d.mass).sum()
    }
}
