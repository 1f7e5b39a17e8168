//! The 7-DoF arm (paper §5.3): `train --task arm`, `reproduce arm`, and
//! `plan MODEL --env ...` (the joint trajectory a robot's controller executes).

use crate::output::{self, f, g};
use crate::particle::LoopProgress;
use crate::plot;
use anyhow::{bail, Context, Result};
use proguide::mapping::MappingModel;
use proguide::selfimprove::Task;
use proguide::tasks::arm::{ArmEnv, ArmRobot, ArmSettings, ArmTask, ENV_NAMES};
use proguide::trainer::arm::{self as exp, ArmConfig, ArmOutput};
use std::path::{Path, PathBuf};

/// Run the arm experiment with a progress bar.
pub fn run_experiment(
    cfg: &ArmConfig,
    demos: Option<&Path>,
    init_var: Option<f64>,
    quiet: bool,
) -> Result<ArmOutput> {
    let total = cfg.inferences.unwrap_or(2010);
    let mut progress = LoopProgress::new(total, quiet);
    let out = match demos {
        None => exp::run(cfg, &mut progress)?,
        Some(path) => {
            let set = proguide::io::read_env_dataset(path)?;
            let source = path.display().to_string();
            let data = proguide::trainer::UserData {
                set: &set.envs,
                source: &source,
                merged_entries: set.merged,
                init_var,
            };
            exp::run_with_dataset(data, cfg, &mut progress)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        }
    };
    progress.finish();
    Ok(out)
}

/// Write every output of a run into `dir` as a unit.
pub fn write_outputs(dir: &Path, out: &ArmOutput, title: &str) -> Result<()> {
    output::write_dir(dir, |d| write_files(d, out, title))
}

fn write_files(dir: &Path, out: &ArmOutput, title: &str) -> Result<()> {
    output::write_json(&dir.join("summary.json"), &out.summary)?;
    let set = proguide::io::EnvDemoSet {
        dof_names: vec!["x".into(), "y".into()],
        merged: 0,
        envs: out
            .demos
            .iter()
            .map(|(e, ds)| {
                (
                    e.to_vec(),
                    ds.iter()
                        .map(|d| proguide::promp::Demo::from_points2(d))
                        .collect(),
                )
            })
            .collect(),
    };
    proguide::io::write_env_dataset(&dir.join("demonstrations.json"), &set)?;
    let model = MappingModel::of_task(&out.task, out.result.mapping.clone())?;
    model.save(&dir.join("model.json"))?;
    MappingModel::of_task(&out.task, out.result.baseline.clone())?
        .save(&dir.join("model_gpr_only.json"))?;
    write_learning_curves(dir, out)?;
    write_held_out(dir, out)?;
    write_execution(dir, out)?;
    write_switching(dir, out)?;
    plot::arm::held_out(&dir.join("held_out.png"), out)?;
    plot::arm::execution(&dir.join("execution.png"), out)?;
    plot::arm::poses(&dir.join("poses.png"), out)?;
    plot::arm::switching(&dir.join("switching.png"), out)?;
    write_report(dir, out, title)
}

fn write_learning_curves(dir: &Path, out: &ArmOutput) -> Result<()> {
    let (series, means) =
        crate::particle::write_loop_curves_csv(dir, &out.result.records, &ENV_NAMES, false)?;
    plot::arm::learning_curves(
        &dir.join("learning_curves.png"),
        &out.summary.data.describe(),
        &series,
        &means,
    )
}

fn write_held_out(dir: &Path, out: &ArmOutput) -> Result<()> {
    let r = &out.result;
    let names = out.task.value_names();
    let mut header: Vec<String> = ENV_NAMES.iter().map(|s| s.to_string()).collect();
    for m in ["gpr_pro", "gpr_only"] {
        header.push(format!("{m}_solved"));
        for k in ["start_error", "end_error", "clearance"] {
            header.push(format!("{m}_{k}"));
        }
        for n in &names {
            header.push(format!("{m}_{n}"));
        }
    }
    let rows = r.held_out_envs.iter().enumerate().map(|(i, e)| {
        let mut row: Vec<String> = e.iter().map(|v| f(*v)).collect();
        for m in [&out.held_out_gpr_pro[i], &out.held_out_gpr_only[i]] {
            row.push((out.task.solved(m) as u8).to_string());
            row.extend(
                [m.start_error, m.end_error, m.clearance]
                    .iter()
                    .map(|v| f(*v)),
            );
            row.extend(m.values.iter().map(|v| f(*v)));
        }
        row
    });
    let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    output::write_csv(&dir.join("held_out.csv"), &header, rows)
}

