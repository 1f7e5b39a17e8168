//! The multimodal mapping: one GP ([`Mapping`]) per *mode* (homotopy class)
//! of the trajectories, over the same environment inputs and kernel
//! (docs/math.md, "Modes").
//!
//! One GP over ProMP weights averages solutions that pass an obstacle on
//! different sides, and the average of a left and a right detour runs
//! through the obstacle. A task labels a trajectory with its [`Mode`]: which
//! side it passes each of the task's obstacles
//! ([`crate::task::Task::mode`]). Every stored entry goes to the GP of its
//! mean trajectory's mode, so each GP only ever averages paths of one
//! class; a query infers every mode and the caller scores them with the
//! task ([`crate::modes`]). With no obstacles (or `--modes 1`) there is one
//! mode and the mapping is the paper's single GP.
//!
//! Only modes with data exist: a mode's GP is created by its first entry
//! and dropped with its last. All modes share the variance floor; each has
//! its own kernel `alpha` (the same value unless it was selected per mode).

use super::{GpConfig, Inference, Mapping, StoredInference};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// One mode's posterior weight means (Eq. 6) and variances (Eq. 7) at an
/// environment.
pub type ModeEstimate = (Mode, Vec<f64>, Vec<f64>);

/// A mode's entries: environments, weight means and variances.
type Entries = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Most obstacles a task may declare (a mode is a bit set of sides).
pub const MAX_OBSTACLES: usize = 16;

/// A mode (homotopy class) of trajectories: bit `i` is set when the
/// trajectory passes obstacle `i` on its **left** (seen travelling from its
/// start to its end), clear when it passes on the right
/// ([`crate::task::side_of`]). Tasks without obstacles have the one mode
/// [`Mode::SINGLE`].
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct Mode(pub u32);

impl Mode {
    /// The only mode of a task without obstacles (and of `--modes 1`).
    pub const SINGLE: Mode = Mode(0);

    /// Whether obstacle `i` is passed on the left.
    pub fn left_of(&self, i: usize) -> bool {
        i < 32 && self.0 & (1 << i) != 0
    }

    /// The mode's name from the task's obstacle names: `"single"` without
    /// obstacles, else `name:left` / `name:right` per obstacle, joined by
    /// commas (e.g. `"cylinder:left"`).
    pub fn name(&self, obstacles: &[String]) -> String {
        if obstacles.is_empty() {
            return "single".into();
        }
        obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| format!("{o}:{}", if self.left_of(i) { "left" } else { "right" }))
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// One GP per mode (docs/math.md, "Modes"): a query infers every mode, and
/// the caller scores them with the task ([`crate::modes`]).
#[derive(Clone, Debug)]
pub struct ModalMapping {
    /// The settings a new mode's GP starts with.
    config: GpConfig,
    /// The task's obstacle names (empty: one mode).
    obstacles: Vec<String>,
    /// The modes with data, sorted by [`Mode`].
    modes: Vec<(Mode, Mapping)>,
    env_dim: usize,
    weights: usize,
}

/// The inferences of every mode at one environment ([`ModalMapping::infer`]).
#[derive(Clone, Debug)]
pub struct ModalInference {
    env: Vec<f64>,
    /// One per mode, in the mapping's mode order when made.
    pub modes: Vec<(Mode, Inference)>,
}

impl ModalInference {
    /// The environment.
    pub fn env(&self) -> &[f64] {
        &self.env
    }

    /// The inference of `mode`, if that mode existed when this was made or updated.
    pub fn get(&self, mode: Mode) -> Option<&Inference> {
        self.modes.iter().find(|(m, _)| *m == mode).map(|(_, i)| i)
    }

    /// Take the inference of `mode` out (for [`ModalMapping::add_inferred`]).
    pub fn take(&mut self, mode: Mode) -> Option<Inference> {
        let k = self.modes.iter().position(|(m, _)| *m == mode)?;
        Some(self.modes.remove(k).1)
    }
}

/// An inference of a mode at a stored environment: the stored entry's own
/// mode (structured, [`Mapping::infer_stored`]) or another mode's plain
/// inference.
#[derive(Clone, Debug)]
pub enum ModeInference {
    /// At a stored entry of this mode's GP.
    Stored(StoredInference),
    /// At an environment this mode's GP does not store.
    Plain(Inference),
}

impl ModeInference {
    /// Posterior means (Eq. 6).
    pub fn mean(&self) -> &[f64] {
        match self {
            ModeInference::Stored(s) => &s.mean,
            ModeInference::Plain(p) => &p.mean,
        }
    }

