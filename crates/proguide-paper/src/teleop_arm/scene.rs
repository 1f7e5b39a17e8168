//! The scene (cylinder and target) and where the guided condition gets its ProMPs: the mapping or any function ([`GuideSource`]).

use super::*;

/// Where the cylinder and the target are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArmScene {
    /// Cylinder axis `p = (x_p, y_p)`.
    pub cylinder: [f64; 2],
    /// Target `g = (x_g, y_g)`.
    pub target: [f64; 2],
}

impl ArmScene {
    /// The mapping's environment vector `(x_p, y_p, x_g, y_g)`.
    pub fn env(&self) -> [f64; 4] {
        [
            self.cylinder[0],
            self.cylinder[1],
            self.target[0],
            self.target[1],
        ]
    }

    /// The cylinder as a solid.
    pub fn cylinder_solid(&self) -> Cylinder {
        Cylinder {
            axis: self.cylinder,
            base: 0.0,
            height: CYLINDER_HEIGHT,
            radius: CYLINDER_RADIUS,
        }
    }
}

/// Where the guide's distribution comes from: the ProMP (2-D, tool-tip
/// `(x, y)`) for an environment `(x_p, y_p, x_g, y_g)`. The arm task's GP
/// mapping ([`MappingSource`]) in the experiment; any closure in tests.
pub trait GuideSource: Sync {
    /// Infer the distribution for `env`.
    fn infer(&self, env: &[f64]) -> Result<ProMp>;
    /// Every mode's distribution for `env` with its name, the best-scored
    /// first (a source with one mode: [`GuideSource::infer`]'s).
    fn infer_modes(&self, env: &[f64]) -> Result<Vec<proguide::guide::ModeCandidate>> {
        Ok(vec![proguide::guide::ModeCandidate {
            mode: proguide::mapping::Mode::SINGLE,
            name: "single".into(),
            promp: self.infer(env)?,
            solved: true,
        }])
    }
}

impl<F: Fn(&[f64]) -> Result<ProMp> + Sync> GuideSource for F {
    fn infer(&self, env: &[f64]) -> Result<ProMp> {
        self(env)
    }
}

/// A mapping model as a [`GuideSource`]: the GP's posterior means (exact,
/// Eq. 6) and variances of the weights as a diagonal ProMP, of every mode
/// ([`GuideSource::infer_modes`]; [`GuideSource::infer`] gives the best
/// scored one, [`proguide::modes`]). The variances come from the low-rank fast
/// path ([`proguide::mapping::FastPath`], relative trace tolerance
/// [`MappingSource::TOL`]), built once: about 0.1 ms per inference instead
/// of about 100 ms for the exact variances at `M = 2 000`.
#[derive(Debug, Clone)]
pub struct MappingSource {
    shape: proguide::mapping::PrompShape,
    fast: proguide::mapping::ModalFastPath,
    task: proguide::tasks::arm::ArmTask,
    scorer: proguide::modes::Scorer,
    obstacles: Vec<String>,
}

impl MappingSource {
    /// Relative trace tolerance of the fast path's pivoted Cholesky.
    pub const TOL: f64 = 1e-8;

    /// Prepare a trained arm model for inference.
    pub fn new(model: &MappingModel) -> Result<MappingSource> {
        let settings = proguide::tasks::arm::ArmSettings::for_shape(&model.shape);
        Ok(MappingSource {
            shape: model.shape.clone(),
            fast: model.mapping.fast_paths(Self::TOL)?,
            task: proguide::tasks::arm::ArmTask::new(settings)?,
            scorer: proguide::modes::Scorer::new(&model.shape, Default::default())?,
            obstacles: model.mapping.obstacles().to_vec(),
        })
    }

    /// Rank of each mode's fast path.
    pub fn ranks(&self) -> Vec<usize> {
        self.fast.modes.iter().map(|(_, f)| f.rank()).collect()
    }

    /// Every mode's distribution for `env`, scored, best first.
    pub fn scored_modes(&self, env: &[f64]) -> Result<Vec<(proguide::modes::ModeScore, ProMp)>> {
        let q = self.fast.query(env)?;
        let cands: Vec<(proguide::mapping::Mode, &[f64], &[f64])> =
            q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
        let scores = self.scorer.score(&self.task, env, &cands)?;
        scores
            .into_iter()
            .map(|sc| {
                let (_, mean, var) = q.iter().find(|x| x.0 == sc.mode).expect("scored mode");
                Ok((sc, self.shape.promp(mean.clone(), var.clone())?))
            })
            .collect()
    }

    /// The task's obstacle names (the modes' names, [`proguide::mapping::Mode::name`]).
    pub fn obstacles(&self) -> &[String] {
        &self.obstacles
    }
}

impl GuideSource for MappingSource {
    fn infer(&self, env: &[f64]) -> Result<ProMp> {
        if let [(_, f)] = self.fast.modes.as_slice() {
            let (mean, var) = f.query(env)?;
            return self.shape.promp(mean, var);
        }
        Ok(self.scored_modes(env)?.swap_remove(0).1)
    }

    fn infer_modes(&self, env: &[f64]) -> Result<Vec<proguide::guide::ModeCandidate>> {
        if self.fast.modes.len() == 1 {
            let (m, _) = &self.fast.modes[0];
            return Ok(vec![proguide::guide::ModeCandidate {
                mode: *m,
                name: m.name(&self.obstacles),
                promp: self.infer(env)?,
                solved: true,
            }]);
        }
        Ok(self
            .scored_modes(env)?
            .into_iter()
            .map(|(s, p)| proguide::guide::ModeCandidate {
                mode: s.mode,
                name: s.mode.name(&self.obstacles),
                promp: p,
                solved: s.solved,
            })
            .collect())
    }
}
