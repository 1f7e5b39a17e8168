//! `proguide serve`: the browser workbench (reference: `docs/workbench.md`).
//!
//! An axum server on a tokio runtime: the page and its assets (embedded in
//! the binary), a JSON API over the loaded mapping models ([`api`]), a
//! WebSocket for live queries and job progress ([`ws`]) and background
//! training jobs ([`jobs`]). Models are held behind a lock as `Arc`s, so a
//! finished training job swaps its model in while requests keep being served.

pub mod api;
pub mod app;
pub mod error;
pub mod guide;
pub mod jobs;
pub mod modes;
pub mod query;
pub mod session;
pub mod state;
pub mod train;
pub mod ws;

use anyhow::{bail, Context, Result};
use app::AppState;
use error::MAX_BODY;
use proguide::mapping::MappingModel;
use state::Served;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

/// Self-improvement iterations of the default particle model trained at
/// start-up (those of `reproduce particle`).
pub const DEFAULT_ITERATIONS: usize = proguide::trainer::particle::ITERATIONS;

/// `proguide serve`
#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on (loopback by default; anything else prints a warning).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Mapping model files (`proguide.mapping.v1` with task info); repeatable.
    /// Without any, the particle and arm models of `reproduce` are trained at
    /// start-up (a minute or two) and cached in the data folder.
    #[arg(long)]
    pub model: Vec<PathBuf>,
    /// Folder for the cached default models, saved demonstrations and trained
    /// models; nothing outside it is written.
    #[arg(long, default_value = "proguide-data")]
    pub data_dir: PathBuf,
    /// Worker threads of the server's runtime.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
}

/// A model name from a file name: its stem, reduced to `[A-Za-z0-9_-]`.
fn name_of(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let s: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "model".into()
    } else {
        s
    }
}

/// A default model: the cached one in `data_dir/models/<name>.json` when it
/// loads and is a model of that task, else trained now by `train` (with
/// progress lines on stderr) and cached there.
fn default_model(
    data_dir: &Path,
    name: &str,
    what: &str,
    train: impl FnOnce(&mut dyn proguide::selfimprove::LoopObserver) -> Result<MappingModel>,
) -> Result<MappingModel> {
    let path = data_dir.join("models").join(format!("{name}.json"));
    if path.exists() {
        match MappingModel::load(&path) {
            Ok(m) if m.task.as_ref().is_some_and(|t| t.name == name) => {
                eprintln!(
                    "proguide serve: using the cached {name} model {}",
                    path.display()
                );
                return Ok(m);
            }
            Ok(_) => eprintln!(
                "proguide serve: {} is not a {name} model; training a new one",
                path.display()
            ),
            Err(e) => {
                eprintln!(
                    "proguide serve: the cached {name} model is unusable ({e}); training a new one"
                )
            }
        }
    }
    eprintln!(
        "proguide serve: training the {name} model ({what}; cached in {})",
        path.display()
    );
    let t0 = std::time::Instant::now();
    let mut last = 0usize;
    let mut progress = |_: &proguide::selfimprove::EnvRecord, done: usize, total: usize| {
        if done * 10 / total.max(1) > last {
            last = done * 10 / total.max(1);
            eprintln!("proguide serve: training the {name} model {done}/{total}");
        }
    };
    let model = train(&mut progress)?;
    std::fs::create_dir_all(path.parent().expect("has parent"))?;
    model.save(&path)?;
    eprintln!(
        "proguide serve: trained the {name} model in {:.1} s ({} environments)",
        t0.elapsed().as_secs_f64(),
        model.mapping.len()
    );
    Ok(model)
}

/// The default particle model (the settings of `reproduce particle`).
fn default_particle(data_dir: &Path) -> Result<MappingModel> {
    let what = format!("{DEFAULT_ITERATIONS} self-improvement iterations, seed 0");
    default_model(data_dir, "particle", &what, |obs| {
        let out = proguide::trainer::particle::run_config(
            proguide::tasks::particle::ParticleTask::default(),
            &proguide::trainer::particle::loop_config(0, DEFAULT_ITERATIONS),
            obs,
        )?;
        Ok(MappingModel::of_task(&out.task, out.result.mapping)?)
    })
}

