//! Tests of the parent module.

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn clip_fraction(set: &[(ParticleEnv, Vec<Vec<[f64; 2]>>)]) -> f64 {
    let (mut clipped, mut total) = (0usize, 0usize);
    for (env, demos) in set {
        for d in demos {
            total += 1;
            if min_signed_distance_points(env, d) < 0.0 {
                clipped += 1;
            }
        }
    }
    clipped as f64 / total as f64
}

const E: ParticleEnv = ParticleEnv::fixed(5.0, 5.0, 8.0, 2.0);

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// docs/tasks.md's definition transcribed case by case (independent of the
/// branch-free form in `signed_distance`).
fn reference_sd(e: &ParticleEnv, p: [f64; 2]) -> f64 {
    let (x, y) = (p[0], p[1]);
    let (x0, x1, ylo, yhi) = (e.xc - 1.0, e.xc + 1.0, e.yc - 1.0, e.yc + 1.0);
    let in_hole_y = y > ylo && y < yhi;
    if x <= x0 {
        if !in_hole_y {
            x0 - x
        } else {
            (x0 - x).hypot(y - ylo).min((x0 - x).hypot(yhi - y))
        }
    } else if x >= x1 {
        if !in_hole_y {
            x - x1
        } else {
            (x - x1).hypot(y - ylo).min((x - x1).hypot(yhi - y))
        }
    } else if y >= yhi {
        yhi - y
    } else if y <= ylo {
        y - ylo
    } else {
        (yhi - y).min(y - ylo)
    }
}

#[test]
fn signed_distance_hand_computed_values() {
    // Wall x in [4, 6], hole y in (4, 6).
    let cases: [([f64; 2], f64); 17] = [
        // left of the wall, outside the hole's y-range
        ([1.0, 8.0], 3.0),
        ([3.0, 0.0], 1.0),
        ([2.0, 6.0], 2.0),
        // left, level with the hole: nearer corner (4, 4) or (4, 6)
        ([1.0, 5.0], 10f64.sqrt()),
        ([3.5, 5.8], 0.29f64.sqrt()),
        // right of the wall
        ([9.0, 7.0], 3.0),
        ([7.0, 4.5], 1.25f64.sqrt()),
        ([6.0, 3.0], 0.0),
        // inside the wall's x-range, above / below the hole (negative)
        ([5.0, 8.0], -2.0),
        ([4.5, 6.5], -0.5),
        ([5.5, 1.0], -3.0),
        // in the hole (positive)
        ([5.0, 5.0], 1.0),
        ([4.2, 5.7], 0.3),
        ([5.9, 4.25], 0.25),
        // hole corners
        ([4.0, 6.0], 0.0),
        ([6.0, 4.0], 0.0),
        ([4.0, 5.0], 1.0),
    ];
    for (p, want) in cases {
        let got = E.signed_distance(p);
        assert!((got - want).abs() < 1e-12, "sd({p:?}) = {got}, want {want}");
        assert!(close(got, reference_sd(&E, p)));
    }
}

#[test]
fn signed_distance_matches_reference_on_random_points() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for _ in 0..200 {
        let env = ParticleEnv::sample(&mut rng);
        for _ in 0..100 {
            let p = [rng.random_range(-1.0..11.0), rng.random_range(-1.0..11.0)];
            let (a, b) = (env.signed_distance(p), reference_sd(&env, p));
            assert!(close(a, b), "{env:?} {p:?}: {a} vs {b}");
        }
    }
}

#[test]
fn signed_distance_continuity_and_the_documented_jump() {
    let eps = 1e-9;
    let sd = |x: f64, y: f64| E.signed_distance([x, y]);
    // Across the hole's edges y = 4 and y = 6, at every x (left, inside, right).
    for x in [1.0, 3.9, 4.0, 4.5, 5.0, 5.99, 6.0, 7.5] {
        for y in [4.0, 6.0] {
            assert!(
                (sd(x, y - eps) - sd(x, y + eps)).abs() < 1e-6,
                "x = {x}, y = {y}"
            );
        }
    }
    // Across the wall faces inside the hole: both formulas give the hole's margin.
    for y in [4.3, 5.0, 5.6] {
        let m = (y - 4.0f64).min(6.0 - y);
        for x in [4.0, 6.0] {
            assert!((sd(x - eps, y) - m).abs() < 1e-6);
            assert!((sd(x + eps, y) - m).abs() < 1e-6);
        }
    }
    // Approaching a wall face outside the hole from free space: sd -> 0, and
    // the face itself (x = xc - 1 belongs to "left") is 0.
    assert!(close(sd(4.0, 8.0), 0.0) && close(sd(6.0, 1.0), 0.0));
    assert!(sd(4.0 - eps, 8.0).abs() < 1e-6);
    // Just inside, the authors' definition jumps to the vertical depth.
    assert!((sd(4.0 + eps, 8.0) + 2.0).abs() < 1e-12);
    assert!((sd(6.0 - eps, 1.0) + 3.0).abs() < 1e-12);
}

