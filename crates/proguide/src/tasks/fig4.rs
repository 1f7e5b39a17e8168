//! The `fig4` task (docs/tasks.md, paper Fig. 4): a trajectory through a window.
//!
//! Unit square. The path goes from [`FIG4_START`] through the window centered
//! at [`FIG4_CENTER`] to [`FIG4_END`]. The window is a hole `y in [0.45, 0.55]`
//! in a wall at `x = 0.5`.

use crate::demonstrator::Demonstrator;
use crate::objective::{Kind, Objective};
use crate::optimizer::OptimConfig;
use crate::relevance::RelevanceConfig;
use rand::{Rng, RngExt};

/// Start `s = (0.1, 0.1)`.
pub const FIG4_START: [f64; 2] = [0.1, 0.1];
/// Window center `c = (0.5, 0.5)`.
pub const FIG4_CENTER: [f64; 2] = [0.5, 0.5];
/// End `g = (0.9, 0.9)`.
pub const FIG4_END: [f64; 2] = [0.9, 0.9];
/// Smallest distance from the window center at which a demonstration crosses `x = 0.5`.
pub const FIG4_MISS_MIN: f64 = 0.08;
/// Largest distance from the window center at which a demonstration crosses `x = 0.5`.
pub const FIG4_MISS_MAX: f64 = 0.2;

/// Attempts per demonstration before [`fig4_demonstrations`] gives up
/// (most attempts succeed, so this is never reached in practice).
const MAX_ATTEMPTS: usize = 10_000;

/// Number of relevance samples in Fig. 4.
pub const FIG4_RELEVANCE_SAMPLES: usize = 200;

/// The Fig. 4 objectives: `start`, `via` (window center), `end`.
pub fn fig4_objectives() -> Vec<Objective> {
    vec![
        Objective::new(Kind::Start {
            point: FIG4_START.to_vec(),
        }),
        Objective::new(Kind::Via {
            point: FIG4_CENTER.to_vec(),
            dofs: None,
        }),
        Objective::new(Kind::End {
            point: FIG4_END.to_vec(),
        }),
    ]
}

/// The Fig. 4 PRO settings: `beta = 100`, 100 samples, 200 relevance
/// samples (`sigma_rel^2 = 1e-5`, `z_rel = 0`), at most 200 iterations.
pub fn fig4_config() -> OptimConfig {
    OptimConfig {
        beta: 100.0,
        samples: 100,
        relevance: RelevanceConfig {
            samples: FIG4_RELEVANCE_SAMPLES,
            sigma2: 1e-5,
            z_rel: 0.0,
        },
        max_iterations: 200,
        ..OptimConfig::default()
    }
}

/// The y values at which the polyline `demo` crosses the line `x = 0.5`,
/// found by linear interpolation between consecutive samples.
pub fn window_crossings(demo: &[[f64; 2]]) -> Vec<f64> {
    let xw = FIG4_CENTER[0];
    demo.windows(2)
        .filter(|s| (s[0][0] < xw) != (s[1][0] < xw))
        .map(|s| {
            let t = (xw - s[0][0]) / (s[1][0] - s[0][0]);
            s[0][1] + t * (s[1][1] - s[0][1])
        })
        .collect()
}

/// Whether `demo` crosses `x = 0.5` at least once and every crossing lies
/// between [`FIG4_MISS_MIN`] and [`FIG4_MISS_MAX`] away from the window
/// center (the suboptimal demonstrations of docs/tasks.md).
pub fn crosses_in_band(demo: &[[f64; 2]]) -> bool {
    let c = window_crossings(demo);
    !c.is_empty()
        && c.iter().all(|y| {
            let miss = (y - FIG4_CENTER[1]).abs();
            (FIG4_MISS_MIN..=FIG4_MISS_MAX).contains(&miss)
        })
}

