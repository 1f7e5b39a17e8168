//! `Robot`: a serial chain from a URDF (built in or a file) with forward
//! kinematics, the geometric Jacobian, inverse kinematics, RNEA and CRBA.

use crate::convert::{arr1, arr2, err, finite, guard, value_error, vec1, vec2};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use proguide::robot::{
    chain_from_urdf_file, tool_offset, BuiltinRobot, Chain, IkConfig, IkSolver, IkTarget,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A robot model: the chain from the URDF's root to a tip link.
#[pyclass(name = "Robot", module = "proguide._native", frozen)]
pub struct PyRobot {
    chain: Chain,
}

impl PyRobot {
    /// A joint vector checked against the chain (length, finite).
    fn joints(&self, field: &str, v: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
        let v = vec1(v);
        self.chain.check_joint_vector(field, &v).map_err(err)?;
        Ok(v)
    }
}

/// A pose as a 4 x 4 homogeneous matrix, row-major.
fn homogeneous(p: &Isometry3<f64>) -> Vec<f64> {
    let m = p.to_homogeneous();
    (0..4)
        .flat_map(|i| (0..4).map(move |j| m[(i, j)]))
        .collect()
}

#[pymethods]
impl PyRobot {
    /// A built-in robot (`iiwa14` or `panda`), to `tip` (default: the flange).
    #[staticmethod]
    #[pyo3(signature = (name, tip=None))]
    fn builtin(name: &str, tip: Option<&str>) -> PyResult<Self> {
        guard(|| {
            let r = BuiltinRobot::from_name(name).map_err(|e| match e {
                proguide::Error::Invalid { message, .. } => value_error("name", message),
                other => err(other),
            })?;
            Ok(PyRobot {
                chain: r.chain(tip).map_err(err)?,
            })
        })
    }

    /// A robot from a URDF file, to `tip` (default: the URDF's only end link).
    #[staticmethod]
    #[pyo3(signature = (path, tip=None))]
    fn from_urdf(path: PathBuf, tip: Option<&str>) -> PyResult<Self> {
        guard(|| {
            Ok(PyRobot {
                chain: chain_from_urdf_file(&path, tip).map_err(err)?,
            })
        })
    }

    /// Pose (4 x 4) of the tip (or of a tool `tool_length` along its z
    /// axis), or of `link`, in the base frame.
    #[pyo3(signature = (q, link=None, tool_length=0.0))]
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        link: Option<&str>,
        tool_length: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let q = self.joints("q", &q)?;
            if !tool_length.is_finite() {
                return Err(value_error(
                    "tool_length",
                    format!("must be finite, got {tool_length}"),
                ));
            }
            let p = match link {
                None if tool_length == 0.0 => self.chain.tip_pose(&q),
                None => self.chain.tool_pose(&q, &tool_offset(tool_length)),
                Some(_) if tool_length != 0.0 => {
                    return Err(value_error(
                        "tool_length",
                        "applies to the tip only (not with link=...)",
                    ))
                }
                Some(l) => self.chain.link_pose(&q, l).map_err(err)?,
            };
            arr2(py, homogeneous(&p), 4, 4)
        })
    }

    /// Geometric Jacobian (6 x n, linear rows first) at the tip origin, in
    /// the base frame.
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let q = self.joints("q", &q)?;
            let j = self.chain.jacobian(&q);
            let n = self.chain.dof();
            let v: Vec<f64> = (0..6)
                .flat_map(|i| (0..n).map(move |k| j[(i, k)]))
                .collect();
            arr2(py, v, 6, n)
        })
    }

    /// Inverse dynamics (RNEA): torques for `(q, qd, qdd)` under gravity.
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        qd: PyReadonlyArray1<'_, f64>,
        qdd: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let q = self.joints("q", &q)?;
            let qd = self.joints("qd", &qd)?;
            let qdd = self.joints("qdd", &qdd)?;
            let mut tau = vec![0.0; self.chain.dof()];
            self.chain.rnea(&q, &qd, &qdd, &mut tau);
            Ok(arr1(py, tau))
        })
    }

    /// Joint-space mass matrix (CRBA), n x n.
    fn mass<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let q = self.joints("q", &q)?;
            let m = self.chain.mass_matrix(&q);
            let n = self.chain.dof();
            let v: Vec<f64> = (0..n)
                .flat_map(|i| (0..n).map(move |k| m[(i, k)]))
                .collect();
            arr2(py, v, n, n)
        })
    }

    /// Inverse kinematics from `q0`: `pose` is a 4 x 4 target of the tool
    /// frame, or (with `tool_down`) a position `(3,)` with the tool's z axis
    /// pointing down. Returns a dict: q, converged, position_error,
    /// rotation_error, iterations (as `proguide robot ik`).
    #[pyo3(signature = (pose, q0, tool_length, tool_down))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        pose: PyReadonlyArray2<'_, f64>,
        q0: Option<PyReadonlyArray1<'_, f64>>,
        tool_length: f64,
        tool_down: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let (m, r, c) = vec2(&pose);
            finite("pose", &m)?;
            if !tool_length.is_finite() {
                return Err(value_error(
                    "tool_length",
                    format!("must be finite, got {tool_length}"),
                ));
            }
            let target = if tool_down {
                if r * c != 3 {
                    return Err(value_error(
                        "pose",
                        format!(
                            "with tool_down=True, expected a position (3,), got {r} x {c} values"
                        ),
                    ));
                }
                IkTarget::ToolDown(Vector3::new(m[0], m[1], m[2]))
            } else {
                if r != 4 || c != 4 {
                    return Err(value_error(
                        "pose",
                        format!("expected a 4 x 4 homogeneous matrix, got {r} x {c} (or give a position with tool_down=True)"),
                    ));
                }
                let last = [m[12], m[13], m[14], m[15]];
                if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-9 {
                    return Err(value_error(
                        "pose",
                        format!("the last row must be [0, 0, 0, 1], got {last:?}"),
                    ));
                }
                let rot = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
                let ortho = (rot * rot.transpose() - Matrix3::identity()).abs().max();
                if ortho > 1e-6 || (rot.determinant() - 1.0).abs() > 1e-6 {
                    return Err(value_error(
                        "pose",
                        "the rotation block is not a rotation matrix (orthonormal with determinant 1 to 1e-6)",
                    ));
                }
                let q =
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
                IkTarget::Pose(Isometry3::from_parts(
                    Translation3::new(m[3], m[7], m[11]),
                    q,
                ))
            };
            let seed: Vec<f64> = match &q0 {
                Some(q) => self.joints("q0", q)?,
                None => self
                    .chain
                    .joints()
                    .iter()
                    .map(|j| j.limits.middle())
                    .collect(),
            };
            let solver = IkSolver::new(&self.chain, tool_offset(tool_length), IkConfig::default())
                .map_err(err)?;
            let sol = py.detach(|| solver.solve(&target, &seed));
            let d = PyDict::new(py);
            d.set_item("q", arr1(py, sol.q.clone()))?;
            d.set_item("converged", sol.report.converged)?;
            d.set_item("position_error", sol.report.position_error)?;
            d.set_item("rotation_error", sol.report.rotation_error)?;
            d.set_item("iterations", sol.report.iterations)?;
            Ok(d)
        })
    }

    /// Number of joints `n`.
    #[getter]
    fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// The model's name (the URDF's robot name).
    #[getter]
    fn name(&self) -> String {
        self.chain.name().to_string()
    }

    /// The base link.
    #[getter]
    fn base(&self) -> String {
        self.chain.base_link().to_string()
    }

    /// The tip link.
    #[getter]
    fn tip(&self) -> String {
        self.chain.tip_link().to_string()
    }

    /// Joint names, base to tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain
            .joint_names()
            .into_iter()
            .map(String::from)
            .collect()
    }

    /// The links on the chain (for `fk(q, link=...)`).
    #[getter]
    fn links(&self) -> Vec<String> {
        self.chain.links().iter().map(|l| l.name.clone()).collect()
    }

    /// Lower position limits (`-inf` for continuous joints).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.chain.lower())
    }

    /// Upper position limits (`inf` for continuous joints).
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.chain.upper())
    }
}
