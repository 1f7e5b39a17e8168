//! A figure of any file the command line writes, recognised by its `format`
//! field or its shape (`proguide plot`, and `--plot` of `fit`, `condition`,
//! `optimize` and `relevance`). The figures are in `plot/files/`; this module
//! reads the files, runs the inferences a mapping model needs (`--env`), and
//! hands plain data to them.

mod read;

use read::{load, Loaded};

use crate::plot::files::{
    self, model::ModelFig, optimize::OptimizeFig, promp::PrompFig, relevance::RelevanceFig,
    samples::SamplesFig, Figure,
};
use anyhow::{anyhow, bail, Context, Result};
use proguide::io;
use proguide::mapping::MappingModel;
use proguide::ProMp;
use std::path::{Path, PathBuf};

/// What to draw (the flags of `proguide plot`).
#[derive(Debug, Clone)]
pub struct PlotRequest {
    /// The file to draw, or two files of the same kind drawn side by side
    /// (before and after).
    pub files: Vec<PathBuf>,
    /// Output image (default: the first file with `.png`, or `.svg` with --svg).
    pub out: Option<PathBuf>,
    /// Write SVG instead of PNG.
    pub svg: bool,
    /// A ProMP: overlay the demonstrations it came from (CSV, JSON dataset or
    /// NPY), resampled to its steps over the sample index.
    pub demos: Option<PathBuf>,
    /// A ProMP, an optimize result or a modes file: also draw K samples.
    pub samples: usize,
    /// Seed of --samples.
    pub seed: u64,
    /// A mapping model: also infer every mode at this environment (comma separated).
    pub env: Option<Vec<f64>>,
    /// A plan CSV: the built-in robot whose joint limits are drawn (iiwa14 or panda).
    pub robot: String,
    /// Size of each panel in pixels, WxH (default 480x400; 960x400 for a
    /// relevance heat map).
    pub panel: Option<(u32, u32)>,
}

/// The default output beside `input`: `a.json` -> `a.png` (or `.svg`).
pub fn beside(input: &Path, svg: bool) -> PathBuf {
    input.with_extension(if svg { "svg" } else { "png" })
}

/// Read the files, build the figure and write it.
pub fn draw(a: PlotRequest) -> Result<()> {
    if a.files.len() > 2 {
        bail!(
            "plot takes one file, or two of the same kind drawn side by side; got {}",
            a.files.len()
        );
    }
    proguide::limits::check_size("--samples", a.samples, 1000, "1000 samples in a figure")?;
    let out = a.out.clone().unwrap_or_else(|| beside(&a.files[0], a.svg));
    if a.files.iter().any(|f| f == &out) {
        bail!(
            "{}: the figure would overwrite its input; give -o",
            out.display()
        );
    }
    io::check_output(&out)?;
    let loaded = a
        .files
        .iter()
        .map(|f| load(f))
        .collect::<Result<Vec<_>>>()?;
    if let [x, y] = loaded.as_slice() {
        if std::mem::discriminant(x) != std::mem::discriminant(y) {
            bail!(
                "{} is {} but {} is {}: plot draws two files side by side only when they are of the same kind",
                a.files[0].display(),
                x.kind(),
                a.files[1].display(),
                y.kind()
            );
        }
    }
    let kind = loaded[0].kind();
    let only = |flag: &str, given: bool, kinds: &[&str]| -> Result<()> {
        if given && !kinds.contains(&kind) {
            bail!(
                "{flag}: {} is {kind}; {flag} applies to {}",
                a.files[0].display(),
                kinds.join(" or ")
            );
        }
        Ok(())
    };
    only("--demos", a.demos.is_some(), &["a ProMP"])?;
    only(
        "--samples",
        a.samples > 0,
        &["a ProMP", "an optimize result", "a modes file"],
    )?;
    only("--env", a.env.is_some(), &["a mapping model"])?;
    let fig = figure(&a, loaded)?;
    let px = panel_px(&a, kind);
    files::size(&fig, px)?;
    files::write(&out, &fig, px, a.svg)?;
    crate::common::output::note(format!("plot: {kind} -> {}", out.display()));
    Ok(())
}

