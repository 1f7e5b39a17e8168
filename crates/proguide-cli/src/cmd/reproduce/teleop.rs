//! `reproduce teleop`: the teleoperated arm in a changing scene (paper
//! §5.4, Fig. 11) with a simulated operator, without and with the guide
//! re-inferred from the arm task's GP mapping.

use crate::common::output::{self, f, g, secs};
use anyhow::{Context, Result};
use proguide::mapping::MappingModel;
use proguide_paper::teleop_arm::{
    self as exp, ConditionSummary, MappingSource, TeleopOutput, TeleopSettings, TeleopTrial,
};
use std::path::Path;

/// Trials per condition with `--quick`.
pub const QUICK_TRIALS: usize = 20;
/// Trials whose paths go to `paths.csv` and whose guides go to `guides.csv`.
const SHOWN: usize = 6;

/// Where the guide's mapping came from.
#[derive(serde::Serialize)]
struct MappingInfo {
    source: String,
    environments: usize,
    trained_here: bool,
    iterations: Option<usize>,
    held_out_success: Option<f64>,
    seconds: f64,
}

pub fn run(dir: &Path, seed: u64, quick: bool, trials: Option<usize>) -> Result<()> {
    let arm_model = dir.parent().map(|p| p.join("arm").join("model.json"));
    output::write_dir(dir, |d| {
        run_into(d, arm_model.as_deref(), seed, quick, trials)
    })
}

fn load_or_train(
    arm_model: Option<&Path>,
    seed: u64,
    quick: bool,
) -> Result<(MappingModel, MappingInfo)> {
    if let Some(p) = arm_model.filter(|p| p.exists()) {
        let t0 = std::time::Instant::now();
        let m = MappingModel::load(p).with_context(|| format!("reading {}", p.display()))?;
        let info = MappingInfo {
            source: p.display().to_string(),
            environments: m.mapping.len(),
            trained_here: false,
            iterations: None,
            held_out_success: None,
            seconds: t0.elapsed().as_secs_f64(),
        };
        return Ok((m, info));
    }
    output::note(format!(
        "teleop: no arm model found, training the one `reproduce arm{}` trains ...",
        if quick { " --quick" } else { "" }
    ));
    let mut progress = crate::common::progress::LoopProgress::new(0, output::quiet());
    let trained = exp::train_mapping(seed, quick, &mut progress);
    progress.finish();
    let (m, ok, s, it) = trained?;
    let info = MappingInfo {
        source: "trained here (arm task, the refinement loop of `reproduce arm`)".into(),
        environments: m.mapping.len(),
        trained_here: true,
        iterations: Some(it),
        held_out_success: Some(ok),
        seconds: s,
    };
    Ok((m, info))
}