    /// Posterior variances (Eq. 7).
    pub fn var(&self) -> &[f64] {
        match self {
            ModeInference::Stored(s) => &s.var,
            ModeInference::Plain(p) => &p.var,
        }
    }
}

fn check_obstacles(obstacles: &[String]) -> Result<()> {
    if obstacles.len() > MAX_OBSTACLES {
        return Err(Error::invalid(
            "obstacles",
            format!(
                "{} obstacles, at most {MAX_OBSTACLES} (2^{MAX_OBSTACLES} modes) are supported",
                obstacles.len()
            ),
        ));
    }
    Ok(())
}

impl ModalMapping {
    /// Fit one GP per mode: entry `i` (`envs[i]`, `means[i]`, `vars[i]`)
    /// goes to the GP of `modes[i]`, in the given order. `obstacles` names
    /// the task's obstacles (empty: every mode must be [`Mode::SINGLE`]).
    /// Validation as [`Mapping::fit`], plus: one mode per entry, each below
    /// `2^obstacles`.
    pub fn fit(
        config: GpConfig,
        obstacles: Vec<String>,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
        modes: Vec<Mode>,
    ) -> Result<ModalMapping> {
        Self::fit_per_mode(|_| config, config, obstacles, envs, means, vars, modes)
    }

    /// [`ModalMapping::fit`] with each mode's own settings (`config_of`),
    /// `config` being those of modes created later.
    pub fn fit_per_mode(
        config_of: impl Fn(Mode) -> GpConfig,
        config: GpConfig,
        obstacles: Vec<String>,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
        modes: Vec<Mode>,
    ) -> Result<ModalMapping> {
        config.validate()?;
        check_obstacles(&obstacles)?;
        if modes.len() != envs.len() {
            return Err(Error::invalid(
                "modes",
                format!("{} modes for {} environments", modes.len(), envs.len()),
            ));
        }
        if envs.is_empty() {
            return Err(Error::invalid("envs", "need at least one environment"));
        }
        let limit = 1u64 << obstacles.len();
        if let Some(i) = modes.iter().position(|m| u64::from(m.0) >= limit) {
            return Err(Error::invalid(
                format!("modes[{i}]"),
                format!(
                    "mode {} does not exist with {} obstacle(s)",
                    modes[i].0,
                    obstacles.len()
                ),
            ));
        }
        let mut keys: Vec<Mode> = modes.clone();
        keys.sort_unstable();
        keys.dedup();
        if keys.len() == 1 {
            // One mode: fit the data as given (no copies of the tables).
            let mapping = Mapping::fit(config_of(keys[0]), envs, means, vars)?;
            return Ok(Self::from_parts(
                config,
                obstacles,
                vec![(keys[0], mapping)],
            ));
        }
        let mut groups: Vec<Entries> = vec![(Vec::new(), Vec::new(), Vec::new()); keys.len()];
        for (((e, m), v), mode) in envs.into_iter().zip(means).zip(vars).zip(&modes) {
            let k = keys.binary_search(mode).expect("every mode is a key");
            groups[k].0.push(e);
            groups[k].1.push(m);
            groups[k].2.push(v);
        }
        let mut fitted = Vec::with_capacity(keys.len());
        for (mode, (e, m, v)) in keys.into_iter().zip(groups) {
            fitted.push((mode, Mapping::fit(config_of(mode), e, m, v)?));
        }
        let out = Self::from_parts(config, obstacles, fitted);
        out.check_shapes()?;
        Ok(out)
    }

    fn from_parts(config: GpConfig, obstacles: Vec<String>, modes: Vec<(Mode, Mapping)>) -> Self {
        let (env_dim, weights) = (modes[0].1.env_dim(), modes[0].1.weights());
        ModalMapping {
            config,
            obstacles,
            modes,
            env_dim,
            weights,
        }
    }

