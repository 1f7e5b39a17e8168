//! The work of a guide request (`POST /api/guide` and the WebSocket's
//! `guide`): the force of the virtual guide at the device's position.

use super::app::AppState;
use super::error::ApiError;
use super::modes::{check_env, check_values, modes_for};
use super::session::GuideSession;
use proguide::guide::{Guide, GuideInput};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `POST /api/guide` request.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuideReq {
    /// Model name.
    pub model: String,
    /// Environment vector.
    pub env: Vec<f64>,
    /// Device (master or slave) position, one value per position DoF.
    pub pos: Vec<f64>,
    /// Phase of the previous answer (none: search the whole mean).
    #[serde(default)]
    pub prev_phase: Option<f64>,
    /// Velocity for damping (optional).
    #[serde(default)]
    pub vel: Option<Vec<f64>>,
    /// Position of the master device when `pos` is a slave's (the page's
    /// mouse): in a session, its recent values choose the mode (default:
    /// `pos`). The force is always for `pos`.
    #[serde(default)]
    pub master: Option<Vec<f64>>,
    /// HTTP: the name of the client's guide session, which follows the
    /// mode the device is in across requests (none: every request starts
    /// on the best mode). Over the WebSocket the connection is the session
    /// and this field is ignored.
    #[serde(default)]
    pub session: Option<String>,
    /// Start the session over: forget the recorded positions, start on
    /// the best mode (e.g. at the start of a run).
    #[serde(default)]
    pub reset: bool,
}

/// `POST /api/guide` response.
#[derive(Serialize)]
pub struct GuideResp {
    /// Force on the device.
    pub force: Vec<f64>,
    /// Phase of the closest point of the mean.
    pub phase: f64,
    /// Eigen-stiffnesses across the mean (ascending).
    pub stiffness: Vec<f64>,
    /// Mean position at the phase.
    pub mean: Vec<f64>,
    /// Distance from the mean across its tangent.
    pub distance: f64,
    /// The name of the mode whose guide acts.
    pub mode: String,
    /// Mode changes in the session since it (re)started (0 without one).
    pub mode_switches: u64,
}

/// The work of `/api/guide` (shared with the WebSocket, which passes the
/// connection's session). Without a session, the best mode's guide of the
/// last environment is cached per model.
pub fn do_guide(
    st: &AppState,
    g: &GuideReq,
    session: Option<&mut GuideSession>,
) -> Result<GuideResp, ApiError> {
    let s = st.model(&g.model)?;
    check_env(&s, &g.env)?;
    let p = s.model.shape.dofs.min(3);
    if g.pos.len() != p {
        return Err(ApiError::bad(format!(
            "pos: the model {:?} guides {p} position values, got {}",
            s.name,
            g.pos.len()
        )));
    }
    check_values("pos", &g.pos)?;
    if let Some(z) = g.prev_phase {
        if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
            return Err(ApiError::bad(format!(
                "prev_phase: must be within [0, 1], got {z}"
            )));
        }
    }
    if s.model.shape.dofs > 3 {
        return Err(ApiError::bad(format!(
            "the model {:?} has {} DoFs; the workbench guides 2-D or 3-D position models",
            s.name, s.model.shape.dofs
        )));
    }
    let mut input = GuideInput::at(&g.pos)
        .map_err(|e| ApiError::bad(e.to_string()))?
        .with_prev_phase(g.prev_phase);
    if let Some(v) = &g.vel {
        if v.len() != p {
            return Err(ApiError::bad(format!(
                "vel: expected {p} values, got {}",
                v.len()
            )));
        }
        check_values("vel", v)?;
        let mut a = [0.0; 3];
        a[..p].copy_from_slice(v);
        input = input.with_velocity(a);
    }
    let mut pos = [0.0; 3];
    pos[..p].copy_from_slice(&g.pos);
    let mut master = pos;
    if let Some(m) = &g.master {
        if m.len() != p {
            return Err(ApiError::bad(format!(
                "master: expected {p} values, got {}",
                m.len()
            )));
        }
        check_values("master", m)?;
        master[..p].copy_from_slice(m);
    }
    let answer = |guide: &Guide, mode: &str, switches: u64| -> Result<GuideResp, ApiError> {
        let out = guide
            .eval(&input)
            .map_err(|e| ApiError::bad(e.to_string()))?;
        Ok(GuideResp {
            force: out.force().to_vec(),
            phase: out.phase,
            stiffness: out.stiffness().to_vec(),
            mean: out.mean[..p].to_vec(),
            distance: out.distance,
            mode: mode.to_string(),
            mode_switches: switches,
        })
    };
    if let Some(sess) = session {
        let f = sess.follow(&s, &g.env, &pos, &master, g.reset)?;
        return answer(f.guide, f.mode, f.switches);
    }
    if let Some(id) = &g.session {
        let sess = st.sessions.get(id)?;
        let mut sess = sess.lock().expect("guide session");
        let f = sess.follow(&s, &g.env, &pos, &master, g.reset)?;
        return answer(f.guide, f.mode, f.switches);
    }
    let key: Vec<u64> = g.env.iter().map(|x| x.to_bits()).collect();
    let cached = {
        let c = s.last_guide.lock().expect("guide cache");
        c.as_ref()
            .filter(|(k, _, _)| *k == key)
            .map(|(_, g, n)| (g.clone(), n.clone()))
    };
    let (guide, name) = match cached {
        Some(x) => x,
        None => {
            let best = modes_for(&s, &g.env, false)?.swap_remove(0);
            let guide = Arc::new(
                Guide::new(&best.promp, None, &s.guide)
                    .map_err(|e| ApiError::bad(e.to_string()))?,
            );
            *s.last_guide.lock().expect("guide cache") =
                Some((key, guide.clone(), best.name.clone()));
            (guide, best.name)
        }
    };
    answer(&guide, &name, 0)
}
