//! Kernel selection benchmarks (BENCHMARKS.md, "Kernel selection"): the
//! leave-one-out score of one `alpha` and a whole choice at `M = 250`, 500
//! and 1000 particle-like environments, `E = 4`, `W = 20`, beside the GP fit
//! at the same sizes (the baseline of the ratios).
//!
//! Run with `cargo bench -p proguide --bench select`.

use divan::Bencher;
use proguide::mapping::select::refine_alpha;
use proguide::mapping::{loo_log_likelihood, select_alpha, AlphaGrid, GpConfig, Mapping};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = 20;

fn main() {
    divan::main();
}

type Data = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// `m` particle environments, means smooth in the environment plus noise,
/// variances `U(1e-4, 1e-2)` (as `--bench gp`).
fn data(m: usize) -> Data {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let envs: Vec<Vec<f64>> = (0..m)
        .map(|_| {
            let xc = rng.random_range(2.0..8.0);
            let yc = rng.random_range(1.0..9.0);
            let xg = rng.random_range(xc + 1.5..10.0);
            vec![xc, yc, xg, rng.random_range(0.0..10.0)]
        })
        .collect();
    let means = envs
        .iter()
        .map(|e| {
            (0..W)
                .map(|n| (0.3 * e[n % 4]).sin() + rng.random_range(-0.1..0.1))
                .collect()
        })
        .collect();
    let vars = (0..m)
        .map(|_| (0..W).map(|_| rng.random_range(1e-4..1e-2)).collect())
        .collect();
    (envs, means, vars)
}

#[divan::bench(args = [250, 500, 1000], sample_count = 5, sample_size = 1)]
fn fit(b: Bencher, m: usize) {
    let (e, mu, v) = data(m);
    b.bench(|| Mapping::fit(GpConfig::default(), e.clone(), mu.clone(), v.clone()).unwrap());
}

#[divan::bench(args = [250, 500, 1000], sample_count = 5, sample_size = 1)]
fn loo_one_alpha(b: Bencher, m: usize) {
    let (e, mu, v) = data(m);
    b.bench(|| loo_log_likelihood(&e, &mu, &v, 1e-2, 1e-10).unwrap());
}

#[divan::bench(args = [250, 500, 1000], sample_count = 3, sample_size = 1)]
fn select(b: Bencher, m: usize) {
    let (e, mu, v) = data(m);
    b.bench(|| select_alpha(&e, &mu, &v, 1e-10, &AlphaGrid::default()).unwrap());
}

/// The loop's re-choice: a climb from the chosen value (what every
/// `KernelSelection::every` additions cost).
#[divan::bench(args = [250, 500, 1000], sample_count = 3, sample_size = 1)]
fn rechoose(b: Bencher, m: usize) {
    let (e, mu, v) = data(m);
    let from = select_alpha(&e, &mu, &v, 1e-10, &AlphaGrid::default())
        .unwrap()
        .alpha;
    b.bench(|| refine_alpha(&e, &mu, &v, 1e-10, &AlphaGrid::default(), from).unwrap());
}
