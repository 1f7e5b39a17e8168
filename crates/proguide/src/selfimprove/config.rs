//! The loop's settings (`LoopConfig`, `ModeSetting`, `StoredVariance`).

use super::*;

/// Which modes the loop's mapping keeps (docs/math.md, "Modes").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeSetting {
    /// One GP per mode of the task ([`Task::mode`]; the default). For a task
    /// without obstacles this is the single GP.
    #[default]
    Task,
    /// The paper's single GP, whatever the task's obstacles (`--modes 1`).
    Single,
}

/// Settings of [`run_loop`] (docs/math.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LoopConfig {
    /// Self-improvement iterations (environments), default 1000.
    pub iterations: usize,
    /// Seed of the environment sequence and of the PRO runs.
    pub seed: u64,
    /// Number of held-out test environments (default 200).
    pub held_out: usize,
    /// Seed of the held-out set (default 12345, docs/math.md).
    pub held_out_seed: u64,
    /// GP settings (`alpha`, `var_floor`).
    pub gp: GpConfig,
    /// Which variances a solved environment stores in the dataset.
    pub stored_variance: StoredVariance,
    /// One GP per mode of the task, or the paper's single GP.
    pub modes: ModeSetting,
    /// PRO also runs from the second-best mode when the two best score
    /// within this reward ratio: both solved or both not, and
    /// `exp(-beta (cost_2 - cost_1)) >= mode_margin` ([`crate::modes::within_margin`];
    /// default 0.1, in `(0, 1]`). The better result is kept.
    pub mode_margin: f64,
    /// How modes are scored ([`crate::modes`]).
    pub score: ScoreSettings,
    /// Bending PRO's start into its mode (`0`: off; default 1.3): a start
    /// whose mean goes through an obstacle, or passes it on the other side
    /// than its mode, is conditioned onto a via point this many times the
    /// obstacle's required clearance from it, on the mode's side, at the
    /// phase of the closest approach ([`crate::modes::bend_into_mode`]).
    /// PRO then runs from both the bent and the unbent start, and from the
    /// second-best mode; solved results in different modes are all stored.
    pub mode_start: f64,
    /// Environments per batch (default 1: the paper's sequential loop): `B`
    /// environments are inferred from one state of the mapping, their PRO
    /// runs go in parallel, then the solved results are added in
    /// environment order. Results depend on `batch` and the seed only.
    pub batch: usize,
    /// Choose the kernel's `alpha` per mode by leave-one-out at the start
    /// and every [`KernelSelection::every`] additions to a mode
    /// ([`KernelTracker`]; `gp.alpha` is then only the start of modes too
    /// small to choose for). `None` (the default): the fixed `gp.alpha`.
    pub auto_alpha: Option<KernelSelection>,
}

/// The variances stored for a solved environment (the `sigma^2_{w,m}` of
/// the GP, Eqs. 6–7: its noise and, averaged, its prior variance).
///
/// PRO's variance state can end far above anything demonstrated: Eq. 4
/// estimates `C_nn = sum R_i (w_i,n - mu^k_n)^2 / sum R_i` around the
/// **old** mean, which is the reward-weighted variance plus the squared
/// step of the mean, `(mu^{k+1}_n - mu^k_n)^2`. While an objective drags a
/// weight a long way (a start or goal far from where the inference put it),
/// every iteration adds its step to the variance, and Eq. 5 only mixes it in
/// by the relevance, so the variance grows with the distance travelled and
/// is not shrunk back once the mean settles (the convergence test looks at
/// the sampled objective values, which a well-placed mean keeps small).
/// Stored as GP noise, such a variance makes the environment's mean count
/// for little, and averaged into the prior it widens every inference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StoredVariance {
    /// `min(sigma^2_PRO, sigma^2_inferred)` per weight, floored at
    /// `var_floor`: never more uncertain than the GP was before PRO started
    /// (the default).
    #[default]
    CapAtInferred,
    /// PRO's variance state after its last iteration (Eq. 5), floored at
    /// `var_floor`.
    Pro,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            iterations: 1000,
            seed: 0,
            held_out: 200,
            held_out_seed: 12345,
            gp: GpConfig::default(),
            stored_variance: StoredVariance::CapAtInferred,
            modes: ModeSetting::Task,
            mode_margin: 0.1,
            score: ScoreSettings::default(),
            mode_start: 1.3,
            batch: 1,
            auto_alpha: None,
        }
    }
}

/// Most environments per batch ([`LoopConfig::batch`]).
pub const MAX_BATCH: usize = 4096;

impl LoopConfig {
    /// Check the GP settings, `held_out >= 1`, `1 <= batch <= MAX_BATCH` and
    /// `0 < mode_margin <= 1`.
    pub fn validate(&self) -> Result<()> {
        self.gp.validate()?;
        if let Some(k) = &self.auto_alpha {
            k.validate()?;
        }
        crate::limits::check_size(
            "iterations",
            self.iterations,
            crate::limits::MAX_LOOP_ITERATIONS,
            "MAX_LOOP_ITERATIONS",
        )?;
        if self.held_out == 0 {
            return Err(Error::invalid(
                "held_out",
                "need at least one held-out environment",
            ));
        }
        if self.batch == 0 || self.batch > MAX_BATCH {
            return Err(Error::invalid(
                "batch",
                format!(
                    "environments per batch must be between 1 and {MAX_BATCH}, got {}",
                    self.batch
                ),
            ));
        }
        if !(self.mode_margin > 0.0 && self.mode_margin <= 1.0) {
            return Err(Error::invalid(
                "mode_margin",
                format!(
                    "a reward ratio in (0, 1] is expected, got {}",
                    self.mode_margin
                ),
            ));
        }
        if !(self.mode_start.is_finite() && (self.mode_start == 0.0 || self.mode_start >= 1.0))
            || self.mode_start > 10.0
        {
            return Err(Error::invalid(
                "mode_start",
                format!(
                    "0 (off) or a factor between 1 and 10 of the obstacles' clearance is expected, got {}",
                    self.mode_start
                ),
            ));
        }
        crate::limits::check_size(
            "score.samples",
            self.score.samples,
            crate::limits::MAX_SAMPLES,
            "MAX_SAMPLES",
        )?;
        Ok(())
    }
}