/// The default arm model: the mapping `reproduce arm` trains (one
/// inference per stored environment, seed 0), without its executions and
/// switching trials.
fn default_arm(data_dir: &Path) -> Result<MappingModel> {
    let cfg = proguide::trainer::arm::ArmConfig::new(0, false);
    let what = "one self-improvement iteration per stored environment, seed 0; about half a minute";
    default_model(data_dir, "arm", what, |obs| {
        Ok(proguide::trainer::arm::train_mapping(&cfg, obs)?.0)
    })
}

/// Load (or train) the models to serve.
fn load_models(a: &ServeArgs, data_dir: &Path) -> Result<BTreeMap<String, Arc<Served>>> {
    let mut out = BTreeMap::new();
    let mut loaded: Vec<(String, MappingModel)> = Vec::new();
    if a.model.is_empty() {
        loaded.push(("particle".into(), default_particle(data_dir)?));
        loaded.push(("arm".into(), default_arm(data_dir)?));
    }
    for p in &a.model {
        let m = MappingModel::load(p)?;
        let mut name = name_of(p);
        let base = name.clone();
        let mut i = 2;
        while loaded.iter().any(|(n, _)| *n == name) {
            name = format!("{base}-{i}");
            i += 1;
        }
        loaded.push((name, m));
    }
    for (name, m) in loaded {
        let s = Served::new(name.clone(), m).with_context(|| format!("model {name:?}"))?;
        out.insert(name, Arc::new(s));
    }
    Ok(out)
}

/// The router of the workbench (page, assets, API, WebSocket).
pub fn router(state: Arc<AppState>) -> axum::Router {
    use axum::routing::{get, post};
    axum::Router::new()
        .route("/", get(api::index))
        .route("/app.js", get(api::app_js))
        .route("/style.css", get(api::style_css))
        .route("/api/models", get(api::models))
        .route("/api/query", post(api::query))
        .route("/api/demos", post(api::demos))
        .route("/api/train", post(api::train))
        .route("/api/jobs/{id}", get(api::job))
        .route("/api/guide", post(api::guide))
        .route("/ws", get(ws::upgrade))
        .fallback(api::not_found)
        .method_not_allowed_fallback(api::method_not_allowed)
        .layer(axum::extract::DefaultBodyLimit::max(MAX_BODY))
        .with_state(state)
}

/// `proguide serve`: load the models, bind, serve until killed.
pub fn run(a: ServeArgs) -> Result<()> {
    if a.threads == 0 || a.threads > 64 {
        bail!("--threads: must be between 1 and 64, got {}", a.threads);
    }
    std::fs::create_dir_all(&a.data_dir)
        .with_context(|| format!("creating the data folder {}", a.data_dir.display()))?;
    let data_dir = std::fs::canonicalize(&a.data_dir)
        .with_context(|| format!("the data folder {}", a.data_dir.display()))?;
    let models = load_models(&a, &data_dir)?;
    let state = Arc::new(AppState {
        models: RwLock::new(models),
        data_dir,
        jobs: jobs::Jobs::new(),
        sessions: session::Sessions::default(),
    });
    if !a.addr.ip().is_loopback() {
        eprintln!(
            "warning: proguide serve is listening on {} — not loopback: anyone who can reach this address can query the models, write demonstrations into the data folder and start training jobs (there is no authentication)",
            a.addr
        );
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(a.threads)
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(a.addr)
            .await
            .with_context(|| format!("binding {}", a.addr))?;
        let local = listener.local_addr()?;
        let names: Vec<String> = state.models.read().expect("lock").keys().cloned().collect();
        eprintln!(
            "proguide serve: models {}; data folder {}",
            names.join(", "),
            state.data_dir.display()
        );
        // The first line on stdout is the address (tests and scripts read it).
        println!("listening on http://{local}");
        use std::io::Write;
        let _ = std::io::stdout().flush();
        // No Nagle delay: the page's small WebSocket answers go out at once.
        use axum::serve::ListenerExt;
        let listener = listener.tap_io(|tcp| {
            let _ = tcp.set_nodelay(true);
        });
        axum::serve(listener, router(state))
            .await
            .context("serving")?;
        Ok::<(), anyhow::Error>(())
    })
}
