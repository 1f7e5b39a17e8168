//! The JSON API of the workbench and the embedded page.
//!
//! Every error is `{"error": "one line"}` with a 4xx status (5xx only for a
//! failure of the server itself). Requests are parsed from the raw body, so
//! a missing `Content-Type` is accepted; unknown fields are rejected.

use super::app::{dataset_path, AppState};
use super::error::{ApiError, Body};
use super::guide::{do_guide, GuideReq, GuideResp};
use super::modes::{check_env, check_values};
use super::query::{do_query, QueryReq, QueryResp};
use super::state::Served;
use super::train::{self, TrainReq};
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use proguide::Demo;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::sync::Arc;

/// Most points of one demonstration.
pub const MAX_DEMO_POINTS: usize = 5000;
/// Most demonstrations in one `/api/demos` request.
pub const MAX_DEMOS: usize = 20;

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

/// `POST /api/query`
pub async fn query(
    State(st): State<Arc<AppState>>,
    Body(q): Body<QueryReq>,
) -> Result<Json<QueryResp>, ApiError> {
    do_query(&st, &q).map(Json)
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

/// `POST /api/train`: start a job; progress goes to the WebSocket.
pub async fn train(
    State(st): State<Arc<AppState>>,
    Body(r): Body<TrainReq>,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let id = train::start(&st, r)?;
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
