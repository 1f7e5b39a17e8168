//! Convex shapes in the plane and in space, with exact distances and
//! intersection tests: axis-aligned rectangles and boxes, vertical cylinders
//! standing on a plane, capsules (swept spheres around a segment) and
//! oriented boxes (separating-axis test).
//!
//! Conventions: distances are Euclidean, in the shapes' units; a *signed*
//! distance is negative inside the shape. All functions are allocation-free.

use nalgebra::{Matrix3, Vector3};

/// An axis-aligned rectangle `[x0, x1] x [y0, y1]` in the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Lower corner `(x0, y0)`.
    pub min: [f64; 2],
    /// Upper corner `(x1, y1)`.
    pub max: [f64; 2],
}

impl Rect {
    /// Exact signed distance of `p` to the rectangle (negative inside: minus
    /// the distance to the nearest edge).
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        let cx = 0.5 * (self.min[0] + self.max[0]);
        let cy = 0.5 * (self.min[1] + self.max[1]);
        let hx = 0.5 * (self.max[0] - self.min[0]);
        let hy = 0.5 * (self.max[1] - self.min[1]);
        let qx = (p[0] - cx).abs() - hx;
        let qy = (p[1] - cy).abs() - hy;
        let outside = qx.max(0.0).hypot(qy.max(0.0));
        outside + qx.max(qy).min(0.0)
    }
}

/// An axis-aligned box in space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vector3<f64>,
    /// Upper corner.
    pub max: Vector3<f64>,
}

impl Aabb {
    /// Exact signed distance of `p` to the box (negative inside).
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        let c = 0.5 * (self.min + self.max);
        let h = 0.5 * (self.max - self.min);
        let q = (p - c).abs() - h;
        let outside = q.map(|v| v.max(0.0)).norm();
        outside + q.max().min(0.0)
    }

    /// The same box as an [`OrientedBox`] (identity rotation).
    pub fn to_oriented(&self) -> OrientedBox {
        OrientedBox {
            center: 0.5 * (self.min + self.max),
            rotation: Matrix3::identity(),
            half_extents: 0.5 * (self.max - self.min),
        }
    }
}

/// A solid cylinder with a vertical axis (parallel to `z`) standing on the
/// plane `z = base`: the points within `radius` of the axis through
/// `(x, y)` with `base <= z <= base + height`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Axis position `(x, y)`.
    pub axis: [f64; 2],
    /// Height of the bottom face.
    pub base: f64,
    /// Height of the cylinder.
    pub height: f64,
    /// Radius.
    pub radius: f64,
}

impl Cylinder {
    /// Horizontal distance of `p` to the cylinder's axis line.
    pub fn axis_distance(&self, p: &Vector3<f64>) -> f64 {
        (p.x - self.axis[0]).hypot(p.y - self.axis[1])
    }

    /// Exact Euclidean distance of `p` to the solid cylinder (0 inside).
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        let r = self.axis_distance(p) - self.radius;
        let dz = (self.base - p.z).max(p.z - self.base - self.height);
        r.max(0.0).hypot(dz.max(0.0))
    }

    /// Exact signed distance of `p` to the solid cylinder (negative inside).
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        let r = self.axis_distance(p) - self.radius;
        let dz = (self.base - p.z).max(p.z - self.base - self.height);
        r.max(0.0).hypot(dz.max(0.0)) + r.max(dz).min(0.0)
    }

    /// Distance between the segment `[a, b]` and the solid cylinder (0 if
    /// they intersect).
    ///
    /// The distance from a point to a convex set is a convex function of the
    /// point, so along the segment it is convex in the segment parameter; a
    /// golden-section search over `[0, 1]` finds its minimum to about
    /// `1e-12` of the segment's length (60 evaluations).
    pub fn segment_distance(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        let f = |t: f64| self.distance(&(a + (b - a) * t));
        golden_min(f, 0.0, 1.0)
    }
}

/// Minimum of a convex function on `[lo, hi]` by golden-section search.
fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    const R: f64 = 0.618_033_988_749_894_9;
    let mut x1 = hi - R * (hi - lo);
    let mut x2 = lo + R * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - R * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + R * (hi - lo);
            f2 = f(x2);
        }
    }
    f1.min(f2).min(f(lo)).min(f(hi))
}

/// A capsule: the points within `radius` of the segment `[a, b]` (a link
/// of a robot arm, a tool).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// One end of the axis segment.
    pub a: Vector3<f64>,
    /// The other end.
    pub b: Vector3<f64>,
    /// Radius.
    pub radius: f64,
}

