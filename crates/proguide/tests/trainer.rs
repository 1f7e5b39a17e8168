//! The library's front door: `Trainer` runs the same loop as
//! `selfimprove::{run_loop, run_refine_loop}` and wraps its mappings in the
//! task's models.

use proguide::mapping::MappingModel;
use proguide::selfimprove::{run_loop, run_refine_loop, LoopConfig, NoLoopObserver, Task};
use proguide::tasks::particle::{particle_initial_dataset, ParticleTask};
use proguide::trainer::{LoopKind, Trainer};

fn setup() -> (ParticleTask, proguide::mapping::Dataset, LoopConfig) {
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(3, &task.fit_config()).unwrap();
    let cfg = LoopConfig {
        iterations: 12,
        seed: 3,
        held_out: 10,
        ..LoopConfig::default()
    };
    (task, (envs, means, vars), cfg)
}

/// `fit` gives the loop's mapping and baseline, bit for bit, as the task's
/// models; `infer` on the model is the mapping's best mode for the environment.
#[test]
fn fit_is_the_loop_with_the_tasks_models() {
    let (task, init, cfg) = setup();
    let direct = run_loop(&task, init.clone(), &cfg, &mut NoLoopObserver).unwrap();
    let trained = Trainer::new(&task).config(cfg.clone()).fit(init).unwrap();
    let want = MappingModel::of_task(&task, direct.mapping.clone()).unwrap();
    let base = MappingModel::of_task(&task, direct.baseline.clone()).unwrap();
    assert_eq!(trained.model.to_json(), want.to_json());
    assert_eq!(trained.baseline.to_json(), base.to_json());
    assert_eq!(trained.result.solved, direct.solved);
    assert_eq!(trained.result.records.len(), cfg.iterations);
    assert_eq!(trained.result.gpr_pro, direct.gpr_pro);
    assert_eq!(trained.result.gpr_only, direct.gpr_only);
    // The self-improved mapping grew by the solved environments; the baseline did not.
    assert_eq!(
        trained.model.mapping.len(),
        trained.baseline.mapping.len() + trained.result.solved
    );
    let env = task.sample_env(&mut proguide::rng::stream(9, "trainer-test", 0));
    let p = trained.model.infer(&env).unwrap();
    let best = want.alternatives(&env).unwrap().swap_remove(0);
    assert_eq!(p.weights().mean, best.mean);
    assert_eq!(p.dofs(), 2);
}

/// `LoopKind::Refine` runs the refinement loop: one inference per stored
/// environment, the dataset's size unchanged.
#[test]
fn refine_kind_is_the_refinement_loop() {
    let (task, init, cfg) = setup();
    let m = init.0.len();
    let direct = run_refine_loop(&task, init.clone(), &cfg, &mut NoLoopObserver).unwrap();
    let trained = Trainer::new(&task)
        .config(cfg)
        .kind(LoopKind::Refine)
        .fit(init)
        .unwrap();
    assert_eq!(
        trained.model.to_json(),
        MappingModel::of_task(&task, direct.mapping)
            .unwrap()
            .to_json()
    );
    assert_eq!(trained.result.solved, direct.solved);
    assert!(trained.result.records.iter().all(|r| r.dataset_size == m));
}
