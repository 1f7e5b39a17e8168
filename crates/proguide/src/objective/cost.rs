//! [`TrajectoryCost`]: objectives evaluated on batches of weight vectors
//! (one matrix product per DoF into a reusable workspace, only at the
//! phases an objective needs).

use super::*;

/// Per-objective evaluation plan: the phases at which positions are computed.
#[derive(Debug, Clone)]
pub(super) struct Plan {
    /// Design rows (`P x N`, row-major).
    design: Vec<f64>,
    /// Number of rows `P`.
    rows: usize,
    /// Number of leading rows forming the full grid (0 if not needed).
    full: usize,
    /// Row read by each term (main first) that reads a single phase.
    term_rows: Vec<usize>,
}

/// Objectives on trajectories of a ProMP basis: the [`CostModel`] used for
/// trajectory optimization.
#[derive(Debug, Clone)]
pub struct TrajectoryCost {
    basis: Basis,
    steps: usize,
    dofs: usize,
    objectives: Vec<Objective>,
    plans: Vec<Plan>,
}

impl TrajectoryCost {
    /// Compile objectives for a basis, number of steps and DoFs (validates them).
    pub fn new(
        basis: &Basis,
        steps: usize,
        dofs: usize,
        objectives: Vec<Objective>,
    ) -> Result<Self> {
        if objectives.is_empty() {
            return Err(Error::invalid("objective", "no objectives given"));
        }
        crate::limits::check_promp_shape(dofs, basis.n, steps, false)?;
        basis.validate()?;
        if steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {steps}"),
            ));
        }
        basis.check_design(steps)?;
        let n = basis.n;
        let grid = basis.design(steps);
        let mut plans = Vec::new();
        for (i, o) in objectives.iter().enumerate() {
            let field = format!("objective[{i}] ({})", o.name);
            o.kind.validate(dofs, &field)?;
            for (j, t) in o.add.iter().enumerate() {
                t.kind.validate(dofs, &format!("{field}.add[{j}]"))?;
                if !(t.weight.is_finite()
                    && t.weight > 0.0
                    && t.weight <= crate::limits::MAX_ABS_VALUE)
                {
                    return Err(Error::invalid(
                        format!("{field}.add[{j}].weight"),
                        format!("must be positive, got {}", t.weight),
                    ));
                }
            }
            let kinds: Vec<&Kind> = std::iter::once(&o.kind)
                .chain(o.add.iter().map(|t| &t.kind))
                .collect();
            let needs_full = kinds.iter().any(|k| k.single_phase().is_none());
            let mut design = if needs_full { grid.clone() } else { Vec::new() };
            let full = if needs_full { steps } else { 0 };
            let mut rows = full;
            let mut term_rows = Vec::new();
            for k in &kinds {
                match k.single_phase() {
                    Some(z) => {
                        // Reuse a grid row when the phase is on the grid.
                        let u = z * (steps - 1) as f64;
                        if needs_full && (u - u.round()).abs() < 1e-12 {
                            term_rows.push(u.round() as usize);
                        } else {
                            design.extend(basis.activations(z));
                            term_rows.push(rows);
                            rows += 1;
                        }
                    }
                    None => term_rows.push(0),
                }
            }
            debug_assert_eq!(design.len(), rows * n);
            plans.push(Plan {
                design,
                rows,
                full,
                term_rows,
            });
        }
        Ok(TrajectoryCost {
            basis: basis.clone(),
            steps,
            dofs,
            objectives,
            plans,
        })
    }

    /// The objectives.
    pub fn objectives(&self) -> &[Objective] {
        &self.objectives
    }

    /// Number of DoFs.
    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// Number of time steps.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The basis.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// Evaluate every objective on one weight vector.
    pub fn evaluate_all(&self, w: &[f64]) -> Vec<f64> {
        let mut ws = Vec::new();
        let mut out = [0.0];
        (0..self.objectives.len())
            .map(|k| {
                self.evaluate(k, w, &mut out, &mut ws);
                out[0]
            })
            .collect()
    }
}

impl CostModel for TrajectoryCost {
    fn dim(&self) -> usize {
        self.dofs * self.basis.n
    }

    fn objective_names(&self) -> Vec<String> {
        self.objectives.iter().map(|o| o.name.clone()).collect()
    }

    fn blocks(&self) -> (usize, usize) {
        (self.dofs, self.basis.n)
    }

    fn values_per_sample(&self) -> usize {
        let rows = self.plans.iter().map(|p| p.rows).max().unwrap_or(0);
        self.dofs.saturating_mul(rows)
    }

    fn evaluate(&self, k: usize, samples: &[f64], out: &mut [f64], workspace: &mut Vec<f64>) {
        let plan = &self.plans[k];
        let obj = &self.objectives[k];
        let s = out.len();
        let n = self.basis.n;
        let w = self.dim();
        let p = plan.rows;
        assert_eq!(samples.len(), s * w, "sample batch has the wrong size");
        // Only grow: objectives of different sizes share the workspace, and
        // every entry used is overwritten by the products below.
        if workspace.len() < self.dofs * s * p {
            workspace.resize(self.dofs * s * p, 0.0);
        }
        let phi = faer::MatRef::from_row_major_slice(&plan.design, p, n);
        for d in 0..self.dofs {
            let dst = faer::MatMut::from_column_major_slice_mut(
                &mut workspace[d * s * p..(d + 1) * s * p],
                p,
                s,
            );
            let rhs = faer::MatRef::from_column_major_slice_with_stride(&samples[d * n..], n, s, w);
            faer::linalg::matmul::matmul(dst, faer::Accum::Replace, phi, rhs, 1.0, faer::Par::Seq);
        }
        for (i, o) in out.iter_mut().enumerate() {
            // Sample i of DoF d occupies workspace[d*s*p + i*p .. + p]; a view
            // with stride s*p starting at i*p addresses all DoFs.
            let v = View {
                data: &workspace[i * p..],
                stride: s * p,
                dofs: self.dofs,
            };
            let mut val = obj.kind.eval(&v, plan.term_rows[0], plan.full);
            for (t, &row) in obj.add.iter().zip(&plan.term_rows[1..]) {
                val += t.weight * t.kind.eval(&v, row, plan.full);
            }
            *o = val;
        }
    }
}
