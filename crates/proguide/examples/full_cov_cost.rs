//! Paired timing of diagonal and full-covariance PRO (BENCHMARKS.md): 40
//! rounds of one 50-iteration run of each (the convergence stop disabled),
//! back to back, on the particle task (`W = 20`, from the GP inference of
//! the first environment of seed 0) and the arm task (`W = 20`, the direct
//! path past a cylinder). Prints the medians and the median of the per-round
//! ratios, which stays meaningful when other jobs load the machine (the
//! divan benchmarks `pro_iteration` and `pro_50_iterations` in
//! `benches/particle.rs` and `benches/arm.rs` time the same runs one variant
//! after the other).
//!
//! `cargo run --release -p proguide --example full_cov_cost`
use proguide::gaussian::{Covariance, Gaussian};
use proguide::mapping::Mapping;
use proguide::objective::TrajectoryCost;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::rng::stream;
use proguide::selfimprove::{LoopConfig, Task};
use proguide::tasks::arm::{ArmEnv, ArmSettings, ArmTask};
use proguide::tasks::particle::{particle_initial_dataset, ParticleTask};
use std::time::Instant;
fn med(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
fn main() {
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(0, &task.fit_config()).unwrap();
    let map = Mapping::fit(LoopConfig::default().gp, envs, means, vars).unwrap();
    let env = task.sample_env(&mut stream(0, "env", 0));
    let inf = map.infer(&env).unwrap();
    let shape = task.shape();
    let pcost = TrajectoryCost::new(
        &shape.basis,
        shape.steps,
        shape.dofs,
        task.objectives(&env).unwrap(),
    )
    .unwrap();
    let pinit = Gaussian::new(inf.mean.clone(), Covariance::Diag(inf.var.clone())).unwrap();
    let pcfg = task.optim_config();
    let arm = ArmTask::new(ArmSettings::default()).unwrap();
    let e = ArmEnv::new(0.55, 0.0, 0.60, 0.30);
    let fitter = proguide::promp::WeightFitter::new(&arm.settings.fit_config()).unwrap();
    let w = fitter
        .weights(&proguide::promp::Demo::from_points2(&e.direct_path(100)))
        .unwrap();
    let ainit = Gaussian::new(w, Covariance::Diag(vec![1e-4; 20])).unwrap();
    let acost = TrajectoryCost::new(
        &arm.basis_functions().unwrap(),
        100,
        2,
        arm.objectives(&e.to_vec()).unwrap(),
    )
    .unwrap();
    let acfg = arm.optim_config();
    for (name, cost, init, base) in [
        ("particle", &pcost, &pinit, &pcfg),
        ("arm", &acost, &ainit, &acfg),
    ] {
        let (mut td, mut tf, mut ratio) = (vec![], vec![], vec![]);
        for k in 0..40u64 {
            let mut t = [0.0; 2];
            for (i, full) in [false, true].into_iter().enumerate() {
                let cfg = OptimConfig {
                    max_iterations: 50,
                    epsilon: 1e-300,
                    full_covariance: full,
                    ..base.clone()
                };
                let t0 = Instant::now();
                let r = optimize(
                    cost,
                    init,
                    Algo::Pro,
                    &cfg,
                    &mut stream(0, "pro", k),
                    &mut NoObserver,
                )
                .unwrap();
                t[i] = t0.elapsed().as_secs_f64() * 1e3;
                assert_eq!(r.iterations, 50);
            }
            td.push(t[0]);
            tf.push(t[1]);
            ratio.push(t[1] / t[0]);
        }
        println!("{name}: 50 iterations, median diag {:.3} ms, full {:.3} ms; median paired ratio {:.3}; per iteration {:.1} / {:.1} us", med(td.clone()), med(tf.clone()), med(ratio), med(td)*20.0, med(tf)*20.0);
    }
}
