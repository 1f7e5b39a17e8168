//! The JSON API of the workbench and the embedded page.
//!
//! Every error is `{"error": "one line"}` with a 4xx status (5xx only for a
//! failure of the server itself). Requests are parsed from the raw body, so
//! a missing `Content-Type` is accepted; unknown fields are rejected.

use super::{AppState, Served, MAX_BODY};
use axum::body::Bytes;
use axum::extract::{FromRequest, Path as UrlPath, Request, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use proguide::guide::{Guide, GuideInput};
use proguide::{Demo, ProMp};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::sync::Arc;

/// Largest magnitude accepted for an environment value or a position.
pub const MAX_VALUE: f64 = 1e6;
/// Most samples a query may ask for.
pub const MAX_SAMPLES: usize = 100;
/// Most points of one demonstration.
pub const MAX_DEMO_POINTS: usize = 5000;
/// Most demonstrations in one `/api/demos` request.
pub const MAX_DEMOS: usize = 20;

/// An API error: a status and one line of text.
#[derive(Debug)]
pub struct ApiError {
    /// HTTP status (4xx for the caller's mistakes).
    pub status: StatusCode,
    /// One line.
    pub message: String,
}

impl ApiError {
    /// 400 Bad Request.
    pub fn bad(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::BAD_REQUEST,
            message: message.into(),
        }
    }
    /// 404 Not Found.
    pub fn not_found(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::NOT_FOUND,
            message: message.into(),
        }
    }
    /// 409 Conflict.
    pub fn conflict(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::CONFLICT,
            message: message.into(),
        }
    }
    /// 500 (a failure of the server, not of the request).
    pub fn internal(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::INTERNAL_SERVER_ERROR,
            message: message.into(),
        }
    }
    /// The JSON body `{"error": ...}`.
    pub fn body(&self) -> Value {
        json!({ "error": self.message.replace('\n', " ") })
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(self.body())).into_response()
    }
}

/// A JSON request body of type `T`, parsed with our error messages: 413 over
/// 1 MiB, 400 for invalid JSON, unknown fields or wrong types.
pub struct Body<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for Body<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError {
                    status: StatusCode::PAYLOAD_TOO_LARGE,
                    message: format!("request body over {} bytes (1 MiB)", MAX_BODY),
                }
            } else {
                ApiError::bad(format!("reading the request body: {}", r.body_text()))
            }
        })?;
        parse(&bytes).map(Body)
    }
}

/// Parse a JSON request (also used for WebSocket messages).
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    if bytes.len() > MAX_BODY {
        return Err(ApiError {
            status: StatusCode::PAYLOAD_TOO_LARGE,
            message: format!("request body over {} bytes (1 MiB)", MAX_BODY),
        });
    }
    serde_json::from_slice(bytes).map_err(|e| ApiError::bad(format!("invalid request: {e}")))
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

/// `GET /`: the page.
pub async fn index() -> Response {
    asset(
        "text/html; charset=utf-8",
        include_str!("assets/index.html"),
    )
}

/// `GET /app.js`
pub async fn app_js() -> Response {
    asset(
        "text/javascript; charset=utf-8",
        include_str!("assets/app.js"),
    )
}

/// `GET /style.css`
pub async fn style_css() -> Response {
    asset("text/css; charset=utf-8", include_str!("assets/style.css"))
}

/// Any other path.
pub async fn not_found() -> ApiError {
    ApiError::not_found("no such page or endpoint; see /api/models")
}

/// A known path with the wrong method.
pub async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError {
        status: StatusCode::METHOD_NOT_ALLOWED,
        message: format!("method {method} is not allowed on {}", uri.path()),
    }
}

/// One entry of `GET /api/models`.
#[derive(Serialize)]
pub struct ModelInfo {
    name: String,
    task: String,
    layout: Option<String>,
    env_names: Vec<String>,
    env_ranges: Vec<[f64; 2]>,
    dofs: usize,
    dof_names: Vec<String>,
    steps: usize,
    environments: usize,
}

fn info(s: &Served) -> ModelInfo {
    ModelInfo {
        name: s.name.clone(),
        task: s.task.name.clone(),
        layout: s.task.layout.clone(),
        env_names: s.task.env_names.clone(),
        env_ranges: s.task.env_ranges.clone(),
        dofs: s.model.shape.dofs,
        dof_names: s.model.shape.dof_names.clone(),
        steps: s.model.shape.steps,
        environments: s.model.mapping.len(),
    }
}

/// `GET /api/models`
pub async fn models(State(st): State<Arc<AppState>>) -> Json<Vec<ModelInfo>> {
    let models = st.models.read().expect("models lock");
    Json(models.values().map(|s| info(s)).collect())
}

