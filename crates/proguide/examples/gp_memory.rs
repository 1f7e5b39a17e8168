//! Resident memory of a fitted GP mapping at `M = 4000`, `E = 4`, `W = 20`
//! (SPEC §10). Run with `cargo run --release --example gp_memory`.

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
