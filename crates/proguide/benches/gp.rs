//! GP mapping benchmarks (BENCHMARKS.md): `M = 4000` particle environments,
//! `E = 4`, `W = 20` weights, `alpha = 1e-3`, variances `U(1e-4, 1e-2)`.
//!
//! Run with `cargo bench --bench gp`. The shared model takes a while to fit.

use divan::Bencher;
use proguide::mapping::{FastPath, GpConfig, Mapping};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::{LazyLock, Mutex};

const M: usize = 4000;
const W: usize = 20;

fn main() {
    divan::main();
}

fn particle_env(rng: &mut ChaCha8Rng) -> Vec<f64> {
    let xc = rng.random_range(2.0..8.0);
    let yc = rng.random_range(1.0..9.0);
    let xg = rng.random_range(xc + 1.5..10.0);
    let yg = rng.random_range(0.0..10.0);
    vec![xc, yc, xg, yg]
}

type Data = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

fn data() -> Data {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let envs: Vec<Vec<f64>> = (0..M).map(|_| particle_env(&mut rng)).collect();
    let means = envs
        .iter()
        .map(|e| {
            (0..W)
                .map(|n| e[n % 4] * 0.1 + rng.random_range(-0.1..0.1))
                .collect()
        })
        .collect();
    let vars = (0..M)
        .map(|_| (0..W).map(|_| rng.random_range(1e-4..1e-2)).collect())
        .collect();
    (envs, means, vars)
}

static DATA: LazyLock<Data> = LazyLock::new(data);
static MODEL: LazyLock<Mutex<Mapping>> = LazyLock::new(|| {
    let (e, m, v) = DATA.clone();
    Mutex::new(Mapping::fit(GpConfig::default(), e, m, v).unwrap())
});
/// A smaller model, the size the particle experiment's self-improvement loop
/// reaches (90 demonstrations + up to 1000 additions).
const M_SMALL: usize = 1000;
static SMALL: LazyLock<Mutex<Mapping>> = LazyLock::new(|| {
    let (e, m, v) = DATA.clone();
    let take = |x: Vec<Vec<f64>>| x.into_iter().take(M_SMALL).collect();
    Mutex::new(Mapping::fit(GpConfig::default(), take(e), take(m), take(v)).unwrap())
});
static FAST: LazyLock<FastPath> = LazyLock::new(|| MODEL.lock().unwrap().fast_path(1e-8).unwrap());

fn queries() -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..64).map(|_| particle_env(&mut rng)).collect()
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn fit(b: Bencher) {
    b.with_inputs(|| DATA.clone())
        .bench_local_values(|(e, m, v)| Mapping::fit(GpConfig::default(), e, m, v).unwrap());
}

#[divan::bench(sample_count = 200)]
fn query_mean(b: Bencher) {
    let mut map = MODEL.lock().unwrap();
    map.truncate(M);
    let qs = queries();
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        map.query_mean(&qs[i]).unwrap()
    });
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn query_mean_and_var_exact(b: Bencher) {
    let mut map = MODEL.lock().unwrap();
    map.truncate(M);
    let qs = queries();
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        map.query(&qs[i]).unwrap()
    });
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn fast_path_build(b: Bencher) {
    let map = MODEL.lock().unwrap();
    b.bench_local(|| map.fast_path(1e-8).unwrap());
}

#[divan::bench(sample_count = 200)]
fn fast_path_query(b: Bencher) {
    let fast = &*FAST;
    let qs = queries();
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        fast.query(&qs[i]).unwrap()
    });
    eprintln!("fast path rank r = {}", fast.rank());
}

/// One add at `M = 4000`; the model is truncated back to `M` between samples
/// (outside the timed region).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn add_one(b: Bencher) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    b.with_inputs(|| {
        MODEL.lock().unwrap().truncate(M);
        (particle_env(&mut rng), vec![0.5; W], vec![1e-3; W])
    })
    .bench_local_values(|(e, m, v)| MODEL.lock().unwrap().add(e, m, v).unwrap());
    let map = MODEL.lock().unwrap();
    eprintln!(
        "GP state at M = {}: {:.1} MB ({} jitter)",
        map.len(),
        map.memory_bytes() as f64 / 1e6,
        map.jitter()
    );
}

#[divan::bench(sample_count = 50, sample_size = 1)]
fn query_mean_and_var_exact_m1000(b: Bencher) {
    let mut map = SMALL.lock().unwrap();
    map.truncate(M_SMALL);
    let qs = queries();
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        map.query(&qs[i]).unwrap()
    });
}

/// One add at `M = 1000`.
#[divan::bench(sample_count = 50, sample_size = 1)]
fn add_one_m1000(b: Bencher) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    b.with_inputs(|| {
        SMALL.lock().unwrap().truncate(M_SMALL);
        (particle_env(&mut rng), vec![0.5; W], vec![1e-3; W])
    })
    .bench_local_values(|(e, m, v)| SMALL.lock().unwrap().add(e, m, v).unwrap());
}

/// The arm's loop at its size: `M = 2024` table-top environments (metres,
/// `alpha = 1`), one inference at a stored environment followed by the
/// replacement of its entry (a smaller variance, as after PRO), at a random
/// row each sample.
const M_ARM: usize = 2024;
static ARM: LazyLock<Mutex<Mapping>> = LazyLock::new(|| {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let envs: Vec<Vec<f64>> = (0..M_ARM)
        .map(|_| {
            vec![
                rng.random_range(0.4..0.7),
                rng.random_range(-0.35..0.35),
                rng.random_range(0.4..0.7),
                rng.random_range(-0.35..0.35),
            ]
        })
        .collect();
    let means = envs
        .iter()
        .map(|e| {
            (0..W)
                .map(|n| e[n % 4] + rng.random_range(-0.01..0.01))
                .collect()
        })
        .collect();
    let vars = (0..M_ARM)
        .map(|_| (0..W).map(|_| rng.random_range(1e-5..1e-4)).collect())
        .collect();
    let cfg = GpConfig {
        alpha: 1.0,
        var_floor: 1e-10,
    };
    Mutex::new(Mapping::fit(cfg, envs, means, vars).unwrap())
});

#[divan::bench(sample_count = 40, sample_size = 1)]
fn infer_and_replace_m2024(b: Bencher) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut map = ARM.lock().unwrap();
    b.bench_local(|| {
        let q = rng.random_range(0..M_ARM);
        let inf = map.infer_stored(q).unwrap();
        let mean = inf.mean.clone();
        let var: Vec<f64> = inf.var.iter().map(|v| v * 0.01).collect();
        map.replace_inferred(inf, mean, var).unwrap();
    });
}

#[divan::bench(sample_count = 40, sample_size = 1)]
fn infer_stored_m2024(b: Bencher) {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let map = ARM.lock().unwrap();
    b.bench_local(|| map.infer_stored(rng.random_range(0..M_ARM)).unwrap());
}