/// Draw `file` beside itself (`a.json` -> `a.png`): what `--plot` of
/// `fit`, `condition`, `optimize` and `relevance` does. `demos` overlays a
/// ProMP's demonstrations.
pub fn plot_beside(file: &Path, demos: Option<&Path>) -> Result<PathBuf> {
    let out = beside(file, false);
    draw(PlotRequest {
        files: vec![file.to_path_buf()],
        out: Some(out.clone()),
        svg: false,
        demos: demos.map(Path::to_path_buf),
        samples: 0,
        seed: 0,
        env: None,
        robot: "iiwa14".into(),
        panel: None,
    })?;
    Ok(out)
}

/// Draw `k` samples of `p` (seeded), `T x D` each.
fn samples(p: &ProMp, k: usize, seed: u64) -> Result<Vec<Vec<f64>>> {
    if k == 0 {
        return Ok(Vec::new());
    }
    let mut rng = proguide::rng::stream(seed, "cli-plot", 0);
    Ok(p.sample_trajectories(k, &mut rng)?)
}

/// The demonstrations of `--demos` resampled to a ProMP's steps (and, for a
/// pose ProMP, turned into rotation vectors relative to its reference).
fn demos_for(path: &Path, p: &ProMp, pose: Option<[f64; 4]>) -> Result<Vec<Vec<f64>>> {
    let set = io::read_demos(path)?;
    let demos = match pose {
        Some(q) if set.dof_names == io::POSE_QUAT_NAMES => {
            proguide::pose::PoseFrame::new(proguide::pose::quat_from_wxyz(q)?)
                .demos_to_6d(&set.demos)
                .map_err(|e| anyhow!("{}: {e}", path.display()))?
        }
        _ => set.demos,
    };
    demos
        .iter()
        .enumerate()
        .map(|(i, d)| {
            if d.dofs != p.dofs() {
                bail!(
                    "--demos: {}: demonstration {i} has {} DoFs, the ProMP {}",
                    path.display(),
                    d.dofs,
                    p.dofs()
                );
            }
            d.resample(p.steps())
                .map_err(|e| anyhow!("--demos: {}: demonstration {i}: {e}", path.display()))
        })
        .collect()
}

/// The panel size: `--panel`, else wide for a heat map.
fn panel_px(a: &PlotRequest, kind: &str) -> (u32, u32) {
    a.panel.unwrap_or(if kind == "a relevance JSON" {
        (960, 400)
    } else {
        (480, 400)
    })
}

