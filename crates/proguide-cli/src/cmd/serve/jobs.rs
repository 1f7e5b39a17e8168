//! The job table of the workbench: each job's last state, and the channel
//! that broadcasts progress and model changes to every WebSocket client.

use serde_json::Value;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::broadcast;

/// The job table and the progress channel.
pub struct Jobs {
    /// Serializes writes of dataset files.
    pub files: tokio::sync::Mutex<()>,
    /// Progress and model-change events (JSON text) for the WebSocket clients.
    pub events: broadcast::Sender<String>,
    table: Mutex<HashMap<u64, Value>>,
    pub(super) next: AtomicU64,
    pub(super) busy: Arc<AtomicBool>,
}

impl Default for Jobs {
    fn default() -> Self {
        Self::new()
    }
}

impl Jobs {
    /// No jobs yet.
    pub fn new() -> Jobs {
        Jobs {
            files: tokio::sync::Mutex::new(()),
            events: broadcast::channel(1024).0,
            table: Mutex::new(HashMap::new()),
            next: AtomicU64::new(1),
            busy: Arc::new(AtomicBool::new(false)),
        }
    }

    /// The last state of job `id`.
    pub fn status(&self, id: u64) -> Option<Value> {
        self.table.lock().expect("jobs").get(&id).cloned()
    }

    /// Record job `id`'s state and broadcast it.
    pub(super) fn publish(&self, id: u64, v: Value) {
        self.table.lock().expect("jobs").insert(id, v.clone());
        // No receivers is fine.
        let _ = self.events.send(v.to_string());
    }
}

/// Clears the busy flag when the job thread ends, however it ends.
pub(super) struct Busy(pub(super) Arc<AtomicBool>);
impl Drop for Busy {
    fn drop(&mut self) {
        self.0.store(false, Ordering::SeqCst);
    }
}
