//! `reproduce beam`: a beam through a window (paper §5.1, Fig. 6) and an
//! assisted teleoperation study with a simulated operator.

use crate::common::output::{self, f, g, secs};
use anyhow::Result;
use proguide::pose::Pose;
use proguide::teleop::Trial;
use proguide_paper::beam::{self as exp, BeamOutput, BeamSettings, ConditionSummary};
use std::path::Path;

/// Study trials per condition with `--quick`.
pub const QUICK_TRIALS: usize = 30;

/// Every this many recorded samples (100 Hz) go to `study_paths.csv`.
const PATH_STRIDE: usize = 5;

pub fn run(dir: &Path, seed: u64, quick: bool) -> Result<()> {
    output::write_dir(dir, |dir| run_into(dir, seed, quick))
}

fn run_into(dir: &Path, seed: u64, quick: bool) -> Result<()> {
    let mut settings = BeamSettings::default();
    if quick {
        settings.study_trials = QUICK_TRIALS;
        settings.variants = false;
    }
    output::note(format!(
        "beam: 10 unguided trials, PRO on their 6-D ProMP (positions, then orientations), {} trials without and with the guide{} ...",
        settings.study_trials,
        if settings.variants { ", variants" } else { "" }
    ));
    let t0 = std::time::Instant::now();
    let out = exp::run(seed, &settings)?;
    let mut summary = serde_json::to_value(&out.summary)?;
    summary["quick"] = serde_json::Value::Bool(quick);
    output::write_json(&dir.join("summary.json"), &summary)?;
    write_csvs(dir, &out)?;
    write_promps(dir, &out)?;
    crate::plot::beam::beam_plots(dir, &out)?;
    let total = t0.elapsed().as_secs_f64();
    write_report(dir, &out, quick, total)?;
    let s = &out.summary;
    output::note(format!(
        "beam: collisions {} unguided, {} guided; completion {} / {}; optimized samples collision-free {}; {}",
        g(s.unguided.collision_rate),
        g(s.guided.collision_rate),
        g(s.unguided.completion_rate),
        g(s.guided.completion_rate),
        g(s.optimized_samples_collision_free),
        secs(total)
    ));
    Ok(())
}

fn pose_cells(p: &Pose) -> Vec<String> {
    p.to_row().iter().map(|v| f(*v)).collect()
}