fn write_execution(dir: &Path, out: &ArmOutput) -> Result<()> {
    let tr = &out.execution.trace;
    let n = tr.dof;
    let mut header = vec!["t".to_string()];
    for p in ["q", "q_ref", "tau"] {
        header.extend((1..=n).map(|j| format!("{p}{j}")));
    }
    header.extend(["tool_x", "tool_y", "tool_z", "tool_error"].map(String::from));
    let rows = (0..tr.len()).map(|k| {
        let mut row = vec![f(tr.t[k])];
        row.extend(tr.q_at(k).iter().map(|v| f(*v)));
        row.extend(tr.q_ref_at(k).iter().map(|v| f(*v)));
        row.extend(tr.tau_at(k).iter().map(|v| f(*v)));
        let p = tr.tool[k];
        row.extend([p.x, p.y, p.z, tr.tool_error(k)].iter().map(|v| f(*v)));
        row
    });
    let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    output::write_csv(&dir.join("execution.csv"), &header, rows)
}

fn write_switching(dir: &Path, out: &ArmOutput) -> Result<()> {
    let header = [
        "trial",
        "moved",
        "phase",
        "xp_before",
        "yp_before",
        "xg_before",
        "yg_before",
        "xp_after",
        "yp_after",
        "xg_after",
        "yg_after",
        "end_error",
        "axis_distance_min",
        "success",
        "error",
    ];
    let rows = out.switches.iter().enumerate().map(|(i, s)| {
        let mut row = vec![
            i.to_string(),
            if s.target_moved { "target" } else { "cylinder" }.to_string(),
            f(s.phase),
        ];
        row.extend(s.before.to_vec().iter().map(|v| f(*v)));
        row.extend(s.after.to_vec().iter().map(|v| f(*v)));
        row.push(f(s.end_error));
        row.push(f(s.axis_distance));
        row.push((s.success as u8).to_string());
        row.push(s.error.as_deref().unwrap_or("").replace([',', '\n'], ";"));
        row
    });
    output::write_csv(&dir.join("switching.csv"), &header, rows)
}

fn method_row(name: &str, h: &exp::ArmHeldOut) -> String {
    format!(
        "| {name} | {} | {} | {} | {} | {} | {} |\n",
        g(h.success_rate),
        g(h.start_error),
        g(h.end_error),
        g(h.clearance_mean),
        g(h.collision_rate),
        g(h.ik_failure_rate)
    )
}

