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

#[test]
fn the_fit_settings_reach_the_arm_task() {
    use crate::task::Task;
    let d = ArmSettings::default();
    let mut s = d.clone();
    s.fit.width = Some(0.05);
    s.fit.ridge = 1e-3;
    let task = ArmTask::new(s).unwrap();
    let shape = task.shape();
    assert_eq!(
        (shape.basis.n, shape.basis.width, shape.steps),
        (10, 0.05, 100)
    );
    // The width and ridge change the fitted demonstrations' weights.
    let (_, m0, ..) = arm_initial_dataset(0, &d.fit_config()).unwrap();
    let (_, m1, ..) = arm_initial_dataset(0, &task.settings.fit_config()).unwrap();
    assert_eq!(m0.len(), m1.len());
    let diff = m0
        .iter()
        .zip(&m1)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    assert!(diff > 1e-3, "largest weight change {diff}");
    // Rebuilt from a model's shape, the task has the model's basis: the
    // default one when the model was trained with the defaults.
    let back = ArmSettings::for_shape(&shape);
    assert_eq!(back.fit.width, Some(0.05));
    let plain = ArmTask::new(d.clone()).unwrap().shape();
    let rebuilt = ArmTask::new(ArmSettings::for_shape(&plain))
        .unwrap()
        .shape();
    assert_eq!(rebuilt.basis, plain.basis);
    // A bad value is an error naming the field.
    let mut bad = d;
    bad.fit.width = Some(-1.0);
    let e = ArmTask::new(bad).unwrap_err().to_string();
    assert!(e.starts_with("basis.width"), "{e}");
}

#[test]
fn arm_settings_keep_flat_keys_and_refuse_unknown_ones() {
    let v = serde_json::to_value(ArmSettings::default()).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "basis",
            "beta",
            "cov",
            "ik_axis_tolerance_deg",
            "ik_position_tolerance",
            "link_radius",
            "max_iterations",
            "min_axis_distance",
            "phase",
            "relevance_samples",
            "ridge",
            "samples",
            "sigma_rel2",
            "steps",
            "tolerance",
            "tool_radius",
            "width",
            "z_rel"
        ]
    );
    let back: ArmSettings = serde_json::from_value(v.clone()).unwrap();
    assert_eq!(back, ArmSettings::default());
    let mut bad = v;
    bad["bogus"] = 1.into();
    let e = serde_json::from_value::<ArmSettings>(bad).unwrap_err();
    assert!(e.to_string().contains("bogus"), "{e}");
}
