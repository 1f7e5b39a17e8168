//! The settings a task shares with every other task: the PRO settings
//! ([`ProSettings`], paper Algorithm 2 with the relevance of Algorithm 1)
//! and the ProMP fit and shape ([`FitConfig`]: `T`, `N`, width, ridge,
//! phase rule; docs/math.md). The particle task
//! ([`crate::tasks::particle::ParticleTask`]), the arm
//! ([`crate::tasks::arm::ArmSettings`]) and a declared task
//! ([`crate::tasks::declared::DeclaredTask`]) each hold one of each, and the
//! task files ([`crate::io::task`]) are read into them, so
//! [`ProSettings::optim_config`], [`FitConfig::check`] and
//! [`FitConfig::shape`] are the one place these settings become an
//! optimizer configuration, get checked, or give a ProMP's shape.
//!
//! Serialized (JSON, the Python options), both are flattened into the
//! task's own keys: `beta`, `samples`, `max_iterations`,
//! `relevance_samples`, `sigma_rel2`, `z_rel`, `cov` (and `epsilon` when
//! set); `steps`, `basis`, `width`, `ridge`, `phase`.

use crate::basis::Basis;
use crate::error::{Error, Result};
use crate::optimizer::{CovChoice, OptimConfig};
use crate::relevance::RelevanceConfig;
use serde::{Deserialize, Serialize};

pub use crate::promp::{FitConfig, PhaseRule};

/// The PRO settings of a task (paper Algorithm 2; the relevance of
/// Algorithm 1). The defaults are [`OptimConfig::default`]'s; each task
/// sets its own (the particle task's `beta = 20`, the arm's `beta = 200`, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ProSettings {
    /// Reward temperature `beta` (`R = exp(-beta o)`, Eq. 7).
    pub beta: f64,
    /// Samples per objective per iteration `S`.
    pub samples: usize,
    /// Maximum number of PRO iterations.
    pub max_iterations: usize,
    /// Relevance samples `S_rel` (Algorithm 1).
    pub relevance_samples: usize,
    /// Relevance perturbation variance `sigma_rel^2` (Algorithm 1).
    pub sigma_rel2: f64,
    /// Chance-correlation threshold `z_rel` (0: the paper's Algorithm 1).
    pub z_rel: f64,
    /// Convergence threshold `epsilon` (`None`: the optimizer's `1e-3`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// The covariance PRO learns: diagonal (the paper's, default) or full
    /// (docs/math.md, "Full-covariance PRO"); the loop stores its diagonal.
    pub cov: CovChoice,
}

impl Default for ProSettings {
    fn default() -> Self {
        let d = OptimConfig::default();
        ProSettings {
            beta: d.beta,
            samples: d.samples,
            max_iterations: d.max_iterations,
            relevance_samples: d.relevance.samples,
            sigma_rel2: d.relevance.sigma2,
            z_rel: d.relevance.z_rel,
            epsilon: None,
            cov: CovChoice::Diag,
        }
    }
}

impl ProSettings {
    /// The optimizer configuration: these settings, the other fields at
    /// their [`OptimConfig::default`] (window 5, variance floor `1e-10`),
    /// and no trace of the mean (the loop does not keep one).
    pub fn optim_config(&self) -> OptimConfig {
        let d = OptimConfig::default();
        OptimConfig {
            beta: self.beta,
            samples: self.samples,
            relevance: RelevanceConfig {
                samples: self.relevance_samples,
                sigma2: self.sigma_rel2,
                z_rel: self.z_rel,
            },
            max_iterations: self.max_iterations,
            epsilon: self.epsilon.unwrap_or(d.epsilon),
            full_covariance: self.cov.is_full(),
            trace_mean: false,
            ..d
        }
    }

