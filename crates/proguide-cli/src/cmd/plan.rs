//! `proguide plan MODEL --env ...`: the joint trajectory a robot's
//! controller executes, from the arm task's mapping (paper §5.3).

use crate::common::output::{self, f, g};
use anyhow::{bail, Context, Result};
use proguide::mapping::MappingModel;
use proguide::tasks::arm::{ArmEnv, ArmRobot, ArmSettings, ArmTask};
use proguide::trainer::arm::{self as exp};
use std::path::PathBuf;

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
    /// Do not refine: by default, when no mode's inferred path passes the
    /// success test, PRO refines the two best-scored modes (the task's
    /// objectives and settings, the self-improvement loop's step, each
    /// weight's start standard deviation at least 1 cm; a few milliseconds)
    /// and the first refined path that passes is planned.
    #[arg(long)]
    pub no_refine: bool,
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
    let settings = ArmSettings::for_shape(&model.shape);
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
    let path_of = |mean: &[f64]| -> Vec<[f64; 2]> {
        query
            .scorer()
            .trajectory(mean)
            .chunks_exact(2)
            .map(|p| [p[0], p[1]])
            .collect()
    };
    // The path of `mean` and its plan when it passes the success test and
    // its IK gives a plan; else why not (`label` names it).
    let attempt = |label: &str, mean: &[f64], tried: &mut Vec<String>| {
        let path = path_of(mean);
        let c = task.check(&env, &path, true);
        if !task.passes(&c) {
            tried.push(format!("{label}: {}", failure(&task, &c)));
            return None;
        }
        match exp::plan_path(&task, &path, a.duration) {
            Ok((plan, _)) => Some((path, plan, c)),
            Err(e) => {
                tried.push(format!("{label}: {e}"));
                None
            }
        }
    };
    let mut chosen = alts.iter().find_map(|alt| {
        attempt(&alt.name, &alt.mean, &mut tried).map(|(p, pl, c)| (alt, p, pl, c))
    });
    // No mode's inference passes: refine the best two with PRO, as the
    // loop does for a new environment, and plan the first that passes.
    let mut refined = None;
    if chosen.is_none() && !a.no_refine {
        let runs =
            exp::refine_modes(&task, &alts, &a.env).context("refining the modes with PRO")?;
        for (alt, run) in alts.iter().zip(&runs) {
            let label = format!("{} refined by PRO", alt.name);
            if run.mean.is_empty() {
                tried.push(format!(
                    "{label}: {}",
                    run.error.as_deref().unwrap_or("failed")
                ));
            } else if let Some((p, pl, c)) = attempt(&label, &run.mean, &mut tried) {
                refined = Some(run.iterations);
                chosen = Some((alt, p, pl, c));
                break;
            }
        }
    }
    let (alt, path, plan, c) = match chosen {
        Some(x) => x,
        None if a.allow_failing => {
            let alt = &alts[0];
            let path = path_of(&alt.mean);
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
        "plan: {} samples over {} s for the {} ({} joints), mode {}{}; tool tip start error {} m, end error {} m, \
closest to the cylinder's axis {} m{}",
        ticks + 1,
        g(a.duration),
        a.robot,
        n,
        alt.name,
        match refined {
            Some(it) => format!(" refined by PRO ({it} iterations: no mode's inferred path passed: {})", tried.join("; ")),
            None => String::new(),
        },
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
