//! A model being served: the file, its fast query path, its mode scorer
//! and the guide settings of its task.

use anyhow::{Context, Result};
use proguide::guide::{GuideConfig, ModeSelect};
use proguide::mapping::{MappingModel, ModalFastPath, TaskInfo};
use std::sync::{Arc, Mutex};

/// Trace tolerance of the low-rank fast path used for queries (see
/// `proguide::mapping::FastPath`): exact means, variances within about
/// `1e-5` relative.
pub const FAST_PATH_TOL: f64 = 1e-8;

/// A model being served: the file's content, its fast query path and its
/// name in the API.
pub struct Served {
    /// Name used by the API (`"model"` fields).
    pub name: String,
    /// Task info of the file (required for serving).
    pub task: TaskInfo,
    /// The model.
    pub model: MappingModel,
    /// Low-rank snapshots for fast queries, one per mode.
    pub fast: ModalFastPath,
    /// The task, rebuilt to score the modes of a multimodal model.
    pub scoring: Option<Box<dyn proguide::task::Task>>,
    /// The mode scorer.
    pub scorer: proguide::modes::Scorer,
    /// Guide settings scaled to the task's world.
    pub guide: GuideConfig,
    /// How a guide session follows the mode the device is in, scaled to
    /// the task's world ([`mode_select`]).
    pub select: ModeSelect,
    /// Cache of the last guide built for requests without a session
    /// (environment bits, the best mode's guide and name).
    pub last_guide: Mutex<Option<CachedGuide>>,
}

/// The best mode's guide of one environment: the environment's bits, the
/// guide and the mode's name ([`Served::last_guide`]).
pub type CachedGuide = (Vec<u64>, Arc<proguide::guide::Guide>, String);

impl Served {
    /// Prepare a model for serving under `name`; it needs task info.
    pub fn new(name: String, model: MappingModel) -> Result<Served> {
        let task = model
            .task
            .clone()
            .context("the model has no \"task\" object (name, env_names); the workbench needs it to draw the task")?;
        model.mapping.prepare_queries();
        let fast = model.mapping.fast_paths(FAST_PATH_TOL)?;
        let scoring = model.scoring_task()?;
        let scorer = proguide::modes::Scorer::new(&model.shape, Default::default())?;
        let guide = guide_config(&task.name).with_lengths(model.guide_lengths());
        let select = mode_select(&task.name);
        Ok(Served {
            name,
            task,
            model,
            fast,
            scoring,
            scorer,
            guide,
            select,
            last_guide: Mutex::new(None),
        })
    }
}

/// Guide settings for a task: the library's defaults are in metres (the
/// arm); the particle world is 10 units wide, so lengths scale by 50.
pub fn guide_config(task: &str) -> GuideConfig {
    let d = GuideConfig::default();
    match task {
        "particle" => GuideConfig {
            k_ref: 20.0,
            sigma_ref: 0.5,
            k_min: 2.0,
            k_max: 60.0,
            f_max: 200.0,
            damping: 0.0,
            ..d
        },
        _ => GuideConfig {
            k_ref: 400.0,
            sigma_ref: 0.01,
            k_min: 40.0,
            k_max: 1600.0,
            f_max: 100.0,
            damping: 0.0,
            ..d
        },
    }
}

/// How a guide session follows the mode the device is in
/// ([`proguide::guide::ModeTracker`]). The page asks for the guide once per
/// 20-ms step of its teleoperation loop, so every evaluation records the
/// position (`every = 1`) and the window is the last 15 (0.3 s, the span of
/// the device server's default at 1 kHz); the observation spread `obs_sd`
/// is the library's 1 cm for the arm (metres) and, like the guide's lengths,
/// 50 times that in the particle world (10 units wide). A guide that is not
/// clear of the task's obstacles is joined again every 3 steps (60 ms, near
/// the device server's 50 ms).
pub fn mode_select(task: &str) -> ModeSelect {
    let d = ModeSelect::default();
    ModeSelect {
        window: 15,
        every: 1,
        retry: 3,
        obs_sd: if task == "particle" { 0.5 } else { d.obs_sd },
        ..d
    }
}