    /// Check the sizes against [`crate::limits`] (`samples`,
    /// `relevance_samples`, `max_iterations`), then every value
    /// ([`OptimConfig::validate`]: `beta > 0`, `samples >= 2`,
    /// `max_iterations >= 1`, `relevance_samples >= 3`, `sigma_rel2 > 0`,
    /// `z_rel >= 0`, `epsilon > 0`); errors name the field.
    pub fn validate(&self) -> Result<()> {
        use crate::limits::{check_size, MAX_ITERATIONS, MAX_SAMPLES};
        check_size("samples", self.samples, MAX_SAMPLES, "MAX_SAMPLES")?;
        check_size(
            "relevance_samples",
            self.relevance_samples,
            MAX_SAMPLES,
            "MAX_SAMPLES",
        )?;
        check_size(
            "max_iterations",
            self.max_iterations,
            MAX_ITERATIONS,
            "MAX_ITERATIONS",
        )?;
        self.optim_config().validate()
    }

    /// The settings of a task file: `beta`, and each other key where the
    /// file gives it ([`ProSettings::default`] otherwise).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_keys(
        beta: f64,
        samples: Option<usize>,
        max_iterations: Option<usize>,
        relevance_samples: Option<usize>,
        sigma_rel2: Option<f64>,
        z_rel: Option<f64>,
        epsilon: Option<f64>,
        cov: Option<CovChoice>,
    ) -> ProSettings {
        let d = ProSettings::default();
        ProSettings {
            beta,
            samples: samples.unwrap_or(d.samples),
            max_iterations: max_iterations.unwrap_or(d.max_iterations),
            relevance_samples: relevance_samples.unwrap_or(d.relevance_samples),
            sigma_rel2: sigma_rel2.unwrap_or(d.sigma_rel2),
            z_rel: z_rel.unwrap_or(d.z_rel),
            epsilon,
            cov: cov.unwrap_or_default(),
        }
    }
}

impl FitConfig {
    /// The basis of the task's ProMPs (`N = basis`, `width`).
    pub fn basis_functions(&self) -> Result<Basis> {
        Basis::new(self.basis, self.width)
    }

    /// The checks a task makes of its fit settings (errors name the field):
    /// `steps >= 2`, a valid basis ([`Basis::new`]: `basis.n`,
    /// `basis.width`) and a finite `ridge >= 0`.
    pub fn check(&self) -> Result<()> {
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        self.basis_functions()?;
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::invalid(
                "ridge",
                format!("must be a non-negative number, got {}", self.ridge),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_pro_settings_give_the_default_optimizer_but_for_the_trace() {
        let c = ProSettings::default().optim_config();
        let d = OptimConfig {
            trace_mean: false,
            ..OptimConfig::default()
        };
        assert_eq!(format!("{c:?}"), format!("{d:?}"));
        let full = ProSettings {
            cov: CovChoice::Full,
            epsilon: Some(1e-4),
            ..Default::default()
        }
        .optim_config();
        assert!(full.full_covariance);
        assert_eq!(full.epsilon, 1e-4);
    }

    #[test]
    fn invalid_settings_name_their_field() {
        let bad = |p: ProSettings, field: &str| {
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        };
        bad(
            ProSettings {
                beta: 0.0,
                ..Default::default()
            },
            "beta",
        );
        bad(
            ProSettings {
                samples: usize::MAX,
                ..Default::default()
            },
            "samples",
        );
        bad(
            ProSettings {
                sigma_rel2: -1.0,
                ..Default::default()
            },
            "sigma",
        );
        let fit = |f: FitConfig, field: &str| {
            let e = f.check().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        };
        fit(
            FitConfig {
                steps: 1,
                ..Default::default()
            },
            "steps",
        );
        fit(
            FitConfig {
                width: Some(-1.0),
                ..Default::default()
            },
            "basis.width",
        );
        fit(
            FitConfig {
                ridge: f64::NAN,
                ..Default::default()
            },
            "ridge",
        );
    }

    #[test]
    fn the_shape_follows_the_fit_settings() {
        let f = FitConfig {
            basis: 7,
            width: Some(0.05),
            steps: 30,
            ..Default::default()
        };
        let s = f.shape(vec!["a".into(), "b".into(), "c".into()]);
        assert_eq!(
            (s.dofs, s.basis.n, s.basis.width, s.steps),
            (3, 7, 0.05, 30)
        );
    }
}
