//! Tests of the parent module.

use super::*;

#[test]
fn grid_count() {
    assert_eq!(prior_grid().len(), 1990);
}

#[test]
fn start_is_reachable_and_direct_path_feasible() {
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let env = ArmEnv::new(0.65, 0.2, 0.55, 0.30);
    let path = env.direct_path(100);
    let c = task.check(&env, &path, false);
    assert!(task.passes(&c), "{c:?}");
}
