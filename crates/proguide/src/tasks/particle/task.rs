//! The particle task for the loop (`ParticleTask`): objectives, metrics, success.

use super::*;

/// Which objective plays the role of the paper's `o_2` (docs/tasks.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParticleObjective {
    /// `walls`: minus the minimum signed distance to the wall (the authors'
    /// implementation of `o_2`; the default).
    #[default]
    Walls,
    /// `via(c)`: the minimum distance to the hole center (the paper's text).
    HoleCenter,
}

impl ParticleObjective {
    /// `"walls"` or `"hole_center"`, as in reports.
    pub fn name(&self) -> &'static str {
        match self {
            ParticleObjective::Walls => "walls",
            ParticleObjective::HoleCenter => "hole_center",
        }
    }
}

/// The particle task of docs/tasks.md for the self-improvement loop
/// ([`crate::task::Task`]): objectives `start(s)`, `walls(e)` (or
/// `via(c)`), `end(g)`; metrics start error, end error and clearance; solved
/// when both errors are at most [`ParticleTask::tolerance`] and the clearance
/// is at least [`ParticleTask::min_clearance`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ParticleTask {
    /// PRO settings (keys `beta`, `samples`, ...): `beta = 20` (paper §5.2),
    /// `S = 100`, at most 200 iterations, `S_rel = 100`, `sigma_rel^2 =
    /// 1e-5`, `z_rel = 0` (the paper's Algorithm 1; docs/choices.md explains
    /// why the loop needs it), a diagonal covariance.
    #[serde(flatten)]
    pub pro: crate::settings::ProSettings,
    /// ProMP fit and shape (keys `steps`, `basis`, `width`, `ridge`,
    /// `phase`): `T = 200`, `N = 10`, the default width `0.7 / (N - 1)`,
    /// ridge `1e-6`, samples placed by index.
    #[serde(flatten)]
    pub fit: crate::promp::FitConfig,
    /// The `o_2` variant.
    pub objective: ParticleObjective,
    /// Success tolerance on the start and end errors (0.1).
    pub tolerance: f64,
    /// Minimum clearance for success (0).
    pub min_clearance: f64,
    /// Fixed start (`e = (xc, yc, xg, yg)`) or free start
    /// (`e = (xs, ys, xc, yc, xg, yg)`).
    pub start: StartLayout,
}

impl Default for ParticleTask {
    fn default() -> Self {
        ParticleTask {
            pro: crate::settings::ProSettings {
                beta: 20.0,
                samples: 100,
                max_iterations: 200,
                relevance_samples: 100,
                sigma_rel2: 1e-5,
                z_rel: 0.0,
                epsilon: None,
                cov: crate::optimizer::CovChoice::Diag,
            },
            fit: crate::promp::FitConfig {
                steps: 200,
                basis: 10,
                width: None,
                ridge: crate::promp::FitConfig::default().ridge,
                phase: crate::promp::PhaseRule::Index,
            },
            objective: ParticleObjective::Walls,
            tolerance: 0.1,
            min_clearance: 0.0,
            start: StartLayout::Fixed,
        }
    }
}

impl ParticleTask {
    /// Check every field (docs/choices.md: errors name the field): `steps >= 2`,
    /// `basis >= 2`, the PRO settings (`beta > 0`, `samples >= 2`,
    /// `max_iterations >= 1`, `relevance_samples >= 3`, `sigma_rel2 > 0`,
    /// `z_rel >= 0`), `tolerance > 0` and a finite `min_clearance`.
    pub fn validate(&self) -> Result<()> {
        self.fit.check()?;
        self.pro.validate()?;
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::invalid(
                "tolerance",
                format!("must be a positive number, got {}", self.tolerance),
            ));
        }
        if !self.min_clearance.is_finite() {
            return Err(Error::invalid(
                "min_clearance",
                format!("must be a finite number, got {}", self.min_clearance),
            ));
        }
        Ok(())
    }

    /// The basis of this task's ProMPs (`N = basis`, `width`).
    pub fn basis_functions(&self) -> Result<crate::basis::Basis> {
        self.fit.basis_functions()
    }

    /// The demonstration fit settings matching this task (`T`, `N`, width
    /// and ridge).
    pub fn fit_config(&self) -> crate::promp::FitConfig {
        self.fit.clone()
    }

    /// The initial dataset of the self-improvement loop for this task (30
    /// environments x 3 simulated demonstrations, docs/tasks.md), as the
    /// per-environment weight means and variances a
    /// [`Trainer`](crate::trainer::Trainer) starts from.
    pub fn initial_dataset(&self, seed: u64) -> Result<crate::mapping::Dataset> {
        let (envs, means, vars, _) =
            super::particle_initial_dataset_layout(seed, &self.fit, self.start)?;
        Ok((envs, means, vars))
    }

    /// The environment of a vector in this task's layout.
    pub fn env(&self, e: &[f64]) -> Result<ParticleEnv> {
        ParticleEnv::from_layout(e, self.start)
    }

    /// Metrics of a trajectory given as points (e.g. a raw demonstration).
    pub fn metrics_points(&self, env: &ParticleEnv, points: &[[f64; 2]]) -> crate::task::Metrics {
        let flat: Vec<f64> = points.iter().flatten().copied().collect();
        particle_metrics(env, &flat)
    }
}

