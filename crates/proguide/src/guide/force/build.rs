//! The guide (`Guide`): built once from a ProMP on a grid of phases, and its mean and covariance.

use super::*;

/// Per-grid-node data of a guide.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Node {
    /// Mean and its phase derivative, position DoFs.
    pub(super) m: [f64; 3],
    pub(super) dm: [f64; 3],
    /// Position covariance (symmetric 3 x 3, row-major).
    pub(super) sp: [f64; 9],
    /// Fallback unit tangent (nearest node with a moving mean).
    pub(super) t: [f64; 3],
    /// Rotation-vector mean and derivative (6-D).
    pub(super) r: [f64; 3],
    pub(super) dr: [f64; 3],
    /// Body-frame orientation covariance at the mean (6-D).
    pub(super) sb: [f64; 9],
}

/// A virtual guide built from a ProMP (2-D, 3-D, or 6-D pose ProMP with the
/// positions in DoFs `0..p` and, for 6-D, the rotation vector relative to
/// `q_ref` in DoFs 3..6; see [`crate::pose`]). Immutable after construction
/// and `Sync`: one guide can serve several devices, each passing its own
/// previous phase.
#[derive(Debug, Clone)]
pub struct Guide {
    pub(super) config: GuideConfig,
    pub(super) p: usize,
    pub(super) orient: bool,
    pub(super) frame: PoseFrame,
    pub(super) nodes: Vec<Node>,
    /// Positions of the nodes, contiguous for the window scan.
    pub(super) pts: Vec<[f64; 3]>,
    /// Grid spacing in phase.
    pub(super) h: f64,
    /// Speed `|d mu / dz|` below which the tangent is undefined.
    pub(super) speed_eps: f64,
    /// False when the mean does not move anywhere (no tangent at all).
    pub(super) has_tangent: bool,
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
    pub(super) fn locate(&self, z: f64) -> (usize, f64) {
        let g = self.nodes.len();
        let u = (z.clamp(0.0, 1.0)) / self.h;
        let j = (u.floor() as usize).min(g - 2);
        (j, (u - j as f64).clamp(0.0, 1.0))
    }

    /// Hermite interpolation of a node field and its derivative per unit `s`.
    #[inline]
    pub(super) fn interp(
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
}
