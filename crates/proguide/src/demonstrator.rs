//! A seeded simulated demonstrator that produces human-like, suboptimal 2-D
//! demonstrations (docs/tasks.md).
//!
//! There are no humans in the test loop, so the tasks use [`Demonstrator`]:
//! a smooth path through a few waypoints, each missed by a Gaussian offset,
//! traversed with a random time warp, with a little tremor and a random
//! number of samples.

use crate::error::{Error, Result};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Length (in samples) of the moving-average filter that turns white noise
/// into tremor.
pub const TREMOR_WINDOW: usize = 9;

/// A simulated human demonstrator for 2-D paths (docs/tasks.md).
///
/// # Model
/// [`Demonstrator::demonstrate`] draws, in this order from the RNG:
/// 1. the number of samples `n`, uniform in `[min_samples, max_samples]`;
/// 2. a Gaussian offset for every waypoint (x then y, waypoint by waypoint):
///    standard deviation `endpoint_sd` for the first and last waypoint (the
///    start and the goal), `waypoint_sd` for the interior ones (a human misses
///    the targets);
/// 3. the time-warp amplitude `a`, uniform in `[-1, 1]`;
/// 4. `2 (n + TREMOR_WINDOW - 1)` standard normal numbers for the tremor.
///
/// The path through the perturbed waypoints `p_0..p_K` is a chain of quintic
/// (minimum-jerk) Hermite segments on a global time `tau in [0, 1]`. Knot
/// `k` sits at a time proportional to the cumulative chord length, so the
/// speed is roughly uniform along the path. The velocity is zero at the
/// start and the goal (a human starts and ends at rest). At an interior knot
/// it is `via_speed` times the non-uniform Catmull-Rom tangent
/// `(p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1})`, and the acceleration at every
/// knot is zero. The curve is therefore C^2, and with two waypoints it is the
/// classic minimum-jerk straight line.
///
/// Sample `i` is taken at `tau = w(u_i)`, `u_i = i / (n - 1)`, with the
/// monotone time warp `w(u) = u + c a sin(pi u)`, `c = min(warp, 0.99/pi)`.
/// The warp fixes both ends, and `w' >= 1 - pi c > 0`, so it keeps the order
/// of the samples. The tremor is a moving average over [`TREMOR_WINDOW`]
/// samples of white noise, scaled so that each coordinate has standard
/// deviation `tremor_sd`. It is added to every sample, including the first
/// and the last.
///
/// The parameters are in the task's units. See [`Demonstrator::unit_square`]
/// and [`Demonstrator::particle`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Demonstrator {
    /// Standard deviation of the offset of each interior waypoint (per coordinate).
    pub waypoint_sd: f64,
    /// Standard deviation of the offset of the first and last waypoint (per coordinate).
    pub endpoint_sd: f64,
    /// Standard deviation of the tremor added to every sample (per coordinate).
    pub tremor_sd: f64,
    /// Time-warp strength `c` in `w(u) = u + c a sin(pi u)`; must be `< 1/pi`.
    pub warp: f64,
    /// Minimum number of samples per demonstration (`>= 2`).
    pub min_samples: usize,
    /// Maximum number of samples per demonstration (`>= min_samples`).
    pub max_samples: usize,
    /// Fraction of the Catmull-Rom tangent speed kept at interior waypoints,
    /// in `[0, 1]`: 1 is a plain Catmull-Rom spline, 0 stops at every waypoint
    /// (a chain of point-to-point minimum-jerk movements). A human slows down
    /// to thread a target. Missing in a file, it defaults to 1.
    #[serde(default = "default_via_speed")]
    pub via_speed: f64,
}

fn default_via_speed() -> f64 {
    1.0
}

impl Demonstrator {
    /// Parameters for the unit-square workspace of `fig4` (docs/tasks.md). The
    /// workspace is `1 x 1`: `waypoint_sd = 0.04` (4 % of the workspace),
    /// `endpoint_sd = 0.01`, `tremor_sd = 0.002`, `warp = 0.2`,
    /// `via_speed = 0.1`, and 80 to 300 samples.
    pub fn unit_square() -> Self {
        Demonstrator {
            waypoint_sd: 0.04,
            endpoint_sd: 0.01,
            tremor_sd: 0.002,
            warp: 0.2,
            min_samples: 80,
            max_samples: 300,
            via_speed: 0.1,
        }
    }

