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
//! the whole grid once; [`GuideConfig::end_capture`] adds one distance).
//! Measured in `benches/guide.rs`.

// Small fixed-size index arithmetic reads best as index loops.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::pose::{self, PoseFrame, Quat};
use crate::promp::ProMp;
use nalgebra::{Matrix3, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

mod build;
mod config;
mod eval;
mod io;
mod math;
pub use build::*;
pub use config::*;
pub use io::*;
use math::*;
