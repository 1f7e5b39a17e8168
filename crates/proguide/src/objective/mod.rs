//! Objectives and their batched evaluation (docs/formats.md).
//!
//! An objective maps a trajectory (`T x D` positions) to a scalar `o` (lower is
//! better); PRO turns it into a reward `R = exp(-beta o)` (paper §3.2). Every
//! objective may carry additive terms (`o + sum_k weight_k * term_k`, paper §5.1
//! and §5.3). Objectives are evaluated on whole batches of weight vectors:
//! the positions are computed with one matrix product per DoF into a reusable
//! workspace, and only at the phases an objective needs (`start`, `end` and
//! `via_at` need one phase, not the whole trajectory), with no per-sample
//! allocation.

use crate::basis::{phase, Basis};
use crate::error::{check_finite, Error, Result};
use crate::geometry::{WallWithHole, HOLE_HALF_HEIGHT, WALL_HALF_WIDTH};
use crate::simd::{dispatch_wide, min_lanes, sum_lanes, LANES};
use serde::{Deserialize, Serialize};

mod cost;
mod kernels;
mod kinds;
mod spec;

pub use self::cost::*;
use self::kernels::*;
pub use self::kinds::*;
pub use self::spec::*;

/// An additive term `weight * kind`.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// Positive weight.
    pub weight: f64,
    /// The term's kind.
    pub kind: Kind,
}

/// A named objective with optional additive terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Unique name (keys the traces).
    pub name: String,
    /// The main term.
    pub kind: Kind,
    /// Additive terms.
    pub add: Vec<Term>,
}

impl Objective {
    /// An objective without additive terms, named after its kind.
    pub fn new(kind: Kind) -> Self {
        Objective {
            name: kind.name().to_string(),
            kind,
            add: Vec::new(),
        }
    }

    /// Evaluate on one trajectory (row-major `T x D`). Convenience for tests and
    /// reporting; the optimizers use [`TrajectoryCost`].
    pub fn eval_trajectory(&self, traj: &[f64], dofs: usize) -> f64 {
        let steps = traj.len() / dofs;
        let mut planes = vec![0.0; traj.len() + 3 * dofs];
        let stride = steps + 3;
        for t in 0..steps {
            for d in 0..dofs {
                planes[d * stride + t] = traj[t * dofs + d];
            }
        }
        // Single-phase kinds read the trajectory at their phase; append those rows.
        let mut extra = steps;
        let mut rows = Vec::new();
        for k in std::iter::once(&self.kind).chain(self.add.iter().map(|t| &t.kind)) {
            let row = match k.single_phase() {
                Some(z) => {
                    let pos = (z * (steps - 1) as f64).round() as usize;
                    if (z * (steps - 1) as f64 - pos as f64).abs() < 1e-12 {
                        pos
                    } else {
                        // Linear interpolation between grid steps.
                        let u = z * (steps - 1) as f64;
                        let i0 = (u.floor() as usize).min(steps - 2);
                        let a = u - i0 as f64;
                        for d in 0..dofs {
                            planes[d * stride + extra] =
                                (1.0 - a) * traj[i0 * dofs + d] + a * traj[(i0 + 1) * dofs + d];
                        }
                        extra += 1;
                        extra - 1
                    }
                }
                None => 0,
            };
            rows.push(row);
        }
        let v = View {
            data: &planes,
            stride,
            dofs,
        };
        let mut o = self.kind.eval(&v, rows[0], steps);
        for (t, &row) in self.add.iter().zip(&rows[1..]) {
            o += t.weight * t.kind.eval(&v, row, steps);
        }
        o
    }
}

/// Assign unique names: the kind's name, or `kind_k` when a kind repeats
/// (docs/formats.md). Explicit names are kept and must be unique.
pub fn assign_names(kinds: Vec<(Option<String>, Kind, Vec<Term>)>) -> Result<Vec<Objective>> {
    let mut counts = std::collections::HashMap::new();
    for (name, kind, _) in &kinds {
        if name.is_none() {
            *counts.entry(kind.name()).or_insert(0usize) += 1;
        }
    }
    let mut seen = std::collections::HashMap::<&'static str, usize>::new();
    let mut out: Vec<Objective> = Vec::new();
    for (name, kind, add) in kinds {
        let name = match name {
            Some(n) => n,
            None => {
                let k = kind.name();
                if counts[k] > 1 {
                    let i = seen.entry(k).or_insert(0);
                    *i += 1;
                    format!("{k}_{i}")
                } else {
                    k.to_string()
                }
            }
        };
        if out.iter().any(|o| o.name == name) {
            return Err(Error::invalid(
                "objective.name",
                format!("objective name {name:?} is used twice"),
            ));
        }
        out.push(Objective { name, kind, add });
    }
    Ok(out)
}

