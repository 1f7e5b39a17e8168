//! `proguide query`: the ProMP a mapping model infers for an environment
//! (the best mode's, and optionally every mode's with its score).

use crate::common::output;
use anyhow::{bail, Context, Result};
use proguide::mapping::MappingModel;
use std::path::PathBuf;

/// `proguide query`
#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    /// Mapping model (`proguide.mapping.v1` JSON).
    pub model: PathBuf,
    /// Environment vector, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub env: Vec<f64>,
    /// Output ProMP JSON (mean and `var`) of the best mode; printed to
    /// stdout when omitted (and no --all-modes).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Also write every mode of a multimodal model, best first, with its
    /// score (`proguide.modes.v1` JSON: docs/formats.md).
    #[arg(long, value_name = "FILE")]
    pub all_modes: Option<PathBuf>,
}

pub fn query(a: QueryArgs) -> Result<()> {
    let model = MappingModel::load(&a.model)?;
    if a.env.len() != model.mapping.env_dim() {
        let what = match &model.task {
            Some(t) => format!(
                " ({}{}: {})",
                t.name,
                t.layout
                    .as_ref()
                    .map(|l| format!(", {l} start"))
                    .unwrap_or_default(),
                t.env_names.join(", ")
            ),
            None => String::new(),
        };
        bail!(
            "--env: the model {}{what} expects {} values, got {}",
            a.model.display(),
            model.mapping.env_dim(),
            a.env.len()
        );
    }
    let modes = model
        .infer_all(&a.env)
        .with_context(|| format!("querying {}", a.model.display()))?;
    if let Some(path) = &a.all_modes {
        let single = model.mapping.as_single().is_some();
        let entries: Vec<serde_json::Value> = modes
            .iter()
            .map(|x| {
                serde_json::json!({
                    "mode": x.mode().0,
                    "name": x.name,
                    "solved": if single { serde_json::Value::Null } else { x.score.solved.into() },
                    "cost": if x.score.cost.is_finite() { serde_json::json!(x.score.cost) } else { serde_json::Value::Null },
                    "promp": proguide::io::promp_to_json(&x.promp),
                })
            })
            .collect();
        let doc = serde_json::json!({
            "format": "proguide.modes.v1",
            "env": a.env,
            "obstacles": model.mapping.obstacles(),
            "best": modes[0].name,
            "modes": entries,
        });
        output::write_json(path, &doc)?;
    }
    let best = &modes[0].promp;
    match (&a.out, &a.all_modes) {
        (Some(path), _) => proguide::io::write_promp(path, best)?,
        (None, None) => println!(
            "{}",
            serde_json::to_string_pretty(&proguide::io::promp_to_json(best))?
        ),
        (None, Some(_)) => {}
    }
    Ok(())
}