#[test]
fn min_signed_distance_matches_pointwise_minimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for len in 1..14 {
        for _ in 0..50 {
            let env = ParticleEnv::sample(&mut rng);
            let xs: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..10.0)).collect();
            let ys: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..10.0)).collect();
            let want = xs
                .iter()
                .zip(&ys)
                .map(|(&x, &y)| reference_sd(&env, [x, y]))
                .fold(f64::INFINITY, f64::min);
            let got = min_signed_distance(&env, &xs, &ys);
            assert!((got - want).abs() < 1e-12, "len {len}: {got} vs {want}");
        }
    }
    // Hand-computed: a straight line y = 8 from x = 0 to 10 crosses the upper
    // box; the deepest sample is at depth 8 - 6 = 2.
    let xs: Vec<f64> = (0..=100).map(|i| i as f64 / 10.0).collect();
    let ys = vec![8.0; xs.len()];
    assert!(close(min_signed_distance(&E, &xs, &ys), -2.0));
    // Through the hole center on y = 5: the closest approach is 1 (in the hole).
    let ys = vec![5.0; xs.len()];
    assert!(close(min_signed_distance(&E, &xs, &ys), 1.0));
    assert_eq!(min_signed_distance(&E, &[], &[]), f64::INFINITY);
    assert!(min_signed_distance(&E, &[1.0, f64::NAN, 2.0], &[5.0; 3]).is_nan());
    assert!(min_signed_distance(&E, &[1.0; 5], &[5.0, 5.0, 5.0, 5.0, f64::INFINITY]).is_nan());
    assert!(close(
        min_signed_distance_points(&E, &[[1.0, 8.0], [5.0, 8.0]]),
        -2.0
    ));
}

#[test]
#[should_panic(expected = "same length")]
fn min_signed_distance_rejects_ragged_input() {
    min_signed_distance(&E, &[1.0, 2.0], &[1.0]);
}

#[test]
fn sample_respects_ranges() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let envs: Vec<ParticleEnv> = (0..10_000).map(|_| ParticleEnv::sample(&mut rng)).collect();
    for e in &envs {
        assert!((2.0..=8.0).contains(&e.xc), "{e:?}");
        assert!((1.0..=9.0).contains(&e.yc), "{e:?}");
        assert!(e.xg >= e.xc + 1.5 && e.xg <= 10.0, "{e:?}");
        assert!((0.0..=10.0).contains(&e.yg), "{e:?}");
    }
    let stat = |f: fn(&ParticleEnv) -> f64| {
        let v: Vec<f64> = envs.iter().map(f).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        (lo, mean, hi)
    };
    // Uniform: the extremes reach the bounds and the means are the midpoints.
    let (lo, mean, hi) = stat(|e| e.xc);
    assert!(
        lo < 2.01 && hi > 7.99 && (mean - 5.0).abs() < 0.05,
        "xc {lo} {mean} {hi}"
    );
    let (lo, mean, hi) = stat(|e| e.yc);
    assert!(
        lo < 1.01 && hi > 8.99 && (mean - 5.0).abs() < 0.07,
        "yc {lo} {mean} {hi}"
    );
    let (lo, mean, hi) = stat(|e| e.yg);
    assert!(
        lo < 0.01 && hi > 9.99 && (mean - 5.0).abs() < 0.09,
        "yg {lo} {mean} {hi}"
    );
    // xg is uniform on [xc + 1.5, 10] given xc: its relative position in
    // that interval is U(0, 1) (mean 0.5, standard error 0.003 here).
    let (lo, mean, hi) = stat(|e| (e.xg - e.xc - 1.5) / (8.5 - e.xc));
    assert!(
        lo < 0.001 && hi > 0.999 && (mean - 0.5).abs() < 0.015,
        "xg {lo} {mean} {hi}"
    );
    let (_, _, hi) = stat(|e| e.xg);
    assert!(hi > 9.99);
    let (lo, _, _) = stat(|e| e.xg - e.xc);
    assert!(lo < 1.51);
}