/// Something that evaluates objectives on batches of weight vectors: the
/// interface the optimizers ([`crate::optimizer`]) drive.
pub trait CostModel: Sync {
    /// Length of a weight vector.
    fn dim(&self) -> usize;
    /// Objective names, in the order they are optimized.
    fn objective_names(&self) -> Vec<String>;
    /// Evaluate objective `k` on `out.len()` weight vectors (`samples` row-major
    /// `out.len() x dim`); `workspace` is scratch the implementation may resize.
    fn evaluate(&self, k: usize, samples: &[f64], out: &mut [f64], workspace: &mut Vec<f64>);
    /// `(blocks, block_len)`: how the weight vector splits into DoFs of `N`
    /// basis weights (used by RWPO's per-index relevance). Default: one block.
    fn blocks(&self) -> (usize, usize) {
        (1, self.dim())
    }
    /// How many `f64` values evaluating one sample needs in the workspace
    /// (checked against the batch limits before a batch is allocated).
    /// Default: [`CostModel::dim`].
    fn values_per_sample(&self) -> usize {
        self.dim()
    }
    /// True when a call of objective `k` costs much more than a row of its
    /// batch (a Python callable behind a binding): the optimizer then
    /// evaluates it on the mean of an iteration's trace as one extra row of
    /// its next batch instead of in a call of its own. Its rows must be
    /// evaluated independently of each other. Default: false.
    fn prefers_fewer_calls(&self, _k: usize) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(steps: usize) -> Vec<f64> {
        (0..steps)
            .flat_map(|t| {
                let z = t as f64 / (steps - 1) as f64;
                [z, 2.0 * z]
            })
            .collect()
    }

