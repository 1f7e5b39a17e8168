//! The virtual guide's force law (paper §1, §5.1 and §5.4: force feedback
//! that pulls the operator to the mean trajectory "inversely proportional to
//! the standard deviation" and "allowed for free movement back and forth along
//! the mean trajectory").
//!
//! # Force law
//! Given the device position `x` (and orientation `q`, velocity `v`, angular
//! velocity `omega`, all optional except `x`):
//! 1. **Phase.** `z*` is the phase of the point of the mean curve `mu(z)`
//!    closest to `x`, searched only in the window `[z_prev - w, z_prev + w]`
//!    (`w` = [`GuideConfig::window`], default 0.1) around the previous
//!    phase, over the whole curve when there is none. The search scans a grid
//!    of phases, then refines on the two neighbouring segments of the cubic
//!    Hermite interpolant of the mean (exact mean and basis derivative at the
//!    grid nodes, so the curve is accurate to `O(h^4)`), by Newton steps on
//!    `|x - mu(z)|^2`. A self-crossing path is therefore never left for its
//!    other branch while the operator moves continuously. The phase moves by
//!    at most `w` per call: after a jump of the device (re-grip, dropped
//!    samples) it catches up over a few calls, or the caller passes no
//!    previous phase to search the whole curve again.
//! 2. **Across the mean only.** With the unit tangent `t` of the mean at
//!    `z*` and the error `e = x - mu(z*)`, only the component of `e` normal
//!    to `t` is pulled back: moving along the mean costs nothing (to first
//!    order: a displacement along the tangent moves `z*`, and on a curved mean
//!    leaves a second-order residual).
//! 3. **Stiffness inversely proportional to the standard deviation.** The
//!    position covariance `Sigma_p(z*)` (the `p x p` block of the trajectory
//!    covariance at `z*`, linearly interpolated between grid nodes) is
//!    projected on the plane normal to `t` and eigendecomposed; along each
//!    eigenvector `n_i` with standard deviation `sigma_i`,
//!    `k_i = clamp(k_ref * sigma_ref / max(sigma_i, sigma_floor), k_min, k_max)`.
//!    Scaling the covariance by 4 doubles every `sigma_i` and halves every
//!    `k_i` (away from the clamps).
//! 4. `F = -sum_i k_i (n_i . e) n_i - D v_perp` (`v_perp` = the velocity
//!    without its tangent component), then `|F|` is saturated at `f_max` (the
//!    vector is scaled, its direction kept).
//! 5. **Orientation (6-D guides).** The mean orientation at `z*` is
//!    `q_mu = q_ref exp(r_mu(z*))` ([`crate::pose`]). The error is the
//!    body-frame rotation `e_b = log(q_mu^-1 q)`; the orientation covariance
//!    block `Sigma_r(z*)` (rotation-vector coordinates) is mapped to that
//!    body frame with the SO(3) right Jacobian, `J_r(r_mu) Sigma_r J_r^T`,
//!    and eigendecomposed (full 3 x 3: the phase is set by the position, so
//!    there is no free direction in orientation); `kr_i` follows the same law
//!    with the rotational parameters, `tau_b = -sum_i kr_i (m_i . e_b) m_i`,
//!    expressed in the world frame `tau = R(q_mu) tau_b`, minus
//!    `D_r omega`, saturated at `tau_max`.
//!
//! # Defaults (SI units: metres, radians, newtons)
//! `k_ref = 500 N/m` at `sigma_ref = 0.01 m`, clamped to `[10, 2000] N/m`,
//! `sigma_floor = 1e-6 m`, damping `D = 5 N s/m`, `f_max = 10 N`;
//! rotation `kr_ref = 1 N m/rad` at `sigma_r_ref = 0.1 rad`, clamped to
//! `[0.05, 5] N m/rad`, `sigma_r_floor = 1e-6 rad`, `D_r = 0.05 N m s/rad`,
//! `tau_max = 1 N m`; window `0.1` in phase; grid `max(1001, 4 (T - 1) + 1)`
//! phases. The values suit a desktop haptic device (the paper's Haption
//! Virtuose 6D renders about 10 N continuously); data in other units need
//! other values, in particular `sigma_ref`.
//!
//! # Cost
//! Everything that depends only on the distribution (mean, derivative,
//! covariance blocks, fallback tangents on the grid) is computed once in
//! [`Guide::new`]; [`Guide::eval`] allocates nothing and scans at most
//! `2 w (G - 1) + 1` grid nodes (201 by default; with
//! [`GuideConfig::reacquire`] on, a device that far from the mean also scans
//! the whole grid once). Measured in `benches/guide.rs`.

