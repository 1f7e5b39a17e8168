//! Online switching (paper Fig. 9B): seeded trials in which the target or
//! the cylinder moves once mid-motion and the plan is re-inferred from the
//! current state, with hysteresis on the side it passes.

use super::*;

/// One switching trial's record.
#[derive(Debug, Clone)]
pub struct SwitchTrial {
    /// The environment before the change.
    pub before: ArmEnv,
    /// The environment after it.
    pub after: ArmEnv,
    /// Whether the target moved (else the cylinder).
    pub target_moved: bool,
    /// Phase of the change.
    pub phase: f64,
    /// The old and new plans' tool-tip paths (the inferred means).
    pub old_path: Vec<[f64; 2]>,
    /// The new plan's path.
    pub new_path: Vec<[f64; 2]>,
    /// The executed tool-tip path (one point per tick).
    pub executed: Vec<[f64; 2]>,
    /// Final distance to the new target (m).
    pub end_error: f64,
    /// Smallest tool-tip distance to the cylinder's axis (the old one before the change) (m).
    pub axis_distance: f64,
    /// Success.
    pub success: bool,
    /// Why it failed before executing, if it did (an infeasible plan).
    pub error: Option<String>,
    /// The side the old plan passes the new cylinder on ([`ArmTask`]'s mode).
    pub old_mode: Mode,
    /// The side the new plan passes it on.
    pub new_mode: Mode,
}

/// One switching trial `i` on a mapping (see the module documentation):
/// draws from `stream(seed, "switch", i)`: the first environment, the phase
/// in `[0.2, 0.6]`, which object moves (a fair coin), and its new position
/// (uniform on the table, the environment admissible, a moved cylinder at
/// least 0.10 m from the tool tip's position at the change).
///
/// With one mode the new plan is the mapping's mean for the new
/// environment (the paper's way). With several, every mode's distribution
/// for the new environment is conditioned on the tool's position at the
/// current phase ([`SwitchTrial`]): candidates whose path ahead passes the
/// cylinder at the success test's clearance and ends on the target come
/// first, then the lower sum of objectives; the side the old plan passes
/// the new cylinder on is kept within [`SWITCH_HYSTERESIS`]; the first
/// candidate whose IK is feasible becomes the plan.
pub fn switch_trial(
    task: &ArmTask,
    query: &ModalQuery<'_>,
    cfg: &ArmConfig,
    i: usize,
) -> Result<SwitchTrial> {
    let mut rng = crate::rng::stream(cfg.seed, "switch", i as u64);
    let before = ArmEnv::sample(&mut rng);
    let phase: f64 = rng.random_range(0.2..=0.6);
    let target_moved = rng.random_bool(0.5);
    let old_path = mean_path(query, &before)?;
    let mut trial = SwitchTrial {
        before,
        after: before,
        target_moved,
        phase,
        old_path: old_path.clone(),
        new_path: Vec::new(),
        executed: Vec::new(),
        end_error: f64::NAN,
        axis_distance: f64::NAN,
        success: false,
        error: None,
        old_mode: Mode::SINGLE,
        new_mode: Mode::SINGLE,
    };
    let (plan, _) = match plan_path(task, &old_path, cfg.duration) {
        Ok(p) => p,
        Err(e) => {
            trial.error = Some(format!("first plan: {e}"));
            return Ok(trial);
        }
    };
    let mut ex = Executor::new(
        task.robot.chain(),
        plan,
        task.robot.ik().tool(),
        cfg.executor.clone(),
    )?;
    ex.run_for(phase * cfg.duration)?;
    let here = {
        let p = ex.trace().tool.last().copied().unwrap_or_default();
        [p.x, p.y]
    };
    let [[x0, x1], [y0, y1]] = crate::tasks::arm::TABLE;
    let after = loop {
        let p = [rng.random_range(x0..=x1), rng.random_range(y0..=y1)];
        let e = if target_moved {
            ArmEnv { goal: p, ..before }
        } else {
            ArmEnv {
                obstacle: p,
                ..before
            }
        };
        let clear_of_tool = target_moved || (p[0] - here[0]).hypot(p[1] - here[1]) >= 0.10;
        if e.admissible() && clear_of_tool {
            break e;
        }
    };
    trial.after = after;
    let side = |p: &[[f64; 2]]| {
        let flat: Vec<f64> = p.iter().flatten().copied().collect();
        task.mode(&after.to_vec(), &flat)
    };
    trial.old_mode = side(&old_path);
    let alts = query.alternatives(&after.to_vec())?;
    let mut candidates = if alts.len() == 1 {
        vec![points(&query.scorer().trajectory(&alts[0].mean))]
    } else {
        switch_candidates(task, query, alts, &after, phase, here, trial.old_mode)?
    };
    let mut last_err = None;
    let mut planned = None;
    for path in candidates.drain(..) {
        match plan_path(task, &path, cfg.duration) {
            Ok((plan, _)) => {
                planned = Some((path, plan));
                break;
            }
            Err(e) => last_err = Some(e),
        }
    }
    match planned {
        Some((path, plan)) => {
            trial.new_mode = side(&path);
            trial.new_path = path;
            ex.switch_plan(plan, cfg.blend)?
        }
        None => {
            trial.error = Some(format!(
                "new plan: {}",
                last_err.map_or_else(|| "no candidate".to_string(), |e| e.to_string())
            ));
            return Ok(trial);
        }
    }
    let switch_tick = ex.trace().len();
    ex.run_to_end()?;
    let tr = ex.trace();
    trial.executed = tr.tool.iter().map(|p| [p.x, p.y]).collect();
    let last = tr.tool.last().copied().unwrap_or_default();
    trial.end_error = (last.x - after.goal[0]).hypot(last.y - after.goal[1]);
    let mut dmin = f64::INFINITY;
    for (k, p) in tr.tool.iter().enumerate() {
        let o = if k < switch_tick {
            before.obstacle
        } else {
            after.obstacle
        };
        dmin = dmin.min((p.x - o[0]).hypot(p.y - o[1]));
    }
    trial.axis_distance = dmin;
    trial.success = trial.end_error <= task.settings.tolerance && dmin >= SWITCH_MIN_AXIS_DISTANCE;
    Ok(trial)
}

