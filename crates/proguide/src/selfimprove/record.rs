//! The loop's records and results (`EnvRecord`, `LoopResult`, observers).

use super::*;

/// What happened to one environment of the loop (one per iteration, given to
/// the [`LoopObserver`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvRecord {
    /// Iteration index `i` (the environment came from `stream(seed, "env", i)`).
    pub index: usize,
    /// The environment.
    pub env: Vec<f64>,
    /// Pre-optimization metrics of GPR+PRO's inferred mean (its best mode's).
    pub gpr_pro: Metrics,
    /// Metrics of the GPR-only baseline's inferred mean (demonstrations only).
    pub gpr_only: Metrics,
    /// Metrics of PRO's optimized mean (what `solved` was applied to).
    pub optimized: Metrics,
    /// Whether the success test passed on PRO's result (then it was added).
    pub solved: bool,
    /// PRO iterations run (by the kept run).
    pub pro_iterations: usize,
    /// Why PRO stopped.
    pub pro_stopped: Stopped,
    /// PRO's error, if it failed numerically (the environment is then unsolved).
    pub pro_error: Option<String>,
    /// Weights whose stored variance was capped at the inferred one
    /// ([`StoredVariance::CapAtInferred`]; 0 when unsolved).
    pub capped_weights: usize,
    /// Jitter on the GP diagonals after this environment (0 normally).
    pub jitter: f64,
    /// Number of environments in the GPR+PRO dataset after this environment.
    pub dataset_size: usize,
    /// The mode PRO's kept run started from.
    #[serde(default)]
    pub start_mode: Mode,
    /// The mode of PRO's kept result (where it was stored when solved).
    #[serde(default)]
    pub mode: Mode,
    /// PRO runs made for this environment (2 when the two best modes were
    /// within [`LoopConfig::mode_margin`]).
    #[serde(default = "one")]
    pub pro_runs: usize,
}

pub(super) fn one() -> usize {
    1
}

/// Receives one [`EnvRecord`] per environment (progress bars, the browser UI).
pub trait LoopObserver {
    /// Called after environment `done - 1` of `total`.
    fn on_env(&mut self, rec: &EnvRecord, done: usize, total: usize);
}

/// A [`LoopObserver`] that does nothing.
pub struct NoLoopObserver;
impl LoopObserver for NoLoopObserver {
    fn on_env(&mut self, _: &EnvRecord, _: usize, _: usize) {}
}

impl<F: FnMut(&EnvRecord, usize, usize)> LoopObserver for F {
    fn on_env(&mut self, rec: &EnvRecord, done: usize, total: usize) {
        self(rec, done, total)
    }
}

/// Wall-clock seconds spent in the parts of [`run_loop`] (not deterministic).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopTiming {
    /// Fitting the initial mapping.
    pub fit: f64,
    /// The GPR-only baseline (all environments).
    pub baseline: f64,
    /// GP inference inside the loop.
    pub infer: f64,
    /// PRO runs (including building the objectives).
    pub pro: f64,
    /// Adding solved environments to the GP.
    pub add: f64,
    /// Held-out evaluation of both mappings.
    pub held_out: f64,
}

/// Everything [`run_loop`] produces.
#[derive(Debug, Clone)]
pub struct LoopResult {
    /// One record per environment, in order.
    pub records: Vec<EnvRecord>,
    /// Environments solved by PRO (added to the dataset).
    pub solved: usize,
    /// Environments not solved (not added).
    pub unsolved: usize,
    /// The final GPR+PRO mapping.
    pub mapping: ModalMapping,
    /// The GPR-only mapping (demonstrations only).
    pub baseline: ModalMapping,
    /// Held-out results of the GPR+PRO mapping.
    pub gpr_pro: HeldOut,
    /// Held-out results of the GPR-only mapping.
    pub gpr_only: HeldOut,
    /// The held-out environments.
    pub held_out_envs: Vec<Vec<f64>>,
    /// Per held-out environment: metrics of GPR+PRO's inferred mean.
    pub held_out_gpr_pro: Vec<Metrics>,
    /// Per held-out environment: metrics of GPR-only's inferred mean.
    pub held_out_gpr_only: Vec<Metrics>,
    /// Per held-out environment: the mode GPR+PRO chose.
    pub held_out_modes: Vec<Mode>,
    /// Total wall-clock seconds.
    pub seconds: f64,
    /// Timing breakdown.
    pub timing: LoopTiming,
    /// Number of times the GP had to raise its jitter level (a refactorization).
    pub jitter_events: usize,
    /// What the automatic choice of `alpha` did ([`LoopConfig::auto_alpha`]).
    pub kernel: Option<KernelReport>,
}

/// Trailing running mean: `out[i]` is the mean of `v[i+1-window ..= i]`
/// (fewer at the start). Used for the learning curves (docs/math.md, window 50).
///
/// # Panics
/// If `window == 0`.
#[track_caller]
pub fn running_mean(v: &[f64], window: usize) -> Vec<f64> {
    assert!(window >= 1, "running_mean: window must be at least 1");
    let mut out = Vec::with_capacity(v.len());
    let mut sum = 0.0;
    for i in 0..v.len() {
        sum += v[i];
        if i >= window {
            sum -= v[i - window];
        }
        let n = (i + 1).min(window);
        // Recompute exactly now and then so rounding never accumulates.
        if i % 1024 == 1023 {
            sum = v[i + 1 - n..=i].iter().sum();
        }
        out.push(sum / n as f64);
    }
    out
}
