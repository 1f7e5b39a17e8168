//! `ProMP`: a trajectory distribution (the library's [`ProMp`]).

use crate::convert::{arr1, arr2, arr3, err, err_named, finite, guard, value_error, vec1, vec2};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use proguide::io::{promp_from_bytes, promp_to_json};
use proguide::{Basis, Covariance, Demo, FitConfig, Gaussian, PhaseRule, ProMp};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyFloat;
use std::path::{Path, PathBuf};

/// Field names of the library's fit settings and their Python parameters.
const FIT_NAMES: &[(&str, &str)] = &[
    ("basis.n", "n_basis"),
    ("basis.width", "width"),
    ("steps", "steps"),
    ("ridge", "ridge"),
];

/// The native ProMP: a basis, a number of steps and a Gaussian over the
/// DoF-major weights (`proguide.ProMP` wraps it).
#[pyclass(name = "ProMP", module = "proguide._native", frozen)]
#[derive(Clone)]
pub struct PyProMp {
    pub(crate) p: ProMp,
    /// The `orientation_ref` of a pose ProMP file (w, x, y, z), kept so that
    /// `save` writes it back and a guide built from it uses it.
    pub(crate) orientation_ref: Option<[f64; 4]>,
}

impl PyProMp {
    pub(crate) fn new(p: ProMp) -> Self {
        PyProMp {
            p,
            orientation_ref: None,
        }
    }
}

/// A phase rule from its name.
fn phase_rule(phase: &str) -> PyResult<PhaseRule> {
    phase.parse().map_err(err)
}