#[test]
fn from_slice_validates_and_round_trips() {
    let e = ParticleEnv::from_slice(&[3.0, 4.0, 7.0, 1.0]).unwrap();
    assert_eq!(e, ParticleEnv::fixed(3.0, 4.0, 7.0, 1.0));
    assert_eq!(e.to_vec(), vec![3.0, 4.0, 7.0, 1.0]);
    assert_eq!(e.goal(), [7.0, 1.0]);
    assert_eq!(e.hole_center(), [3.0, 4.0]);
    for bad in [
        &[1.0, 2.0, 3.0][..],
        &[1.0, 2.0, 3.0, 4.0, 5.0][..],
        &[][..],
    ] {
        let msg = ParticleEnv::from_slice(bad).unwrap_err().to_string();
        assert!(msg.starts_with("env:") && msg.contains("4 values"), "{msg}");
        assert!(msg.contains(&format!("got {}", bad.len())), "{msg}");
    }
    let msg = ParticleEnv::from_slice(&[1.0, f64::NAN, 3.0, 4.0])
        .unwrap_err()
        .to_string();
    assert!(msg.starts_with("env:") && msg.contains("index 1"), "{msg}");
    assert!(ParticleEnv::from_slice(&[1.0, 2.0, f64::INFINITY, 4.0]).is_err());
}

#[test]
fn wall_boxes_are_clipped_to_the_world() {
    assert_eq!(
        E.wall_boxes(),
        [[4.0, 0.0, 6.0, 4.0], [4.0, 6.0, 6.0, 10.0]]
    );
    let low = ParticleEnv::fixed(2.0, 1.0, 5.0, 5.0);
    assert_eq!(
        low.wall_boxes(),
        [[1.0, 0.0, 3.0, 0.0], [1.0, 2.0, 3.0, 10.0]]
    );
    let odd = ParticleEnv::fixed(9.5, 9.5, 10.0, 5.0);
    assert_eq!(
        odd.wall_boxes(),
        [[8.5, 0.0, 10.0, 8.5], [8.5, 10.0, 10.0, 10.0]]
    );
    // Points inside a box have negative signed distance, its center included.
    for b in E.wall_boxes() {
        let c = [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0];
        assert!(E.signed_distance(c) < 0.0);
    }
}

#[test]
fn particle_demos_clip_often_and_start_and_end_near_targets() {
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let set = particle_demonstrations(&mut rng, 30, 3);
        assert_eq!(set.len(), 30);
        for (env, demos) in &set {
            assert_eq!(demos.len(), 3);
            for d in demos {
                assert!((80..=300).contains(&d.len()));
                let s = d[0];
                let e = d[d.len() - 1];
                let g = env.goal();
                assert!(
                    (s[0] - START[0]).hypot(s[1] - START[1]) < 0.5,
                    "start {s:?}"
                );
                assert!(
                    (e[0] - g[0]).hypot(e[1] - g[1]) < 0.5,
                    "end {e:?} goal {g:?}"
                );
            }
        }
        let f = clip_fraction(&set);
        assert!(f >= 0.3, "seed {seed}: clip fraction {f}");
        // Imperfect, not hopeless: most demonstrations get through.
        assert!(f <= 0.65, "seed {seed}: clip fraction {f}");
    }
}

#[test]
fn particle_demos_are_deterministic() {
    let a = particle_demonstrations(&mut ChaCha8Rng::seed_from_u64(1), 4, 3);
    let b = particle_demonstrations(&mut ChaCha8Rng::seed_from_u64(1), 4, 3);
    assert_eq!(a, b);
    let c = particle_demonstrations(&mut ChaCha8Rng::seed_from_u64(2), 4, 3);
    assert_ne!(a[0].0, c[0].0);
}

#[test]
fn particle_task_keys_are_unchanged() {
    let v = serde_json::to_value(ParticleTask::default()).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "basis",
            "beta",
            "cov",
            "max_iterations",
            "min_clearance",
            "objective",
            "phase",
            "relevance_samples",
            "ridge",
            "samples",
            "sigma_rel2",
            "start",
            "steps",
            "tolerance",
            "width",
            "z_rel"
        ]
    );
    let back: ParticleTask = serde_json::from_value(v).unwrap();
    assert_eq!(back, ParticleTask::default());
    // The shared settings give the task's optimizer and shape.
    use crate::task::Task;
    let t = ParticleTask::default();
    let c = t.optim_config();
    assert_eq!(
        (c.beta, c.samples, c.max_iterations, c.relevance.sigma2),
        (20.0, 100, 200, 1e-5)
    );
    assert!(!c.trace_mean && !c.full_covariance);
    assert_eq!((t.shape().steps, t.shape().basis.n), (200, 10));
}
