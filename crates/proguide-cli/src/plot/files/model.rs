//! A mapping model (`train`): its stored environments and their mean paths
//! per mode and, for an environment, every mode's inferred distribution
//! (the best one emphasised); and `query --all-modes`' `proguide.modes.v1`
//! file, the same modes without the model.

use super::{column, dof_panels, path_panels, phases, projections, Dist, Scene, Traces};
use crate::plot::{Marker, Panel, Rgb, Series, Style};
use proguide::ProMp;

/// The stored entries of one mode of a mapping.
pub struct ModeEntries {
    /// Mode name (`single`, `obstacle:left`, ...).
    pub name: String,
    /// The stored environment vectors.
    pub envs: Vec<Vec<f64>>,
    /// The mean trajectory (`T x D`) of each stored ProMP.
    pub paths: Vec<Vec<f64>>,
}

/// One mode's inference at an environment.
pub struct Alternative {
    /// Mode name.
    pub name: String,
    /// The task's success test on its mean (`None`: not scored, one mode).
    pub solved: Option<bool>,
    /// Mean cost of its objectives (NaN: not scored).
    pub cost: f64,
    /// The inferred ProMP.
    pub promp: ProMp,
}

/// Every mode at one environment, best first.
pub struct Modes {
    /// The environment.
    pub env: Vec<f64>,
    /// The modes, best first.
    pub alternatives: Vec<Alternative>,
    /// What surrounds the path (walls, obstacles, goal), when known.
    pub scene: Scene,
}

/// A mapping model file to draw.
pub struct ModelFig {
    /// The file's name (for titles).
    pub name: String,
    /// The task it was trained for, if recorded.
    pub task: Option<String>,
    /// Names of the environment's entries.
    pub env_names: Vec<String>,
    /// Sampling ranges of the entries, if recorded.
    pub env_ranges: Vec<[f64; 2]>,
    /// DoF names of its ProMPs.
    pub dof_names: Vec<String>,
    /// Per mode, the stored entries.
    pub modes: Vec<ModeEntries>,
    /// Every mode inferred at `--env`, if asked.
    pub query: Option<Modes>,
}