fn write_report(dir: &Path, out: &ArmOutput, title: &str) -> Result<()> {
    let s = &out.summary;
    let mut r = format!("# {title}\n\n");
    r.push_str(&format!(
        "A KUKA LBR iiwa 14 (base at the table's origin) moves a tool pointing down, tip 0.25 m above \
the table, from `s = (0.45, -0.30)` to a target around a cylinder (radius 0.04 m, height 0.30 m), \
environment `e = (x_p, y_p, x_g, y_g)` over the table region `x in [0.40, 0.70]`, `y in [-0.35, 0.35]` \
(paper §5.3; see `docs/arm.md`). The GP (one per weight, {}) starts from **{} environments**: \
{} demonstrated ({}) and {} prior-knowledge entries on a 7 x 7 x 7 x 7 grid (pairs closer than 0.1 m \
and cylinders within 0.1 m of the start excluded; the paper had 2 004 + 20) whose mean is the direct \
path and whose variance is the demonstrations' average. The refinement loop made **{} inferences** \
(one per stored environment in a seeded random order; PRO with `o1 = |tau(0) - s| + d`, \
`o2 = max(-min_t |tau(t) - p|, -0.2) + d`, `o3 = |tau(T) - g| + d`, `beta = 200`, 100 samples, at most \
50 iterations, {:.1} on average); **{} solved** results replaced their entry.\n\n",
        output::alpha_text(s.kernel.as_ref(), &out.result.mapping),
        s.environments,
        s.demonstrated_environments,
        s.data.describe(),
        s.grid_environments,
        s.inferences,
        s.pro_iterations_mean,
        s.solved,
    ));
    r.push_str(&format!(
        "## Held-out test set\n\n{} environments (seed {}, uniform over the table, same exclusions), the \
inferred mean without optimization. Success: start and end within 0.02 m, the tool tip at least 0.10 m \
from the cylinder's axis, the IK feasible along the whole path (1 mm, tool axis within 1 degree, joint \
limits), no link capsule (radius 0.07 m) or tool capsule (0.02 m) touching the cylinder. Clearance is the \
tool's distance to the cylinder, `min_t |tau(t) - p| - 0.06` m; a collision is the tool or a link \
capsule intersecting the cylinder.\n\n",
        s.held_out, s.held_out_seed
    ));
    r.push_str("| method | success rate | start error (m) | end error (m) | clearance mean (m) | collision rate | IK failure rate |\n|---|---|---|---|---|---|---|\n");
    r.push_str(&method_row("GPR + PRO (refined)", &s.gpr_pro));
    r.push_str(&method_row("GPR only (initial set)", &s.gpr_only));
    if s.modes.len() > 1 {
        r.push_str(
            "\nModes: one GP per side of the cylinder (`--modes 1` trains the paper's single GP, which \
averages a left and a right detour into a path through it). A query infers both and takes the \
better-scored; entries before -> after the loop, and the held-out tables where the mode was chosen:\n\n",
        );
        for m in &s.modes {
            r.push_str(&format!(
                "- `{}`: {} -> {} entries, chosen on {}\n",
                m.name, m.initial_entries, m.entries, m.held_out
            ));
        }
    }
    r.push_str(&format!(
        "\n## Execution and switching\n\nPlans (IK of the inferred mean, timed over 3 s with zero start \
and end velocity) executed by computed torque at 1 kHz on a plant with +10 % link masses and \
0.5 N·m·s/rad viscous friction: over {} held-out plans the tool-tip RMS error is **{} mm**, the maximum \
**{} mm** (peak torque {} of the effort limits). Switching: {} seeded trials, the target or the cylinder \
moves once at a phase in [0.2, 0.6], the mapping is queried for the new environment (with modes: the best \
mode from the current state, conditioned on it, with hysteresis) and the controller continues \
on the new plan from the current phase with a 150 ms blend: **success rate {}** (new target within 0.02 m, \
tool tip at least 0.06 m from the axis throughout; mean final error {} m, smallest axis distance {} m; {} \
new plans on the other side of the cylinder).\n\n",
        s.tracking.plans,
        g(s.tracking.rms_error_m * 1e3),
        g(s.tracking.max_error_m * 1e3),
        g(s.tracking.peak_effort_ratio),
        s.switching.trials,
        g(s.switching.success_rate),
        g(s.switching.end_error_mean),
        g(s.switching.axis_distance_min),
        s.switching.side_changes,
    ));
    r.push_str(&format!(
        "## Against the paper\n\nThe paper reports Fig. 10's learning curves (GPR + PRO clearly superior to \
GPR on the demonstrations, which is good only for the first inferences) and shows the switching \
qualitatively (Figs. 2, 9); it gives no success rates. Here the held-out success is {} for GPR + PRO and \
{} for GPR only. The GPR-only mapping is mostly the prior grid's direct paths, so it succeeds \
wherever the direct path already clears the cylinder.\n\n",
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate)
    ));
    r.push_str(&format!(
        "Wall time {:.1} s (PRO {:.1} s, GP inference {:.1} s, GP replacements {:.1} s, execution and \
switching {:.1} s).\n\n",
        s.seconds, s.timing.pro, s.timing.infer, s.timing.add, s.execution_seconds
    ));
    r.push_str(&output::alpha_history_table(s.kernel.as_ref()));
    r.push_str(
        "![learning curves](learning_curves.png)\n\n![held-out tables](held_out.png)\n\n\
![executed plan](execution.png)\n\n![arm poses](poses.png)\n\n![switching](switching.png)\n\n\
Files: `summary.json`, `model.json` (the GPR + PRO mapping), `model_gpr_only.json`, \
`demonstrations.json`, `learning_curves.csv`, `held_out.csv`, `execution.csv`, `switching.csv`.\n",
    );
    output::write(&dir.join("report.md"), r.as_bytes())
}

/// `reproduce arm`
pub fn reproduce(
    dir: &Path,
    seed: u64,
    quick: bool,
    quiet: bool,
    modes: proguide::selfimprove::ModeSetting,
    alpha: Option<proguide::mapping::AlphaSetting>,
    batch: usize,
) -> Result<()> {
    let d = ArmConfig::new(seed, quick);
    let cfg = ArmConfig {
        modes,
        alpha: alpha.unwrap_or(d.alpha),
        batch,
        ..d
    };
    output::note(format!(
        "arm: refinement loop ({} inferences), 200 held-out, {} switching trials ...",
        cfg.inferences
            .map_or("one per stored environment".to_string(), |n| n.to_string()),
        cfg.switch_trials
    ));
    let out = run_experiment(&cfg, None, None, quiet)?;
    let title = format!(
        "7-DoF arm: path planning around a cylinder (paper §5.3, Figs. 9-10){}",
        if quick { " -- quick run" } else { "" }
    );
    write_outputs(dir, &out, &title)?;
    let s = &out.summary;
    output::note(format!(
        "arm: held-out success GPR+PRO {} vs GPR only {}; tracking RMS {} mm; switching {} ({:.1} s)",
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        g(s.tracking.rms_error_m * 1e3),
        g(s.switching.success_rate),
        s.seconds
    ));
    Ok(())
}

