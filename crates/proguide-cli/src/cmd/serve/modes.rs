//! Every mode's distribution a served model gives for an environment, and
//! the checks of request values: shared by queries, guides and sessions.

use super::error::ApiError;
use super::state::Served;
use proguide::ProMp;

/// Largest magnitude accepted for an environment value or a position.
pub const MAX_VALUE: f64 = 1e6;
/// Most samples a query may ask for.
pub const MAX_SAMPLES: usize = 100;

/// Check an environment vector against a model.
pub fn check_env(s: &Served, env: &[f64]) -> Result<(), ApiError> {
    let e = s.model.mapping.env_dim();
    if env.len() != e {
        return Err(ApiError::bad(format!(
            "env: the model {:?} ({}: {}) expects {e} values, got {}",
            s.name,
            s.task.name,
            s.task.env_names.join(", "),
            env.len()
        )));
    }
    check_values("env", env)
}

/// Check that every value of `field` is finite and within [`MAX_VALUE`].
pub fn check_values(field: &str, v: &[f64]) -> Result<(), ApiError> {
    if let Some(i) = v
        .iter()
        .position(|x| !(x.is_finite() && x.abs() <= MAX_VALUE))
    {
        return Err(ApiError::bad(format!(
            "{field}[{i}]: must be a finite number within ±{MAX_VALUE:e}, got {}",
            v[i]
        )));
    }
    Ok(())
}

pub fn rows(flat: &[f64], d: usize) -> Vec<Vec<f64>> {
    flat.chunks_exact(d).map(|c| c.to_vec()).collect()
}

/// One mode of a mapping query: the mode, its weights' mean and variance.
type ModeQuery = (proguide::mapping::Mode, Vec<f64>, Vec<f64>);

/// One mode's distribution for an environment, with its score
/// ([`modes_for`]).
pub struct ModeDist {
    /// The mode.
    pub mode: proguide::mapping::Mode,
    /// Its name.
    pub name: String,
    /// Whether its mean passes the task's success test (`None`: not scored).
    pub solved: Option<bool>,
    /// Its cost (`None`: not scored).
    pub cost: Option<f64>,
    /// Its distribution.
    pub promp: ProMp,
}

/// Every mode's distribution a served model gives for `env` (the fast
/// path unless `exact`), best first: a multimodal model's modes scored by
/// the task ([`proguide::modes::Scorer`]: solved first, then the lower
/// cost); a model of one mode gives it unscored.
pub fn modes_for(s: &Served, env: &[f64], exact: bool) -> Result<Vec<ModeDist>, ApiError> {
    check_env(s, env)?;
    let q = if exact {
        s.model.mapping.query(env)
    } else {
        s.fast.query(env)
    }
    .map_err(|e| ApiError::bad(e.to_string()))?;
    let scores = match (&s.scoring, q.len()) {
        (Some(task), n) if n > 1 => {
            let cands: Vec<(proguide::mapping::Mode, &[f64], &[f64])> =
                q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
            Some(
                s.scorer
                    .score(task.as_ref(), env, &cands)
                    .map_err(|e| ApiError::internal(e.to_string()))?,
            )
        }
        _ => None,
    };
    // Each mode's (mode, mean, variance), taken out in the scored order.
    let mut q: Vec<Option<ModeQuery>> = q.into_iter().map(Some).collect();
    let order: Vec<(proguide::mapping::Mode, Option<bool>, Option<f64>)> = match scores {
        Some(sc) => sc
            .into_iter()
            .map(|x| (x.mode, Some(x.solved), x.cost.is_finite().then_some(x.cost)))
            .collect(),
        None => q
            .iter()
            .map(|e| (e.as_ref().expect("all there").0, None, None))
            .collect(),
    };
    order
        .into_iter()
        .map(|(mode, solved, cost)| {
            let (_, mean, var) = q
                .iter_mut()
                .find(|e| e.as_ref().is_some_and(|e| e.0 == mode))
                .and_then(Option::take)
                .expect("a scored mode was queried");
            let promp = s
                .model
                .shape
                .promp(mean, var)
                .map_err(|e| ApiError::internal(e.to_string()))?;
            Ok(ModeDist {
                mode,
                name: s.model.mapping.mode_name(mode),
                solved,
                cost,
                promp,
            })
        })
        .collect()
}
