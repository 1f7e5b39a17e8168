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