/// Check an environment vector against a model.
pub fn check_env(s: &Served, env: &[f64]) -> Result<(), ApiError> {
    let e = s.model.mapping.env_dim();
    if env.len() != e {
        return Err(ApiError::bad(format!(
            "env: the model {:?} ({}: {}) expects {e} values, got {}",
            s.name,
            s.task.name,
            s.task.env_names.join(", "),
            env.len()
        )));
    }
    check_values("env", env)
}

fn check_values(field: &str, v: &[f64]) -> Result<(), ApiError> {
    if let Some(i) = v
        .iter()
        .position(|x| !(x.is_finite() && x.abs() <= MAX_VALUE))
    {
        return Err(ApiError::bad(format!(
            "{field}[{i}]: must be a finite number within ±{MAX_VALUE:e}, got {}",
            v[i]
        )));
    }
    Ok(())
}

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

fn rows(flat: &[f64], d: usize) -> Vec<Vec<f64>> {
    flat.chunks_exact(d).map(|c| c.to_vec()).collect()
}

/// One mode of a mapping query: the mode, its weights' mean and variance.
type ModeQuery = (proguide::mapping::Mode, Vec<f64>, Vec<f64>);

/// One mode's distribution for an environment, with its score
/// ([`modes_for`]).
pub struct ModeDist {
    /// The mode.
    pub mode: proguide::mapping::Mode,
    /// Its name.
    pub name: String,
    /// Whether its mean passes the task's success test (`None`: not scored).
    pub solved: Option<bool>,
    /// Its cost (`None`: not scored).
    pub cost: Option<f64>,
    /// Its distribution.
    pub promp: ProMp,
}

/// Every mode's distribution a served model gives for `env` (the fast
/// path unless `exact`), best first: a multimodal model's modes scored by
/// the task ([`proguide::modes::Scorer`]: solved first, then the lower
/// cost); a model of one mode gives it unscored.
pub fn modes_for(s: &Served, env: &[f64], exact: bool) -> Result<Vec<ModeDist>, ApiError> {
    check_env(s, env)?;
    let q = if exact {
        s.model.mapping.query(env)
    } else {
        s.fast.query(env)
    }
    .map_err(|e| ApiError::bad(e.to_string()))?;
    let scores = match (&s.scoring, q.len()) {
        (Some(task), n) if n > 1 => {
            let cands: Vec<(proguide::mapping::Mode, &[f64], &[f64])> =
                q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
            Some(
                s.scorer
                    .score(task.as_ref(), env, &cands)
                    .map_err(|e| ApiError::internal(e.to_string()))?,
            )
        }
        _ => None,
    };
    // Each mode's (mode, mean, variance), taken out in the scored order.
    let mut q: Vec<Option<ModeQuery>> = q.into_iter().map(Some).collect();
    let order: Vec<(proguide::mapping::Mode, Option<bool>, Option<f64>)> = match scores {
        Some(sc) => sc
            .into_iter()
            .map(|x| (x.mode, Some(x.solved), x.cost.is_finite().then_some(x.cost)))
            .collect(),
        None => q
            .iter()
            .map(|e| (e.as_ref().expect("all there").0, None, None))
            .collect(),
    };
    order
        .into_iter()
        .map(|(mode, solved, cost)| {
            let (_, mean, var) = q
                .iter_mut()
                .find(|e| e.as_ref().is_some_and(|e| e.0 == mode))
                .and_then(Option::take)
                .expect("a scored mode was queried");
            let promp = s
                .model
                .shape
                .promp(mean, var)
                .map_err(|e| ApiError::internal(e.to_string()))?;
            Ok(ModeDist {
                mode,
                name: s.model.mapping.mode_name(mode),
                solved,
                cost,
                promp,
            })
        })
        .collect()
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

/// `POST /api/query`
pub async fn query(
    State(st): State<Arc<AppState>>,
    Body(q): Body<QueryReq>,
) -> Result<Json<QueryResp>, ApiError> {
    do_query(&st, &q).map(Json)
}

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
    session: Option<&mut super::session::GuideSession>,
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

/// `POST /api/guide`
pub async fn guide(
    State(st): State<Arc<AppState>>,
    Body(g): Body<GuideReq>,
) -> Result<Json<GuideResp>, ApiError> {
    do_guide(&st, &g, None).map(Json)
}

/// `POST /api/demos` request.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemosReq {
    /// Model name (the dataset is `datasets/<model>.json` in the data folder).
    pub model: String,
    /// Environment vector the demonstrations were drawn in.
    pub env: Vec<f64>,
    /// Demonstrations: points, one value per DoF.
    pub demos: Vec<Vec<Vec<f64>>>,
}