/// The candidate plans of a switch with several modes (see
/// [`switch_trial`]), in the order they are tried.
fn switch_candidates(
    task: &ArmTask,
    query: &ModalQuery<'_>,
    alts: Vec<crate::modes::Alternative>,
    after: &ArmEnv,
    phase: f64,
    here: [f64; 2],
    old_mode: Mode,
) -> Result<Vec<Vec<[f64; 2]>>> {
    let env = after.to_vec();
    let shape = query.shape();
    let from = (phase * (shape.steps - 1) as f64).ceil() as usize;
    let s = &task.settings;
    let mut scored = Vec::new();
    for alt in alts {
        let p = shape.promp(alt.mean.clone(), alt.var.clone())?.condition(
            phase,
            &here,
            Some(&SWITCH_CONDITION_COV),
        )?;
        let traj = p.mean_trajectory();
        let path = points(&traj);
        let ahead = &path[from.min(path.len() - 1)..];
        let clear = ahead
            .iter()
            .map(|q| (q[0] - after.obstacle[0]).hypot(q[1] - after.obstacle[1]))
            .fold(f64::INFINITY, f64::min);
        let end = path[path.len() - 1];
        let ok = clear >= s.min_axis_distance
            && (end[0] - after.goal[0]).hypot(end[1] - after.goal[1]) <= s.tolerance;
        let cost = query.cost(&env, &traj)?;
        scored.push((alt.mode(), ok, cost, path));
    }
    let key = |c: &f64| if c.is_finite() { *c } else { f64::INFINITY };
    scored.sort_by(|a, b| b.1.cmp(&a.1).then(key(&a.2).total_cmp(&key(&b.2))));
    // Hysteresis: keep the old plan's side while it is good enough.
    if let Some(k) = scored.iter().position(|c| c.0 == old_mode) {
        let (best_ok, best_cost) = (scored[0].1, key(&scored[0].2));
        let kept = &scored[k];
        let close = (-s.pro.beta * (key(&kept.2) - best_cost)).exp() >= SWITCH_HYSTERESIS;
        if k > 0 && kept.1 == best_ok && close {
            let c = scored.remove(k);
            scored.insert(0, c);
        }
    }
    Ok(scored.into_iter().map(|(_, _, _, p)| p).collect())
}
