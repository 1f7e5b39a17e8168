//! Training jobs (`POST /api/train`): the self-improvement loop on a saved
//! dataset on its own thread, its progress published through the job table
//! ([`super::jobs`]), and the new model swapped in when it finishes.

use super::app::{dataset_path, AppState};
use super::error::ApiError;
use super::jobs::Busy;
use super::state::Served;
use proguide::selfimprove::EnvRecord;
use proguide::tasks::particle::{ParticleTask, StartLayout};
use serde::Deserialize;
use serde_json::{json, Value};
use std::sync::atomic::Ordering;
use std::sync::Arc;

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

/// Most self-improvement iterations a job may ask for.
pub const MAX_ITERATIONS: usize = 5000;
/// Held-out environments a job evaluates at the end (the experiment uses
/// 200; fewer keep a job from the page short).
pub const HELD_OUT: usize = 50;

/// Validate a training request, then run it on its own thread; returns the
/// job id. One job at a time (409 while one runs).
pub fn start(st: &Arc<AppState>, r: TrainReq) -> Result<u64, ApiError> {
    if r.task != "particle" {
        return Err(ApiError::bad(format!(
            "task: {:?} cannot be trained by the workbench; supported: particle",
            r.task
        )));
    }
    if r.iterations == 0 || r.iterations > MAX_ITERATIONS {
        return Err(ApiError::bad(format!(
            "iterations: must be 1 to {MAX_ITERATIONS}, got {}",
            r.iterations
        )));
    }
    let name = r.model.clone().unwrap_or_else(|| r.task.clone());
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(ApiError::bad(format!(
            "model: {name:?} is not a model name (letters, digits, '-' and '_', at most 64)"
        )));
    }
    let path = dataset_path(st, &r.dataset)?;
    if !path.exists() {
        return Err(ApiError::not_found(format!(
            "dataset: no dataset {:?} in the data folder (save demonstrations first)",
            r.dataset
        )));
    }
    let set = proguide::io::read_env_dataset(&path)
        .map_err(|e| ApiError::bad(format!("dataset: {e}")))?;
    let layout = match set.envs.first().map(|(e, _)| e.len()) {
        Some(4) => StartLayout::Fixed,
        Some(6) => StartLayout::Free,
        Some(n) => {
            return Err(ApiError::bad(format!(
                "dataset: environments of {n} values; the particle task needs 4 (xc, yc, xg, yg) or 6 (xs, ys, xc, yc, xg, yg)"
            )))
        }
        None => return Err(ApiError::bad("dataset: no environments")),
    };
    if let Some((e, d)) = set.envs.iter().find(|(_, d)| d.len() < 2) {
        return Err(ApiError::bad(format!(
            "dataset: the environment {e:?} has {} demonstration(s); each needs at least 2",
            d.len()
        )));
    }
    if st.jobs.busy.swap(true, Ordering::SeqCst) {
        return Err(ApiError::conflict(
            "a training job is already running; wait for it to finish",
        ));
    }
    let busy = Busy(st.jobs.busy.clone());
    let id = st.jobs.next.fetch_add(1, Ordering::SeqCst);
    st.jobs.publish(
        id,
        json!({"type": "job", "job": id, "state": "running", "done": 0,
               "total": r.iterations, "model": name}),
    );
    let st = st.clone();
    std::thread::Builder::new()
        .name(format!("train-{id}"))
        .spawn(move || {
            let _busy = busy;
            let v = match run(&st, id, &name, layout, &set, &r, &path) {
                Ok(v) => v,
                Err(e) => json!({"type": "job", "job": id, "state": "failed",
                                 "model": name, "error": e.to_string()}),
            };
            st.jobs.publish(id, v);
        })
        .map_err(|e| ApiError::internal(format!("starting the job: {e}")))?;
    Ok(id)
}

fn run(
    st: &Arc<AppState>,
    id: u64,
    name: &str,
    layout: StartLayout,
    set: &proguide::io::EnvDemoSet,
    r: &TrainReq,
    path: &std::path::Path,
) -> anyhow::Result<Value> {
    let task = ParticleTask {
        start: layout,
        ..ParticleTask::default()
    };
    let source = format!("datasets/{}", path.file_name().unwrap().to_string_lossy());
    let data = proguide::trainer::UserData {
        set: &set.envs,
        source: &source,
        merged_entries: set.merged,
        init_var: None,
    };
    let mut solved = 0usize;
    let mut curve: Vec<[f64; 2]> = Vec::new();
    let step = (r.iterations / 100).max(1);
    let mut observer = |rec: &EnvRecord, done: usize, total: usize| {
        solved += rec.solved as usize;
        if done.is_multiple_of(step) || done == total {
            let rate = solved as f64 / done as f64;
            curve.push([done as f64, rate]);
            st.jobs.publish(
                id,
                json!({"type": "job", "job": id, "state": "running", "done": done,
                       "total": total, "solved": solved, "success_rate": rate,
                       "dataset_size": rec.dataset_size,
                       "clearance": rec.optimized.clearance, "model": name}),
            );
        }
    };
    let out = proguide::trainer::particle::run_with_dataset(
        task,
        data,
        &proguide::selfimprove::LoopConfig {
            held_out: HELD_OUT,
            ..proguide::trainer::particle::loop_config(r.seed, r.iterations)
        },
        &mut observer,
    )?;
    let model = proguide::mapping::MappingModel::of_task(&out.task, out.result.mapping.clone())?;
    let dir = st.data_dir.join("models");
    std::fs::create_dir_all(&dir)?;
    let file = dir.join(format!("{name}.json"));
    model.save(&file)?;
    let served = Served::new(name.to_string(), model)?;
    let envs = served.model.mapping.len();
    st.models
        .write()
        .expect("models lock")
        .insert(name.to_string(), Arc::new(served));
    let _ = st
        .jobs
        .events
        .send(json!({"type": "models", "changed": name}).to_string());
    let s = &out.summary;
    Ok(
        json!({"type": "job", "job": id, "state": "done", "done": r.iterations,
              "total": r.iterations, "solved": s.solved, "model": name,
              "environments": envs, "seconds": s.seconds,
              "held_out_success": s.gpr_pro.success_rate,
              "held_out_success_gpr_only": s.gpr_only.success_rate,
              "file": file.display().to_string()}),
    )
}