fn env_text(env: &[f64]) -> String {
    env.iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The panels of a mapping model.
pub fn panels(f: &ModelFig) -> Vec<Panel> {
    let mut out = Vec::new();
    let e = f.env_names.len();
    let total: usize = f.modes.iter().map(|m| m.envs.len()).sum();
    // The stored environments, two entries per panel.
    for k in (0..e).step_by(2).take(3) {
        let (a, b) = (k, (k + 1).min(e - 1));
        let two = b != a;
        let mut p = Panel {
            title: format!("{}: {total} stored environments", f.name),
            x_label: f.env_names[a].clone(),
            y_label: if two {
                f.env_names[b].clone()
            } else {
                "entry".into()
            },
            ..Panel::default()
        };
        if f.env_ranges.len() == e {
            let pad = |r: [f64; 2]| {
                let m = 0.05 * (r[1] - r[0]).max(1e-9);
                (r[0] - m, r[1] + m)
            };
            p.x_range = Some(pad(f.env_ranges[a]));
            if two {
                p.y_range = Some(pad(f.env_ranges[b]));
            }
        }
        for (i, m) in f.modes.iter().enumerate() {
            let xs: Vec<f64> = m.envs.iter().map(|v| v[a]).collect();
            let ys: Vec<f64> = if two {
                m.envs.iter().map(|v| v[b]).collect()
            } else {
                (0..m.envs.len()).map(|j| j as f64).collect()
            };
            p.series.push(
                Series::points(
                    &format!("{} ({})", m.name, m.envs.len()),
                    &xs,
                    &ys,
                    Rgb::palette(i),
                    3,
                )
                .with_alpha(0.6),
            );
        }
        if let Some(q) = &f.query {
            let y = if two { q.env[b] } else { 0.0 };
            p.markers
                .push(Marker::cross(q.env[a], y, "--env", Rgb::BLACK));
        }
        out.push(p);
    }
    // The stored mean paths.
    let d = f.dof_names.len();
    let pairs = projections(d, false);
    let mut p = Panel {
        title: format!("{}: mean path of every stored ProMP", f.name),
        ..Panel::default()
    };
    let (a, b) = pairs.first().copied().unwrap_or((0, 0));
    if pairs.is_empty() {
        p.x_label = "phase z".into();
        p.y_label = f.dof_names.first().cloned().unwrap_or_default();
    } else {
        p.x_label = f.dof_names[a].clone();
        p.y_label = f.dof_names[b].clone();
        p.equal_aspect = true;
    }
    for (i, m) in f.modes.iter().enumerate() {
        let curves: Vec<(Vec<f64>, Vec<f64>)> = m
            .paths
            .iter()
            .map(|t| {
                if pairs.is_empty() {
                    let c = column(t, d, 0);
                    (phases(c.len()), c)
                } else {
                    (column(t, d, a), column(t, d, b))
                }
            })
            .collect();
        let alpha = (30.0 / m.paths.len().max(1) as f64).clamp(0.08, 0.7);
        p.series.push(
            Series::many(&m.name, &curves, Rgb::palette(i), Style::Line { width: 1 })
                .with_alpha(alpha),
        );
    }
    out.push(p);
    if let Some(q) = &f.query {
        let order: Vec<String> = f.modes.iter().map(|m| m.name.clone()).collect();
        out.extend(modes_panels(&f.name, &f.dof_names, q, &[], &order));
    }
    out
}

/// The panels of every mode at one environment: paths in space, then each
/// DoF over the phase; the best mode solid and thick, the others dashed.
/// A mode's color is that of its name's place in `order` (the model's
/// modes), else of its rank; `traces` are drawn under the modes.
pub fn modes_panels(
    name: &str,
    dof_names: &[String],
    m: &Modes,
    traces: &[Traces],
    order: &[String],
) -> Vec<Panel> {
    let d = dof_names.len();
    let dists: Vec<Dist> = m
        .alternatives
        .iter()
        .enumerate()
        .map(|(i, alt)| {
            let score = match alt.solved {
                None => String::new(),
                Some(s) => format!(
                    ": {}, cost {}",
                    if s { "solved" } else { "not solved" },
                    if alt.cost.is_finite() {
                        crate::common::output::g(alt.cost)
                    } else {
                        "n/a".into()
                    }
                ),
            };
            let best = if i == 0 && m.alternatives.len() > 1 {
                " (best)"
            } else {
                ""
            };
            let color = order.iter().position(|n| *n == alt.name).unwrap_or(i);
            let mut dist = Dist::of(
                &alt.promp,
                &format!("{}{best}{score}", alt.name),
                Rgb::palette(color),
            );
            if i > 0 {
                dist.dashed = true;
                dist.width = 2;
                dist.band_alpha = 0.12;
                dist.band_label.clear();
            } else {
                dist.width = 4;
                dist.band_alpha = 0.3;
            }
            dist
        })
        .collect();
    // The best mode first (in the legend too), the others dashed over it.
    let ordered = dists;
    let title = format!("{name}: at ({})", env_text(&m.env));
    let steps = m
        .alternatives
        .first()
        .map(|a| a.promp.steps())
        .unwrap_or_default();
    let mut out = path_panels(
        dof_names,
        d,
        &projections(d, false),
        &ordered,
        traces,
        &m.scene,
        &title,
    );
    out.extend(dof_panels(
        dof_names,
        d,
        false,
        &phases(steps),
        "phase z",
        &ordered,
        traces,
        &title,
    ));
    out
}

/// The figure title of a mapping model.
pub fn title(files: &[ModelFig]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.name.clone()).collect();
    let f = &files[0];
    let modes: Vec<&str> = f.modes.iter().map(|m| m.name.as_str()).collect();
    format!(
        "{}: mapping model{}, {} mode{} ({}){}",
        super::names_title(&names),
        f.task
            .as_ref()
            .map(|t| format!(" of the {t} task"))
            .unwrap_or_default(),
        modes.len(),
        if modes.len() == 1 { "" } else { "s" },
        modes.join(", "),
        if f.query.is_some() {
            "; every mode inferred at --env, the best solid"
        } else {
            ""
        },
    )
}

/// The figure title of a modes file.
pub fn modes_title(names: &[String], m: &Modes) -> String {
    format!(
        "{}: every mode at ({}), best first ({})",
        super::names_title(names),
        env_text(&m.env),
        m.alternatives
            .first()
            .map(|a| a.name.as_str())
            .unwrap_or(""),
    )
}
