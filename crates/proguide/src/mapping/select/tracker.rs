//! [`KernelTracker`]: the choices of `alpha` per mode over the
//! self-improvement loop (rechosen every `rechoose_every` new entries) and
//! their report.

use super::*;

/// One choice of `alpha` for one mode in the loop (the `alpha_history` of
/// `summary.json`, docs/formats.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlphaRecord {
    /// The mode's name ([`Mode::name`]; `"single"` without obstacles).
    pub mode: String,
    /// The loop iteration after which it was chosen (`None`: at the start,
    /// from the initial entries).
    pub iteration: Option<usize>,
    /// The mode's entries at the time.
    pub entries: usize,
    /// The chosen `alpha`.
    pub alpha: f64,
    /// The `alpha` before (`None` at the start).
    pub previous: Option<f64>,
    /// The LOO log-likelihood of the choice (summed over entries and weights).
    pub loo_log_likelihood: f64,
    /// The `alpha` of the highest LOO log-likelihood found; the choice is
    /// the smallest `alpha` within one standard error of it
    /// ([`AlphaRule::OneStandardError`], the default) or the peak itself
    /// ([`AlphaRule::Best`]).
    pub peak_alpha: f64,
    /// The standard error of the peak's LOO log-likelihood over the entries.
    pub std_error: f64,
    /// Candidates scored on all entries.
    pub evaluations: usize,
    /// Wall-clock seconds of the choice and the refit (not deterministic).
    pub seconds: f64,
}

impl AlphaRecord {
    /// The record of selection `sel` for `mode` (the search's fields from
    /// `sel`, the loop's from the arguments).
    fn of(
        sel: &Selection,
        mode: String,
        iteration: Option<usize>,
        entries: usize,
        previous: Option<f64>,
        seconds: f64,
    ) -> AlphaRecord {
        AlphaRecord {
            mode,
            iteration,
            entries,
            alpha: sel.alpha,
            previous,
            loo_log_likelihood: sel.loo_log_likelihood,
            peak_alpha: sel.peak_alpha,
            std_error: sel.std_error,
            evaluations: sel.tried.len(),
            seconds,
        }
    }
}

/// What the loop's automatic choice did (the `alpha_chosen`,
/// `alpha_history` and `alpha_selection_seconds` keys of `summary.json`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KernelReport {
    /// The final `alpha` of each mode of the final mapping, by mode name.
    pub alpha_chosen: BTreeMap<String, f64>,
    /// Every choice, in order.
    pub alpha_history: Vec<AlphaRecord>,
    /// Total wall-clock seconds of the choices and refits.
    pub alpha_selection_seconds: f64,
}

/// The automatic choice of `alpha` inside the self-improvement loop, per
/// mode (docs/math.md, "Choosing alpha"):
///
/// - at the start ([`KernelTracker::fit`]), every mode with at least
///   [`KernelSelection::min_entries`] initial entries gets its own
///   [`select_alpha`] choice; smaller modes, and modes created later by the
///   loop, start from the `alpha` of the mode with the most entries (the
///   configured `alpha` when no mode is large enough);
/// - after every [`KernelSelection::every`] entries added to or replaced in a
///   mode ([`KernelTracker::changed`]), its `alpha` is re-chosen with
///   [`refine_alpha`] from the current value (a full [`select_alpha`] for a
///   mode never chosen) and, if it changed, that mode's GP is refitted
///   ([`ModalMapping::refit_mode`]). A refit gives the factors new row
///   stamps, so inferences made before it are recomputed when next brought
///   up to date ([`crate::mapping::Mapping::update_inference`], [`crate::mapping::Mapping::add_inferred`]).
///
/// Everything is deterministic: the same entries in the same order give the
/// same choices.
#[derive(Debug, Clone)]
pub struct KernelTracker {
    settings: KernelSelection,
    var_floor: f64,
    /// Entries added or replaced per mode since its last choice.
    since: BTreeMap<Mode, usize>,
    /// Modes whose alpha was chosen at least once.
    chosen: Vec<Mode>,
    history: Vec<AlphaRecord>,
    seconds: f64,
}

