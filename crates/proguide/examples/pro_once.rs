//! One PRO run of the particle task (for profiling with callgrind).
use proguide::gaussian::{Covariance, Gaussian};
use proguide::mapping::Mapping;
use proguide::objective::TrajectoryCost;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::rng::stream;
use proguide::selfimprove::{LoopConfig, Task};
use proguide::tasks::particle::{particle_initial_dataset, ParticleTask};

fn main() {
    let task = ParticleTask::default();
    let (envs, means, vars, _) = particle_initial_dataset(0, &task.fit_config()).unwrap();
    let map = Mapping::fit(LoopConfig::default().gp, envs, means, vars).unwrap();
    let env = task.sample_env(&mut stream(0, "env", 0));
    let inf = map.infer(&env).unwrap();
    let shape = task.shape();
    let cost = TrajectoryCost::new(
        &shape.basis,
        shape.steps,
        shape.dofs,
        task.objectives(&env).unwrap(),
    )
    .unwrap();
    let init = Gaussian::new(inf.mean.clone(), Covariance::Diag(inf.var.clone())).unwrap();
    let cfg = OptimConfig {
        epsilon: 1e-300,
        ..task.optim_config()
    };
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1);
    let t0 = std::time::Instant::now();
    for i in 0..n {
        let r = optimize(
            &cost,
            &init,
            Algo::Pro,
            &cfg,
            &mut stream(0, "pro", i as u64),
            &mut NoObserver,
        )
        .unwrap();
        std::hint::black_box(r);
    }
    println!(
        "{:.3} ms per run",
        t0.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}
