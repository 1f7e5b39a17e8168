//! Statistics the studies share: the median, and one condition's summary
//! of operator trials (the beam study and the teleoperated arm).

use serde::Serialize;

/// What a condition summary needs of one operator trial.
pub trait TrialOutcome {
    /// The trial touched the obstacle (the wall, the cylinder) at some tick.
    fn collided(&self) -> bool;
    /// It reached the goal within the time limit.
    fn completed(&self) -> bool;
    /// It succeeded (the study's test, e.g. completed without a collision).
    fn succeeded(&self) -> bool;
    /// Completion time, s (`None`: not completed).
    fn completion_time(&self) -> Option<f64>;
    /// Operator effort `integral |F_op| dt`, N s.
    fn effort(&self) -> f64;
    /// Guide effort `integral |F_guide| dt`, N s (0 unguided).
    fn guide_effort(&self) -> f64;
}

/// One condition's row of a study's `summary.json` (unguided, guided, a
/// variant): the rates and means every study reports, then the study's
/// own numbers `X` (flattened into the same JSON object).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConditionSummary<X> {
    /// Fraction of trials that touched the obstacle.
    pub collision_rate: f64,
    /// Fraction of trials that succeeded ([`TrialOutcome::succeeded`]).
    pub success_rate: f64,
    /// Fraction of trials that reached the goal.
    pub completion_rate: f64,
    /// Mean completion time of the completed trials, s (NaN: none completed).
    pub time_s: f64,
    /// Mean operator effort `integral |F_op| dt`, N s.
    pub effort: f64,
    /// Mean guide effort `integral |F_guide| dt`, N s (0 unguided).
    pub guide_effort: f64,
    /// The study's own numbers.
    #[serde(flatten)]
    pub extra: X,
}

/// The shared part of a condition's summary over `trials`, with the
/// study's own numbers `extra`.
pub fn summarize_condition<T: TrialOutcome, X>(trials: &[T], extra: X) -> ConditionSummary<X> {
    let n = trials.len().max(1) as f64;
    let rate = |f: &dyn Fn(&T) -> bool| trials.iter().filter(|t| f(t)).count() as f64 / n;
    let mean = |f: &dyn Fn(&T) -> f64| trials.iter().map(f).sum::<f64>() / n;
    let done = completion_times(trials);
    ConditionSummary {
        collision_rate: rate(&|t| t.collided()),
        success_rate: rate(&|t| t.succeeded()),
        completion_rate: rate(&|t| t.completed()),
        time_s: if done.is_empty() {
            f64::NAN
        } else {
            done.iter().sum::<f64>() / done.len() as f64
        },
        effort: mean(&|t| t.effort()),
        guide_effort: mean(&|t| t.guide_effort()),
        extra,
    }
}

/// The completion times of the completed trials, in trial order.
pub fn completion_times<T: TrialOutcome>(trials: &[T]) -> Vec<f64> {
    trials.iter().filter_map(|t| t.completion_time()).collect()
}

/// Median of a slice (NaN-free input; the mean of the two middle values for
/// even lengths; NaN when empty).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn median_odd_even() {
        assert_eq!(super::median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(super::median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(super::median(&[]).is_nan());
    }
}