/// Build the figure of the loaded files.
fn figure(a: &PlotRequest, loaded: Vec<Loaded>) -> Result<Figure> {
    let names: Vec<String> = a.files.iter().map(|f| files::file_name(f)).collect();
    let px = panel_px(a, loaded[0].kind());
    let mut loaded = loaded;
    match loaded[0].kind() {
        "a ProMP" => {
            let mut figs = Vec::new();
            for (l, name) in loaded.iter().zip(&names) {
                let Loaded::Promp { p, pose } = l else {
                    unreachable!("kinds checked")
                };
                let demos = match &a.demos {
                    Some(d) => demos_for(d, p, *pose)?,
                    None => Vec::new(),
                };
                figs.push(PrompFig {
                    name: name.clone(),
                    promp: p,
                    pose: pose.is_some() && p.dofs() == 6,
                    demos,
                    demos_name: a.demos.as_deref().map(files::file_name).unwrap_or_default(),
                    samples: samples(p, a.samples, a.seed)?,
                });
            }
            let panels = figs.iter().map(files::promp::panels).collect();
            Ok(files::arrange(files::promp::title(&figs), panels, px))
        }
        "a trajectory CSV" => {
            let figs: Vec<SamplesFig> = loaded
                .iter()
                .zip(&names)
                .map(|(l, name)| {
                    let Loaded::Samples(set) = l else {
                        unreachable!("kinds checked")
                    };
                    SamplesFig {
                        name: name.clone(),
                        dof_names: set.dof_names.clone(),
                        trajs: set
                            .demos
                            .iter()
                            .map(|d| {
                                let t = d
                                    .times
                                    .clone()
                                    .unwrap_or_else(|| (0..d.len()).map(|i| i as f64).collect());
                                (t, d.points.clone())
                            })
                            .collect(),
                    }
                })
                .collect();
            let panels = figs.iter().map(files::samples::panels).collect();
            Ok(files::arrange(files::samples::title(&figs), panels, px))
        }
        "an optimize result" => {
            let mut figs = Vec::new();
            for (l, name) in loaded.iter().zip(&names) {
                let Loaded::Optimize(o) = l else {
                    unreachable!("kinds checked")
                };
                figs.push(OptimizeFig {
                    name: name.clone(),
                    start: o.start.as_ref(),
                    result: &o.result,
                    pose: o.pose,
                    algo: o.algo.clone(),
                    iterations: o.iterations,
                    stopped: o.stopped.clone(),
                    traces: o
                        .traces
                        .iter()
                        .map(|t| files::optimize::Trace {
                            name: t.name.clone(),
                            sampled: t.sampled.clone(),
                            on_mean: t.on_mean.clone(),
                        })
                        .collect(),
                    samples: samples(&o.result, a.samples, a.seed)?,
                });
            }
            let panels = figs.iter().map(files::optimize::panels).collect();
            Ok(files::arrange(files::optimize::title(&figs), panels, px))
        }
        "a relevance JSON" => {
            let figs: Vec<RelevanceFig> = loaded
                .into_iter()
                .map(|l| match l {
                    Loaded::Relevance(r) => r,
                    _ => unreachable!("kinds checked"),
                })
                .collect();
            let panels = figs.iter().map(files::relevance::panels).collect();
            Ok(files::arrange(files::relevance::title(&figs), panels, px))
        }
        "a plan CSV" => {
            let robot = proguide::robot::BuiltinRobot::from_name(&a.robot)
                .map_err(|e| anyhow!("--robot: {e}"))?;
            let chain = robot.chain(None)?;
            let limits: Vec<(f64, f64, f64)> = chain
                .joints()
                .iter()
                .map(|j| (j.limits.lower, j.limits.upper, j.limits.velocity))
                .collect();
            let mut figs = Vec::new();
            for (l, file) in loaded.drain(..).zip(&a.files) {
                let Loaded::Plan(mut f) = l else {
                    unreachable!("kinds checked")
                };
                if f.q.len() != limits.len() {
                    bail!(
                        "{}: {} joints, but the {} has {} (--robot)",
                        file.display(),
                        f.q.len(),
                        robot.name(),
                        limits.len()
                    );
                }
                f.limits = Some((robot.name().to_string(), limits.clone()));
                figs.push(f);
            }
            let panels = figs.iter().map(files::plan::panels).collect();
            Ok(files::arrange(files::plan::title(&figs), panels, px))
        }
        "a modes file" => {
            let mut panels = Vec::new();
            let mut first = None;
            for (l, name) in loaded.into_iter().zip(&names) {
                let Loaded::Modes(m) = l else {
                    unreachable!("kinds checked")
                };
                let p0 = &m.alternatives[0].promp;
                let dof_names = p0.dof_names().to_vec();
                let extra = samples(p0, a.samples, a.seed)?;
                let traces: Vec<files::Traces> = if extra.is_empty() {
                    Vec::new()
                } else {
                    vec![files::Traces {
                        label: format!("{} samples of the best mode", extra.len()),
                        trajs: extra,
                        color: crate::plot::Rgb::BLACK,
                        alpha: 0.4,
                    }]
                };
                let ps = files::model::modes_panels(name, &dof_names, &m, &traces, &[]);
                panels.push(ps);
                first.get_or_insert(m);
            }
            let m = first.expect("one file at least");
            Ok(files::arrange(
                files::model::modes_title(&names, &m),
                panels,
                px,
            ))
        }
        _ => {
            let mut figs = Vec::new();
            for (l, name) in loaded.into_iter().zip(&names) {
                let Loaded::Model(model) = l else {
                    unreachable!("kinds checked")
                };
                figs.push(model_fig(name, &model, a.env.as_deref())?);
            }
            let panels = figs
                .iter()
                .map(|f| {
                    let mut ps = files::model::panels(f);
                    // The arm's table and tool tip are in metres.
                    if f.task.as_deref() == Some("arm") {
                        for p in &mut ps {
                            for l in [&mut p.x_label, &mut p.y_label] {
                                if f.env_names.contains(l) || f.dof_names.contains(l) {
                                    l.push_str(" (m)");
                                }
                            }
                        }
                    }
                    ps
                })
                .collect();
            Ok(files::arrange(files::model::title(&figs), panels, px))
        }
    }
}