    /// Parameters for the `10 x 10` world of the particle task (docs/tasks.md):
    /// `waypoint_sd = 0.5` (5 % of the workspace, docs/tasks.md's upper end),
    /// `endpoint_sd = 0.1` (the start error is Rayleigh with mean 0.13 and
    /// exceeds 0.3 about 1 % of the time), `tremor_sd = 0.02`, `warp = 0.2`,
    /// `via_speed = 0.1`, and 80 to 300 samples.
    pub fn particle() -> Self {
        Demonstrator {
            waypoint_sd: 0.5,
            endpoint_sd: 0.1,
            tremor_sd: 0.02,
            warp: 0.2,
            min_samples: 80,
            max_samples: 300,
            via_speed: 0.1,
        }
    }

    /// Check the parameters: standard deviations finite and `>= 0`,
    /// `0 <= via_speed <= 1`, `0 <= warp < 1/pi`, `2 <= min_samples <= max_samples`.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("demonstrator.waypoint_sd", self.waypoint_sd),
            ("demonstrator.endpoint_sd", self.endpoint_sd),
            ("demonstrator.tremor_sd", self.tremor_sd),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a finite number >= 0, got {v}"),
                ));
            }
        }
        if !(self.via_speed.is_finite() && (0.0..=1.0).contains(&self.via_speed)) {
            return Err(Error::invalid(
                "demonstrator.via_speed",
                format!("must be in [0, 1], got {}", self.via_speed),
            ));
        }
        if !(self.warp.is_finite() && self.warp >= 0.0 && self.warp < 1.0 / PI) {
            return Err(Error::invalid(
                "demonstrator.warp",
                format!(
                    "must be in [0, 1/pi) to keep the time warp monotone, got {}",
                    self.warp
                ),
            ));
        }
        if self.min_samples < 2 || self.min_samples > self.max_samples {
            return Err(Error::invalid(
                "demonstrator.min_samples",
                format!(
                    "need 2 <= min_samples <= max_samples, got {} and {}",
                    self.min_samples, self.max_samples
                ),
            ));
        }
        Ok(())
    }

    /// One demonstration: a smooth path through `waypoints` (the first is the
    /// start, the last the goal, at least 2 points). Each waypoint gets a
    /// Gaussian offset (the endpoints with `endpoint_sd`, the interior ones
    /// with `waypoint_sd`). The path is traversed with a random monotone time
    /// warp, gets a small tremor, and has a random number of samples in
    /// `[min_samples, max_samples]`. See the type's documentation for the
    /// exact model and the order in which random numbers are drawn.
    ///
    /// Deterministic given the RNG state.
    ///
    /// # Panics
    /// If fewer than 2 waypoints are given, a waypoint is not finite, or the
    /// parameters fail [`Demonstrator::validate`] (programmer errors;
    /// validate user-provided parameters first).
    #[track_caller]
    pub fn demonstrate<R: Rng + ?Sized>(
        &self,
        waypoints: &[[f64; 2]],
        rng: &mut R,
    ) -> Vec<[f64; 2]> {
        if let Err(e) = self.validate() {
            panic!("invalid demonstrator: {e}");
        }
        assert!(
            waypoints.len() >= 2,
            "Demonstrator::demonstrate needs at least 2 waypoints, got {}",
            waypoints.len()
        );
        assert!(
            waypoints.iter().flatten().all(|v| v.is_finite()),
            "Demonstrator::demonstrate: waypoints must be finite"
        );
        let n = rng.random_range(self.min_samples..=self.max_samples);

        // 1. Perturbed waypoints.
        let last = waypoints.len() - 1;
        let pts: Vec<[f64; 2]> = waypoints
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let sd = if k == 0 || k == last {
                    self.endpoint_sd
                } else {
                    self.waypoint_sd
                };
                let ox: f64 = rng.sample(StandardNormal);
                let oy: f64 = rng.sample(StandardNormal);
                [w[0] + sd * ox, w[1] + sd * oy]
            })
            .collect();

        // 2. Knot times proportional to the cumulative chord length.
        let chords: Vec<f64> = pts
            .windows(2)
            .map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]).max(1e-9))
            .collect();
        let total: f64 = chords.iter().sum();
        let mut knots = Vec::with_capacity(pts.len());
        knots.push(0.0);
        let mut acc = 0.0;
        for c in &chords {
            acc += c / total;
            knots.push(acc);
        }
        knots[last] = 1.0;

        // 3. Knot velocities: zero at the ends, Catmull-Rom inside.
        let mut vel = vec![[0.0; 2]; pts.len()];
        for k in 1..last {
            let dt = knots[k + 1] - knots[k - 1];
            for d in 0..2 {
                vel[k][d] = self.via_speed * (pts[k + 1][d] - pts[k - 1][d]) / dt;
            }
        }

        // 4. Time warp.
        let a: f64 = rng.random_range(-1.0..=1.0);
        let c = self.warp.min(0.99 / PI);

        // 5. Tremor: moving average of white noise, per coordinate.
        let m = TREMOR_WINDOW;
        let scale = self.tremor_sd * (m as f64).sqrt() / m as f64;
        let mut tremor = [vec![0.0; n], vec![0.0; n]];
        for tr in tremor.iter_mut() {
            let white: Vec<f64> = (0..n + m - 1)
                .map(|_| rng.sample::<f64, _>(StandardNormal))
                .collect();
            let mut sum: f64 = white[..m].iter().sum();
            for i in 0..n {
                if i > 0 {
                    sum += white[i + m - 1] - white[i - 1];
                }
                tr[i] = scale * sum;
            }
        }

        // 6. Sample the curve.
        let mut seg = 0;
        (0..n)
            .map(|i| {
                let u = i as f64 / (n - 1) as f64;
                let tau = (u + c * a * (PI * u).sin()).clamp(0.0, 1.0);
                while seg + 1 < last && tau > knots[seg + 1] {
                    seg += 1;
                }
                let h = knots[seg + 1] - knots[seg];
                let s = ((tau - knots[seg]) / h).clamp(0.0, 1.0);
                let (s2, s3) = (s * s, s * s * s);
                let (s4, s5) = (s3 * s, s3 * s2);
                let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
                let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
                let h3 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
                let h4 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
                let mut p = [0.0; 2];
                for (d, pd) in p.iter_mut().enumerate() {
                    *pd = h0 * pts[seg][d]
                        + h1 * h * vel[seg][d]
                        + h3 * h * vel[seg + 1][d]
                        + h4 * pts[seg + 1][d]
                        + tremor[d][i];
                }
                p
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn quiet() -> Demonstrator {
        Demonstrator {
            waypoint_sd: 0.0,
            endpoint_sd: 0.0,
            tremor_sd: 0.0,
            warp: 0.0,
            min_samples: 101,
            max_samples: 101,
            via_speed: 1.0,
        }
    }

    #[test]
    fn noise_free_two_waypoints_is_minimum_jerk_line() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let d = quiet().demonstrate(&[[0.0, 0.0], [2.0, 1.0]], &mut rng);
        assert_eq!(d.len(), 101);
        for (i, p) in d.iter().enumerate() {
            let s: f64 = i as f64 / 100.0;
            let mj = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
            assert!((p[0] - 2.0 * mj).abs() < 1e-12, "x at {i}: {}", p[0]);
            assert!((p[1] - mj).abs() < 1e-12, "y at {i}: {}", p[1]);
        }
    }

    #[test]
    fn noise_free_path_passes_through_waypoints_smoothly() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut q = quiet();
        // 3 waypoints with chords 1 and 1: the middle knot is at tau = 0.5,
        // i.e. sample 1000 of 2001.
        q.min_samples = 2001;
        q.max_samples = 2001;
        let wp = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let d = q.demonstrate(&wp, &mut rng);
        assert_eq!(d[0], [0.0, 0.0]);
        assert!((d[1000][0] - 1.0).abs() < 1e-12 && d[1000][1].abs() < 1e-12);
        assert!((d[2000][0] - 1.0).abs() < 1e-12 && (d[2000][1] - 1.0).abs() < 1e-12);
        // Catmull-Rom tangent at the middle knot: (p2 - p0) / (t2 - t0) = (1, 1).
        let h = 1.0 / 2000.0;
        let v = [
            (d[1001][0] - d[999][0]) / (2.0 * h),
            (d[1001][1] - d[999][1]) / (2.0 * h),
        ];
        assert!(
            (v[0] - 1.0).abs() < 1e-4 && (v[1] - 1.0).abs() < 1e-4,
            "{v:?}"
        );
        // C^2: the acceleration is continuous through the knot (zero there),
        // while it is large inside the segments.
        let acc = |i: usize, k: usize| (d[i + 1][k] - 2.0 * d[i][k] + d[i - 1][k]) / (h * h);
        for k in 0..2 {
            for i in 999..=1001 {
                assert!(acc(i, k).abs() < 0.5, "acc({i}, {k}) = {}", acc(i, k));
            }
        }
        // (19.1 measured; a C^1 Catmull-Rom cubic would jump by O(10) at the knot.)
        assert!(acc(250, 0).abs() > 5.0, "{}", acc(250, 0));
        // Zero velocity at the ends.
        assert!((d[1][0] - d[0][0]).abs() < 1e-8);
    }

    #[test]
    fn deterministic_and_sample_count_in_range() {
        let demo = Demonstrator::particle();
        let wp = [[0.5, 5.0], [5.0, 5.0], [9.0, 2.0]];
        let a = demo.demonstrate(&wp, &mut ChaCha8Rng::seed_from_u64(7));
        let b = demo.demonstrate(&wp, &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(a, b);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut lens = Vec::new();
        for _ in 0..200 {
            let d = demo.demonstrate(&wp, &mut rng);
            assert!((80..=300).contains(&d.len()));
            lens.push(d.len());
        }
        let (lo, hi) = (*lens.iter().min().unwrap(), *lens.iter().max().unwrap());
        assert!(lo < 100 && hi > 280, "sample counts span only {lo}..{hi}");
    }

    #[test]
    fn time_warp_stays_monotone() {
        // Along a straight line the x coordinate must be non-decreasing
        // for any warp amplitude (no tremor).
        let mut q = quiet();
        q.warp = 0.99 / PI;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut max_shift: f64 = 0.0;
        for _ in 0..50 {
            let d = q.demonstrate(&[[0.0, 0.0], [1.0, 0.0]], &mut rng);
            for w in d.windows(2) {
                assert!(w[1][0] >= w[0][0] - 1e-15);
            }
            // The midpoint moves away from the unwarped 0.5 for most amplitudes.
            max_shift = max_shift.max((d[50][0] - 0.5).abs());
        }
        assert!(max_shift > 0.2, "warp has no visible effect: {max_shift}");
    }

    #[test]
    fn noise_statistics_match_parameters() {
        // Endpoint offsets: the first sample minus tremor has sd endpoint_sd.
        let demo = Demonstrator {
            tremor_sd: 0.0,
            ..Demonstrator::particle()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let wp = [[0.0, 0.0], [5.0, 5.0], [10.0, 0.0]];
        let k = 4000;
        let mut s2 = 0.0;
        for _ in 0..k {
            let d = demo.demonstrate(&wp, &mut rng);
            s2 += d[0][0] * d[0][0] + d[0][1] * d[0][1];
        }
        let sd = (s2 / (2 * k) as f64).sqrt();
        assert!((sd - 0.1).abs() < 0.005, "endpoint sd {sd}");

        // Tremor: straight noise-free line plus tremor; residual sd = tremor_sd.
        let demo = Demonstrator {
            waypoint_sd: 0.0,
            endpoint_sd: 0.0,
            tremor_sd: 0.02,
            warp: 0.0,
            min_samples: 300,
            max_samples: 300,
            via_speed: 1.0,
        };
        let mut s2 = 0.0;
        let mut cnt = 0;
        let mut lag1 = 0.0;
        for _ in 0..200 {
            let d = demo.demonstrate(&[[0.0, 0.0], [10.0, 0.0]], &mut rng);
            for i in 0..d.len() {
                s2 += d[i][1] * d[i][1];
                cnt += 1;
                if i > 0 {
                    lag1 += d[i][1] * d[i - 1][1];
                }
            }
        }
        let sd = (s2 / cnt as f64).sqrt();
        assert!((sd - 0.02).abs() < 0.001, "tremor sd {sd}");
        // Low-pass: a moving average over 9 samples has lag-1 correlation 8/9.
        let rho = lag1 / s2;
        assert!(
            (rho - 8.0 / 9.0).abs() < 0.02,
            "tremor lag-1 correlation {rho}"
        );
    }

    #[test]
    fn validate_rejects_bad_parameters() {
        assert!(Demonstrator::unit_square().validate().is_ok());
        assert!(Demonstrator::particle().validate().is_ok());
        let bad = [
            Demonstrator {
                waypoint_sd: -1.0,
                ..Demonstrator::particle()
            },
            Demonstrator {
                tremor_sd: f64::NAN,
                ..Demonstrator::particle()
            },
            Demonstrator {
                warp: 0.5,
                ..Demonstrator::particle()
            },
            Demonstrator {
                min_samples: 1,
                ..Demonstrator::particle()
            },
            Demonstrator {
                min_samples: 301,
                ..Demonstrator::particle()
            },
            Demonstrator {
                via_speed: 1.5,
                ..Demonstrator::particle()
            },
        ];
        let fields = [
            "waypoint_sd",
            "tremor_sd",
            "warp",
            "min_samples",
            "min_samples",
            "via_speed",
        ];
        for (d, f) in bad.iter().zip(fields) {
            let e = d.validate().unwrap_err().to_string();
            assert!(e.contains(f), "{e}");
        }
    }

    #[test]
    #[should_panic(expected = "at least 2 waypoints")]
    fn one_waypoint_panics() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        Demonstrator::particle().demonstrate(&[[0.0, 0.0]], &mut rng);
    }
}