fn run_into(
    dir: &Path,
    arm_model: Option<&Path>,
    seed: u64,
    quick: bool,
    trials: Option<usize>,
) -> Result<()> {
    let t0 = std::time::Instant::now();
    let (model, info) = load_or_train(arm_model, seed, quick)?;
    let mut settings = TeleopSettings::default();
    if quick {
        settings.trials = QUICK_TRIALS;
    }
    if let Some(n) = trials {
        anyhow::ensure!(n >= 1, "--trials: need at least 1");
        settings.trials = n;
    }
    output::note(format!(
        "teleop: {} trials without and with the guide (mapping: {}, {} environments) ...",
        settings.trials, info.source, info.environments
    ));
    let source = MappingSource::new(&model)?;
    let out = exp::run(&settings, &source, seed)?;
    let s = &out.summary;
    let mut summary = serde_json::to_value(s)?;
    summary["reinfer_ms"] = serde_json::json!(s.reinfer_ms.median);
    summary["reinfer_latency_ms"] = serde_json::to_value(&s.reinfer_ms)?;
    summary["quick"] = serde_json::Value::Bool(quick);
    summary["mapping"] = serde_json::to_value(&info)?;
    output::write_json(&dir.join("summary.json"), &summary)?;
    write_csvs(dir, &out)?;
    let pairs = shown_pairs(&out);
    crate::plot::teleop::fig11(
        &dir.join("teleop_fig11.png"),
        "Teleoperated arm, top view (like Fig. 11): the guide re-inferred after every change, in the operator's mode",
        &pairs,
    )?;
    if settings.variants {
        // The same trials with every guide as the mapping infers it.
        let plain = settings.as_inferred();
        let chain = proguide::robot::Chain::iiwa14();
        let inferred = pairs
            .iter()
            .map(|(_, u)| exp::simulate_trial(&plain, &chain, &source, seed, u.index, true))
            .collect::<proguide::Result<Vec<_>>>()?;
        let plain_pairs: Vec<_> = inferred
            .iter()
            .zip(&pairs)
            .map(|(d, (_, u))| (d, *u))
            .collect();
        crate::plot::teleop::fig11(
            &dir.join("teleop_fig11_as_inferred.png"),
            "The same trials, every guide as the mapping infers it (the paper's way: as_inferred)",
            &plain_pairs,
        )?;
    }
    let total = t0.elapsed().as_secs_f64();
    write_report(dir, &out, &info, quick, total)?;
    output::note(format!(
        "teleop: collisions {} unguided, {} guided; success {} / {}; re-inference {} ms (median); {}",
        g(s.unguided.collision_rate),
        g(s.guided.collision_rate),
        g(s.unguided.success_rate),
        g(s.guided.success_rate),
        g(s.reinfer_ms.median),
        secs(total)
    ));
    Ok(())
}

/// Up to three trials for the figure: those with the most guides (changes
/// the guided trial went through), preferring ones where the conditions differ.
fn shown_pairs(out: &TeleopOutput) -> Vec<(&TeleopTrial, &TeleopTrial)> {
    let mut idx: Vec<usize> = (0..out.guided.len()).collect();
    idx.sort_by_key(|&i| {
        let gd = &out.guided[i];
        let differ = gd.collided != out.unguided[i].collided;
        (std::cmp::Reverse(gd.guides.len().min(3)), !differ, i)
    });
    idx.into_iter()
        .take(3)
        .map(|i| (&out.guided[i], &out.unguided[i]))
        .collect()
}

fn opt(v: Option<f64>) -> String {
    v.map(f).unwrap_or_default()
}

