//! Core benchmarks (BENCHMARKS.md): relevance with 200 samples in the Fig. 4 setting,
//! one PRO iteration, and a ProMP fit of 100 demonstrations.
//!
//! `cargo bench -p proguide --bench core`

use proguide::objective::TrajectoryCost;
use proguide::optimizer::{optimize, Algo, NoObserver, OptimConfig};
use proguide::promp::{Demo, FitConfig, ProMp};
use proguide::relevance::{relevance_into, RelevanceWorkspace};
use proguide::tasks::fig4::{fig4_config, fig4_demonstrations, fig4_objectives};

fn main() {
    divan::main();
}

fn fig4_setup() -> (ProMp, TrajectoryCost, OptimConfig) {
    let demos = fig4_demonstrations(&mut proguide::rng::stream(0, "fig4-demos", 0), 5);
    let ds: Vec<Demo> = demos.iter().map(|d| Demo::from_points2(d)).collect();
    let p = ProMp::fit(&ds, None, &FitConfig::default()).unwrap();
    let cost = TrajectoryCost::new(p.basis(), p.steps(), 2, fig4_objectives()).unwrap();
    (p, cost, fig4_config())
}

/// One Algorithm-1 call, 200 samples, 20 weights, T = 100 (target <= 50 µs for `via`).
#[divan::bench(args = ["start", "via", "end"])]
fn relevance_fig4(bencher: divan::Bencher, objective: &str) {
    let (p, cost, cfg) = fig4_setup();
    let k = ["start", "via", "end"]
        .iter()
        .position(|o| *o == objective)
        .unwrap();
    let mut rng = proguide::rng::stream(1, "bench", 0);
    let mut ws = RelevanceWorkspace::default();
    bencher.bench_local(|| {
        relevance_into(
            &cost,
            k,
            &p.weights().mean,
            &cfg.relevance,
            &mut rng,
            &mut ws,
        )
    });
}

/// One full PRO iteration of Fig. 4 (3 objectives x (200 relevance + 100 samples)).
#[divan::bench]
fn pro_iteration_fig4(bencher: divan::Bencher) {
    let (p, cost, cfg) = fig4_setup();
    let cfg = OptimConfig {
        max_iterations: 1,
        trace_mean: false,
        ..cfg
    };
    bencher.bench_local(|| {
        let mut rng = proguide::rng::stream(2, "bench", 0);
        optimize(
            &cost,
            p.weights(),
            Algo::Pro,
            &cfg,
            &mut rng,
            &mut NoObserver,
        )
        .unwrap()
    });
}

/// Fit a ProMP (N = 10, T = 100, D = 2) to 100 demonstrations of 300 samples.
#[divan::bench]
fn promp_fit_100_demos(bencher: divan::Bencher) {
    let demos: Vec<Demo> = (0..100)
        .map(|i| {
            let a = 0.5 + i as f64 / 100.0;
            let rows: Vec<Vec<f64>> = (0..300)
                .map(|j| {
                    let s = j as f64 / 299.0;
                    vec![s, a * (3.0 * s).sin()]
                })
                .collect();
            Demo::from_rows(&rows).unwrap()
        })
        .collect();
    let cfg = FitConfig::default();
    bencher.bench_local(|| ProMp::fit(&demos, None, &cfg).unwrap());
}

/// 4000 standard normal draws (the relevance call's draws: 200 samples x 20 weights).
#[divan::bench]
fn normals_4000(bencher: divan::Bencher) {
    let mut rng = proguide::rng::stream(3, "bench", 0);
    let mut buf = vec![0.0; 4000];
    bencher.bench_local(|| proguide::rng::fill_normal(&mut rng, &mut buf));
}

/// Batched evaluation of one objective on 200 weight vectors (Fig. 4 setting).
#[divan::bench(args = ["start", "via", "end"])]
fn evaluate_200(bencher: divan::Bencher, objective: &str) {
    use proguide::objective::CostModel;
    let (p, cost, _) = fig4_setup();
    let k = ["start", "via", "end"]
        .iter()
        .position(|o| *o == objective)
        .unwrap();
    let mut rng = proguide::rng::stream(4, "bench", 0);
    let samples = p.weights().sample(200, &mut rng).unwrap();
    let mut out = vec![0.0; 200];
    let mut ws = Vec::new();
    bencher.bench_local(|| cost.evaluate(k, &samples, &mut out, &mut ws));
}
