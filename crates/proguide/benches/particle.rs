//! Particle-task and relevance benchmarks (BENCHMARKS.md).
//!
//! - `pro_run_full`: one PRO run of the particle task forced to its full 200
//!   iterations x 3 objectives x 100 samples, `T = 200` (target <= 50 ms),
//!   from the GP inference of the demonstrations for the first environment
//!   of seed 0;
//! - `pro_run_default`: the same run with the default convergence test;
//! - `pro_iteration`: one PRO iteration (3 objectives, 100 relevance samples
//!   and 100 samples each, `W = 20`) with the diagonal covariance and with
//!   the full one (target: full at most 3x diagonal; this includes the
//!   run's setup, which `pro_50_iterations`, forced to 50 iterations,
//!   amortizes); `pro_run_full_cov`:
//!   the full-covariance run forced to 200 iterations;
//! - `relevance_fig4_via`: one Algorithm-1 call in the `fig4` setting (via
//!   objective, 200 samples, `T = 100`, `N = 10`; target <= 50 µs);
//! - the pieces of a PRO iteration: batched evaluation of each particle
//!   objective on 100 samples, the 4000 normal draws of one objective step.
//!
//! Run with `cargo bench --bench particle`.

use divan::Bencher;
use proguide::gaussian::{Covariance, Gaussian};
use proguide::mapping::Mapping;
use proguide::objective::{CostModel, TrajectoryCost};
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::promp::{Demo, FitConfig, ProMp};
use proguide::relevance::{relevance_into, RelevanceWorkspace};
use proguide::rng::{fill_normal, stream};
use proguide::selfimprove::{LoopConfig, Task};
use proguide::tasks::fig4::{fig4_config, fig4_demonstrations, fig4_objectives};
use proguide::tasks::particle::{particle_initial_dataset, ParticleTask};
use std::sync::LazyLock;

fn main() {
    divan::main();
}

struct Setup {
    cost: TrajectoryCost,
    init: Gaussian,
    cfg: OptimConfig,
}

static PARTICLE: LazyLock<Setup> = LazyLock::new(|| {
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
    Setup {
        cost,
        init: Gaussian::new(inf.mean.clone(), Covariance::Diag(inf.var.clone())).unwrap(),
        cfg: task.optim_config(),
    }
});

#[divan::bench(sample_count = 20)]
fn pro_run_full(b: Bencher) {
    let s = &*PARTICLE;
    let cfg = OptimConfig {
        epsilon: 1e-300,
        ..s.cfg.clone()
    };
    b.bench(|| {
        let r = optimize(
            &s.cost,
            &s.init,
            Algo::Pro,
            &cfg,
            &mut stream(0, "pro", 0),
            &mut NoObserver,
        )
        .unwrap();
        assert_eq!(r.iterations, 200);
        r
    });
}

#[divan::bench(sample_count = 20)]
fn pro_run_default(b: Bencher) {
    let s = &*PARTICLE;
    b.bench(|| {
        optimize(
            &s.cost,
            &s.init,
            Algo::Pro,
            &s.cfg,
            &mut stream(0, "pro", 0),
            &mut NoObserver,
        )
        .unwrap()
    });
}

#[divan::bench(args = ["diag", "full"])]
fn pro_iteration(b: Bencher, cov: &str) {
    let s = &*PARTICLE;
    let cfg = OptimConfig {
        max_iterations: 1,
        full_covariance: cov == "full",
        ..s.cfg.clone()
    };
    let mut k = 0u64;
    b.bench_local(|| {
        k += 1;
        optimize(
            &s.cost,
            &s.init,
            Algo::Pro,
            &cfg,
            &mut stream(0, "pro", k),
            &mut NoObserver,
        )
        .unwrap()
    });
}

#[divan::bench(args = ["diag", "full"], sample_count = 30)]
fn pro_50_iterations(b: Bencher, cov: &str) {
    let s = &*PARTICLE;
    let cfg = OptimConfig {
        max_iterations: 50,
        epsilon: 1e-300,
        full_covariance: cov == "full",
        ..s.cfg.clone()
    };
    let mut k = 0u64;
    b.bench_local(|| {
        k += 1;
        let r = optimize(
            &s.cost,
            &s.init,
            Algo::Pro,
            &cfg,
            &mut stream(0, "pro", k),
            &mut NoObserver,
        )
        .unwrap();
        assert_eq!(r.iterations, 50);
        r
    });
}

#[divan::bench(sample_count = 20)]
fn pro_run_full_cov(b: Bencher) {
    let s = &*PARTICLE;
    let cfg = OptimConfig {
        epsilon: 1e-300,
        full_covariance: true,
        ..s.cfg.clone()
    };
    b.bench(|| {
        let r = optimize(
            &s.cost,
            &s.init,
            Algo::Pro,
            &cfg,
            &mut stream(0, "pro", 0),
            &mut NoObserver,
        )
        .unwrap();
        assert_eq!(r.iterations, 200);
        r
    });
}

#[divan::bench(args = [0, 1, 2])]
fn particle_evaluate_100(b: Bencher, k: usize) {
    let s = &*PARTICLE;
    let g = Gaussian::new(s.init.mean.clone(), Covariance::Diag(vec![1e-3; 20])).unwrap();
    let w = g.sample(100, &mut stream(1, "bench", 0)).unwrap();
    let mut out = vec![0.0; 100];
    let mut ws = Vec::new();
    b.bench_local(|| {
        s.cost.evaluate(k, &w, &mut out, &mut ws);
        out[0]
    });
}

#[divan::bench]
fn normals_2000(b: Bencher) {
    let mut rng = stream(2, "bench", 0);
    let mut z = vec![0.0; 2000];
    b.bench_local(|| {
        fill_normal(&mut rng, &mut z);
        z[0]
    });
}

static FIG4: LazyLock<(TrajectoryCost, Vec<f64>)> = LazyLock::new(|| {
    let demos = fig4_demonstrations(&mut stream(0, "fig4-demos", 0), 5);
    let fit = FitConfig {
        basis: 10,
        steps: 100,
        ..FitConfig::default()
    };
    let ds: Vec<Demo> = demos.iter().map(|d| Demo::from_points2(d)).collect();
    let p = ProMp::fit(&ds, None, &fit).unwrap();
    let cost = TrajectoryCost::new(p.basis(), p.steps(), 2, fig4_objectives()).unwrap();
    (cost, p.weights().mean.clone())
});

#[divan::bench]
fn relevance_fig4_via(b: Bencher) {
    let (cost, mean) = &*FIG4;
    let cfg = fig4_config().relevance;
    let mut rng = stream(0, "fig4-relevance", 0);
    let mut ws = RelevanceWorkspace::default();
    b.bench_local(|| relevance_into(cost, 1, mean, &cfg, &mut rng, &mut ws));
}