fn write_csvs(dir: &Path, out: &TeleopOutput) -> Result<()> {
    let mut rows = Vec::new();
    let mut paths = Vec::new();
    let mut changes = Vec::new();
    let mut guides = Vec::new();
    for (cond, trials) in [("unguided", &out.unguided), ("guided", &out.guided)] {
        for t in trials.iter() {
            rows.push(vec![
                cond.to_string(),
                t.index.to_string(),
                t.collided.to_string(),
                opt(t.first_collision),
                t.collision_after_change.to_string(),
                f(t.min_clearance),
                t.completed.to_string(),
                t.success.to_string(),
                opt(t.completion_time),
                f(t.effort),
                f(t.guide_effort),
                t.changes.iter().filter(|c| !c.skipped).count().to_string(),
                f(t.max_tracking_error),
                f(t.cylinder_depth_error),
            ]);
            for c in &t.changes {
                changes.push(vec![
                    cond.to_string(),
                    t.index.to_string(),
                    f(c.time),
                    format!("{:?}", c.moved).to_lowercase(),
                    c.skipped.to_string(),
                    f(c.scene.cylinder[0]),
                    f(c.scene.cylinder[1]),
                    f(c.scene.target[0]),
                    f(c.scene.target[1]),
                    opt(c.noticed),
                    opt(c.guide_swapped),
                ]);
            }
            if t.index < SHOWN {
                for s in &t.samples {
                    paths.push(vec![
                        cond.to_string(),
                        t.index.to_string(),
                        f(s.t),
                        f(s.device[0]),
                        f(s.device[1]),
                        f(s.tool[0]),
                        f(s.tool[1]),
                        f(s.tool[2]),
                        f(s.intended[0]),
                        f(s.intended[1]),
                        f(s.clearance),
                        f(s.guide_force[0]),
                        f(s.guide_force[1]),
                    ]);
                }
                for (k, gr) in t.guides.iter().enumerate() {
                    for (step, (m, sd)) in gr.mean.iter().zip(&gr.sd).enumerate() {
                        guides.push(vec![
                            t.index.to_string(),
                            k.to_string(),
                            f(gr.from),
                            step.to_string(),
                            f(m[0]),
                            f(m[1]),
                            f(sd[0]),
                            f(sd[1]),
                        ]);
                    }
                }
            }
        }
    }
    output::write_csv(
        &dir.join("trials.csv"),
        &[
            "condition",
            "trial",
            "collided",
            "first_collision_s",
            "collision_after_change",
            "min_clearance_m",
            "completed",
            "success",
            "completion_s",
            "effort_ns",
            "guide_effort_ns",
            "changes",
            "max_tracking_error_m",
            "cylinder_depth_error_m",
        ],
        rows,
    )?;
    output::write_csv(
        &dir.join("changes.csv"),
        &[
            "condition",
            "trial",
            "t",
            "moved",
            "skipped",
            "xp",
            "yp",
            "xg",
            "yg",
            "noticed_s",
            "guide_swapped_s",
        ],
        changes,
    )?;
    output::write_csv(
        &dir.join("paths.csv"),
        &[
            "condition",
            "trial",
            "t",
            "device_x",
            "device_y",
            "tool_x",
            "tool_y",
            "tool_z",
            "intended_x",
            "intended_y",
            "clearance_m",
            "guide_fx",
            "guide_fy",
        ],
        paths,
    )?;
    output::write_csv(
        &dir.join("guides.csv"),
        &[
            "trial", "guide", "from_s", "step", "mean_x", "mean_y", "sd_x", "sd_y",
        ],
        guides,
    )
}

fn cond_row(name: &str, c: &ConditionSummary) -> String {
    format!(
        "| {name} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
        g(c.collision_rate),
        g(c.success_rate),
        g(c.completion_rate),
        g(c.time_s),
        g(c.effort),
        g(c.guide_effort),
        g(c.extra.min_clearance_mean),
        g(c.extra.collisions_after_change),
    )
}