fn write_csvs(dir: &Path, out: &BeamOutput) -> Result<()> {
    // The demonstrations: the fitted trials, 7-value pose rows over time.
    let mut rows = Vec::new();
    for (i, t) in out.fit_trials.iter().enumerate() {
        for (time, p) in t.times.iter().zip(&t.poses) {
            let mut r = vec![i.to_string(), f(*time)];
            r.extend(pose_cells(p));
            rows.push(r);
        }
    }
    output::write_csv(
        &dir.join("demos.csv"),
        &["demo", "t", "x", "y", "z", "qw", "qx", "qy", "qz"],
        rows,
    )?;
    // Per-trial outcomes of the study.
    let mean = out.frame.poses(&out.optimization.promp.mean_trajectory())?;
    let opt = |v: Option<f64>| v.map(f).unwrap_or_default();
    let mut rows = Vec::new();
    let mut paths = Vec::new();
    for (cond, trials) in [
        ("fit", &out.fit_trials),
        ("unguided", &out.unguided),
        ("guided", &out.guided),
    ] {
        for (i, t) in trials.iter().enumerate() {
            let (d, a) = exp::distance_to_mean(t, &mean);
            let w = &t.intent.landmarks[1];
            rows.push(vec![
                cond.to_string(),
                i.to_string(),
                t.collided.to_string(),
                opt(t.first_collision),
                f(t.contact_time),
                t.completed.to_string(),
                opt(t.completion_time),
                f(t.effort),
                f(t.torque_effort),
                f(t.assist_effort),
                f(d),
                f(a),
                f(w.depth),
                f(w.shift[0]),
                f(w.shift[1]),
                f(w.shift[2]),
                f(w.rotation[0]),
                f(w.rotation[1]),
                f(w.rotation[2]),
                f(t.intent.pace),
                f(t.intent.delay),
            ]);
            if cond != "fit" {
                push_path(&mut paths, cond, i, t);
            }
        }
    }
    output::write_csv(
        &dir.join("study_trials.csv"),
        &[
            "condition",
            "trial",
            "collided",
            "first_collision_s",
            "contact_s",
            "completed",
            "completion_s",
            "effort_ns",
            "torque_effort_nms",
            "guide_effort_ns",
            "mean_distance_m",
            "mean_angle_rad",
            "window_depth_error_m",
            "window_shift_x",
            "window_shift_y",
            "window_shift_z",
            "window_rotation_x",
            "window_rotation_y",
            "window_rotation_z",
            "pace",
            "delay_s",
        ],
        rows,
    )?;
    output::write_csv(
        &dir.join("study_paths.csv"),
        &[
            "condition",
            "trial",
            "t",
            "x",
            "y",
            "z",
            "qw",
            "qx",
            "qy",
            "qz",
        ],
        paths,
    )?;
    // Means and standard deviations per DoF (the per-DoF plot).
    let (m0, s0) = (
        out.trials_promp.mean_trajectory(),
        out.trials_promp.std_trajectory(),
    );
    let p1 = &out.optimization.promp;
    let (m1, s1) = (p1.mean_trajectory(), p1.std_trajectory());
    let steps = p1.steps();
    let dofs = ["x", "y", "z", "rx", "ry", "rz"];
    let mut header = vec!["step".to_string(), "phase".to_string()];
    for who in ["trials", "optimized"] {
        for what in ["mean", "sd"] {
            for d in dofs {
                header.push(format!("{who}_{what}_{d}"));
            }
        }
    }
    let header_ref: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    output::write_csv(
        &dir.join("promp_dofs.csv"),
        &header_ref,
        (0..steps).map(|t| {
            let mut r = vec![t.to_string(), f(t as f64 / (steps - 1) as f64)];
            for v in [&m0, &s0, &m1, &s1] {
                r.extend(v[t * 6..t * 6 + 6].iter().map(|x| f(*x)));
            }
            r
        }),
    )?;
    let mut trace = Vec::new();
    for (problem, r) in [
        ("positions", &out.optimization.positions),
        ("orientations", &out.optimization.orientations),
    ] {
        for row in &r.trace {
            for ((name, sampled), (_, on_mean)) in
                row.objectives.iter().zip(&row.mean_trajectory_objectives)
            {
                trace.push(vec![
                    problem.to_string(),
                    row.iteration.to_string(),
                    name.clone(),
                    f(*sampled),
                    f(*on_mean),
                ]);
            }
        }
    }
    output::write_csv(
        &dir.join("trace.csv"),
        &[
            "problem",
            "iteration",
            "objective",
            "mean_sampled",
            "on_mean",
        ],
        trace,
    )
}

fn push_path(rows: &mut Vec<Vec<String>>, cond: &str, i: usize, t: &Trial) {
    for (k, (time, p)) in t.times.iter().zip(&t.poses).enumerate() {
        if k % PATH_STRIDE == 0 || k + 1 == t.poses.len() {
            let mut r = vec![cond.to_string(), i.to_string(), f(*time)];
            r.extend(pose_cells(p));
            rows.push(r);
        }
    }
}

fn write_promps(dir: &Path, out: &BeamOutput) -> Result<()> {
    let q = out.frame.q_ref.quaternion();
    for (name, p) in [
        ("promp.json", &out.optimization.promp),
        ("trials_promp.json", &out.trials_promp),
    ] {
        let mut v = proguide::io::promp_to_json(p);
        v["orientation_ref"] = serde_json::json!([q.w, q.i, q.j, q.k]);
        output::write_json(&dir.join(name), &v)?;
    }
    Ok(())
}

fn cond_row(name: &str, c: &ConditionSummary) -> String {
    format!(
        "| {name} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
        g(c.collision_rate),
        g(c.completion_rate),
        g(c.success_rate),
        g(c.time_s),
        g(c.effort),
        g(c.extra.torque_effort),
        g(c.extra.mean_distance_m),
        g(c.extra.mean_angle_rad),
    )
}