/// `train --task arm`: the settings from the flags the arm accepts.
pub fn train(a: &crate::particle::TrainArgs) -> Result<()> {
    if a.start != crate::particle::StartArg::Fixed || a.objective != "walls" {
        bail!("--start and --objective belong to --task particle");
    }
    if a.width.is_some() || a.ridge.is_some() || a.phase.is_some() {
        bail!("--width, --ridge and --phase are not offered by --task arm (it uses the default basis width and ridge)");
    }
    if a.cov.is_some() {
        bail!("--cov: not offered by --task arm (its PRO is diagonal); use it with --task particle or a task file");
    }
    let d = ArmSettings::default();
    let settings = ArmSettings {
        basis: a.basis.unwrap_or(d.basis),
        steps: a.steps.unwrap_or(d.steps),
        ..d
    };
    settings.validate().map_err(|e| anyhow::anyhow!("--{e}"))?;
    let d = ArmConfig::new(a.seed, false);
    let cfg = ArmConfig {
        inferences: a.iterations,
        settings,
        alpha: a.alpha.unwrap_or(d.alpha),
        modes: a.modes.into(),
        batch: a.batch,
        ..d
    };
    let out = run_experiment(&cfg, a.demos.as_deref(), a.init_var, a.quiet)?;
    write_outputs(&a.out_dir, &out, "Training the arm mapping")?;
    let s = &out.summary;
    output::note(format!(
        "trained in {:.1} s: {} of {} inferences solved; held-out success GPR+PRO {} vs GPR only {}; model {}",
        s.seconds,
        s.solved,
        s.inferences,
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        a.out_dir.join("model.json").display()
    ));
    Ok(())
}

/// `proguide plan`
#[derive(clap::Args, Debug)]
pub struct PlanArgs {
    /// Mapping model of the arm task (`train --task arm` or `reproduce arm`).
    pub model: PathBuf,
    /// Environment `x_p,y_p,x_g,y_g` (cylinder and target on the table, m).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub env: Vec<f64>,
    /// Built-in robot: iiwa14 or panda.
    #[arg(long, default_value = "iiwa14")]
    pub robot: String,
    /// Duration of the plan (s).
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true)]
    pub duration: f64,
    /// Sample rate of the CSV (Hz).
    #[arg(long, default_value_t = 1000.0, allow_hyphen_values = true)]
    pub rate: f64,
    /// Output CSV: t, q1..qn, qd1..qdn, qdd1..qddn.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Write the best-scored mode's plan even when no mode's path passes
    /// the task's success test (by default that is an error and nothing is
    /// written).
    #[arg(long)]
    pub allow_failing: bool,
}