#[pymethods]
impl PyProMp {
    /// Fit to demonstrations (list of `(n_i, D)` arrays) by ridge regression
    /// and maximum likelihood, exactly as `proguide fit`.
    #[staticmethod]
    #[pyo3(signature = (demos, times, n_basis, steps, width, ridge, phase, dof_names))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        py: Python<'_>,
        demos: Vec<PyReadonlyArray2<'_, f64>>,
        times: Option<Vec<PyReadonlyArray1<'_, f64>>>,
        n_basis: usize,
        steps: usize,
        width: Option<f64>,
        ridge: f64,
        phase: &str,
        dof_names: Option<Vec<String>>,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = FitConfig {
                basis: n_basis,
                width,
                ridge,
                steps,
                phase: phase_rule(phase)?,
            };
            if let Some(t) = &times {
                if t.len() != demos.len() {
                    return Err(value_error(
                        "times",
                        format!("has {} arrays for {} demonstrations", t.len(), demos.len()),
                    ));
                }
            }
            let mut ds = Vec::with_capacity(demos.len());
            for (i, a) in demos.iter().enumerate() {
                let (points, _, d) = vec2(a);
                let mut demo = Demo {
                    dofs: d,
                    points,
                    times: None,
                };
                if let Some(t) = &times {
                    demo = demo
                        .with_times(vec1(&t[i]))
                        .map_err(|e| value_error(&format!("demo {i}"), e))?;
                }
                ds.push(demo);
            }
            if cfg.phase == PhaseRule::Time && times.is_none() {
                return Err(value_error(
                    "phase",
                    "the phase rule \"time\" needs time stamps: give times=[...] (one array per demonstration)",
                ));
            }
            if let (Some(names), Some(d)) = (&dof_names, ds.first()) {
                if names.len() != d.dofs {
                    return Err(value_error(
                        "dof_names",
                        format!("has {} names for {} DoFs", names.len(), d.dofs),
                    ));
                }
            }
            let p = py
                .detach(|| ProMp::fit(&ds, dof_names, &cfg))
                .map_err(|e| err_named(e, FIT_NAMES))?;
            Ok(PyProMp::new(p))
        })
    }

    /// A ProMP from a weight distribution: `mean` (`D N`) and `cov`
    /// (`D N x D N`, full) or `var` (`D N`, diagonal).
    #[staticmethod]
    #[pyo3(signature = (mean, cov, var, n_basis, steps, width, dof_names))]
    #[allow(clippy::too_many_arguments)]
    fn from_weight_distribution(
        mean: PyReadonlyArray1<'_, f64>,
        cov: Option<PyReadonlyArray2<'_, f64>>,
        var: Option<PyReadonlyArray1<'_, f64>>,
        n_basis: usize,
        steps: usize,
        width: Option<f64>,
        dof_names: Option<Vec<String>>,
    ) -> PyResult<Self> {
        guard(|| {
            let mean = vec1(&mean);
            let w = mean.len();
            if n_basis == 0 || !w.is_multiple_of(n_basis) || w == 0 {
                return Err(value_error(
                    "mean",
                    format!(
                        "has {w} weights, which is not a positive multiple of n_basis = {n_basis} \
                         (weights are DoF-major: all n_basis weights of DoF 0, then DoF 1, ...)"
                    ),
                ));
            }
            let dofs = w / n_basis;
            let cov = match (cov, var) {
                (Some(c), None) => full_cov(&c, w)?,
                (None, Some(v)) => Covariance::Diag(vec1(&v)),
                _ => {
                    return Err(value_error(
                        "cov",
                        "give exactly one of cov (full) and var (diagonal)",
                    ))
                }
            };
            let basis = Basis::new(n_basis, width).map_err(|e| err_named(e, FIT_NAMES))?;
            let names = match dof_names {
                Some(n) => {
                    if n.len() != dofs {
                        return Err(value_error(
                            "dof_names",
                            format!("has {} names for {dofs} DoFs", n.len()),
                        ));
                    }
                    n
                }
                None => proguide::promp::default_dof_names(dofs),
            };
            let g = Gaussian::new(mean, cov).map_err(err)?;
            let p = ProMp::new(basis, steps, names, g).map_err(|e| err_named(e, FIT_NAMES))?;
            Ok(PyProMp::new(p))
        })
    }

    /// Read a ProMP JSON file (`proguide.promp.v1`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            let bytes = proguide::io::read_bytes(&path).map_err(err)?;
            Self::from_bytes_at(&bytes, &path)
        })
    }

    /// Parse ProMP JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        guard(|| Self::from_bytes_at(text.as_bytes(), Path::new("<json>")))
    }

    /// Write the ProMP JSON file (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        guard(|| {
            proguide::io::write_promp_with_ref(&path, &self.p, self.orientation_ref).map_err(err)
        })
    }

    /// The ProMP JSON text (pretty-printed, as `save` writes it).
    fn to_json(&self) -> PyResult<String> {
        guard(|| {
            let mut v = promp_to_json(&self.p);
            if let Some(q) = self.orientation_ref {
                if let Some(o) = v.as_object_mut() {
                    o.insert(
                        "orientation_ref".into(),
                        serde_json::Value::from(q.to_vec()),
                    );
                }
            }
            serde_json::to_string_pretty(&v).map_err(|e| value_error("json", e))
        })
    }

    /// Mean trajectory, `(steps, D)`.
    fn mean_trajectory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| arr2(py, self.p.mean_trajectory(), self.p.steps(), self.p.dofs()))
    }

    /// Per-step variance of each DoF, `(steps, D)`.
    fn var_trajectory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let v: Vec<f64> = self.p.std_trajectory().iter().map(|s| s * s).collect();
            arr2(py, v, self.p.steps(), self.p.dofs())
        })
    }

    /// Trajectory covariance `(steps D, steps D)`; `dof_major` orders the
    /// index as `d * steps + t` (movement_primitives), otherwise `t * D + d`.
    fn cov_trajectory<'py>(
        &self,
        py: Python<'py>,
        dof_major: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let (t_, d_) = (self.p.steps(), self.p.dofs());
            let dim = t_ * d_;
            proguide::limits::checked_product(
                "steps",
                &[dim, dim],
                proguide::limits::MAX_BATCH_VALUES,
                "MAX_BATCH_VALUES ((steps x DoFs)^2)",
            )
            .map_err(err)?;
            let c = py.detach(|| self.p.trajectory_covariance());
            let c = if dof_major {
                let mut out = vec![0.0; dim * dim];
                for r in 0..dim {
                    let (tr, dr) = (r / d_, r % d_);
                    for k in 0..dim {
                        let (tk, dk) = (k / d_, k % d_);
                        out[(dr * t_ + tr) * dim + dk * t_ + tk] = c[r * dim + k];
                    }
                }
                out
            } else {
                c
            };
            arr2(py, c, dim, dim)
        })
    }

    /// The trajectory `(steps, D)` of one weight vector (`D N`).
    fn trajectory<'py>(
        &self,
        py: Python<'py>,
        weights: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let w = vec1(&weights);
            if w.len() != self.p.num_weights() {
                return Err(value_error(
                    "weights",
                    format!(
                        "expected {} weights (DoF-major), got {}",
                        self.p.num_weights(),
                        w.len()
                    ),
                ));
            }
            finite("weights", &w)?;
            arr2(py, self.p.trajectory(&w), self.p.steps(), self.p.dofs())
        })
    }

    /// `n` trajectories `(n, steps, D)` from the seeded stream `proguide
    /// sample --seed` uses (the same weight draws; the trajectories by one
    /// matrix product per chunk of samples, equal to the command line's to
    /// rounding).
    fn sample_trajectories<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        guard(|| {
            let (steps, dofs) = (self.p.steps(), self.p.dofs());
            check_count(n, steps * dofs)?;
            let p = &self.p;
            let flat = py
                .detach(|| {
                    let mut rng = proguide::rng::stream(seed, "cli-sample", 0);
                    let w = p.sample_weights(n, &mut rng)?;
                    Ok::<_, proguide::Error>(crate::batch::trajectories(
                        &p.design(),
                        steps,
                        p.basis().n(),
                        dofs,
                        &w,
                        n,
                    ))
                })
                .map_err(err)?;
            arr3(py, flat, n, steps, dofs)
        })
    }

    /// `n` weight vectors `(n, D N)` from the same stream as `sample_trajectories`.
    fn sample_weights<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let w = self.p.num_weights();
            check_count(n, w)?;
            let s = py
                .detach(|| {
                    let mut rng = proguide::rng::stream(seed, "cli-sample", 0);
                    self.p.sample_weights(n, &mut rng)
                })
                .map_err(err)?;
            arr2(py, s, n, w)
        })
    }

    /// Condition on a via point `y` (`D`) at phase `t` with observation
    /// covariance `y_cov` (`D x D`; None: `1e-6 I`).
    ///
    /// Called in loops, so it takes only what the wrapper's fast path passes
    /// (float64 arrays, a float phase) and reads them without NumPy's borrow
    /// bookkeeping; anything else is a `TypeError`, on which the wrapper
    /// converts and checks the arguments and calls again.
    #[pyo3(signature = (y, t, y_cov=None))]
    fn condition_position(
        &self,
        y: &Bound<'_, PyArray1<f64>>,
        t: &Bound<'_, PyAny>,
        y_cov: Option<&Bound<'_, PyArray2<f64>>>,
    ) -> PyResult<Self> {
        guard(|| {
            let t = t
                .cast::<PyFloat>()
                .map_err(|_| PyTypeError::new_err("t: expected a float"))?
                .value();
            // SAFETY: the GIL is held from here until the values have been
            // read (the conditioning below runs without releasing it), and no
            // code of this extension keeps a mutable view of a caller's array
            // with the GIL released.
            let y = unsafe { y.as_array() };
            // Contiguous arrays (the usual case) are read in place, others copied.
            let y_copy: Vec<f64>;
            let y: &[f64] = match y.as_slice() {
                Some(s) => s,
                None => {
                    y_copy = y.to_vec();
                    &y_copy
                }
            };
            let d = self.p.dofs();
            let sy_copy: Vec<f64>;
            let sy: Option<&[f64]> = match y_cov {
                Some(c) => {
                    // SAFETY: as for `y`.
                    let c = unsafe { c.as_array() };
                    let (r, k) = c.dim();
                    if r != d || k != d {
                        return Err(value_error(
                            "y_cov",
                            format!("expected a {d} x {d} matrix, got {r} x {k}"),
                        ));
                    }
                    match c.to_slice() {
                        Some(s) => Some(s),
                        None => {
                            sy_copy = c.iter().copied().collect();
                            Some(&sy_copy)
                        }
                    }
                }
                None => None,
            };
            let p = self
                .p
                .condition(t, y, sy)
                .map_err(|e| err_named(e, &[("phase", "t"), ("point", "y"), ("var", "y_cov")]))?;
            Ok(PyProMp {
                p,
                orientation_ref: self.orientation_ref,
            })
        })
    }

    /// The same basis, steps and names with another weight distribution
    /// (`var` diagonal or `cov` full).
    #[pyo3(signature = (mean, var=None, cov=None))]
    fn with_weights(
        &self,
        mean: PyReadonlyArray1<'_, f64>,
        var: Option<PyReadonlyArray1<'_, f64>>,
        cov: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<Self> {
        guard(|| {
            let cov = match (var, cov) {
                (Some(v), None) => Covariance::Diag(vec1(&v)),
                (None, Some(c)) => full_cov(&c, self.p.num_weights())?,
                _ => return Err(value_error("cov", "give exactly one of var and cov")),
            };
            let p = self
                .p
                .with_weights(Gaussian::new(vec1(&mean), cov).map_err(err)?)
                .map_err(err)?;
            Ok(PyProMp {
                p,
                orientation_ref: self.orientation_ref,
            })
        })
    }

    /// The `(steps, N)` design matrix (basis activations at `t / (steps - 1)`).
    fn design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| arr2(py, self.p.design(), self.p.steps(), self.p.basis().n()))
    }

    /// Basis activations at phases `z` (`(len(z), N)`).
    fn activations<'py>(
        &self,
        py: Python<'py>,
        z: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let z = vec1(&z);
            finite("z", &z)?;
            let n = self.p.basis().n();
            let out: Vec<f64> = z
                .iter()
                .flat_map(|&x| self.p.basis().activations(x))
                .collect();
            arr2(py, out, z.len(), n)
        })
    }

    /// Mean of the weights (`D N`, DoF-major).
    #[getter]
    fn weight_mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.p.weights().mean.clone())
    }

    /// Full covariance of the weights (`D N x D N`).
    #[getter]
    fn weight_cov<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let w = self.p.num_weights();
        arr2(py, self.p.weights().full_cov(), w, w)
    }

    /// Variances of the weights (the covariance's diagonal).
    #[getter]
    fn weight_var<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.p.weights().variances())
    }

    /// True when the covariance is stored diagonal (PRO's output).
    #[getter]
    fn is_diagonal(&self) -> bool {
        matches!(self.p.weights().cov, Covariance::Diag(_))
    }

    /// Number of DoFs `D`.
    #[getter]
    fn n_dims(&self) -> usize {
        self.p.dofs()
    }

    /// Basis functions per DoF `N`.
    #[getter]
    fn n_basis(&self) -> usize {
        self.p.basis().n()
    }

    /// Time steps `T`.
    #[getter]
    fn steps(&self) -> usize {
        self.p.steps()
    }

    /// Basis width `b` (phase units).
    #[getter]
    fn width(&self) -> f64 {
        self.p.basis().width()
    }

    /// Basis centers.
    #[getter]
    fn centers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.p.basis().centers().to_vec())
    }

    /// DoF names.
    #[getter]
    fn dof_names(&self) -> Vec<String> {
        self.p.dof_names().to_vec()
    }

    /// Reference orientation `(w, x, y, z)` of a pose ProMP file, if any.
    #[getter]
    fn orientation_ref(&self) -> Option<[f64; 4]> {
        self.orientation_ref
    }
}