// Small fixed-size index arithmetic reads best as index loops.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::pose::{self, PoseFrame, Quat};
use crate::promp::ProMp;
use nalgebra::{Matrix3, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Settings of a [`Guide`]; see the module docs for the law and the units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GuideConfig {
    /// Stiffness across the mean where the standard deviation is `sigma_ref`.
    pub k_ref: f64,
    /// Standard deviation at which the stiffness is `k_ref` (position units).
    pub sigma_ref: f64,
    /// Stiffness floor (force per position unit, `>= 0`).
    pub k_min: f64,
    /// Stiffness ceiling (`>= k_min`).
    pub k_max: f64,
    /// Floor on a standard deviation before dividing by it (`> 0`).
    pub sigma_floor: f64,
    /// Damping of the velocity across the mean (`>= 0`; force per velocity).
    pub damping: f64,
    /// Saturation of the force magnitude (`> 0`).
    pub f_max: f64,
    /// Rotational stiffness where the orientation standard deviation is `sigma_r_ref`.
    pub kr_ref: f64,
    /// Orientation standard deviation (radians) at which the stiffness is `kr_ref`.
    pub sigma_r_ref: f64,
    /// Rotational stiffness floor (`>= 0`).
    pub kr_min: f64,
    /// Rotational stiffness ceiling (`>= kr_min`).
    pub kr_max: f64,
    /// Floor on an orientation standard deviation (`> 0`, radians).
    pub sigma_r_floor: f64,
    /// Damping of the angular velocity (`>= 0`).
    pub damping_r: f64,
    /// Saturation of the torque magnitude (`> 0`).
    pub tau_max: f64,
    /// Half-width of the phase search window around the previous phase (`(0, 1]`).
    pub window: f64,
    /// Number of grid phases (`0` = `max(1001, 4 (T - 1) + 1)`; otherwise `>= 2`).
    pub grid: usize,
    /// Re-acquisition distance (`>= 0`, position units; `0` = off): when the
    /// device is farther than this from the closest point in the window and
    /// a point on the whole mean is less than half as far, the phase jumps
    /// there. Lets an operator who has cut across a loop of the mean pick
    /// it up ahead instead of being held at the loop; on the mean (distance
    /// below this) the phase never jumps, so a self-crossing path is still
    /// followed through its crossing.
    pub reacquire: f64,
}

impl Default for GuideConfig {
    fn default() -> Self {
        GuideConfig {
            k_ref: 500.0,
            sigma_ref: 0.01,
            k_min: 10.0,
            k_max: 2000.0,
            sigma_floor: 1e-6,
            damping: 5.0,
            f_max: 10.0,
            kr_ref: 1.0,
            sigma_r_ref: 0.1,
            kr_min: 0.05,
            kr_max: 5.0,
            sigma_r_floor: 1e-6,
            damping_r: 0.05,
            tau_max: 1.0,
            window: 0.1,
            grid: 0,
            reacquire: 0.0,
        }
    }
}

impl GuideConfig {
    /// Check every parameter (finite, signs, `min <= max`, window in `(0, 1]`).
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("k_ref", self.k_ref),
            ("sigma_ref", self.sigma_ref),
            ("sigma_floor", self.sigma_floor),
            ("f_max", self.f_max),
            ("kr_ref", self.kr_ref),
            ("sigma_r_ref", self.sigma_r_ref),
            ("sigma_r_floor", self.sigma_r_floor),
            ("tau_max", self.tau_max),
            ("window", self.window),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a positive finite number, got {v}"),
                ));
            }
        }
        let nonneg = [
            ("k_min", self.k_min),
            ("k_max", self.k_max),
            ("damping", self.damping),
            ("kr_min", self.kr_min),
            ("kr_max", self.kr_max),
            ("damping_r", self.damping_r),
            ("reacquire", self.reacquire),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a finite number >= 0, got {v}"),
                ));
            }
        }
        if self.k_min > self.k_max {
            return Err(Error::invalid(
                "k_min",
                format!("{} is above k_max {}", self.k_min, self.k_max),
            ));
        }
        if self.kr_min > self.kr_max {
            return Err(Error::invalid(
                "kr_min",
                format!("{} is above kr_max {}", self.kr_min, self.kr_max),
            ));
        }
        if self.window > 1.0 {
            return Err(Error::invalid(
                "window",
                format!(
                    "must be at most 1 (the whole phase range), got {}",
                    self.window
                ),
            ));
        }
        if self.grid == 1 {
            return Err(Error::invalid(
                "grid",
                "need at least 2 grid phases (or 0 for the default)",
            ));
        }
        Ok(())
    }

    /// Position stiffness for a standard deviation `sigma`.
    pub fn stiffness(&self, sigma: f64) -> f64 {
        (self.k_ref * self.sigma_ref / sigma.max(self.sigma_floor)).clamp(self.k_min, self.k_max)
    }

    /// Rotational stiffness for an orientation standard deviation `sigma`.
    pub fn rot_stiffness(&self, sigma: f64) -> f64 {
        (self.kr_ref * self.sigma_r_ref / sigma.max(self.sigma_r_floor))
            .clamp(self.kr_min, self.kr_max)
    }
}