    #[test]
    fn single_trajectory_values() {
        let tr = straight(11);
        let o = |k: Kind| Objective::new(k).eval_trajectory(&tr, 2);
        assert!(
            (o(Kind::Start {
                point: vec![0.0, 1.0]
            }) - 1.0)
                .abs()
                < 1e-12
        );
        assert!(
            (o(Kind::End {
                point: vec![1.0, 2.0]
            }))
            .abs()
                < 1e-12
        );
        // Closest grid point to (0.5, 0) on the line (z, 2z): min over grid.
        let via = o(Kind::Via {
            point: vec![0.5, 0.0],
            dofs: None,
        });
        let best = (0..11)
            .map(|t| {
                let z = t as f64 / 10.0;
                ((z - 0.5).powi(2) + (2.0 * z).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((via - best).abs() < 1e-12);
        let via_y = o(Kind::Via {
            point: vec![1.0],
            dofs: Some(vec![1]),
        });
        assert!(via_y.abs() < 1e-12); // y = 1 at z = 0.5, a grid point
        let len = o(Kind::Length { dofs: None });
        assert!((len - 5f64.sqrt()).abs() < 1e-12);
        assert!(o(Kind::Jerk { dofs: None }).abs() < 1e-12);
        let d = o(Kind::DirectPath {
            from: vec![0.0, 0.0],
            to: vec![1.0, 2.0],
        });
        assert!(d.abs() < 1e-12);
        let c = o(Kind::Clearance {
            point: vec![0.0, 0.0],
            clip: 0.2,
            dofs: vec![0, 1],
        });
        assert!((c - 0.0).abs() < 1e-12); // passes through the point: -0
        let c2 = o(Kind::Clearance {
            point: vec![5.0, 5.0],
            clip: 0.2,
            dofs: vec![0, 1],
        });
        assert!((c2 + 0.2).abs() < 1e-12); // far away: clipped
        let va = o(Kind::ViaAt {
            point: vec![0.25, 0.5],
            phase: 0.25,
        });
        assert!(va.abs() < 1e-12); // interpolated between grid steps
    }

    #[test]
    fn direct_path_2d_matches_the_per_step_sum() {
        // The packed 2-D loop against the definition, summed step by step,
        // for lengths around the 8-lane chunk: equal up to a few ulps.
        let (from, to) = ([0.45, -0.30], [0.61, 0.27]);
        for steps in [1usize, 2, 7, 8, 9, 16, 100, 101] {
            let tr: Vec<f64> = (0..steps)
                .flat_map(|t| {
                    let a = t as f64 * 0.37;
                    [
                        0.5 + 0.1 * a.sin(),
                        -0.2 + 0.05 * a.cos() + 0.003 * t as f64,
                    ]
                })
                .collect();
            let got = Objective::new(Kind::DirectPath {
                from: from.to_vec(),
                to: to.to_vec(),
            })
            .eval_trajectory(&tr, 2);
            let mut total = 0.0;
            for t in 0..steps {
                let z = crate::basis::phase(t, steps);
                let dx = tr[2 * t] - (from[0] + z * (to[0] - from[0]));
                let dy = tr[2 * t + 1] - (from[1] + z * (to[1] - from[1]));
                total += (dx * dx + dy * dy).sqrt();
            }
            let want = total / steps as f64;
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want,
                "steps {steps}: {got} vs {want}"
            );
            assert!(want > 0.0);
        }
    }

    #[test]
    fn jerk_of_cubic_is_constant() {
        // x = t^3 (in steps): third difference = 6 everywhere.
        let tr: Vec<f64> = (0..10).map(|t| (t as f64).powi(3)).collect();
        let j = Objective::new(Kind::Jerk { dofs: None }).eval_trajectory(&tr, 1);
        assert!((j - 6.0).abs() < 1e-9);
    }

    #[test]
    fn batched_matches_single() {
        let basis = Basis::new(6, None).unwrap();
        let steps = 30;
        let objs = objectives_from_specs(&[
            ObjectiveSpec {
                kind: "start".into(),
                point: Some(vec![0.1, 0.2]),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "via".into(),
                point: Some(vec![0.5, 0.5]),
                add: vec![ObjectiveSpec {
                    kind: "length".into(),
                    weight: Some(0.1),
                    ..Default::default()
                }],
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "via_at".into(),
                point: Some(vec![0.3, 0.3]),
                phase: Some(0.37),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "end".into(),
                point: Some(vec![0.9, 0.9]),
                ..Default::default()
            },
        ])
        .unwrap();
        let cost = TrajectoryCost::new(&basis, steps, 2, objs.clone()).unwrap();
        let mut rng = crate::rng::stream(1, "t", 0);
        let s = 7;
        let mut w = vec![0.0; s * 12];
        crate::rng::fill_normal(&mut rng, &mut w);
        let phi = basis.design(steps);
        let mut ws = Vec::new();
        for (k, o) in objs.iter().enumerate() {
            let mut out = vec![0.0; s];
            cost.evaluate(k, &w, &mut out, &mut ws);
            for i in 0..s {
                let tr = crate::promp::trajectory_from_design(
                    &phi,
                    steps,
                    6,
                    2,
                    &w[i * 12..(i + 1) * 12],
                );
                let single = if k == 2 {
                    // via_at at an off-grid phase: exact basis evaluation.
                    let a = basis.activations(0.37);
                    let x: f64 = (0..6).map(|j| a[j] * w[i * 12 + j]).sum();
                    let y: f64 = (0..6).map(|j| a[j] * w[i * 12 + 6 + j]).sum();
                    ((x - 0.3).powi(2) + (y - 0.3).powi(2)).sqrt()
                } else {
                    o.eval_trajectory(&tr, 2)
                };
                assert!(
                    (out[i] - single).abs() < 1e-12,
                    "objective {k} sample {i}: {} vs {single}",
                    out[i]
                );
            }
        }
    }

    #[test]
    fn spec_errors_name_the_field() {
        let e = objectives_from_specs(&[ObjectiveSpec {
            kind: "teleport".into(),
            ..Default::default()
        }])
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("objective[0].kind") && e.contains("teleport"),
            "{e}"
        );
        let e = objectives_from_specs(&[ObjectiveSpec {
            kind: "start".into(),
            ..Default::default()
        }])
        .unwrap_err()
        .to_string();
        assert!(e.contains("objective[0].point"), "{e}");
        let objs = objectives_from_specs(&[ObjectiveSpec {
            kind: "start".into(),
            point: Some(vec![0.0]),
            ..Default::default()
        }])
        .unwrap();
        let basis = Basis::new(4, None).unwrap();
        let e = TrajectoryCost::new(&basis, 10, 2, objs)
            .unwrap_err()
            .to_string();
        assert!(e.contains("point") && e.contains("expected 2"), "{e}");
        let neg = objectives_from_specs(&[ObjectiveSpec {
            kind: "start".into(),
            point: Some(vec![0.0, 0.0]),
            add: vec![ObjectiveSpec {
                kind: "length".into(),
                weight: Some(-1.0),
                ..Default::default()
            }],
            ..Default::default()
        }])
        .unwrap();
        assert!(TrajectoryCost::new(&basis, 10, 2, neg).is_err());
    }

    #[test]
    fn repeated_kinds_get_numbered_names() {
        let objs = objectives_from_specs(&[
            ObjectiveSpec {
                kind: "via".into(),
                point: Some(vec![0.0, 0.0]),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "via".into(),
                point: Some(vec![1.0, 0.0]),
                ..Default::default()
            },
            ObjectiveSpec {
                kind: "end".into(),
                point: Some(vec![1.0, 1.0]),
                ..Default::default()
            },
        ])
        .unwrap();
        let names: Vec<_> = objs.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["via_1", "via_2", "end"]);
    }
}