/// `plan`: infer the mean for the environment, solve the IK along it, time
/// it, and write the sampled joint trajectory.
pub fn plan(a: PlanArgs) -> Result<()> {
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 3600.0) {
        bail!(
            "--duration: must be a positive number of seconds (at most 3600), got {}",
            a.duration
        );
    }
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 100_000.0) {
        bail!(
            "--rate: must be a positive rate in Hz (at most 100000), got {}",
            a.rate
        );
    }
    if a.env.len() != 4 {
        bail!(
            "--env: the arm task needs 4 values x_p,y_p,x_g,y_g, got {}",
            a.env.len()
        );
    }
    if let Some(i) = a.env.iter().position(|v| !v.is_finite()) {
        bail!("--env: value {} is not a finite number", i + 1);
    }
    let robot = proguide::robot::BuiltinRobot::from_name(&a.robot)
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    let model = MappingModel::load(&a.model)?;
    match &model.task {
        Some(t) if t.name != "arm" => bail!(
            "{}: a model of the {} task; plan needs an arm model (train --task arm)",
            a.model.display(),
            t.name
        ),
        _ => {}
    }
    if model.mapping.env_dim() != 4 || model.shape.dofs != 2 {
        bail!(
            "{}: plan needs an arm model (4 environment values, 2 DoFs), this one has {} and {}",
            a.model.display(),
            model.mapping.env_dim(),
            model.shape.dofs
        );
    }
    let env = ArmEnv::from_slice(&a.env)?;
    let settings = ArmSettings {
        steps: model.shape.steps,
        basis: model.shape.basis.n,
        ..ArmSettings::default()
    };
    let task = ArmTask::with_robot(settings, ArmRobot::builtin(robot)?)?;
    // Every mode, best first; the first whose path passes the success test
    // (and whose IK gives a plan) is written.
    let query = proguide::modes::ModalQuery::exact(
        &task,
        &model.mapping,
        &model.shape,
        Default::default(),
    )?;
    let alts = query
        .alternatives(&a.env)
        .with_context(|| format!("querying {}", a.model.display()))?;
    let mut tried = Vec::new();
    let mut chosen = None;
    for alt in &alts {
        let path: Vec<[f64; 2]> = query
            .scorer()
            .trajectory(&alt.mean)
            .chunks_exact(2)
            .map(|p| [p[0], p[1]])
            .collect();
        let c = task.check(&env, &path, true);
        if !task.passes(&c) {
            tried.push(format!("{}: {}", alt.name, failure(&task, &c)));
            continue;
        }
        match exp::plan_path(&task, &path, a.duration) {
            Ok((plan, _)) => {
                chosen = Some((alt, path, plan, c));
                break;
            }
            Err(e) => tried.push(format!("{}: {e}", alt.name)),
        }
    }
    let (alt, path, plan, c) = match chosen {
        Some(x) => x,
        None if a.allow_failing => {
            let alt = &alts[0];
            let path: Vec<[f64; 2]> = query
                .scorer()
                .trajectory(&alt.mean)
                .chunks_exact(2)
                .map(|p| [p[0], p[1]])
                .collect();
            let (plan, _) =
                exp::plan_path(&task, &path, a.duration).map_err(|e| anyhow::anyhow!("{e}"))?;
            let c = task.check(&env, &path, true);
            output::note(format!(
                "plan: warning: no mode passes the task's success test ({}); writing the best-scored one as --allow-failing asks",
                tried.join("; ")
            ));
            (alt, path, plan, c)
        }
        None => bail!(
            "{}: no plan for --env {} passes the arm task's success test ({}); nothing written (--allow-failing writes the best-scored one anyway)",
            a.model.display(),
            a.env.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","),
            tried.join("; ")
        ),
    };
    let _ = &path;
    let n = plan.dof();
    let mut header = vec!["t".to_string()];
    for p in ["q", "qd", "qdd"] {
        header.extend((1..=n).map(|j| format!("{p}{j}")));
    }
    let ticks = (a.duration * a.rate).round() as usize;
    let rows = (0..=ticks).map(|k| {
        let t = (k as f64 / a.rate).min(a.duration);
        let s = plan.sample(t);
        let mut row = vec![f(t)];
        row.extend(s.q.as_slice()[..n].iter().map(|v| f(*v)));
        row.extend(s.qd.as_slice()[..n].iter().map(|v| f(*v)));
        row.extend(s.qdd.as_slice()[..n].iter().map(|v| f(*v)));
        row
    });
    let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    output::write_csv(&a.out, &header, rows)?;
    output::note(format!(
        "plan: {} samples over {} s for the {} ({} joints), mode {}; tool tip start error {} m, end error {} m, \
closest to the cylinder's axis {} m{}",
        ticks + 1,
        g(a.duration),
        a.robot,
        n,
        alt.name,
        g(c.start_error),
        g(c.end_error),
        g(c.axis_distance),
        if task.passes(&c) {
            String::new()
        } else {
            " (the path does NOT pass the task's success test)".into()
        }
    ));
    Ok(())
}

/// Why a path fails the arm task's success test, in a few words.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN fails each test too
fn failure(task: &ArmTask, c: &proguide::tasks::arm::ArmCheck) -> String {
    let s = &task.settings;
    if !(c.start_error <= s.tolerance) {
        format!("start error {} m > {} m", g(c.start_error), g(s.tolerance))
    } else if !(c.end_error <= s.tolerance) {
        format!("end error {} m > {} m", g(c.end_error), g(s.tolerance))
    } else if !(c.axis_distance >= s.min_axis_distance) {
        format!(
            "passes {} m from the cylinder's axis (needs {} m)",
            g(c.axis_distance),
            g(s.min_axis_distance)
        )
    } else if !c.ik_feasible {
        format!(
            "IK infeasible at step {}",
            c.ik_failed_step.map_or("?".into(), |k| k.to_string())
        )
    } else {
        format!(
            "an arm link comes within {} m of the cylinder",
            g(c.capsule_clearance)
        )
    }
}