/// A mapping model's figure data: its stored entries per mode and, with
/// `env`, every mode's exact GP inference there (Eqs. 6–7), scored.
fn model_fig(name: &str, model: &MappingModel, env: Option<&[f64]>) -> Result<ModelFig> {
    let shape = &model.shape;
    let e = model.mapping.env_dim();
    let env_names = match &model.task {
        Some(t) if t.env_names.len() == e => t.env_names.clone(),
        _ => (0..e).map(|i| format!("e{i}")).collect(),
    };
    let template = shape.promp(vec![0.0; shape.weights()], vec![1.0; shape.weights()])?;
    let modes = model
        .mapping
        .modes()
        .iter()
        .map(|(mode, gp)| files::model::ModeEntries {
            name: model.mapping.mode_name(*mode),
            envs: gp.envs().to_vec(),
            paths: gp.means().iter().map(|w| template.trajectory(w)).collect(),
        })
        .collect();
    let query = match env {
        None => None,
        Some(env) => {
            if env.len() != e {
                bail!(
                    "--env: {name} expects {e} values ({}), got {}",
                    env_names.join(", "),
                    env.len()
                );
            }
            let alts = model
                .alternatives(env)
                .with_context(|| format!("querying {name}"))?;
            let single = model.mapping.as_single().is_some();
            let alternatives = alts
                .into_iter()
                .map(|x| {
                    Ok(files::model::Alternative {
                        promp: shape.promp(x.mean.clone(), x.var.clone())?,
                        solved: (!single).then_some(x.score.solved),
                        cost: x.score.cost,
                        name: x.name,
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            Some(files::model::Modes {
                env: env.to_vec(),
                alternatives,
                scene: scene(model, env),
            })
        }
    };
    Ok(ModelFig {
        name: name.to_string(),
        task: model.task.as_ref().map(|t| t.name.clone()),
        env_names,
        env_ranges: model
            .task
            .as_ref()
            .map(|t| t.env_ranges.clone())
            .unwrap_or_default(),
        dof_names: shape.names(),
        modes,
        query,
    })
}

/// What surrounds the path at `env`, from the task the model records: the
/// particle's wall, start and goal; the arm's cylinder and target; a task
/// file's point obstacles.
fn scene(model: &MappingModel, env: &[f64]) -> files::Scene {
    use proguide::tasks::particle::{ParticleEnv, StartLayout};
    let mut s = files::Scene::default();
    let Some(info) = &model.task else {
        return s;
    };
    if info.name == "particle" && info.source.is_none() {
        let layout = match info.layout.as_deref() {
            Some("free") => StartLayout::Free,
            _ => StartLayout::Fixed,
        };
        if let Ok(p) = ParticleEnv::from_layout(env, layout) {
            s.rects = p.wall_boxes().to_vec();
            s.points
                .push((p.start, "start".into(), crate::plot::Rgb::GREEN));
            s.points
                .push(([p.xg, p.yg], "goal".into(), crate::plot::Rgb::RED));
        }
        return s;
    }
    if let Ok(Some(task)) = proguide::tasks::from_info(info, &model.shape) {
        let names = task.obstacles();
        for (i, (o, clearance)) in task.point_obstacles(env).into_iter().enumerate() {
            if o.dofs == [0, 1] {
                let name = names.get(i).cloned().unwrap_or_default();
                s.obstacles.push((o.point, clearance, name));
            }
        }
        if info.name == "arm" && env.len() == 4 {
            s.points
                .push(([env[2], env[3]], "target".into(), crate::plot::Rgb::RED));
        }
    }
    s
}
