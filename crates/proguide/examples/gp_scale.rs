//! Resident memory of a fitted GP mapping at `M = 4000`, `E = 4`, `W = 20`
//! (BENCHMARKS.md), and the fast path's variance error against the exact one.
//! Run with `cargo run --release --example gp_scale`.

use proguide::mapping::{GpConfig, Mapping};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn vm(key: &str) -> String {
    std::fs::read_to_string("/proc/self/status")
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with(key))
        .map(|l| l.trim().to_string())
        .unwrap_or_else(|| format!("{key} unavailable"))
}

fn main() {
    let (m, w) = (4000, 20);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let envs: Vec<Vec<f64>> = (0..m)
        .map(|_| {
            let xc = rng.random_range(2.0..8.0);
            let yc = rng.random_range(1.0..9.0);
            let xg = rng.random_range(xc + 1.5..10.0);
            vec![xc, yc, xg, rng.random_range(0.0..10.0)]
        })
        .collect();
    let means = (0..m)
        .map(|_| (0..w).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let vars = (0..m)
        .map(|_| (0..w).map(|_| rng.random_range(1e-4..1e-2)).collect())
        .collect();
    let t = std::time::Instant::now();
    let mut map = Mapping::fit(GpConfig::default(), envs, means, vars).unwrap();
    println!(
        "fit: {:.2} s, jitter {}",
        t.elapsed().as_secs_f64(),
        map.jitter()
    );
    println!("after fit: {} {}", vm("VmRSS"), vm("VmHWM"));
    for tol in [1e-6, 1e-8, 1e-10] {
        let fast = map.fast_path(tol).unwrap();
        let mut q = ChaCha8Rng::seed_from_u64(1);
        let (mut worst, mut above, mut total) = (0.0f64, 0, 0);
        for _ in 0..10 {
            let xc = q.random_range(2.0..8.0);
            let yc = q.random_range(1.0..9.0);
            let xg = q.random_range(xc + 1.5..10.0);
            let env = [xc, yc, xg, q.random_range(0.0..10.0)];
            let (m1, v1) = map.query(&env).unwrap();
            let (m2, v2) = fast.query(&env).unwrap();
            assert_eq!(m1, m2);
            for (a, b) in v2.iter().zip(&v1) {
                worst = worst.max((a - b).abs() / b);
                above += usize::from(a > b);
                total += 1;
            }
        }
        println!(
            "fast path tol {tol:e}: rank {}, worst relative variance error {worst:.2e}, \
             {above}/{total} above exact",
            fast.rank()
        );
    }
    map.add(vec![5.0, 5.0, 8.0, 5.0], vec![0.0; w], vec![1e-3; w])
        .unwrap();
    println!(
        "after one add (M = {}): {} {}; GP state {:.1} MB",
        map.len(),
        vm("VmRSS"),
        vm("VmHWM"),
        map.memory_bytes() as f64 / 1e6
    );
}
