//! `Guide`: the virtual guide of assisted teleoperation (force towards the
//! mean, stiffness from the variance), evaluated as `proguide guide eval`.

use crate::convert::{err, err_named, guard, value_error};
use crate::promp::PyProMp;
use proguide::guide::{Guide, GuideConfig, GuideInput};
use proguide::pose::{quat_from_wxyz, PoseFrame};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::{Map, Value};

/// A guide built from a 2-D, 3-D or 6-D pose ProMP.
#[pyclass(name = "Guide", module = "proguide._native", frozen)]
pub struct PyGuide {
    guide: Guide,
}

/// Coordinates of a device vector: `lens` allowed lengths, all finite.
fn coords(field: &str, v: &[f64], lens: &[usize]) -> PyResult<()> {
    if !lens.contains(&v.len()) {
        let want: Vec<String> = lens.iter().map(|n| n.to_string()).collect();
        return Err(value_error(
            field,
            format!("expected {} values, got {}", want.join(" or "), v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(value_error(
            field,
            format!("value {i} is not finite ({})", v[i]),
        ));
    }
    Ok(())
}

#[pymethods]
impl PyGuide {
    /// Build a guide; `config_json` holds the force-law settings to change
    /// (fields of the library's `GuideConfig`), `q_ref` the reference
    /// orientation (w, x, y, z) of a 6-D pose ProMP.
    #[new]
    #[pyo3(signature = (promp, config_json, q_ref=None))]
    fn new(promp: &PyProMp, config_json: &str, q_ref: Option<Vec<f64>>) -> PyResult<Self> {
        guard(|| {
            let given: Map<String, Value> = match serde_json::from_str(config_json) {
                Ok(Value::Object(m)) => m,
                _ => return Err(value_error("gains", "expected keyword settings")),
            };
            let mut base = serde_json::to_value(GuideConfig::default())
                .map_err(|e| value_error("gains", e))?;
            let obj = base
                .as_object_mut()
                .ok_or_else(|| value_error("gains", "internal: settings are not an object"))?;
            for (k, v) in given {
                if !obj.contains_key(&k) {
                    let mut names: Vec<&String> = obj.keys().collect();
                    names.sort();
                    let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
                    return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                        "Guide() got an unexpected setting {k:?}; settings: {}",
                        names.join(", ")
                    )));
                }
                obj.insert(k, v);
            }
            let cfg: GuideConfig =
                serde_json::from_value(base).map_err(|e| value_error("gains", e))?;
            cfg.validate().map_err(|e| err_named(e, &[]))?;
            let q = q_ref.or_else(|| promp.orientation_ref.map(|q| q.to_vec()));
            let frame = match q {
                Some(q) => {
                    coords("q_ref", &q, &[4])?;
                    Some(PoseFrame::new(
                        quat_from_wxyz([q[0], q[1], q[2], q[3]])
                            .map_err(|e| value_error("q_ref", e))?,
                    ))
                }
                None => None,
            };
            let guide = Guide::new(&promp.p, frame, &cfg).map_err(err)?;
            Ok(PyGuide { guide })
        })
    }

    /// Evaluate at a device position (and orientation, velocity, previous
    /// phase): the dict `proguide guide eval` prints.
    #[pyo3(signature = (pos, quat=None, vel=None, prev_phase=None))]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        pos: Vec<f64>,
        quat: Option<Vec<f64>>,
        vel: Option<Vec<f64>>,
        prev_phase: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let g = &self.guide;
            let p = g.positions();
            coords("pos", &pos, &[p])?;
            if let Some(z) = prev_phase {
                if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
                    return Err(value_error(
                        "prev_phase",
                        format!("must be a phase in [0, 1], got {z}"),
                    ));
                }
            }
            let mut input = GuideInput::at(&pos)
                .map_err(err)?
                .with_prev_phase(prev_phase);
            if let Some(v) = &vel {
                coords("vel", v, &[p])?;
                let mut vv = [0.0; 3];
                vv[..p].copy_from_slice(v);
                input = input.with_velocity(vv);
            }
            match (&quat, g.has_orientation()) {
                (Some(q), true) => {
                    coords("quat", q, &[4])?;
                    quat_from_wxyz([q[0], q[1], q[2], q[3]]).map_err(|e| value_error("quat", e))?;
                    input = input.with_orientation([q[0], q[1], q[2], q[3]]);
                }
                (None, true) => {
                    return Err(value_error(
                        "quat",
                        "required by a 6-D pose guide (w, x, y, z)",
                    ))
                }
                (Some(_), false) => PyErr::warn(
                    py,
                    &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                    &std::ffi::CString::new(format!(
                        "quat ignored: a {p}-D guide has no orientation"
                    ))
                    .expect("no NUL in the message"),
                    1,
                )?,
                (None, false) => {}
            }
            let out = g.eval(&input).map_err(err)?;
            let n = out.n_stiffness;
            let d = PyDict::new(py);
            d.set_item("force", out.force().to_vec())?;
            d.set_item("torque", out.torque().to_vec())?;
            d.set_item("phase", out.phase)?;
            d.set_item("stiffness", out.stiffness().to_vec())?;
            d.set_item("min_stiffness", out.min_stiffness)?;
            d.set_item(
                "directions",
                out.directions[..n]
                    .iter()
                    .map(|v| v[..p].to_vec())
                    .collect::<Vec<_>>(),
            )?;
            d.set_item(
                "stiffness_matrix",
                out.stiffness_matrix[..p]
                    .iter()
                    .map(|r| r[..p].to_vec())
                    .collect::<Vec<_>>(),
            )?;
            d.set_item(
                "rot_stiffness",
                if g.has_orientation() {
                    out.rot_stiffness.to_vec()
                } else {
                    vec![]
                },
            )?;
            d.set_item("mean", out.mean[..p].to_vec())?;
            d.set_item("tangent", out.tangent[..p].to_vec())?;
            d.set_item("distance", out.distance)?;
            d.set_item("angle", out.angle)?;
            d.set_item("saturated", out.saturated)?;
            Ok(d)
        })
    }

    /// Position DoFs of the guide (2 or 3).
    #[getter]
    fn positions(&self) -> usize {
        self.guide.positions()
    }

    /// True for a 6-D pose guide.
    #[getter]
    fn has_orientation(&self) -> bool {
        self.guide.has_orientation()
    }

    /// The force-law settings in effect.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(self.guide.config()).map_err(|e| value_error("gains", e))?;
        crate::convert::json_to_py(py, &v)
    }
}