impl PyProMp {
    fn from_bytes_at(bytes: &[u8], path: &Path) -> PyResult<Self> {
        let p = promp_from_bytes(bytes, path).map_err(err)?;
        let text = std::str::from_utf8(bytes).unwrap_or("");
        let orientation_ref =
            match proguide::io::parse_json(text.trim_start_matches('\u{feff}'), path) {
                Ok(v) => proguide::io::orientation_ref_from_json(&v, path).map_err(err)?,
                Err(e) => return Err(err(e)),
            };
        Ok(PyProMp { p, orientation_ref })
    }
}

/// A full weight covariance, checked as the ProMP file reader checks one:
/// `w x w`, finite, symmetric within the file format's tolerance, positive
/// semi-definite (the sampler's tolerance).
fn full_cov(c: &PyReadonlyArray2<'_, f64>, w: usize) -> PyResult<Covariance> {
    let (c, r, k) = vec2(c);
    if r != w || k != w {
        return Err(value_error(
            "cov",
            format!("expected a {w} x {w} matrix, got {r} x {k}"),
        ));
    }
    proguide::gaussian::check_full_covariance(&c, w).map_err(err)?;
    Ok(Covariance::Full(c))
}

/// Check a number of samples against the library's limits.
fn check_count(n: usize, per_sample: usize) -> PyResult<()> {
    if n == 0 {
        return Err(value_error("n", "must be at least 1"));
    }
    proguide::limits::check_size("n", n, proguide::limits::MAX_SAMPLES, "MAX_SAMPLES")
        .map_err(err)?;
    proguide::limits::checked_product(
        "n",
        &[n, per_sample],
        proguide::limits::MAX_BATCH_VALUES,
        "MAX_BATCH_VALUES (samples x values per sample)",
    )
    .map_err(err)?;
    Ok(())
}

/// Read demonstrations (`.csv`, `.json` dataset, `.npy`): `(dof_names,
/// [arrays (n_i, D)], [times or None])`.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn read_demos<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(
    Vec<String>,
    Vec<Bound<'py, PyArray2<f64>>>,
    Vec<Option<Bound<'py, PyArray1<f64>>>>,
)> {
    guard(|| {
        let set = proguide::io::read_demos(&path).map_err(err)?;
        let mut arrays = Vec::with_capacity(set.demos.len());
        let mut times = Vec::with_capacity(set.demos.len());
        for d in set.demos {
            let n = d.len();
            arrays.push(arr2(py, d.points, n, d.dofs)?);
            times.push(d.times.map(|t| arr1(py, t)));
        }
        Ok((set.dof_names, arrays, times))
    })
}
