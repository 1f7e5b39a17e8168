//! Arm-task benchmarks (paper §5.3): one PRO run of the task (3 objectives,
//! at most 50 iterations of 100 samples, `T = 100`) from a direct-path
//! ProMP with the demonstrations' average variance, and the success test
//! of one inferred mean (IK warm-started along 100 steps, link and tool
//! capsules against the cylinder); one PRO iteration of the task with the
//! diagonal and with the full covariance (`W = 20`; target: full at most 3x
//! diagonal), and the same forced to 50 iterations (setup amortized). The GP replacement at `M = 2024` is in
//! `benches/gp.rs` (`infer_and_replace_m2024`), the IK step in `benches/robot.rs`.
//!
//! `cargo bench --bench arm`

use divan::{black_box, Bencher};
use proguide::gaussian::{Covariance, Gaussian};
use proguide::objective::TrajectoryCost;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::selfimprove::Task;
use proguide::tasks::arm::{ArmEnv, ArmSettings, ArmTask};

fn main() {
    divan::main();
}

/// The cylinder on the direct path: PRO has to find a detour.
const ENV: ArmEnv = ArmEnv::new(0.55, 0.0, 0.60, 0.30);

#[divan::bench(sample_count = 20, sample_size = 1)]
fn pro_run(b: Bencher) {
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let fit = task.settings.fit_config();
    let fitter = proguide::promp::WeightFitter::new(&fit).unwrap();
    let w = fitter
        .weights(&proguide::promp::Demo::from_points2(&ENV.direct_path(100)))
        .unwrap();
    let start = Gaussian::new(w, Covariance::Diag(vec![1e-4; 20])).unwrap();
    let cost = TrajectoryCost::new(
        &task.basis_functions().unwrap(),
        100,
        2,
        task.objectives(&ENV.to_vec()).unwrap(),
    )
    .unwrap();
    let cfg = task.optim_config();
    let mut k = 0u64;
    b.bench_local(|| {
        k += 1;
        let mut rng = proguide::rng::stream(0, "bench-arm-pro", k);
        black_box(optimize(&cost, &start, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap())
    });
}

#[divan::bench(args = ["diag", "full"])]
fn pro_iteration(b: Bencher, cov: &str) {
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let fit = task.settings.fit_config();
    let fitter = proguide::promp::WeightFitter::new(&fit).unwrap();
    let w = fitter
        .weights(&proguide::promp::Demo::from_points2(&ENV.direct_path(100)))
        .unwrap();
    let start = Gaussian::new(w, Covariance::Diag(vec![1e-4; 20])).unwrap();
    let cost = TrajectoryCost::new(
        &task.basis_functions().unwrap(),
        100,
        2,
        task.objectives(&ENV.to_vec()).unwrap(),
    )
    .unwrap();
    let cfg = OptimConfig {
        max_iterations: 1,
        full_covariance: cov == "full",
        ..task.optim_config()
    };
    let mut k = 0u64;
    b.bench_local(|| {
        k += 1;
        let mut rng = proguide::rng::stream(0, "bench-arm-pro", k);
        black_box(optimize(&cost, &start, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap())
    });
}

#[divan::bench(args = ["diag", "full"], sample_count = 30)]
fn pro_50_iterations(b: Bencher, cov: &str) {
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let fit = task.settings.fit_config();
    let fitter = proguide::promp::WeightFitter::new(&fit).unwrap();
    let w = fitter
        .weights(&proguide::promp::Demo::from_points2(&ENV.direct_path(100)))
        .unwrap();
    let start = Gaussian::new(w, Covariance::Diag(vec![1e-4; 20])).unwrap();
    let cost = TrajectoryCost::new(
        &task.basis_functions().unwrap(),
        100,
        2,
        task.objectives(&ENV.to_vec()).unwrap(),
    )
    .unwrap();
    let cfg = OptimConfig {
        max_iterations: 50,
        epsilon: 1e-300,
        full_covariance: cov == "full",
        ..task.optim_config()
    };
    let mut k = 0u64;
    b.bench_local(|| {
        k += 1;
        let mut rng = proguide::rng::stream(0, "bench-arm-pro", k);
        let r = optimize(&cost, &start, Algo::Pro, &cfg, &mut rng, &mut NoObserver).unwrap();
        assert_eq!(r.iterations, 50);
        black_box(r)
    });
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn success_test_100_steps(b: Bencher) {
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let env = ArmEnv::new(0.65, 0.2, 0.55, 0.30);
    let path = env.direct_path(100);
    b.bench_local(|| black_box(task.check(&env, &path, true)));
}

/// The multimodal mapping of the arm's initial dataset (`M = 2 010`: 20
/// demonstrated environments and the prior grid, each entry in the mode of
/// the side its mean passes the cylinder on) and its fast paths.
fn modal() -> &'static (ArmTask, proguide::mapping::ModalMapping) {
    static M: std::sync::OnceLock<(ArmTask, proguide::mapping::ModalMapping)> =
        std::sync::OnceLock::new();
    M.get_or_init(|| {
        let task = ArmTask::new(ArmSettings::default()).unwrap();
        let fit = task.settings.fit_config();
        let (envs, means, vars, _, _) = proguide::tasks::arm::arm_initial_dataset(0, &fit).unwrap();
        let shape = task.shape();
        let design = shape.basis.design(shape.steps);
        let modes = envs
            .iter()
            .zip(&means)
            .map(|(e, m)| {
                let t = proguide::promp::trajectory_from_design(&design, 100, 10, 2, m);
                task.mode(e, &t)
            })
            .collect();
        let gp = proguide::GpConfig {
            alpha: 1.0,
            ..Default::default()
        };
        let map = proguide::mapping::ModalMapping::fit(
            gp,
            vec!["cylinder".into()],
            envs,
            means,
            vars,
            modes,
        )
        .unwrap();
        (task, map)
    })
}

/// An arm query over every mode with scoring (`M = 2 010`, fast path:
/// exact means, low-rank variances; each mode's mean and 4 samples costed
/// with the objectives, the success test on the mean with the IK and
/// capsules where its tool-tip tests pass). Target: at most 2 ms.
/// `through`: the cylinder on the direct path (no mode passes the tool-tip
/// tests: no IK); `clear`: beside it (a mode passes them: 100 IK steps).
#[divan::bench(args = ["through", "clear"], sample_count = 50)]
fn modal_query_scored(b: Bencher, case: &str) {
    let (task, map) = modal();
    let q = proguide::modes::ModalQuery::fast(task, map, &task.shape(), Default::default(), 1e-8)
        .unwrap();
    let env = match case {
        "through" => vec![0.55, 0.0, 0.60, 0.30],
        _ => vec![0.65, 0.2, 0.55, 0.30],
    };
    b.bench_local(|| black_box(q.alternatives(black_box(&env)).unwrap()));
}
