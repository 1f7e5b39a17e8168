//! Evaluating the guide: the closest phase on the mean and the force law.

use super::*;

impl Guide {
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
    /// With [`GuideConfig::end_capture`] on, a device that close to the
    /// mean's end is at phase 1.
    pub fn closest_phase(&self, x: &[f64; 3], prev: Option<f64>) -> f64 {
        let c = self.config.end_capture;
        if c > 0.0 {
            if let Some(end) = self.pts.last() {
                let e = sub3(x, end);
                if dot3(&e, &e) < c * c {
                    return 1.0;
                }
            }
        }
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