impl KernelTracker {
    /// Fit the modal mapping of [`ModalMapping::fit`] with each mode's
    /// `alpha` chosen from its entries (see the type docs); `config.alpha`
    /// is the fallback for modes too small to choose for.
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        settings: &KernelSelection,
        config: GpConfig,
        obstacles: Vec<String>,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
        modes: Vec<Mode>,
    ) -> Result<(ModalMapping, KernelTracker)> {
        settings.validate()?;
        config.validate()?;
        let t = Instant::now();
        if modes.len() != envs.len() {
            return Err(Error::invalid(
                "modes",
                format!("{} modes for {} environments", modes.len(), envs.len()),
            ));
        }
        let mut keys: Vec<Mode> = modes.clone();
        keys.sort_unstable();
        keys.dedup();
        let mut tracker = KernelTracker {
            settings: settings.clone(),
            var_floor: config.var_floor,
            since: BTreeMap::new(),
            chosen: Vec::new(),
            history: Vec::new(),
            seconds: 0.0,
        };
        let mut alphas: BTreeMap<Mode, f64> = BTreeMap::new();
        let mut largest: Option<(usize, Mode)> = None;
        for &mode in &keys {
            let idx: Vec<usize> = (0..modes.len()).filter(|&i| modes[i] == mode).collect();
            if idx.len() > largest.map_or(0, |l| l.0) {
                largest = Some((idx.len(), mode));
            }
            if idx.len() < settings.min_entries {
                continue;
            }
            let tm = Instant::now();
            let pick = |t: &Vec<Vec<f64>>| -> Vec<Vec<f64>> {
                idx.iter().map(|&i| t[i].clone()).collect()
            };
            let sel = select_alpha(
                &pick(&envs),
                &pick(&means),
                &pick(&vars),
                config.var_floor,
                &settings.grid,
            )?;
            alphas.insert(mode, sel.alpha);
            tracker.chosen.push(mode);
            tracker.history.push(AlphaRecord::of(
                &sel,
                mode.name(&obstacles),
                None,
                idx.len(),
                None,
                tm.elapsed().as_secs_f64(),
            ));
        }
        let fallback = largest
            .and_then(|(_, m)| alphas.get(&m).copied())
            .unwrap_or(config.alpha);
        let default = GpConfig {
            alpha: fallback,
            ..config
        };
        let mapping = ModalMapping::fit_per_mode(
            |m| GpConfig {
                alpha: alphas.get(&m).copied().unwrap_or(fallback),
                ..config
            },
            default,
            obstacles,
            envs,
            means,
            vars,
            modes,
        )?;
        tracker.seconds = t.elapsed().as_secs_f64();
        Ok((mapping, tracker))
    }

    /// Record that one entry of `mode` was added or replaced after loop
    /// iteration `iteration`; re-choose and refit that mode when it is due
    /// (see the type docs).
    pub fn changed(
        &mut self,
        mapping: &mut ModalMapping,
        mode: Mode,
        iteration: usize,
    ) -> Result<()> {
        let every = self.settings.every;
        let count = self.since.entry(mode).or_insert(0);
        *count += 1;
        if every == 0 || *count < every {
            return Ok(());
        }
        let Some(gp) = mapping.get(mode) else {
            return Ok(());
        };
        if gp.len() < self.settings.min_entries {
            return Ok(());
        }
        *count = 0;
        let t = Instant::now();
        let current = gp.config().alpha;
        let sel = if self.chosen.contains(&mode) {
            refine_alpha(
                gp.envs(),
                gp.means(),
                gp.vars(),
                self.var_floor,
                &self.settings.grid,
                current,
            )?
        } else {
            self.chosen.push(mode);
            select_alpha(
                gp.envs(),
                gp.means(),
                gp.vars(),
                self.var_floor,
                &self.settings.grid,
            )?
        };
        let entries = gp.len();
        if sel.alpha != current {
            mapping.refit_mode(
                mode,
                GpConfig {
                    alpha: sel.alpha,
                    var_floor: self.var_floor,
                },
            )?;
        }
        // Modes created from now on start from the largest mode's alpha.
        if let Some((_, g)) = mapping.modes().iter().max_by_key(|(_, g)| g.len()) {
            let c = *g.config();
            mapping.set_new_mode_config(c);
        }
        let seconds = t.elapsed().as_secs_f64();
        self.seconds += seconds;
        self.history.push(AlphaRecord::of(
            &sel,
            mapping.mode_name(mode),
            Some(iteration),
            entries,
            Some(current),
            seconds,
        ));
        Ok(())
    }

    /// The choices so far.
    pub fn history(&self) -> &[AlphaRecord] {
        &self.history
    }

    /// The report for `summary.json`: the final `alpha` of each mode of
    /// `mapping` and the history.
    pub fn report(&self, mapping: &ModalMapping) -> KernelReport {
        KernelReport {
            alpha_chosen: mapping
                .modes()
                .iter()
                .map(|(m, g)| (mapping.mode_name(*m), g.config().alpha))
                .collect(),
            alpha_history: self.history.clone(),
            alpha_selection_seconds: self.seconds,
        }
    }
}