    fn check_shapes(&self) -> Result<()> {
        for (mode, m) in &self.modes {
            if m.env_dim() != self.env_dim || m.weights() != self.weights {
                return Err(Error::invalid(
                    "envs",
                    format!(
                        "mode {}: environments of {} values and {} weights, the first mode has {} and {}",
                        mode.name(&self.obstacles),
                        m.env_dim(),
                        m.weights(),
                        self.env_dim,
                        self.weights
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The paper's single GP as a modal mapping with one mode and no obstacles.
    pub fn single(mapping: Mapping) -> ModalMapping {
        let config = *mapping.config();
        Self::from_parts(config, Vec::new(), vec![(Mode::SINGLE, mapping)])
    }

    /// The modes with data and their GPs, sorted by mode.
    pub fn modes(&self) -> &[(Mode, Mapping)] {
        &self.modes
    }

    /// The GP of `mode`, if that mode has data.
    pub fn get(&self, mode: Mode) -> Option<&Mapping> {
        self.index_of(mode).map(|k| &self.modes[k].1)
    }

    fn index_of(&self, mode: Mode) -> Option<usize> {
        self.modes.binary_search_by_key(&mode, |(m, _)| *m).ok()
    }

    /// The only GP, when there is exactly one mode.
    pub fn as_single(&self) -> Option<&Mapping> {
        match self.modes.as_slice() {
            [(_, m)] => Some(m),
            _ => None,
        }
    }

    /// The task's obstacle names (empty: one mode).
    pub fn obstacles(&self) -> &[String] {
        &self.obstacles
    }

    /// The name of `mode` ([`Mode::name`]).
    pub fn mode_name(&self, mode: Mode) -> String {
        mode.name(&self.obstacles)
    }

    /// Settings of modes created from now on.
    pub fn config(&self) -> &GpConfig {
        &self.config
    }

    /// Environments stored over all modes.
    pub fn len(&self) -> usize {
        self.modes.iter().map(|(_, m)| m.len()).sum()
    }

    /// Always `false`: a modal mapping holds at least one environment.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Environment dimension `E`.
    pub fn env_dim(&self) -> usize {
        self.env_dim
    }

    /// Number of weights `W`.
    pub fn weights(&self) -> usize {
        self.weights
    }

    /// The largest jitter any mode's GP needed.
    pub fn jitter(&self) -> f64 {
        self.modes
            .iter()
            .map(|(_, m)| m.jitter())
            .fold(0.0, f64::max)
    }

    /// Bytes held by all modes' GPs ([`Mapping::memory_bytes`]).
    pub fn memory_bytes(&self) -> usize {
        self.modes.iter().map(|(_, m)| m.memory_bytes()).sum()
    }

    /// Add one entry to the GP of `mode` ([`Mapping::add`]), creating that
    /// mode's GP if it has no data yet.
    pub fn add(&mut self, mode: Mode, env: Vec<f64>, mean: Vec<f64>, var: Vec<f64>) -> Result<()> {
        self.add_with(mode, None, env, mean, var)
    }

    /// [`ModalMapping::add`] reusing `inference` (of `mode`'s GP at `env`,
    /// [`Mapping::add_inferred`]) when given.
    pub fn add_inferred(
        &mut self,
        mode: Mode,
        inference: Option<Inference>,
        mean: Vec<f64>,
        var: Vec<f64>,
    ) -> Result<()> {
        let env = match &inference {
            Some(i) => i.env().to_vec(),
            None => {
                return Err(Error::invalid(
                    "inference",
                    "add_inferred needs the inference (use add)",
                ))
            }
        };
        self.add_with(mode, inference, env, mean, var)
    }

    fn add_with(
        &mut self,
        mode: Mode,
        inference: Option<Inference>,
        env: Vec<f64>,
        mean: Vec<f64>,
        var: Vec<f64>,
    ) -> Result<()> {
        if u64::from(mode.0) >= 1u64 << self.obstacles.len() {
            return Err(Error::invalid(
                "mode",
                format!(
                    "mode {} does not exist with {} obstacle(s)",
                    mode.0,
                    self.obstacles.len()
                ),
            ));
        }
        match self.modes.binary_search_by_key(&mode, |(m, _)| *m) {
            Ok(k) => {
                let gp = &mut self.modes[k].1;
                match inference {
                    Some(inf) => gp.add_inferred(inf, mean, var),
                    None => gp.add(env, mean, var),
                }
            }
            Err(k) => {
                if env.len() != self.env_dim {
                    return Err(Error::dimension(
                        "env",
                        self.env_dim,
                        env.len(),
                        "environment values",
                    ));
                }
                if mean.len() != self.weights {
                    return Err(Error::invalid(
                        "mean",
                        format!("{} weights, the mapping has {}", mean.len(), self.weights),
                    ));
                }
                let gp = Mapping::fit(self.config, vec![env], vec![mean], vec![var])?;
                self.modes.insert(k, (mode, gp));
                Ok(())
            }
        }
    }

    /// Remove entry `index` of `mode`'s GP ([`Mapping::remove`]); the mode
    /// disappears with its last entry. Errors if it does not exist or it is
    /// the mapping's last entry.
    pub fn remove(&mut self, mode: Mode, index: usize) -> Result<()> {
        let k = self.index_of(mode).ok_or_else(|| {
            Error::invalid("mode", format!("mode {} has no data", self.mode_name(mode)))
        })?;
        let gp = &mut self.modes[k].1;
        if gp.len() == 1 {
            if index != 0 {
                return Err(Error::invalid(
                    "index",
                    format!("environment {index} does not exist (the mode holds 1)"),
                ));
            }
            if self.modes.len() == 1 {
                return Err(Error::invalid(
                    "index",
                    "cannot remove the only environment of a mapping",
                ));
            }
            self.modes.remove(k);
            return Ok(());
        }
        gp.remove(index)
    }

    /// Refit the GP of `mode` from its entries with `config` (a new kernel
    /// `alpha`, [`super::select::KernelTracker`]). The entries keep their
    /// order; inferences made before are stale and are recomputed when next
    /// brought up to date ([`Mapping::update_inference`]). On error the
    /// mapping is unchanged.
    pub fn refit_mode(&mut self, mode: Mode, config: GpConfig) -> Result<()> {
        let k = self.index_of(mode).ok_or_else(|| {
            Error::invalid("mode", format!("mode {} has no data", self.mode_name(mode)))
        })?;
        let g = &self.modes[k].1;
        let fresh = Mapping::fit(
            config,
            g.envs().to_vec(),
            g.means().to_vec(),
            g.vars().to_vec(),
        )?;
        self.modes[k].1 = fresh;
        Ok(())
    }

    /// Set the settings modes created from now on start with.
    pub fn set_new_mode_config(&mut self, config: GpConfig) {
        self.config = config;
    }

    /// Replace entry `index` of `mode`'s GP ([`Mapping::replace_inferred`]).
    pub fn replace_inferred(
        &mut self,
        mode: Mode,
        inference: StoredInference,
        mean: Vec<f64>,
        var: Vec<f64>,
    ) -> Result<()> {
        let k = self.index_of(mode).ok_or_else(|| {
            Error::invalid("mode", format!("mode {} has no data", self.mode_name(mode)))
        })?;
        self.modes[k].1.replace_inferred(inference, mean, var)
    }

    /// Exact inference (Eqs. 6–7) of every mode at `env`, in mode order.
    pub fn infer(&self, env: &[f64]) -> Result<ModalInference> {
        let mut v = self.infer_many(std::slice::from_ref(&env.to_vec()))?;
        Ok(v.pop().expect("one inference"))
    }

    /// [`ModalMapping::infer`] for several environments (each mode's
    /// factors streamed once for all, [`Mapping::infer_many`]).
    pub fn infer_many(&self, envs: &[Vec<f64>]) -> Result<Vec<ModalInference>> {
        self.per_mode(envs, |gp| gp.infer_many(envs))
    }

    /// Unfinished inferences of every mode ([`Mapping::start_inferences`]).
    pub fn start_inferences(&self, envs: &[Vec<f64>]) -> Result<Vec<ModalInference>> {
        self.per_mode(envs, |gp| gp.start_inferences(envs))
    }

    /// One [`ModalInference`] per environment from `infer(gp)`, the GP's
    /// inferences of `envs` in order, for every mode in mode order.
    fn per_mode(
        &self,
        envs: &[Vec<f64>],
        infer: impl Fn(&Mapping) -> Result<Vec<Inference>>,
    ) -> Result<Vec<ModalInference>> {
        let mut out: Vec<ModalInference> = envs
            .iter()
            .map(|e| ModalInference {
                env: e.clone(),
                modes: Vec::with_capacity(self.modes.len()),
            })
            .collect();
        for (mode, gp) in &self.modes {
            for (o, inf) in out.iter_mut().zip(infer(gp)?) {
                o.modes.push((*mode, inf));
            }
        }
        Ok(out)
    }

    /// Extend the forward solves of a batch ([`Mapping::advance_inferences`]),
    /// per mode by up to `rows(mode, gp, done)` rows, where `done` is how far
    /// the batch's solves of that mode have come.
    pub fn advance_inferences(
        &self,
        infs: &mut [ModalInference],
        rows: impl Fn(&Mapping, usize) -> usize,
    ) {
        for (mode, gp) in &self.modes {
            let mut batch: Vec<Inference> = Vec::with_capacity(infs.len());
            let mut slots = Vec::with_capacity(infs.len());
            for (j, inf) in infs.iter_mut().enumerate() {
                if let Some(k) = inf.modes.iter().position(|(m, _)| m == mode) {
                    batch.push(inf.modes.swap_remove(k).1);
                    slots.push(j);
                }
            }
            if batch.is_empty() {
                continue;
            }
            let done = batch[0].len();
            gp.advance_inferences(&mut batch, rows(gp, done));
            for (j, inf) in slots.into_iter().zip(batch) {
                infs[j].modes.push((*mode, inf));
            }
        }
        for inf in infs.iter_mut() {
            inf.modes.sort_by_key(|(m, _)| *m);
        }
    }

    /// Bring `inf` up to date with this mapping ([`Mapping::update_inference`]
    /// per mode): modes created since are inferred afresh, modes dropped
    /// since are removed. Afterwards it equals `self.infer(inf.env())`.
    pub fn update_inference(&self, inf: &mut ModalInference) -> Result<()> {
        let mut old = std::mem::take(&mut inf.modes);
        for (mode, gp) in &self.modes {
            let updated = match old.iter().position(|(m, _)| m == mode) {
                Some(k) => {
                    let mut i = old.swap_remove(k).1;
                    gp.update_inference(&mut i)?;
                    i
                }
                None => gp.infer(&inf.env)?,
            };
            inf.modes.push((*mode, updated));
        }
        Ok(())
    }

    /// Inference of every mode at stored entry `index` of `mode`'s GP: that
    /// mode's by [`Mapping::infer_stored`], the others' by
    /// [`Mapping::infer`] at the same environment (run side by side).
    pub fn infer_at_stored(&self, mode: Mode, index: usize) -> Result<Vec<(Mode, ModeInference)>> {
        let k = self.index_of(mode).ok_or_else(|| {
            Error::invalid("mode", format!("mode {} has no data", self.mode_name(mode)))
        })?;
        let gp = &self.modes[k].1;
        if index >= gp.len() {
            return Err(Error::invalid(
                "index",
                format!(
                    "environment {index} does not exist (mode {} holds {})",
                    self.mode_name(mode),
                    gp.len()
                ),
            ));
        }
        let env = gp.envs()[index].clone();
        self.modes
            .iter()
            .map(|(m, g)| {
                Ok((
                    *m,
                    if *m == mode {
                        ModeInference::Stored(g.infer_stored(index)?)
                    } else {
                        ModeInference::Plain(g.infer(&env)?)
                    },
                ))
            })
            .collect()
    }

    /// Posterior means (Eq. 6) of every mode at `env` ([`Mapping::query_mean`]).
    pub fn query_mean(&self, env: &[f64]) -> Result<Vec<(Mode, Vec<f64>)>> {
        self.modes
            .iter()
            .map(|(m, g)| Ok((*m, g.query_mean(env)?)))
            .collect()
    }

    /// Exact posterior means and variances of every mode ([`Mapping::query`]).
    pub fn query(&self, env: &[f64]) -> Result<Vec<ModeEstimate>> {
        self.modes
            .iter()
            .map(|(m, g)| {
                let (mean, var) = g.query(env)?;
                Ok((*m, mean, var))
            })
            .collect()
    }

    /// Compute what the mean queries need now, for every mode
    /// ([`Mapping::prepare_queries`]).
    pub fn prepare_queries(&self) {
        for (_, g) in &self.modes {
            g.prepare_queries();
        }
    }

    /// The low-rank fast path of every mode ([`Mapping::fast_path`]).
    pub fn fast_paths(&self, tol: f64) -> Result<ModalFastPath> {
        Ok(ModalFastPath {
            modes: self
                .modes
                .iter()
                .map(|(m, g)| Ok((*m, g.fast_path(tol)?)))
                .collect::<Result<_>>()?,
        })
    }

    /// Every entry as `(mode, env, mean, var)`, mode by mode.
    pub fn entries(&self) -> impl Iterator<Item = (Mode, &[f64], &[f64], &[f64])> {
        self.modes.iter().flat_map(|(m, g)| {
            g.envs()
                .iter()
                .zip(g.means())
                .zip(g.vars())
                .map(move |((e, mu), v)| (*m, e.as_slice(), mu.as_slice(), v.as_slice()))
        })
    }
}

/// The fast paths of every mode of a [`ModalMapping`] (exact means,
/// approximate variances; [`super::FastPath`]).
#[derive(Clone, Debug)]
pub struct ModalFastPath {
    /// One per mode, in mode order.
    pub modes: Vec<(Mode, super::FastPath)>,
}

impl ModalFastPath {
    /// Means and variances of every mode at `env`.
    pub fn query(&self, env: &[f64]) -> Result<Vec<ModeEstimate>> {
        self.modes
            .iter()
            .map(|(m, f)| {
                let (mean, var) = f.query(env)?;
                Ok((*m, mean, var))
            })
            .collect()
    }
}