fn write_report(
    dir: &Path,
    out: &TeleopOutput,
    info: &MappingInfo,
    quick: bool,
    total: f64,
) -> Result<()> {
    let s = &out.summary;
    let st = &s.settings;
    let mut r = String::new();
    r.push_str("# Teleoperation of a robot arm in a changing scene (paper §5.4, Fig. 11)\n\n");
    r.push_str(&format!(
        "A simulated operator drives the tool tip of a simulated KUKA LBR iiwa 14 through a haptic device \
from `s = (0.45, -0.30)` to a target on the table, around a cylinder (radius 0.04 m), with the tool tip at \
0.25 m pointing down; the robot follows by inverse kinematics at every tick and a computed-torque \
controller at 1 kHz on a plant that differs from its model (links +10 %, joint friction). A scripted \
second person moves the cylinder (back into the way) or the target {} to {} times per trial, at times \
uniform in [{}, {}] s. With the guide, the environment `(x_p, y_p, x_g, y_g)` goes to the GP mapping after \
every change and the device feels the new virtual guide {} s later (conditioned on the tool's position \
when it takes over: {}; the mode the operator is in, tracked from the tool's recent positions: {}; bent \
where its mean leads into the cylinder, off the table or round the target: {}). See \
`docs/teleoperation.md` for the operator model and every choice.\n\n",
        st.script.min_changes,
        st.script.max_changes,
        st.script.window[0],
        st.script.window[1],
        st.reinfer_latency,
        st.condition_on_tool,
        st.track_modes.is_some(),
        st.detour.is_some()
    ));
    r.push_str(&format!(
        "Seed {}{}; {} trials per condition, trial `i` of both conditions sharing its scenes, changes, \
misperceptions and motor noise. Mapping: {} ({} environments{}).\n\n",
        s.seed,
        if quick { ", `--quick`" } else { "" },
        s.trials,
        info.source,
        info.environments,
        match (info.iterations, info.held_out_success) {
            (Some(i), Some(h)) => format!(
                "; {i} inferences of the refinement loop, held-out success of its inferred means {} on 200 environments",
                g(h)
            ),
            _ => String::new(),
        }
    ));
    r.push_str("## Results\n\n");
    r.push_str("| condition | collision rate | success rate | completion rate | time (s) | operator effort (N s) | guide effort (N s) | mean smallest clearance (m) | collisions after a change |\n|---|---|---|---|---|---|---|---|---|\n");
    r.push_str(&cond_row("unguided", &s.unguided));
    r.push_str(&cond_row("guided", &s.guided));
    for v in &s.variants {
        r.push_str(&cond_row(&format!("guided, `{}`", v.name), &v.guided));
    }
    r.push('\n');
    if !s.variants.is_empty() {
        r.push_str("Variants of the guided condition, on the same trials:\n\n");
        for v in &s.variants {
            r.push_str(&format!(
                "- `{}`: {} (collision rate {} of the unguided one).\n",
                v.name,
                v.description,
                g(v.collision_rate_ratio)
            ));
        }
        r.push_str(
            "\nThe guided condition is what `proguide guide serve --model` serves: of the mapping's modes (one \
GP per side of the cylinder) the one the operator is in, by the likelihood of the tool's recent positions \
with hysteresis (`TeleopSettings::track_modes`), conditioned on the tool and taking over only where its \
mean ahead keeps clear of the cylinder (the clear-ahead rule: other modes and later join phases are tried, \
`ModeTracker::join`), and within 0.05 m of its end the guide pulls onto the target (the end capture, the \
arm task's guide lengths, which the served guide uses too). The `bend` variant also bends \
every guide where its mean, ahead of the tool, leads into the cylinder, off the table or round the target \
(`TeleopSettings::detour`, off by default): it uses what the guide knows at run time and the mapping's \
inputs do not say. The `as_inferred` variant takes the mapping's best-scored mode without tracking \
(with a single-GP mapping, the paper's way). Withholding is an option a user can turn on \
(`TeleopSettings::withhold_below`). The reference distribution is not a method but a yardstick: how much the guide itself helps this operator \
when the distribution is right for the environment, apart from the mapping's errors. Its side of the \
cylinder is chosen from the start, as a mapping of `(x_p, y_p, x_g, y_g)` must; after a change the tool \
may be on the other side, and the guide, conditioned on the tool, then leads across the cylinder: \
withholding those guides is the last variant.\n\n",
        );
    }
    r.push_str(&format!(
        "Collision: the tool or a link capsule intersects the cylinder at any tick; success: the tool tip \
within {} m of the current target and slower than {} m/s, without a collision, within {} s; time: mean \
completion time. Scene changes scheduled before the trials ended: {} ({} of the cylinder), of which {} \
made and {} skipped (no free place). Tracking: the robot's tool tip stayed within {} m of the commanded \
position (RMS {} m).\n\n",
        st.goal_tolerance,
        st.goal_speed,
        st.time_limit,
        s.changes,
        s.cylinder_moves,
        s.changes - s.skipped_changes,
        s.skipped_changes,
        g(s.guided.extra.max_tracking_error_m.max(s.unguided.extra.max_tracking_error_m)),
        g(s.guided.extra.rms_tracking_error_m),
    ));
    let l = &s.reinfer_ms;
    r.push_str(&format!(
        "Re-inference after a change (GP inference of the weights' means and variances, conditioning on \
the tool and the target, the bend, guide rebuild), measured in the trials: median {} ms, mean {}, 95th percentile {}, largest {} \
({} re-inferences; wall clock, with the other trials running in parallel). The simulation uses the \
modelled {} s instead, so results do not depend on the machine.\n\n",
        g(l.median),
        g(l.mean),
        g(l.p95),
        g(l.max),
        l.count,
        st.reinfer_latency
    ));
    r.push_str("| target | condition | measured | met |\n|---|---|---|---|\n");
    let mut targets = vec![("guided", &s.guided, s.collision_rate_ratio)];
    for (name, label) in [
        ("bend", "guided, `bend`"),
        ("as_inferred", "guided, `as_inferred`"),
    ] {
        if let Some(v) = s.variants.iter().find(|v| v.name == name) {
            targets.push((label, &v.guided, v.collision_rate_ratio));
        }
    }
    for (name, c, ratio) in targets {
        r.push_str(&format!(
            "| collision rate <= 1/5 of unguided | {name} | {} / {} = {} | {} |\n",
            g(c.collision_rate),
            g(s.unguided.collision_rate),
            g(ratio),
            // Rates are counts over the same number of trials: compare
            // with a rounding allowance, so 6/100 against 30/100 is met.
            output::yes_no(c.collision_rate * 5.0 <= s.unguided.collision_rate + 1e-9)
        ));
        r.push_str(&format!(
            "| completion rate >= unguided | {name} | {} vs {} | {} |\n",
            g(c.completion_rate),
            g(s.unguided.completion_rate),
            output::yes_no(c.completion_rate >= s.unguided.completion_rate)
        ));
    }
    r.push('\n');
    r.push_str("![Fig. 11-like top views](teleop_fig11.png)\n\n");
    r.push_str(
        "Each row is one trial, each panel one guide: at the start and after each change. Orange: the \
guide's tube (mean ± 2σ of the distribution the guide used); red: the cylinder where it stands then (gray: \
before the change); green: the target; blue: the guided trial's tool path while this guide was active \
(faded before); purple dashed: the unguided trial's whole path.\n\n",
    );
    if !s.variants.is_empty() {
        r.push_str(
            "![The same trials with every guide as inferred](teleop_fig11_as_inferred.png)\n\nThe same \
trials with every guide as the mapping infers it (the `as_inferred` variant, the paper's way): some \
tubes cross the cylinder, and after a change some lead the tool across to its other side.\n\n",
        );
    }
    r.push_str("## Comparison with the paper\n\n");
    r.push_str(
        "The paper shows the experiment with a human operator and the real robot (Fig. 11: the guide \
adapts online to the moved objects) and reports no rates. Here both sides are simulated: the operator \
is a model (its collisions come from misjudged depth, a reaction delay and noticing a moved object late), \
so the rates measure the model with and without the guide, not people. The guide's force law is the \
paper's: force towards the mean across it, stiffness inversely proportional to the standard deviation, \
free along the mean. Its distribution is the mapping's mode the operator is in, conditioned on the tool \
when it takes over; the `as_inferred` variant uses the mapping's best mode as it is.\n\n",
    );
    r.push_str(&format!(
        "Run time: {} (study {}).\n\nFiles: `summary.json`, `trials.csv` (per trial and condition), \
`changes.csv` (every change: time, object, new scene, when the operator noticed it, when the guide \
swapped), `paths.csv` (device, tool, intended position, clearance and guide force at 100 Hz for the \
first {SHOWN} trials), `guides.csv` (the guides of those trials: mean and standard deviation per step).\n",
        secs(total),
        secs(s.seconds)
    ));
    output::write(&dir.join("report.md"), r.as_bytes())
}
