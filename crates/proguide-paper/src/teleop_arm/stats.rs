//! The study's numbers: a condition's summary ([`ConditionSummary`], shared with the beam study), the re-inference latency and `summary.json`.

use super::*;

/// The teleoperated arm's own numbers of a condition (beside the shared
/// ones of [`ConditionSummary`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmCondition {
    /// Mean of the trials' smallest signed distance to the cylinder, m.
    pub min_clearance_mean: f64,
    /// Of the collisions, the fraction that came after a scene change.
    pub collisions_after_change: f64,
    /// Largest commanded-to-actual tool-tip distance over all trials, m.
    pub max_tracking_error_m: f64,
    /// Mean of the trials' RMS tracking error, m.
    pub rms_tracking_error_m: f64,
    /// Largest IK position error of any tick, m.
    pub max_ik_error_m: f64,
}

/// Rates and means of one condition: a collision is the arm touching the
/// cylinder, success is reaching the target without one.
pub type ConditionSummary = crate::summary::ConditionSummary<ArmCondition>;

impl TrialOutcome for TeleopTrial {
    fn collided(&self) -> bool {
        self.collided
    }
    fn completed(&self) -> bool {
        self.completed
    }
    fn succeeded(&self) -> bool {
        self.success
    }
    fn completion_time(&self) -> Option<f64> {
        self.completion_time
    }
    fn effort(&self) -> f64 {
        self.effort
    }
    fn guide_effort(&self) -> f64 {
        self.guide_effort
    }
}

/// Summarize trials.
pub fn summarize(trials: &[TeleopTrial]) -> ConditionSummary {
    let n = trials.len().max(1) as f64;
    let mean = |f: &dyn Fn(&TeleopTrial) -> f64| trials.iter().map(f).sum::<f64>() / n;
    let coll = trials.iter().filter(|t| t.collided).count();
    let extra = ArmCondition {
        min_clearance_mean: mean(&|t| t.min_clearance),
        collisions_after_change: if coll == 0 {
            0.0
        } else {
            trials.iter().filter(|t| t.collision_after_change).count() as f64 / coll as f64
        },
        max_tracking_error_m: trials
            .iter()
            .map(|t| t.max_tracking_error)
            .fold(0.0, f64::max),
        rms_tracking_error_m: mean(&|t| t.rms_tracking_error),
        max_ik_error_m: trials.iter().map(|t| t.max_ik_error).fold(0.0, f64::max),
    };
    crate::summary::summarize_condition(trials, extra)
}

/// Measured re-inference latency (GP inference plus guide rebuild), ms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Latency {
    /// Re-inferences timed.
    pub count: usize,
    /// Median, ms.
    pub median: f64,
    /// Mean, ms.
    pub mean: f64,
    /// 95th percentile, ms.
    pub p95: f64,
    /// Largest, ms.
    pub max: f64,
}

impl Latency {
    /// Statistics of the timings.
    pub fn of(v: &[f64]) -> Latency {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let at = |q: f64| {
            if n == 0 {
                f64::NAN
            } else {
                s[((q * (n - 1) as f64).round() as usize).min(n - 1)]
            }
        };
        Latency {
            count: n,
            median: crate::summary::median(&s),
            mean: if n == 0 {
                f64::NAN
            } else {
                s.iter().sum::<f64>() / n as f64
            },
            p95: at(0.95),
            max: at(1.0),
        }
    }
}

/// The study's summary (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct TeleopSummary {
    /// Trials per condition.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// Without the guide.
    pub unguided: ConditionSummary,
    /// With the guide.
    pub guided: ConditionSummary,
    /// Guided collision rate over unguided (NaN when the unguided rate is 0).
    pub collision_rate_ratio: f64,
    /// Measured re-inference latency after each change (guided trials).
    pub reinfer_ms: Latency,
    /// Scene changes of the guided trials scheduled before each trial ended,
    /// made or skipped (both conditions schedule the same ones).
    pub changes: usize,
    /// Of them, cylinder moves (made or skipped).
    pub cylinder_moves: usize,
    /// Changes skipped because no candidate position was free.
    pub skipped_changes: usize,
    /// Variants of the guided condition on the same trials
    /// ([`run_variants`]; empty unless [`TeleopSettings::variants`]).
    pub variants: Vec<TeleopVariant>,
    /// Seconds of the whole study.
    pub seconds: f64,
    /// The settings.
    pub settings: TeleopSettings,
}

/// One variant of the guided condition, run on the same trials (scenes,
/// changes, misperceptions and noise) as the study.
#[derive(Debug, Clone, Serialize)]
pub struct TeleopVariant {
    /// Short name (`as_inferred`, `as_inferred_withhold_0.06`, `reference_guide`, `reference_guide_withhold_0.06`).
    pub name: String,
    /// What differs from the study's guided condition.
    pub description: String,
    /// The guided trials' rates.
    pub guided: ConditionSummary,
    /// Their collision rate over the unguided one (NaN when that is 0).
    pub collision_rate_ratio: f64,
}

/// The withholding distance of the `*_withhold_0.06` variants: the tool
/// (radius 0.02 m) touches the cylinder (radius 0.04 m) closer than this, m.
pub const WITHHOLD_VARIANT: f64 = 0.06;

pub(crate) fn ratio(guided: f64, unguided: f64) -> f64 {
    if unguided > 0.0 {
        guided / unguided
    } else {
        f64::NAN
    }
}