/// One device sample. Arrays are fixed-size so that an evaluation never
/// allocates: a 2-D guide reads `position[0..2]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GuideInput {
    /// Device position (a 2-D guide ignores `z`).
    pub position: [f64; 3],
    /// Device orientation `(w, x, y, z)`, needed by a 6-D guide, ignored by
    /// position-only ones. Normalized before use.
    pub orientation: Option<[f64; 4]>,
    /// Device velocity, for damping across the mean (none: no damping).
    pub velocity: Option<[f64; 3]>,
    /// Device angular velocity (world frame, rad/s), for rotational damping.
    pub angular_velocity: Option<[f64; 3]>,
    /// Phase found at the previous sample: the search stays within
    /// [`GuideConfig::window`] of it. None: search the whole curve.
    pub prev_phase: Option<f64>,
}

impl GuideInput {
    /// An input from a position of 2 or 3 values (`z = 0` for 2 values).
    pub fn at(position: &[f64]) -> Result<GuideInput> {
        let mut p = [0.0; 3];
        match position.len() {
            2 | 3 => p[..position.len()].copy_from_slice(position),
            n => {
                return Err(Error::invalid(
                    "position",
                    format!("expected 2 or 3 coordinates, got {n}"),
                ))
            }
        }
        Ok(GuideInput {
            position: p,
            ..GuideInput::default()
        })
    }

    /// With the previous phase.
    pub fn with_prev_phase(mut self, z: Option<f64>) -> Self {
        self.prev_phase = z;
        self
    }

    /// With an orientation `(w, x, y, z)`.
    pub fn with_orientation(mut self, q: [f64; 4]) -> Self {
        self.orientation = Some(q);
        self
    }

    /// With a velocity.
    pub fn with_velocity(mut self, v: [f64; 3]) -> Self {
        self.velocity = Some(v);
        self
    }
}

/// The result of [`Guide::eval`]. Fixed-size arrays; the accessor methods
/// return the meaningful parts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GuideOutput {
    /// Force on the device; the first [`Guide::positions`] entries are used.
    pub force: [f64; 3],
    /// Torque on the device (world frame); zero for a position-only guide.
    pub torque: [f64; 3],
    /// Phase `z*` of the closest point of the mean (pass it back as
    /// [`GuideInput::prev_phase`]).
    pub phase: f64,
    /// Eigen-stiffnesses across the mean, ascending (the first is the
    /// smallest): `stiffness[i]` acts along `directions[i]`, the principal
    /// directions of the position covariance projected on the plane normal to
    /// the mean's tangent at `z*`. `p - 1` of them are used (1 for a 2-D
    /// guide, 2 for 3-D and 6-D); `p` when the mean does not move at all
    /// (no tangent: a plain spring in every direction).
    pub stiffness: [f64; 3],
    /// Unit directions of [`GuideOutput::stiffness`] (position space).
    pub directions: [[f64; 3]; 3],
    /// How many entries of `stiffness` / `directions` are used.
    pub n_stiffness: usize,
    /// The smallest stiffness across the mean (`stiffness[0]`).
    pub min_stiffness: f64,
    /// The stiffness matrix `K = sum_i k_i n_i n_i^T` (row-major, `p x p` used):
    /// its diagonal is the stiffness along each position DoF, zero along the
    /// tangent.
    pub stiffness_matrix: [[f64; 3]; 3],
    /// Rotational eigen-stiffnesses, ascending (6-D guides; zero otherwise).
    pub rot_stiffness: [f64; 3],
    /// Unit tangent of the mean at `z*` (zero when the mean does not move).
    pub tangent: [f64; 3],
    /// Mean position at `z*`.
    pub mean: [f64; 3],
    /// Distance from the mean across the tangent, `|e_perp|`.
    pub distance: f64,
    /// Orientation error angle (radians) to the mean orientation at `z*` (6-D).
    pub angle: f64,
    /// True when the force or the torque was saturated.
    pub saturated: bool,
    /// Number of position DoFs `p` of the guide.
    pub positions: usize,
    /// True for a 6-D guide.
    pub orientation: bool,
}

impl GuideOutput {
    /// The force (`p` values).
    pub fn force(&self) -> &[f64] {
        &self.force[..self.positions]
    }

    /// The torque (3 values for a 6-D guide, none otherwise).
    pub fn torque(&self) -> &[f64] {
        if self.orientation {
            &self.torque
        } else {
            &[]
        }
    }

    /// The eigen-stiffnesses across the mean (ascending).
    pub fn stiffness(&self) -> &[f64] {
        &self.stiffness[..self.n_stiffness]
    }
}

/// Per-grid-node data of a guide.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    /// Mean and its phase derivative, position DoFs.
    m: [f64; 3],
    dm: [f64; 3],
    /// Position covariance (symmetric 3 x 3, row-major).
    sp: [f64; 9],
    /// Fallback unit tangent (nearest node with a moving mean).
    t: [f64; 3],
    /// Rotation-vector mean and derivative (6-D).
    r: [f64; 3],
    dr: [f64; 3],
    /// Body-frame orientation covariance at the mean (6-D).
    sb: [f64; 9],
}

