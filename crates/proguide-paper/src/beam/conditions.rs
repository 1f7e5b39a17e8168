//! The study's conditions (step 5): distances to the optimized mean, a condition's summary ([`ConditionSummary`], shared with the teleoperated arm) and the guide's timing.

use super::*;

/// Mean distance of a trial's recorded positions to the optimized mean path
/// (the polyline through its steps) and the mean angle of its orientations
/// to the mean orientation at the nearest point of that path.
pub fn distance_to_mean(trial: &Trial, mean: &[Pose]) -> (f64, f64) {
    let pts: Vec<Vector3<f64>> = mean.iter().map(|p| p.position).collect();
    let (mut d, mut a) = (0.0, 0.0);
    for p in &trial.poses {
        let (dist, i, s) = polyline_nearest(&p.position, &pts);
        let q = interpolate(&mean[i], &mean[(i + 1).min(mean.len() - 1)], s).orientation;
        d += dist;
        a += pose::angle_between(&q, &p.orientation);
    }
    let n = trial.poses.len().max(1) as f64;
    (d / n, a / n)
}

/// The beam study's own numbers of a condition (beside the shared ones
/// of [`ConditionSummary`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BeamCondition {
    /// Trials run.
    pub trials: usize,
    /// Median completion time of the completed trials, s.
    pub time_s_median: f64,
    /// Mean operator torque effort `integral |tau_op| dt`, N m s.
    pub torque_effort: f64,
    /// Mean time in contact with the wall, s.
    pub contact_time_s: f64,
    /// Mean (over trials) of the mean distance of the beam's position to the optimized mean path, m.
    pub mean_distance_m: f64,
    /// Mean (over trials) of the mean angle to the optimized mean orientation, rad.
    pub mean_angle_rad: f64,
}

/// One condition's row of the beam study's `summary.json`: a collision is
/// the beam touching the wall, success is completing without one.
pub type ConditionSummary = crate::summary::ConditionSummary<BeamCondition>;

impl TrialOutcome for Trial {
    fn collided(&self) -> bool {
        self.collided
    }
    fn completed(&self) -> bool {
        self.completed
    }
    fn succeeded(&self) -> bool {
        self.completed && !self.collided
    }
    fn completion_time(&self) -> Option<f64> {
        self.completion_time
    }
    fn effort(&self) -> f64 {
        self.effort
    }
    fn guide_effort(&self) -> f64 {
        self.assist_effort
    }
}

/// Summarize trials against the optimized mean poses.
pub fn summarize(trials: &[Trial], mean: &[Pose]) -> ConditionSummary {
    let n = trials.len().max(1) as f64;
    let mean_of = |f: &dyn Fn(&Trial) -> f64| trials.iter().map(f).sum::<f64>() / n;
    let dist: Vec<(f64, f64)> = trials
        .par_iter()
        .map(|t| distance_to_mean(t, mean))
        .collect();
    let extra = BeamCondition {
        trials: trials.len(),
        time_s_median: crate::summary::median(&completion_times(trials)),
        torque_effort: mean_of(&|t| t.torque_effort),
        contact_time_s: mean_of(&|t| t.contact_time),
        mean_distance_m: dist.iter().map(|d| d.0).sum::<f64>() / n,
        mean_angle_rad: dist.iter().map(|d| d.1).sum::<f64>() / n,
    };
    summarize_condition(trials, extra)
}

/// Mean microseconds of one guide evaluation, replaying the recorded poses
/// of trials (velocities from finite differences, the previous phase given),
/// and the number of calls timed.
pub fn time_guide_calls(guide: &Guide, trials: &[Trial]) -> Result<(f64, usize)> {
    let mut inputs = Vec::new();
    for t in trials {
        for i in 1..t.poses.len() {
            let (a, b) = (&t.poses[i - 1], &t.poses[i]);
            let dt = (t.times[i] - t.times[i - 1]).max(1e-9);
            let v = (b.position - a.position) / dt;
            let w = pose::log(&(b.orientation * a.orientation.inverse())) / dt;
            let q = b.orientation.quaternion();
            inputs.push(GuideInput {
                position: b.position.into(),
                orientation: Some([q.w, q.i, q.j, q.k]),
                velocity: Some(v.into()),
                angular_velocity: Some(w.into()),
                prev_phase: None,
            });
        }
    }
    if inputs.is_empty() {
        return Ok((f64::NAN, 0));
    }
    // Phases from one pass, so the timed pass has the tracking window every call.
    let mut prev = None;
    for inp in inputs.iter_mut() {
        inp.prev_phase = prev;
        prev = Some(guide.eval(inp)?.phase);
    }
    let mut out = proguide::guide::GuideOutput::default();
    let t0 = Instant::now();
    for inp in &inputs {
        guide.eval_into(inp, &mut out)?;
        std::hint::black_box(&out);
    }
    let us = t0.elapsed().as_secs_f64() * 1e6 / inputs.len() as f64;
    Ok((us, inputs.len()))
}
