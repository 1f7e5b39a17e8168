//! The work of a query (`POST /api/query` and the WebSocket's `query`).

use super::app::AppState;
use super::error::ApiError;
use super::modes::{modes_for, rows, MAX_SAMPLES};
use serde::{Deserialize, Serialize};

/// `POST /api/query` request.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueryReq {
    /// Model name.
    pub model: String,
    /// Environment vector.
    pub env: Vec<f64>,
    /// Number of sampled trajectories (0..=100).
    #[serde(default)]
    pub samples: usize,
    /// Seed of the samples.
    #[serde(default)]
    pub seed: u64,
    /// Exact GP variances instead of the fast path's.
    #[serde(default)]
    pub exact: bool,
}

/// `POST /api/query` response. `mean`, `std` and `samples` are the best
/// mode's; `modes` has every mode, best first.
#[derive(Serialize)]
pub struct QueryResp {
    /// Model name.
    pub model: String,
    /// The best mode's mean trajectory, one point per step.
    pub mean: Vec<Vec<f64>>,
    /// The best mode's standard deviation per step and DoF.
    pub std: Vec<Vec<f64>>,
    /// Trajectories sampled from the best mode's distribution.
    pub samples: Vec<Vec<Vec<f64>>>,
    /// The best mode's name.
    pub mode: String,
    /// Every mode, best first (one for a model of one mode).
    pub modes: Vec<ModeResp>,
    /// The task's obstacles, in the order of the modes' sides.
    pub obstacles: Vec<String>,
    /// Server-side computation time (microseconds).
    pub micros: u64,
}

/// One mode in a [`QueryResp`].
#[derive(Serialize)]
pub struct ModeResp {
    /// Its name (`"cylinder:left"`; `"single"` without obstacles).
    pub name: String,
    /// The mode as a number: bit `i` set when obstacle `i` is passed on
    /// the left.
    pub mode: u32,
    /// Whether its mean passes the task's success test (`null`: not
    /// scored, a model of one mode).
    pub solved: Option<bool>,
    /// The task's objectives averaged over its mean and samples; lower is
    /// better (`null`: not scored, or not finite).
    pub cost: Option<f64>,
    /// Mean trajectory, one point per step.
    pub mean: Vec<Vec<f64>>,
    /// Standard deviation per step and DoF.
    pub std: Vec<Vec<f64>>,
}

/// The work of `/api/query` (shared with the WebSocket).
pub fn do_query(st: &AppState, q: &QueryReq) -> Result<QueryResp, ApiError> {
    let t0 = std::time::Instant::now();
    let s = st.model(&q.model)?;
    if q.samples > MAX_SAMPLES {
        return Err(ApiError::bad(format!(
            "samples: at most {MAX_SAMPLES}, got {}",
            q.samples
        )));
    }
    let all = modes_for(&s, &q.env, q.exact)?;
    let d = s.model.shape.dofs;
    let mut rng = proguide::rng::stream(q.seed, "workbench-samples", 0);
    let samples = all[0]
        .promp
        .sample_trajectories(q.samples, &mut rng)
        .map_err(|e| ApiError::internal(e.to_string()))?
        .iter()
        .map(|t| rows(t, d))
        .collect();
    let modes: Vec<ModeResp> = all
        .into_iter()
        .map(|m| ModeResp {
            mean: rows(&m.promp.mean_trajectory(), d),
            std: rows(&m.promp.std_trajectory(), d),
            name: m.name,
            mode: m.mode.0,
            solved: m.solved,
            cost: m.cost,
        })
        .collect();
    Ok(QueryResp {
        model: s.name.clone(),
        mean: modes[0].mean.clone(),
        std: modes[0].std.clone(),
        samples,
        mode: modes[0].name.clone(),
        modes,
        obstacles: s.model.mapping.obstacles().to_vec(),
        micros: t0.elapsed().as_micros() as u64,
    })
}
