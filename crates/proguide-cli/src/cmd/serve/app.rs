//! The server's shared state: the models being served, the data folder,
//! the training jobs and the guide sessions.

use super::error::ApiError;
use super::jobs::Jobs;
use super::session::Sessions;
use super::state::Served;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, RwLock};

/// Shared server state.
pub struct AppState {
    /// Models by name.
    pub models: RwLock<BTreeMap<String, Arc<Served>>>,
    /// The data folder (absolute).
    pub data_dir: PathBuf,
    /// Training jobs and the progress channel.
    pub jobs: Jobs,
    /// Guide sessions of HTTP clients (`"session"` in `/api/guide`).
    pub sessions: Sessions,
}

impl AppState {
    /// The model called `name`, or a 404 error naming the loaded ones.
    pub fn model(&self, name: &str) -> std::result::Result<Arc<Served>, ApiError> {
        let models = self.models.read().expect("models lock");
        models.get(name).cloned().ok_or_else(|| {
            let names: Vec<&str> = models.keys().map(|s| s.as_str()).collect();
            ApiError::not_found(format!(
                "unknown model {name:?}; loaded: {}",
                names.join(", ")
            ))
        })
    }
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