/// A dataset file name: `[A-Za-z0-9_-]{1,64}`, optionally with `.json`;
/// the file is `datasets/<name>.json` under the data folder.
pub fn dataset_path(st: &AppState, name: &str) -> Result<std::path::PathBuf, ApiError> {
    let stem = name.strip_suffix(".json").unwrap_or(name);
    if stem.is_empty()
        || stem.len() > 64
        || !stem
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(ApiError::bad(format!(
            "dataset: {name:?} is not a dataset name (letters, digits, '-' and '_', at most 64; no paths)"
        )));
    }
    Ok(st.data_dir.join("datasets").join(format!("{stem}.json")))
}

/// `POST /api/demos`: append to the model's dataset.
pub async fn demos(
    State(st): State<Arc<AppState>>,
    Body(r): Body<DemosReq>,
) -> Result<Json<Value>, ApiError> {
    let s = st.model(&r.model)?;
    check_env(&s, &r.env)?;
    let d = s.model.shape.dofs;
    if r.demos.is_empty() || r.demos.len() > MAX_DEMOS {
        return Err(ApiError::bad(format!(
            "demos: need 1 to {MAX_DEMOS} demonstrations, got {}",
            r.demos.len()
        )));
    }
    let mut parsed = Vec::with_capacity(r.demos.len());
    for (i, demo) in r.demos.iter().enumerate() {
        if demo.len() < 2 || demo.len() > MAX_DEMO_POINTS {
            return Err(ApiError::bad(format!(
                "demos[{i}]: need 2 to {MAX_DEMO_POINTS} points, got {}",
                demo.len()
            )));
        }
        for (j, p) in demo.iter().enumerate() {
            if p.len() != d {
                return Err(ApiError::bad(format!(
                    "demos[{i}][{j}]: has {} values, the model has {d} DoFs",
                    p.len()
                )));
            }
            check_values(&format!("demos[{i}][{j}]"), p)?;
        }
        parsed.push(Demo::from_rows(demo).map_err(|e| ApiError::bad(format!("demos[{i}]: {e}")))?);
    }
    let path = dataset_path(&st, &s.name)?;
    // One writer at a time (read, append, write atomically).
    let _guard = st.jobs.files.lock().await;
    let mut set = if path.exists() {
        proguide::io::read_env_dataset(&path)
            .map_err(|e| ApiError::conflict(format!("the existing dataset is unreadable: {e}")))?
    } else {
        let names = if s.model.shape.dof_names.len() == d {
            s.model.shape.dof_names.clone()
        } else {
            proguide::promp::default_dof_names(d)
        };
        proguide::io::EnvDemoSet {
            dof_names: names,
            envs: Vec::new(),
            merged: 0,
        }
    };
    let added = parsed.len();
    match set.envs.iter_mut().find(|(e, _)| *e == r.env) {
        Some((_, ds)) => ds.extend(parsed),
        None => set.envs.push((r.env.clone(), parsed)),
    }
    std::fs::create_dir_all(path.parent().expect("has parent"))
        .map_err(|e| ApiError::internal(format!("creating the datasets folder: {e}")))?;
    proguide::io::write_env_dataset(&path, &set).map_err(|e| ApiError::internal(e.to_string()))?;
    let total: usize = set.envs.iter().map(|(_, d)| d.len()).sum();
    let in_env = set
        .envs
        .iter()
        .find(|(e, _)| *e == r.env)
        .map_or(0, |(_, d)| d.len());
    Ok(Json(json!({
        "dataset": format!("{}.json", s.name),
        "path": path.display().to_string(),
        "added": added,
        "environments": set.envs.len(),
        "demos": total,
        "demos_in_env": in_env,
    })))
}

/// `POST /api/train` request.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainReq {
    /// Task to train (`particle`).
    pub task: String,
    /// Dataset name in the data folder (as returned by `/api/demos`).
    pub dataset: String,
    /// Self-improvement iterations (1..=5000).
    pub iterations: usize,
    /// Name of the model to create or replace (default: the task's name).
    #[serde(default)]
    pub model: Option<String>,
    /// Seed of the loop.
    #[serde(default)]
    pub seed: u64,
}

/// `POST /api/train`: start a job; progress goes to the WebSocket.
pub async fn train(
    State(st): State<Arc<AppState>>,
    Body(r): Body<TrainReq>,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let id = super::jobs::start(&st, r)?;
    Ok((StatusCode::ACCEPTED, Json(json!({ "job": id }))))
}

/// `GET /api/jobs/{id}`: a job's last state.
pub async fn job(
    State(st): State<Arc<AppState>>,
    UrlPath(id): UrlPath<String>,
) -> Result<Json<Value>, ApiError> {
    let id: u64 = id
        .parse()
        .map_err(|_| ApiError::bad(format!("job id: not a number: {id:?}")))?;
    st.jobs
        .status(id)
        .map(Json)
        .ok_or_else(|| ApiError::not_found(format!("no job {id}")))
}