/// `n` synthetic user demonstrations for `fig4` (docs/tasks.md).
///
/// Each one is a [`Demonstrator::unit_square`] path through the waypoints
/// start, `(0.5, 0.5 +- m)` and end, where `m ~ U(0.08, 0.2)` and the sign
/// is random (each `+-` with probability 1/2). The demonstrator's noise can
/// move the actual crossing of `x = 0.5` out of that band, so the produced
/// samples are checked with [`crosses_in_band`] and the demonstration is
/// redrawn (sign, `m` and all) until it passes. Deterministic given the RNG.
///
/// # Panics
/// If a demonstration fails the check 10 000 times in a row (it does not:
/// most attempts pass).
pub fn fig4_demonstrations(seed_rng: &mut impl Rng, n: usize) -> Vec<Vec<[f64; 2]>> {
    let demo = Demonstrator::unit_square();
    (0..n)
        .map(|_| {
            for _ in 0..MAX_ATTEMPTS {
                let sign = if seed_rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let m = seed_rng.random_range(FIG4_MISS_MIN..=FIG4_MISS_MAX);
                let via = [FIG4_CENTER[0], FIG4_CENTER[1] + sign * m];
                let d = demo.demonstrate(&[FIG4_START, via, FIG4_END], seed_rng);
                if crosses_in_band(&d) {
                    return d;
                }
            }
            panic!(
                "fig4_demonstrations: no demonstration crossed the band in {MAX_ATTEMPTS} attempts"
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn window_crossings_interpolates_linearly() {
        // Crosses x = 0.5 at 1/4 of the way from (0.4, 0.2) to (0.8, 0.6): y = 0.3.
        let d = [[0.1, 0.0], [0.4, 0.2], [0.8, 0.6], [0.9, 0.9]];
        let c = window_crossings(&d);
        assert_eq!(c.len(), 1);
        assert!((c[0] - 0.3).abs() < 1e-12);
        assert!(crosses_in_band(&d)); // miss 0.2
                                      // Back and forth: three crossings; the middle one at y = 0.5 misses nothing.
        let d = [[0.4, 0.3], [0.6, 0.3], [0.4, 0.5], [0.6, 0.5]];
        let c = window_crossings(&d);
        assert_eq!(c.len(), 3);
        for (got, want) in c.iter().zip([0.3, 0.4, 0.5]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
        assert!(!crosses_in_band(&d));
        // The same with the last crossing moved into the band is accepted.
        assert!(crosses_in_band(&[
            [0.4, 0.3],
            [0.6, 0.3],
            [0.4, 0.5],
            [0.6, 0.7]
        ]));
        // Never crosses.
        assert!(!crosses_in_band(&[[0.1, 0.1], [0.4, 0.4]]));
        // Crosses too close to the center.
        assert!(!crosses_in_band(&[[0.4, 0.45], [0.6, 0.55]]));
    }

    #[test]
    fn fig4_demos_cross_in_band_for_20_seeds() {
        let mut both_sides = [0usize; 2];
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let demos = fig4_demonstrations(&mut rng, 5);
            assert_eq!(demos.len(), 5);
            for d in &demos {
                assert!((80..=300).contains(&d.len()));
                let c = window_crossings(d);
                assert!(!c.is_empty(), "seed {seed}: no crossing");
                for y in &c {
                    let miss = (y - 0.5).abs();
                    assert!(
                        (0.08..=0.2).contains(&miss),
                        "seed {seed}: crossing at y = {y}"
                    );
                }
                both_sides[(c[0] > 0.5) as usize] += 1;
                let s = d[0];
                let e = d[d.len() - 1];
                assert!((s[0] - 0.1).hypot(s[1] - 0.1) < 0.06, "start {s:?}");
                assert!((e[0] - 0.9).hypot(e[1] - 0.9) < 0.06, "end {e:?}");
            }
        }
        // Random sign: both sides occur in roughly equal numbers (100 demos).
        assert!(both_sides[0] > 30 && both_sides[1] > 30, "{both_sides:?}");
    }

    #[test]
    fn fig4_demos_are_deterministic() {
        let a = fig4_demonstrations(&mut ChaCha8Rng::seed_from_u64(3), 5);
        let b = fig4_demonstrations(&mut ChaCha8Rng::seed_from_u64(3), 5);
        let c = fig4_demonstrations(&mut ChaCha8Rng::seed_from_u64(4), 5);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
