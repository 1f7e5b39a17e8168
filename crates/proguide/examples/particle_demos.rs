//! The simulated demonstrator's imperfection on the particle task (docs/tasks.md).
//!
//! Prints, for seed 0 (or the seed given as the first argument), the
//! fraction of the 30 x 3 demonstrations that clip the wall and their start
//! and end errors, then the clip fraction for seeds 0..10.
//!
//! ```text
//! cargo run -p proguide --example particle_demos [SEED]
//! ```

use proguide::tasks::particle::{min_signed_distance, particle_demonstrations, START};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Stats {
    clip: f64,
    start_err: Vec<f64>,
    end_err: Vec<f64>,
    clearance: Vec<f64>,
}

fn stats(seed: u64) -> Stats {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let set = particle_demonstrations(&mut rng, 30, 3);
    let (mut start_err, mut end_err, mut clearance) = (vec![], vec![], vec![]);
    for (env, demos) in &set {
        let g = env.goal();
        for d in demos {
            let xs: Vec<f64> = d.iter().map(|p| p[0]).collect();
            let ys: Vec<f64> = d.iter().map(|p| p[1]).collect();
            clearance.push(min_signed_distance(env, &xs, &ys));
            let (s, e) = (d[0], d[d.len() - 1]);
            start_err.push((s[0] - START[0]).hypot(s[1] - START[1]));
            end_err.push((e[0] - g[0]).hypot(e[1] - g[1]));
        }
    }
    let clip = clearance.iter().filter(|&&c| c < 0.0).count() as f64 / clearance.len() as f64;
    Stats {
        clip,
        start_err,
        end_err,
        clearance,
    }
}

fn summary(v: &[f64]) -> String {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    format!(
        "mean {mean:.3}  median {:.3}  min {:.3}  max {:.3}",
        s[s.len() / 2],
        s[0],
        s[s.len() - 1]
    )
}

fn main() {
    let seed = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0u64);
    let st = stats(seed);
    println!(
        "seed {seed}: {} demonstrations (30 environments x 3)",
        st.start_err.len()
    );
    println!("  clip fraction (min signed distance < 0): {:.3}", st.clip);
    println!("  start error |tau(0) - s|:   {}", summary(&st.start_err));
    println!("  end error   |tau(T-1) - g|: {}", summary(&st.end_err));
    println!("  clearance   min_t sd:       {}", summary(&st.clearance));
    let per_seed: Vec<String> = (0..10).map(|s| format!("{:.3}", stats(s).clip)).collect();
    println!("clip fraction, seeds 0..10: {}", per_seed.join(" "));
}
