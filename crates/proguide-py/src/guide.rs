//! `Guide`: the virtual guide of assisted teleoperation (force towards the
//! mean, stiffness from the variance), evaluated as `proguide guide eval`.

use crate::convert::{err, err_named, guard, value_error};
use crate::promp::PyProMp;
use proguide::guide::{Guide, GuideConfig, GuideInput, GuideOutput, MappedGuide, ModeSelect};
use proguide::pose::{quat_from_wxyz, PoseFrame};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::de::DeserializeOwned;
use serde::Serialize;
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

/// Settings `T` from keyword settings (its fields to change; `who` names
/// the constructor, `what` the settings in errors).
fn overlay_settings<T: Serialize + DeserializeOwned>(
    base: &T,
    json: &str,
    who: &str,
    what: &str,
) -> PyResult<T> {
    let given: Map<String, Value> = match serde_json::from_str(json) {
        Ok(Value::Object(m)) => m,
        _ => return Err(value_error(what, "expected keyword settings")),
    };
    let mut base = serde_json::to_value(base).map_err(|e| value_error(what, e))?;
    let obj = base
        .as_object_mut()
        .ok_or_else(|| value_error(what, "internal: settings are not an object"))?;
    for (k, v) in given {
        if !obj.contains_key(&k) {
            let mut names: Vec<&String> = obj.keys().collect();
            names.sort();
            let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "{who}() got an unexpected {}setting {k:?}; settings: {}",
                if what == "gains" {
                    String::new()
                } else {
                    format!("{what} ")
                },
                names.join(", ")
            )));
        }
        obj.insert(k, v);
    }
    serde_json::from_value(base).map_err(|e| value_error(what, e))
}

/// The force law from keyword settings (fields of the library's
/// `GuideConfig` to change from `base`).
fn guide_config(base: &GuideConfig, config_json: &str, who: &str) -> PyResult<GuideConfig> {
    let cfg: GuideConfig = overlay_settings(base, config_json, who, "gains")?;
    cfg.validate().map_err(|e| err_named(e, &[]))?;
    Ok(cfg)
}

/// The device state of one evaluation of `g`, checked.
fn guide_input(
    py: Python<'_>,
    g: &Guide,
    pos: &[f64],
    quat: Option<&[f64]>,
    vel: Option<&[f64]>,
    prev_phase: Option<f64>,
) -> PyResult<GuideInput> {
    let p = g.positions();
    coords("pos", pos, &[p])?;
    if let Some(z) = prev_phase {
        if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
            return Err(value_error(
                "prev_phase",
                format!("must be a phase in [0, 1], got {z}"),
            ));
        }
    }
    let mut input = GuideInput::at(pos)
        .map_err(err)?
        .with_prev_phase(prev_phase);
    if let Some(v) = vel {
        coords("vel", v, &[p])?;
        let mut vv = [0.0; 3];
        vv[..p].copy_from_slice(v);
        input = input.with_velocity(vv);
    }
    match (quat, g.has_orientation()) {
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
            &std::ffi::CString::new(format!("quat ignored: a {p}-D guide has no orientation"))
                .expect("no NUL in the message"),
            1,
        )?,
        (None, false) => {}
    }
    Ok(input)
}

/// The dict `proguide guide eval` prints, from one evaluation of `g`.
fn output_dict<'py>(
    py: Python<'py>,
    (p, orientation): (usize, bool),
    out: &GuideOutput,
) -> PyResult<Bound<'py, PyDict>> {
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
        if orientation {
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
            let cfg = guide_config(&GuideConfig::default(), config_json, "Guide")?;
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
            let input = guide_input(py, g, &pos, quat.as_deref(), vel.as_deref(), prev_phase)?;
            let out = g.eval(&input).map_err(err)?;
            output_dict(py, (g.positions(), g.has_orientation()), &out)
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

/// The guide of a mapping at an environment that follows the operator's
/// mode (what `proguide guide serve --model` serves), evaluated in the
/// caller's loop.
#[pyclass(name = "MappedGuide", module = "proguide._native")]
pub struct PyMappedGuide {
    g: MappedGuide,
}

#[pymethods]
impl PyMappedGuide {
    /// Build the guide of `mapping` at `env`; `config_json` holds the
    /// force-law settings to change, `select_json` the mode choice's
    /// (fields of the library's `ModeSelect`).
    #[new]
    fn new(
        py: Python<'_>,
        mapping: &crate::model::PyMapping,
        env: Vec<f64>,
        config_json: &str,
        select_json: &str,
    ) -> PyResult<Self> {
        guard(|| {
            // As `guide serve --model`: the model's task's re-acquisition
            // and end-capture lengths (the arm's 0.03 and 0.05 m), then the gains.
            let base = GuideConfig::default().with_lengths(mapping.model.guide_lengths());
            let cfg = guide_config(&base, config_json, "MappedGuide")?;
            let select: ModeSelect =
                overlay_settings(&ModeSelect::default(), select_json, "MappedGuide", "select")?;
            select.validate().map_err(|e| match e {
                proguide::Error::Invalid { field, message } => {
                    value_error(&format!("select.{field}"), message)
                }
                e => err(e),
            })?;
            mapping.check_env(&env)?;
            let model = mapping.model.clone();
            let g = py
                .detach(|| MappedGuide::new(model, &env, None, cfg, select))
                .map_err(err)?;
            Ok(PyMappedGuide { g })
        })
    }

    /// A new environment: every mode inferred again, the operator's side kept.
    fn set_env(&mut self, py: Python<'_>, env: Vec<f64>) -> PyResult<()> {
        guard(|| {
            let e = self.g.env_dim();
            if env.len() != e {
                return Err(value_error(
                    "env",
                    format!("the mapping expects {e} values, got {}", env.len()),
                ));
            }
            coords("env", &env, &[e])?;
            let g = &mut self.g;
            py.detach(|| g.set_env(&env)).map_err(err)
        })
    }

    /// Evaluate at a device position (and velocity, previous phase): the
    /// dict of `Guide.eval` with the acting mode's name (`"mode"`).
    #[pyo3(signature = (pos, vel=None, prev_phase=None))]
    fn eval<'py>(
        &mut self,
        py: Python<'py>,
        pos: Vec<f64>,
        vel: Option<Vec<f64>>,
        prev_phase: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let input = guide_input(py, self.g.guide(), &pos, None, vel.as_deref(), prev_phase)?;
            // The acting mode before the call: a switch this position asks
            // for acts from the next call.
            let mode = self.g.current_mode();
            let shape = (self.g.guide().positions(), false);
            let out = self.g.eval(&input).map_err(err)?;
            let d = output_dict(py, shape, &out)?;
            d.set_item("mode", mode)?;
            Ok(d)
        })
    }

    /// The acting mode's name.
    #[getter]
    fn mode(&self) -> String {
        self.g.current_mode()
    }

    /// The modes' names, best-scored first at the current environment.
    #[getter]
    fn modes(&self) -> Vec<String> {
        self.g.mode_names()
    }

    /// How many times another mode took over.
    #[getter]
    fn switches(&self) -> usize {
        self.g.switches()
    }

    /// Position DoFs of the guide (2 or 3).
    #[getter]
    fn positions(&self) -> usize {
        self.g.guide().positions()
    }

    /// The force-law settings in effect.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v =
            serde_json::to_value(self.g.guide().config()).map_err(|e| value_error("gains", e))?;
        crate::convert::json_to_py(py, &v)
    }
}