/// Start error `|tau(0) - s|`, end error `|tau(T-1) - g|` and clearance
/// `min_t sd(tau(t))` of a trajectory (`T x 2` row-major) in `env`
/// (docs/tasks.md), `s` being the environment's start. An empty trajectory gives
/// NaN errors.
pub fn particle_metrics(env: &ParticleEnv, traj: &[f64]) -> crate::task::Metrics {
    let t = traj.len() / 2;
    if t == 0 {
        return crate::task::Metrics::nan();
    }
    let g = env.goal();
    let xs: Vec<f64> = traj.chunks_exact(2).map(|p| p[0]).collect();
    let ys: Vec<f64> = traj.chunks_exact(2).map(|p| p[1]).collect();
    crate::task::Metrics {
        start_error: (xs[0] - env.start[0]).hypot(ys[0] - env.start[1]),
        end_error: (xs[t - 1] - g[0]).hypot(ys[t - 1] - g[1]),
        clearance: min_signed_distance(env, &xs, &ys),
        values: Vec::new(),
    }
}

impl crate::task::Task for ParticleTask {
    fn name(&self) -> &str {
        "particle"
    }

    fn env_dim(&self) -> usize {
        self.start.env_dim()
    }

    fn sample_env(&self, rng: &mut crate::rng::Rng) -> Vec<f64> {
        ParticleEnv::sample_layout(rng, self.start).to_layout(self.start)
    }

    fn objectives(&self, env: &[f64]) -> Result<Vec<crate::objective::Objective>> {
        use crate::objective::{Kind, Objective};
        let e = self.env(env)?;
        let o2 = match self.objective {
            ParticleObjective::Walls => Kind::Walls { wall: e.wall() },
            ParticleObjective::HoleCenter => Kind::Via {
                point: e.hole_center().to_vec(),
                dofs: None,
            },
        };
        Ok(vec![
            Objective::new(Kind::Start {
                point: e.start.to_vec(),
            }),
            Objective::new(o2),
            Objective::new(Kind::End {
                point: e.goal().to_vec(),
            }),
        ])
    }

    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> crate::task::Metrics {
        match self.env(env) {
            Ok(e) => particle_metrics(&e, mean_traj),
            Err(_) => crate::task::Metrics::nan(),
        }
    }

    fn solved(&self, m: &crate::task::Metrics) -> bool {
        m.start_error <= self.tolerance
            && m.end_error <= self.tolerance
            && m.clearance >= self.min_clearance
    }

    fn optim_config(&self) -> crate::optimizer::OptimConfig {
        self.pro.optim_config()
    }

    fn shape(&self) -> crate::mapping::PrompShape {
        self.fit.shape(vec!["x".into(), "y".into()])
    }

    /// The name `particle`, the start layout and the environment's names and ranges.
    fn task_info(&self) -> Option<crate::mapping::TaskInfo> {
        Some(crate::mapping::TaskInfo {
            name: "particle".into(),
            layout: Some(self.start.name().into()),
            env_names: self.start.env_names(),
            env_ranges: self.start.env_ranges(),
            source: None,
        })
    }
}