impl Capsule {
    /// Signed distance of `p` to the capsule (negative inside).
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        point_segment_distance(p, &self.a, &self.b) - self.radius
    }

    /// Signed distance between the capsule and a solid cylinder: the
    /// distance between the capsule's axis segment and the cylinder minus
    /// the capsule's radius (negative: they intersect).
    pub fn cylinder_distance(&self, c: &Cylinder) -> f64 {
        c.segment_distance(&self.a, &self.b) - self.radius
    }

    /// Signed distance between two capsules (negative: they intersect).
    pub fn capsule_distance(&self, o: &Capsule) -> f64 {
        segment_segment_distance(&self.a, &self.b, &o.a, &o.b) - self.radius - o.radius
    }
}

/// Distance from `p` to the segment `[a, b]` (a degenerate segment is a point).
pub fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Distance between the segments `[p1, q1]` and `[p2, q2]` (closest points
/// by the clamped normal equations, with the parallel and degenerate cases
/// handled).
pub fn segment_segment_distance(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> f64 {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let eps = 1e-300;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > 1e-14 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

/// A box with any orientation: `center`, `rotation` (columns are the box's
/// local axes in the world frame) and `half_extents` along those axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// Center in the world frame.
    pub center: Vector3<f64>,
    /// Rotation from the box frame to the world frame (orthonormal columns).
    pub rotation: Matrix3<f64>,
    /// Half extents along the box's local x, y, z axes.
    pub half_extents: Vector3<f64>,
}

impl OrientedBox {
    /// The eight corners in the world frame.
    pub fn corners(&self) -> [Vector3<f64>; 8] {
        let mut out = [Vector3::zeros(); 8];
        for (i, c) in out.iter_mut().enumerate() {
            let s = Vector3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            *c = self.center + self.rotation * s.component_mul(&self.half_extents);
        }
        out
    }

    /// Whether two oriented boxes overlap (separating-axis test over the 15
    /// candidate axes: 3 face normals of each box and the 9 cross products
    /// of their edges). Touching boxes count as overlapping. Near-parallel
    /// edge pairs get a small epsilon (Gottschalk's robustness term), which
    /// can only make the test report an overlap, never miss one.
    pub fn intersects(&self, o: &OrientedBox) -> bool {
        let a = &self.half_extents;
        let b = &o.half_extents;
        // Rotation of o's frame in self's frame and the translation in self's frame.
        let r = self.rotation.transpose() * o.rotation;
        let t = self.rotation.transpose() * (o.center - self.center);
        let mut abs_r = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                abs_r[(i, j)] = r[(i, j)].abs() + 1e-12;
            }
        }
        // self's face normals.
        for i in 0..3 {
            let ra = a[i];
            let rb = b[0] * abs_r[(i, 0)] + b[1] * abs_r[(i, 1)] + b[2] * abs_r[(i, 2)];
            if t[i].abs() > ra + rb {
                return false;
            }
        }
        // o's face normals.
        for j in 0..3 {
            let ra = a[0] * abs_r[(0, j)] + a[1] * abs_r[(1, j)] + a[2] * abs_r[(2, j)];
            let rb = b[j];
            let tj = t[0] * r[(0, j)] + t[1] * r[(1, j)] + t[2] * r[(2, j)];
            if tj.abs() > ra + rb {
                return false;
            }
        }
        // Edge cross products A_i x B_j.
        for i in 0..3 {
            let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
            for j in 0..3 {
                let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
                let ra = a[i1] * abs_r[(i2, j)] + a[i2] * abs_r[(i1, j)];
                let rb = b[j1] * abs_r[(i, j2)] + b[j2] * abs_r[(i, j1)];
                let tl = t[i2] * r[(i1, j)] - t[i1] * r[(i2, j)];
                if tl.abs() > ra + rb {
                    return false;
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn rect_and_box_signed_distances() {
        let r = Rect {
            min: [0.0, 0.0],
            max: [2.0, 1.0],
        };
        assert!((r.signed_distance([3.0, 0.5]) - 1.0).abs() < 1e-15);
        assert!((r.signed_distance([3.0, 2.0]) - 2f64.sqrt()).abs() < 1e-15);
        assert!((r.signed_distance([1.0, 0.5]) + 0.5).abs() < 1e-15);
        assert!((r.signed_distance([1.8, 0.5]) + 0.2).abs() < 1e-15);
        let b = Aabb {
            min: v(0.0, 0.0, 0.0),
            max: v(1.0, 1.0, 1.0),
        };
        assert!((b.signed_distance(&v(2.0, 2.0, 2.0)) - 3f64.sqrt()).abs() < 1e-15);
        assert!((b.signed_distance(&v(0.5, 0.5, 0.9)) + 0.1).abs() < 1e-15);
    }

    #[test]
    fn cylinder_distances() {
        let c = Cylinder {
            axis: [0.5, 0.0],
            base: 0.0,
            height: 0.3,
            radius: 0.04,
        };
        // Beside the cylinder, within its height: horizontal gap.
        assert!((c.distance(&v(0.6, 0.0, 0.1)) - 0.06).abs() < 1e-15);
        // Above the top rim: diagonal to the rim.
        assert!((c.distance(&v(0.6, 0.0, 0.4)) - 0.06f64.hypot(0.1)).abs() < 1e-15);
        // Straight above the axis: vertical gap.
        assert!((c.distance(&v(0.5, 0.0, 0.5)) - 0.2).abs() < 1e-15);
        assert_eq!(c.distance(&v(0.5, 0.01, 0.1)), 0.0);
        assert!((c.signed_distance(&v(0.5, 0.0, 0.1)) + 0.04).abs() < 1e-15);
        // A horizontal segment passing 0.1 beside the axis at z = 0.25.
        let d = c.segment_distance(&v(0.4, -0.1, 0.25), &v(0.6, -0.1, 0.25));
        assert!((d - 0.06).abs() < 1e-9, "{d}");
        // A vertical segment from above, stopping 0.05 above the top.
        let d = c.segment_distance(&v(0.5, 0.0, 0.9), &v(0.5, 0.0, 0.35));
        assert!((d - 0.05).abs() < 1e-9, "{d}");
        // Through the cylinder.
        let d = c.segment_distance(&v(0.3, 0.0, 0.1), &v(0.7, 0.0, 0.1));
        assert!(d < 1e-9);
        let cap = Capsule {
            a: v(0.4, -0.1, 0.25),
            b: v(0.6, -0.1, 0.25),
            radius: 0.07,
        };
        assert!((cap.cylinder_distance(&c) - (0.06 - 0.07)).abs() < 1e-9);
    }

    #[test]
    fn segment_distances_match_brute_force() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut r = || v(rng.random(), rng.random(), rng.random());
        for _ in 0..200 {
            let (p1, q1, p2, q2) = (r(), r(), r(), r());
            let got = segment_segment_distance(&p1, &q1, &p2, &q2);
            let mut best = f64::INFINITY;
            for i in 0..=400 {
                let s = i as f64 / 400.0;
                let p = p1 + (q1 - p1) * s;
                best = best.min(point_segment_distance(&p, &p2, &q2));
            }
            assert!(got <= best + 1e-12 && best - got < 1e-4, "{got} vs {best}");
        }
        // Parallel segments.
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(1.0, 0.0, 0.0),
            &v(0.5, 1.0, 0.0),
            &v(2.0, 1.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-15);
        // Degenerate.
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(0.0, 0.0, 0.0),
            &v(3.0, 4.0, 0.0),
            &v(3.0, 4.0, 0.0),
        );
        assert!((d - 5.0).abs() < 1e-15);
    }

    #[test]
    fn oriented_boxes_separating_axes() {
        let a = OrientedBox {
            center: v(0.0, 0.0, 0.0),
            rotation: Matrix3::identity(),
            half_extents: v(1.0, 1.0, 1.0),
        };
        let mut b = a;
        b.center = v(2.5, 0.0, 0.0);
        assert!(!a.intersects(&b));
        b.center = v(1.9, 0.0, 0.0);
        assert!(a.intersects(&b));
        // Rotated 45 degrees about z: its corner reaches sqrt 2 from its center.
        b.rotation =
            *Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_4).matrix();
        b.center = v(1.0 + 2f64.sqrt() + 0.01, 0.0, 0.0);
        assert!(!a.intersects(&b));
        b.center = v(1.0 + 2f64.sqrt() - 0.01, 0.0, 0.0);
        assert!(a.intersects(&b));
        // An edge-edge separation that no face normal detects: two boxes
        // rotated about different axes, approaching edge to edge.
        let ra = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_4);
        let rb = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_4);
        let a2 = OrientedBox {
            center: v(0.0, 0.0, 0.0),
            rotation: *ra.matrix(),
            half_extents: v(1.0, 0.1, 0.1),
        };
        let b2 = OrientedBox {
            center: v(0.0, 0.0, 0.5),
            rotation: *rb.matrix(),
            half_extents: v(0.1, 1.0, 0.1),
        };
        // Compare with a brute-force check on sample points of each box.
        let inside = |bx: &OrientedBox, p: &Vector3<f64>| {
            let l = bx.rotation.transpose() * (p - bx.center);
            (0..3).all(|k| l[k].abs() <= bx.half_extents[k])
        };
        let mut overlap = false;
        for i in 0..=20 {
            for j in 0..=20 {
                for k in 0..=20 {
                    let s = v(
                        i as f64 / 10.0 - 1.0,
                        j as f64 / 10.0 - 1.0,
                        k as f64 / 10.0 - 1.0,
                    );
                    let p = a2.center + a2.rotation * s.component_mul(&a2.half_extents);
                    overlap |= inside(&b2, &p);
                }
            }
        }
        assert_eq!(a2.intersects(&b2), overlap);
        assert!(!overlap);
    }
}