/// A virtual guide built from a ProMP (2-D, 3-D, or 6-D pose ProMP with the
/// positions in DoFs `0..p` and, for 6-D, the rotation vector relative to
/// `q_ref` in DoFs 3..6; see [`crate::pose`]). Immutable after construction
/// and `Sync`: one guide can serve several devices, each passing its own
/// previous phase.
#[derive(Debug, Clone)]
pub struct Guide {
    config: GuideConfig,
    p: usize,
    orient: bool,
    frame: PoseFrame,
    nodes: Vec<Node>,
    /// Positions of the nodes, contiguous for the window scan.
    pts: Vec<[f64; 3]>,
    /// Grid spacing in phase.
    h: f64,
    /// Speed `|d mu / dz|` below which the tangent is undefined.
    speed_eps: f64,
    /// False when the mean does not move anywhere (no tangent at all).
    has_tangent: bool,
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm3(a: &[f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

fn sub3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale3(a: &[f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn cross3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a^T S b` for a row-major symmetric 3 x 3.
fn quad(s: &[f64; 9], a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let mut acc = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            acc += a[i] * s[i * 3 + j] * b[j];
        }
    }
    acc
}

/// Cubic Hermite basis at `s` and its derivative (per unit `s`).
#[inline]
fn hermite(s: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let s2 = s * s;
    let s3 = s2 * s;
    (
        [
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        ],
        [
            6.0 * s2 - 6.0 * s,
            3.0 * s2 - 4.0 * s + 1.0,
            -6.0 * s2 + 6.0 * s,
            3.0 * s2 - 2.0 * s,
        ],
        [
            12.0 * s - 6.0,
            6.0 * s - 4.0,
            -12.0 * s + 6.0,
            6.0 * s - 2.0,
        ],
    )
}

/// Principal directions of `sp` restricted to the plane spanned by the
/// orthonormal `n1`, `n2` (closed-form 2 x 2 symmetric eigendecomposition),
/// with their stiffnesses; the larger variance (smaller stiffness) first.
fn eig2(
    sp: &[f64; 9],
    n1: &[f64; 3],
    n2: &[f64; 3],
    cfg: &GuideConfig,
    dirs: &mut [[f64; 3]; 3],
    ks: &mut [f64; 3],
) {
    let a11 = quad(sp, n1, n1);
    let a22 = quad(sp, n2, n2);
    let a12 = quad(sp, n1, n2);
    let mid = 0.5 * (a11 + a22);
    let rad = (0.25 * (a11 - a22) * (a11 - a22) + a12 * a12).sqrt();
    let phi = 0.5 * (2.0 * a12).atan2(a11 - a22);
    let (cs, sn) = (phi.cos(), phi.sin());
    for k in 0..3 {
        dirs[0][k] = cs * n1[k] + sn * n2[k];
        dirs[1][k] = -sn * n1[k] + cs * n2[k];
    }
    ks[0] = cfg.stiffness((mid + rad).max(0.0).sqrt());
    ks[1] = cfg.stiffness((mid - rad).max(0.0).sqrt());
}

impl Guide {
    /// Build a guide. `frame` gives the reference orientation of a 6-D pose
    /// ProMP (`None` = identity); it is ignored for 2-D and 3-D ProMPs.
    /// Errors: a ProMP with other than 2, 3 or 6 DoFs, an invalid ProMP or
    /// configuration, a covariance with a clearly negative variance.
    pub fn new(promp: &ProMp, frame: Option<PoseFrame>, config: &GuideConfig) -> Result<Guide> {
        config.validate()?;
        promp.validate()?;
        let (p, orient) = match promp.dofs {
            2 => (2, false),
            3 => (3, false),
            6 => (3, true),
            d => {
                return Err(Error::invalid(
                    "dofs",
                    format!(
                        "a guide needs a 2-D, 3-D or 6-D pose ProMP (x, y, z, rx, ry, rz), got {d} DoFs"
                    ),
                ))
            }
        };
        let g = if config.grid == 0 {
            (4 * (promp.steps - 1) + 1).max(1001)
        } else {
            config.grid
        };
        let n = promp.basis.n;
        let dofs = promp.dofs;
        let w = promp.num_weights();
        let cov = promp.weights.full_cov();
        let mean = &promp.weights.mean;
        let h = 1.0 / (g - 1) as f64;
        let frame = frame.unwrap_or_default();
        let mut nodes = vec![Node::default(); g];
        let mut phi = vec![0.0; n];
        let mut max_var = 0.0f64;
        for (j, node) in nodes.iter_mut().enumerate() {
            let z = j as f64 * h;
            promp.basis.activations_into(z, &mut phi);
            let dphi = promp.basis.derivatives(z);
            let mut mu = [0.0; 6];
            let mut dmu = [0.0; 6];
            for d in 0..dofs {
                for i in 0..n {
                    mu[d] += phi[i] * mean[d * n + i];
                    dmu[d] += dphi[i] * mean[d * n + i];
                }
            }
            // Trajectory covariance block between DoFs a and b at z.
            let block = |a: usize, b: usize| -> f64 {
                let mut s = 0.0;
                for i in 0..n {
                    let row = &cov[(a * n + i) * w + b * n..(a * n + i) * w + b * n + n];
                    let mut t = 0.0;
                    for k in 0..n {
                        t += row[k] * phi[k];
                    }
                    s += phi[i] * t;
                }
                s
            };
            for a in 0..p {
                node.m[a] = mu[a];
                node.dm[a] = dmu[a];
                for b in a..p {
                    let v = block(a, b);
                    node.sp[a * 3 + b] = v;
                    node.sp[b * 3 + a] = v;
                }
                max_var = max_var.max(node.sp[a * 3 + a]);
            }
            if orient {
                let mut sr = Matrix3::zeros();
                for a in 0..3 {
                    node.r[a] = mu[3 + a];
                    node.dr[a] = dmu[3 + a];
                    for b in a..3 {
                        let v = block(3 + a, 3 + b);
                        sr[(a, b)] = v;
                        sr[(b, a)] = v;
                    }
                }
                let jr = pose::right_jacobian(&Vector3::from(node.r));
                let sb = jr * sr * jr.transpose();
                for a in 0..3 {
                    for b in 0..3 {
                        node.sb[a * 3 + b] = 0.5 * (sb[(a, b)] + sb[(b, a)]);
                    }
                }
            }
        }
        // A clearly negative variance means the covariance is not PSD.
        for (j, node) in nodes.iter().enumerate() {
            for a in 0..p {
                if node.sp[a * 3 + a] < -1e-9 * max_var.max(1e-300) {
                    return Err(Error::invalid(
                        "cov",
                        format!(
                            "the trajectory variance of DoF {a} at phase {} is negative ({}); the covariance is not positive semi-definite",
                            j as f64 * h,
                            node.sp[a * 3 + a]
                        ),
                    ));
                }
            }
        }
        let max_speed = nodes.iter().map(|nd| norm3(&nd.dm)).fold(0.0, f64::max);
        let extent = nodes.iter().map(|nd| norm3(&nd.m)).fold(0.0, f64::max);
        let speed_eps = (1e-9 * max_speed)
            .max(1e-12 * extent)
            .max(f64::MIN_POSITIVE);
        // A mean whose whole path is shorter than 1e-6 of its scale does not
        // move (constant demonstrations fit with the ridge term drift by
        // about that much): no tangent anywhere, a spring in every direction.
        let path: f64 = nodes
            .windows(2)
            .map(|w| norm3(&sub3(&w[1].m, &w[0].m)))
            .sum();
        let scale = extent.max(max_var.max(0.0).sqrt()).max(f64::MIN_POSITIVE);
        let has_tangent = max_speed > speed_eps && path > 1e-6 * scale;
        // Fallback tangents: the node's own where the mean moves, else the
        // nearest moving node's.
        let own: Vec<bool> = nodes.iter().map(|nd| norm3(&nd.dm) > speed_eps).collect();
        let mut prev_own = vec![usize::MAX; g];
        let mut last = usize::MAX;
        for j in 0..g {
            if own[j] {
                last = j;
            }
            prev_own[j] = last;
        }
        let mut next = usize::MAX;
        for j in (0..g).rev() {
            if own[j] {
                next = j;
            }
            let src = match (prev_own[j], next) {
                (usize::MAX, usize::MAX) => None,
                (a, usize::MAX) => Some(a),
                (usize::MAX, b) => Some(b),
                (a, b) => Some(if j - a <= b - j { a } else { b }),
            };
            if let Some(i) = src {
                let dm = nodes[i].dm;
                nodes[j].t = scale3(&dm, 1.0 / norm3(&dm));
            }
        }
        let pts = nodes.iter().map(|nd| nd.m).collect();
        Ok(Guide {
            config: *config,
            p,
            orient,
            frame,
            nodes,
            pts,
            h,
            speed_eps,
            has_tangent,
        })
    }

    /// Number of position DoFs `p` (2 or 3).
    pub fn positions(&self) -> usize {
        self.p
    }

    /// True for a 6-D pose guide (it also returns a torque).
    pub fn has_orientation(&self) -> bool {
        self.orient
    }

    /// The settings.
    pub fn config(&self) -> &GuideConfig {
        &self.config
    }

    /// The reference orientation of a 6-D guide (identity otherwise).
    pub fn frame(&self) -> &PoseFrame {
        &self.frame
    }

    /// Number of grid phases.
    pub fn grid_len(&self) -> usize {
        self.nodes.len()
    }

    /// Segment index and local coordinate `s in [0, 1]` of phase `z`.
    fn locate(&self, z: f64) -> (usize, f64) {
        let g = self.nodes.len();
        let u = (z.clamp(0.0, 1.0)) / self.h;
        let j = (u.floor() as usize).min(g - 2);
        (j, (u - j as f64).clamp(0.0, 1.0))
    }

    /// Hermite interpolation of a node field and its derivative per unit `s`.
    #[inline]
    fn interp(
        &self,
        j: usize,
        s: f64,
        f: impl Fn(&Node) -> ([f64; 3], [f64; 3]),
    ) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (b, db, ddb) = hermite(s);
        let (a0, d0) = f(&self.nodes[j]);
        let (a1, d1) = f(&self.nodes[j + 1]);
        let h = self.h;
        let mut c = [0.0; 3];
        let mut dc = [0.0; 3];
        let mut ddc = [0.0; 3];
        for k in 0..3 {
            let (x0, x1, x2, x3) = (a0[k], h * d0[k], a1[k], h * d1[k]);
            c[k] = b[0] * x0 + b[1] * x1 + b[2] * x2 + b[3] * x3;
            dc[k] = db[0] * x0 + db[1] * x1 + db[2] * x2 + db[3] * x3;
            ddc[k] = ddb[0] * x0 + ddb[1] * x1 + ddb[2] * x2 + ddb[3] * x3;
        }
        (c, dc, ddc)
    }

    /// Mean position at phase `z` (clamped to `[0, 1]`), from the
    /// precomputed grid (cubic Hermite). The unused coordinate of a 2-D guide is 0.
    pub fn mean_position(&self, z: f64) -> [f64; 3] {
        let (j, s) = self.locate(z);
        self.interp(j, s, |n| (n.m, n.dm)).0
    }

    /// Position covariance `Sigma_p(z)` (`p x p` used, the rest 0) at phase
    /// `z` (clamped to `[0, 1]`), linear between grid nodes: with
    /// [`Guide::mean_position`], what a visualization of the guide's tube needs.
    pub fn position_covariance(&self, z: f64) -> [[f64; 3]; 3] {
        let (j, s) = self.locate(z);
        let mut out = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                out[a][b] =
                    (1.0 - s) * self.nodes[j].sp[a * 3 + b] + s * self.nodes[j + 1].sp[a * 3 + b];
            }
        }
        out
    }

    /// Mean orientation at phase `z` of a 6-D guide (identity otherwise).
    pub fn mean_orientation(&self, z: f64) -> Quat {
        if !self.orient {
            return UnitQuaternion::identity();
        }
        let (j, s) = self.locate(z);
        let r = self.interp(j, s, |n| (n.r, n.dr)).0;
        self.frame.orientation(&Vector3::from(r))
    }

    /// The closest point on segment `j` (local coordinate and squared
    /// distance), by Newton steps on `|x - c(s)|^2` started from the chord
    /// projection, clamped to `[lo, hi]` within the segment.
    fn refine(&self, x: &[f64; 3], j: usize, lo: f64, hi: f64) -> (f64, f64) {
        let a = &self.pts[j];
        let b = &self.pts[j + 1];
        let ab = sub3(b, a);
        let l2 = dot3(&ab, &ab);
        let mut s = if l2 > 0.0 {
            (dot3(&sub3(x, a), &ab) / l2).clamp(lo, hi)
        } else {
            0.5f64.clamp(lo, hi)
        };
        let f = |n: &Node| (n.m, n.dm);
        let (c, _, _) = self.interp(j, s, f);
        let mut best = (s, dot3(&sub3(x, &c), &sub3(x, &c)));
        for _ in 0..4 {
            let (c, dc, ddc) = self.interp(j, s, f);
            let e = sub3(x, &c);
            let g = -dot3(&e, &dc);
            let hss = dot3(&dc, &dc) - dot3(&e, &ddc);
            if !(hss > 0.0) {
                break;
            }
            let sn = (s - g / hss).clamp(lo, hi);
            let (cn, _, _) = self.interp(j, sn, f);
            let dn = dot3(&sub3(x, &cn), &sub3(x, &cn));
            if dn <= best.1 {
                best = (sn, dn);
            }
            if (sn - s).abs() < 1e-14 {
                break;
            }
            s = sn;
        }
        best
    }

    /// The closest phase to `x` on the mean, within the window around
    /// `prev` (whole curve for `None`). Inputs must be finite (see [`Guide::eval`]).
    pub fn closest_phase(&self, x: &[f64; 3], prev: Option<f64>) -> f64 {
        let (z, d2) = self.closest_in_window(x, prev);
        let r = self.config.reacquire;
        if prev.is_some() && r > 0.0 && d2 > r * r {
            let (zg, dg2) = self.closest_in_window(x, None);
            if dg2 < 0.25 * d2 {
                return zg;
            }
        }
        z
    }

    /// The closest phase in the window around `prev` and its squared distance.
    fn closest_in_window(&self, x: &[f64; 3], prev: Option<f64>) -> (f64, f64) {
        let g = self.nodes.len();
        let (zlo, zhi) = match prev {
            Some(z) => (
                (z - self.config.window).max(0.0),
                (z + self.config.window).min(1.0),
            ),
            None => (0.0, 1.0),
        };
        let jlo = ((zlo / self.h).ceil() as usize).min(g - 1);
        let jhi = ((zhi / self.h).floor() as usize).min(g - 1).max(jlo);
        let mut jbest = jlo;
        let mut dbest = f64::INFINITY;
        for (k, pt) in self.pts[jlo..=jhi].iter().enumerate() {
            let e = sub3(x, pt);
            let d = dot3(&e, &e);
            if d < dbest {
                dbest = d;
                jbest = jlo + k;
            }
        }
        // Refine on the segments on either side of the best node, within the window.
        let mut zbest = jbest as f64 * self.h;
        let mut cand = |j: usize| {
            let z0 = j as f64 * self.h;
            let lo = ((zlo - z0) / self.h).clamp(0.0, 1.0);
            let hi = ((zhi - z0) / self.h).clamp(0.0, 1.0);
            if lo > hi {
                return;
            }
            let (s, d) = self.refine(x, j, lo, hi);
            if d < dbest {
                dbest = d;
                zbest = z0 + s * self.h;
            }
        };
        if jbest > 0 {
            cand(jbest - 1);
        }
        if jbest + 1 < g {
            cand(jbest);
        }
        (zbest.clamp(zlo, zhi), dbest)
    }

    /// Evaluate the guide for one device sample (module docs): the force
    /// (and torque), the phase, and the stiffness across the mean.
    ///
    /// Errors (never NaN): a non-finite value in the input, a previous phase
    /// outside `[0, 1]`, a 6-D guide without an orientation, a quaternion of
    /// (near) zero norm. Allocates nothing on success.
    pub fn eval(&self, input: &GuideInput) -> Result<GuideOutput> {
        let mut out = GuideOutput::default();
        self.eval_into(input, &mut out)?;
        Ok(out)
    }

    /// [`Guide::eval`] writing into `out`.
    pub fn eval_into(&self, input: &GuideInput, out: &mut GuideOutput) -> Result<()> {
        let p = self.p;
        let mut x = [0.0; 3];
        x[..p].copy_from_slice(&input.position[..p]);
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("position", "contains a non-finite value"));
        }
        if let Some(z) = input.prev_phase {
            if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
                return Err(Error::invalid(
                    "prev_phase",
                    format!("must be a phase in [0, 1], got {z}"),
                ));
            }
        }
        let mut v = [0.0; 3];
        if let Some(vel) = input.velocity {
            v[..p].copy_from_slice(&vel[..p]);
            if !v.iter().all(|x| x.is_finite()) {
                return Err(Error::invalid("velocity", "contains a non-finite value"));
            }
        }
        let q_dev = if self.orient {
            let q = input.orientation.ok_or_else(|| {
                Error::invalid(
                    "orientation",
                    "a 6-D pose guide needs the device orientation",
                )
            })?;
            if !q.iter().all(|x| x.is_finite()) {
                return Err(Error::invalid("orientation", "contains a non-finite value"));
            }
            let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
            if !(n >= pose::MIN_QUAT_NORM) {
                return Err(Error::invalid(
                    "orientation",
                    format!("quaternion norm {n} is too small to be an orientation"),
                ));
            }
            if let Some(w) = input.angular_velocity {
                if !w.iter().all(|x| x.is_finite()) {
                    return Err(Error::invalid(
                        "angular_velocity",
                        "contains a non-finite value",
                    ));
                }
            }
            Some(UnitQuaternion::new_unchecked(Quaternion::new(
                q[0] / n,
                q[1] / n,
                q[2] / n,
                q[3] / n,
            )))
        } else {
            None
        };

        let z = self.closest_phase(&x, input.prev_phase);
        let (j, s) = self.locate(z);
        let (c, dc, _) = self.interp(j, s, |n| (n.m, n.dm));
        // Tangent: the interpolant's, else the nodes' fallback.
        let speed = norm3(&dc) / self.h;
        let t = if !self.has_tangent {
            [0.0; 3]
        } else if speed > self.speed_eps {
            scale3(&dc, 1.0 / (speed * self.h))
        } else {
            let n0 = &self.nodes[j].t;
            let n1 = &self.nodes[j + 1].t;
            let m = [
                (1.0 - s) * n0[0] + s * n1[0],
                (1.0 - s) * n0[1] + s * n1[1],
                (1.0 - s) * n0[2] + s * n1[2],
            ];
            let l = norm3(&m);
            if l > 0.0 {
                scale3(&m, 1.0 / l)
            } else {
                *n0
            }
        };
        // Covariance at z*, linear between nodes.
        let mut sp = [0.0; 9];
        for (k, spk) in sp.iter_mut().enumerate() {
            *spk = (1.0 - s) * self.nodes[j].sp[k] + s * self.nodes[j + 1].sp[k];
        }
        let e = sub3(&x, &c);
        let tn = dot3(&t, &t);
        let e_perp = if tn > 0.0 {
            sub3(&e, &scale3(&t, dot3(&e, &t)))
        } else {
            e
        };
        let v_perp = if tn > 0.0 {
            sub3(&v, &scale3(&t, dot3(&v, &t)))
        } else {
            v
        };

        // Principal directions across the mean and their stiffnesses.
        let cfg = &self.config;
        let mut dirs = [[0.0; 3]; 3];
        let mut ks = [0.0; 3];
        let nk;
        if tn > 0.0 && p == 2 {
            let nrm = [-t[1], t[0], 0.0];
            let var = quad(&sp, &nrm, &nrm).max(0.0);
            dirs[0] = nrm;
            ks[0] = cfg.stiffness(var.sqrt());
            nk = 1;
        } else if tn > 0.0 {
            // Orthonormal basis (n1, n2) of the plane normal to t.
            let ia = if t[0].abs() <= t[1].abs() && t[0].abs() <= t[2].abs() {
                0
            } else if t[1].abs() <= t[2].abs() {
                1
            } else {
                2
            };
            let mut a = [0.0; 3];
            a[ia] = 1.0;
            let n1 = sub3(&a, &scale3(&t, dot3(&a, &t)));
            let n1 = scale3(&n1, 1.0 / norm3(&n1));
            let n2 = cross3(&t, &n1);
            eig2(&sp, &n1, &n2, cfg, &mut dirs, &mut ks);
            nk = 2;
        } else if p == 2 {
            // The mean does not move: a spring in every direction.
            eig2(
                &sp,
                &[1.0, 0.0, 0.0],
                &[0.0, 1.0, 0.0],
                cfg,
                &mut dirs,
                &mut ks,
            );
            nk = 2;
        } else {
            let mut m = Matrix3::zeros();
            for a in 0..3 {
                for b in 0..3 {
                    m[(a, b)] = sp[a * 3 + b];
                }
            }
            let eig = SymmetricEigen::new(m);
            for i in 0..3 {
                let col = eig.eigenvectors.column(i);
                dirs[i] = [col[0], col[1], col[2]];
                ks[i] = cfg.stiffness(eig.eigenvalues[i].max(0.0).sqrt());
            }
            nk = 3;
        }
        // Sort ascending by stiffness (at most 3 entries).
        for a in 0..nk {
            for b in a + 1..nk {
                if ks[b] < ks[a] {
                    ks.swap(a, b);
                    dirs.swap(a, b);
                }
            }
        }
        let mut f = [0.0; 3];
        let mut kmat = [[0.0; 3]; 3];
        for i in 0..nk {
            let d = &dirs[i];
            let pe = dot3(d, &e_perp);
            for a in 0..3 {
                f[a] -= ks[i] * pe * d[a];
                for b in 0..3 {
                    kmat[a][b] += ks[i] * d[a] * d[b];
                }
            }
        }
        for a in 0..3 {
            f[a] -= cfg.damping * v_perp[a];
        }
        let mut saturated = false;
        let fn_ = norm3(&f);
        if fn_ > cfg.f_max {
            f = scale3(&f, cfg.f_max / fn_);
            saturated = true;
        }

        // Orientation.
        let mut torque = [0.0; 3];
        let mut kr = [0.0; 3];
        let mut angle = 0.0;
        if let Some(qd) = q_dev {
            let (r, _, _) = self.interp(j, s, |n| (n.r, n.dr));
            let q_mu = self.frame.orientation(&Vector3::from(r));
            let eb = pose::log(&(q_mu.inverse() * qd));
            angle = eb.norm();
            let mut sb = Matrix3::zeros();
            for a in 0..3 {
                for b in 0..3 {
                    sb[(a, b)] = (1.0 - s) * self.nodes[j].sb[a * 3 + b]
                        + s * self.nodes[j + 1].sb[a * 3 + b];
                }
            }
            let eig = SymmetricEigen::new(sb);
            let mut tb = Vector3::zeros();
            for i in 0..3 {
                let m = eig.eigenvectors.column(i);
                let k = cfg.rot_stiffness(eig.eigenvalues[i].max(0.0).sqrt());
                kr[i] = k;
                tb -= m * (k * m.dot(&eb));
            }
            kr.sort_by(f64::total_cmp);
            let mut tw = q_mu * tb;
            if let Some(w) = input.angular_velocity {
                tw -= Vector3::from(w) * cfg.damping_r;
            }
            let tn = tw.norm();
            if tn > cfg.tau_max {
                tw *= cfg.tau_max / tn;
                saturated = true;
            }
            torque = [tw.x, tw.y, tw.z];
        }

        out.force = f;
        out.torque = torque;
        out.phase = z;
        out.stiffness = ks;
        out.directions = dirs;
        out.n_stiffness = nk;
        out.min_stiffness = ks[0];
        out.stiffness_matrix = kmat;
        out.rot_stiffness = kr;
        out.tangent = t;
        out.mean = c;
        out.distance = norm3(&e_perp);
        out.angle = angle;
        out.saturated = saturated;
        out.positions = p;
        out.orientation = self.orient;
        if !(f.iter().chain(&torque).all(|v| v.is_finite()) && z.is_finite()) {
            return Err(Error::Numerical(
                "the guide produced a non-finite force (degenerate distribution)".into(),
            ));
        }
        Ok(())
    }
}