fn write_report(dir: &Path, out: &BeamOutput, quick: bool, total: f64) -> Result<()> {
    let s = &out.summary;
    let st = &s.settings;
    let o = &s.optimization;
    let mut r = String::new();
    r.push_str(
        "# The beam through a window (paper §5.1, Fig. 6) and an assisted teleoperation study\n\n",
    );
    r.push_str(
        "A wall at `x = 0.5` m (0.05 m thick, `y in [-1, 1]`, `z in [0, 1]`) with a window 0.12 m wide and \
0.50 m tall centred at `(0.5, 0, 0.4)`; a beam 0.04 x 0.40 x 0.04 m moves from `(0.2, -0.15, 0.4)` to \
`(0.8, 0.15, 0.4)`, lying along `y` at both ends, so it must turn upright to pass. Collisions: the beam's \
oriented box against the wall's boxes (separating-axis test), at every step and on the motion between \
steps. A seeded simulated operator (misjudged depth and orientation, a reaction delay, motor noise, a \
mass-damper device) makes the trials; see `docs/teleoperation.md` for the task, the operator model \
and the choices below.\n\n",
    );
    r.push_str(&format!(
        "Seed {}{}. ProMP: {} basis functions per DoF, `T = {}` steps, 6 DoFs `(x, y, z, rx, ry, rz)` \
(rotation vectors relative to the trials' mean start orientation). PRO in two problems, positions then \
orientations, four via points each, reward `exp(-beta (o + beta_l l + beta_j j))` with `beta = {}`, \
`beta_l = {}`, `beta_j = {}`, {} iterations of {} samples; relevance `z_rel = {}` (positions) and `{}` \
(orientations); orientation errors in radians of the rotation vector{}.\n\n",
        s.seed,
        if quick { ", `--quick`" } else { "" },
        st.basis,
        st.steps,
        st.beta,
        st.beta_l,
        st.beta_j,
        st.iterations,
        st.samples,
        st.relevance.z_rel,
        st.orientation_relevance.z_rel,
        if st.orientation_scale == 1.0 {
            String::new()
        } else {
            format!(", scaled by {} m", st.orientation_scale)
        },
    ));
    r.push_str("## Trials and the optimized ProMP\n\n");
    r.push_str(&format!(
        "- The {} unguided trials the ProMP is fitted to: **{} collided**, {} reached the end pose.\n\
- Optimized mean: via-point distances {} m; orientation errors at the via-point phases {} rad; \
collision-free: {}.\n\
- Sampled trajectories collision-free (of {}): **optimized ProMP {}**, the trials' ProMP {}.\n\
- PRO: {} and {} iterations ({}), {}.\n\n",
        s.fit.trials,
        s.fit.collided,
        s.fit.completed,
        o.via_distances_m.map(g).join(", "),
        o.orientation_errors_rad.map(g).join(", "),
        output::yes_no(o.mean_collision_free),
        s.samples_checked,
        g(s.optimized_samples_collision_free),
        g(s.trials_samples_collision_free),
        o.iterations[0],
        o.iterations[1],
        o.stopped.join(", ").replace('_', " "),
        secs(o.seconds),
    ));
    r.push_str("![trials and the optimized ProMP](beam_fig6.png)\n\n");
    r.push_str(
        "A: the trials in an oblique view (lines beyond the wall are faded). \
B: the optimized ProMP's mean with the beam drawn along it, and sampled trajectories. C: top view, \
the wall cut at the window's height. D: the beam's outline where each trial crosses the wall's \
mid-plane, seen along the wall's normal: a flat or tilted beam does not fit the window.\n\n",
    );
    r.push_str("![per-DoF distributions](beam_dofs.png)\n\n");
    r.push_str(
        "Each DoF over the phase: the trials, the trials' ProMP and the optimized one (mean and ±2σ), \
the via points and orientation targets at the phases where the optimized mean passes them.\n\n",
    );
    r.push_str(&format!("## Study: {} trials per condition\n\n", s.trials));
    r.push_str(
        "Trial `i` of every condition uses the same random stream: the same misperceptions, timing and \
noise (a paired comparison). Guided: the device feels the guide's force and torque (built from the \
optimized ProMP, `docs/guide-protocol.md`) added to the operator's.\n\n",
    );
    r.push_str("| condition | collision rate | completion rate | success rate | time (s) | effort (N s) | torque effort (N m s) | mean distance to the optimized mean (m) | mean angle to it (rad) |\n|---|---|---|---|---|---|---|---|---|\n");
    r.push_str(&cond_row("unguided", &s.unguided));
    r.push_str(&cond_row("guided", &s.guided));
    if let Some(ny) = &s.guided_no_yield {
        r.push_str(&cond_row("guided, operator never yields", ny));
    }
    if let Some(sr) = &s.guided_strong_rotation {
        r.push_str(&cond_row(
            &format!(
                "guided, stronger rotational guide (`kr_max` {} N m/rad, `tau_max` {} N m)",
                exp::STRONG_KR_MAX,
                exp::STRONG_TAU_MAX
            ),
            sr,
        ));
    }
    r.push('\n');
    r.push_str(&format!(
        "Success = completed without touching the wall; time = mean completion time of the completed \
trials; effort = `integral |F_op| dt` over the trial. Guide evaluation: {} µs per call (mean of {} \
calls replaying the guided trials' states).\n\n",
        g(s.guide_call_us),
        s.guide_calls_timed
    ));
    r.push_str("| target | measured | met |\n|---|---|---|\n");
    r.push_str(&format!(
        "| at least half of the 10 fitted trials collide | {} of {} | {} |\n",
        s.fit.collided,
        s.fit.trials,
        output::yes_no(2 * s.fit.collided >= s.fit.trials)
    ));
    r.push_str(&format!(
        "| optimized ProMP: >= 95 % of samples collision-free | {} | {} |\n",
        g(s.optimized_samples_collision_free),
        output::yes_no(s.optimized_samples_collision_free >= 0.95)
    ));
    r.push_str(&format!(
        "| guided collision rate <= 1/5 of unguided | {} / {} = {} | {} |\n",
        g(s.guided.collision_rate),
        g(s.unguided.collision_rate),
        g(s.collision_rate_ratio),
        output::yes_no(s.guided.collision_rate * 5.0 <= s.unguided.collision_rate)
    ));
    r.push_str(&format!(
        "| guided completion rate >= unguided | {} vs {} | {} |\n\n",
        g(s.guided.completion_rate),
        g(s.unguided.completion_rate),
        output::yes_no(s.guided.completion_rate >= s.unguided.completion_rate)
    ));
    r.push_str("![study](beam_study.png)\n\n");
    r.push_str(
        "A: rates per condition. B: where each study trial crosses the wall's mid-plane: the beam's tilt \
in the wall's plane and its offset across the window; inside the outline a beam centred on the wall \
fits the window. C, D: the study's trials from above.\n\n",
    );
    if !s.variants.is_empty() {
        r.push_str("## Variants of the optimization (same trials)\n\n");
        r.push_str("| variant | samples collision-free | mean collision-free | largest via distance (m) | largest orientation error (rad) |\n|---|---|---|---|---|\n");
        r.push_str(&format!(
            "| default (this run) | {} | {} | {} | {} |\n",
            g(s.optimized_samples_collision_free),
            output::yes_no(o.mean_collision_free),
            g(o.via_distances_m.iter().copied().fold(0.0, f64::max)),
            g(o.orientation_errors_rad.iter().copied().fold(0.0, f64::max)),
        ));
        for v in &s.variants {
            r.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                v.description,
                g(v.optimized_samples_collision_free),
                output::yes_no(v.mean_collision_free),
                g(v.max_via_distance_m),
                g(v.max_orientation_error_rad),
            ));
        }
        r.push('\n');
    }
    r.push_str("![convergence](beam_convergence.png)\n\n");
    r.push_str(
        "The via-point distances and orientation errors of the mean after every iteration (without \
the length and jerk terms the rewards also contain).\n\n",
    );
    r.push_str(&format!(
        "Run time: {} (library part {}).\n\n\
Files: `summary.json`, `demos.csv` (the fitted trials, 7-value poses over time), `study_trials.csv` \
(per trial: outcome, effort, the operator's misperception of the window), `study_paths.csv` (poses at \
20 Hz), `promp_dofs.csv` (means and standard deviations per DoF), `trace.csv`, `promp.json` (the \
optimized ProMP, with its `orientation_ref`, ready for `proguide guide serve`), `trials_promp.json`.\n",
        secs(total),
        secs(s.seconds)
    ));
    output::write(&dir.join("report.md"), r.as_bytes())
}
