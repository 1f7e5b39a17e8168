//! The arm task's training run (paper §5.3), shared by `train --task arm`
//! and `reproduce arm`: the loop with a progress bar, execution and
//! switching trials, and their files, figures and report.

use crate::common::output::{self, f, g};
use crate::common::progress::LoopProgress;
use crate::common::run_files;
use crate::plot;
use anyhow::Result;
use proguide::selfimprove::Task;
use proguide::tasks::arm::ENV_NAMES;
use proguide::trainer::arm::{self as exp, ArmConfig, ArmOutput};
use std::path::Path;

/// Run the arm experiment with a progress bar.
pub fn run_experiment(
    cfg: &ArmConfig,
    demos: Option<&Path>,
    init_var: Option<f64>,
    quiet: bool,
) -> Result<ArmOutput> {
    // (One inference per stored environment unless told: the loop gives
    // the bar its count.)
    let mut progress = LoopProgress::new(cfg.inferences.unwrap_or(0), quiet);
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
    run_files::write_demonstrations(
        dir,
        out.demos.iter().map(|(e, ds)| (e.to_vec(), ds.as_slice())),
    )?;
    run_files::write_models(dir, &out.task, &out.result, false)?;
    write_learning_curves(dir, out)?;
    write_held_out(dir, out)?;
    write_execution(dir, out)?;
    write_switching(dir, out)?;
    let drawn = super::held_out_draws(&out.task, &out.result, 8, 0, "")?;
    plot::arm::held_out(&dir.join("held_out.png"), out, &drawn)?;
    plot::arm::execution(&dir.join("execution.png"), out)?;
    plot::arm::poses(&dir.join("poses.png"), out)?;
    plot::arm::switching(&dir.join("switching.png"), out)?;
    write_report(dir, out, title)
}

fn write_learning_curves(dir: &Path, out: &ArmOutput) -> Result<()> {
    let (series, means) =
        crate::common::curves::write_loop_curves_csv(dir, &out.result.records, &ENV_NAMES, false)?;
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

/// The held-out row of a method in the report.
fn method_row(name: &'static str, h: &exp::ArmHeldOut) -> (&'static str, Vec<f64>) {
    (
        name,
        vec![
            h.success_rate,
            h.start_error,
            h.end_error,
            h.clearance_mean,
            h.collision_rate,
            h.ik_failure_rate,
        ],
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
    r.push_str(&run_files::methods_table(
        &[
            "success rate",
            "start error (m)",
            "end error (m)",
            "clearance mean (m)",
            "collision rate",
            "IK failure rate",
        ],
        &[
            method_row("GPR + PRO (refined)", &s.gpr_pro),
            method_row("GPR only (initial set)", &s.gpr_only),
        ],
    ));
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
        "\nWhat `proguide plan` delivers on the same environments: the first mode (in score order) \
whose inferred path passes the success test, else PRO's refinement of the two best modes (the loop's \
step, each weight's start standard deviation at least 1 cm): **{}** of them get a passing path \
(GPR+PRO mapping alone {}); no mode's inferred path passed in {}, refinement solved {} of those \
({:.2} s in all).\n",
        g(s.plan.success_rate),
        g(s.gpr_pro.success_rate),
        s.plan.tried,
        s.plan.refined,
        s.plan.seconds
    ));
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
        "arm: held-out success GPR+PRO {} vs GPR only {} (plan, with PRO's refinement: {}); tracking RMS {} mm; switching {} ({:.1} s)",
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        g(s.plan.success_rate),
        g(s.tracking.rms_error_m * 1e3),
        g(s.switching.success_rate),
        s.seconds
    ));
    Ok(())
}
