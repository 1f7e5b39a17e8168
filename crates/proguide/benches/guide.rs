//! Virtual guide benchmarks: one [`Guide::eval`] call (target <= 5 µs, no
//! allocation) for 2-D, 3-D and 6-D pose guides, a device moving along the
//! mean with the previous phase fed back, and the guide's construction.
//!
//! `cargo bench -p proguide --bench guide`

use nalgebra::Vector3;
use proguide::guide::{Guide, GuideConfig, GuideInput};
use proguide::pose::{self, PoseFrame};
use proguide::{Demo, FitConfig, ProMp};

fn main() {
    divan::main();
}

/// A ProMP of `dofs` (2, 3 or 6) DoFs: 5 demonstrations of a curved reach
/// (a turn about z for the orientation), `T = 100`, `N = 10`.
fn promp(dofs: usize) -> (ProMp, PoseFrame) {
    let frame = PoseFrame::new(nalgebra::UnitQuaternion::from_euler_angles(0.2, 0.1, 0.3));
    let demos: Vec<Demo> = (0..5)
        .map(|k| {
            let o = 0.01 * (k as f64 - 2.0);
            let rows: Vec<Vec<f64>> = (0..150)
                .map(|i| {
                    let s = i as f64 / 149.0;
                    let a = 2.5 * s;
                    let p = [0.3 * a.cos() + o * s, 0.3 * a.sin() + o, 0.2 * s - o];
                    match dofs {
                        2 => p[..2].to_vec(),
                        3 => p.to_vec(),
                        _ => {
                            let q =
                                frame.q_ref * pose::exp(&Vector3::new(o, -o, (1.5 + 3.0 * o) * s));
                            let r = frame.rotvec(&q);
                            vec![p[0], p[1], p[2], r.x, r.y, r.z]
                        }
                    }
                })
                .collect();
            Demo::from_rows(&rows).unwrap()
        })
        .collect();
    (
        ProMp::fit(&demos, None, &FitConfig::default()).unwrap(),
        frame,
    )
}

/// Device samples along the mean with a 5 mm wobble; 1000 per sweep.
fn samples(g: &Guide) -> Vec<GuideInput> {
    (0..1000)
        .map(|i| {
            let z = i as f64 / 999.0;
            let m = g.mean_position(z);
            let w = 0.005 * (i as f64 * 0.37).sin();
            let mut inp = GuideInput::at(&[m[0] + w, m[1] - w, m[2] + w]).unwrap();
            if g.has_orientation() {
                let q = g.mean_orientation(z) * pose::exp(&Vector3::new(w, 0.0, -w));
                inp = inp.with_orientation([q.w, q.i, q.j, q.k]);
            }
            inp.with_velocity([0.01, -0.02, 0.0])
        })
        .collect()
}

/// One eval with the previous phase fed back (the 1 kHz loop).
#[divan::bench(args = [2, 3, 6])]
fn eval_tracking(bencher: divan::Bencher, dofs: usize) {
    let (p, frame) = promp(dofs);
    let g = Guide::new(&p, Some(frame), &GuideConfig::default()).unwrap();
    let xs = samples(&g);
    let mut i = 0usize;
    let mut prev = None;
    bencher.bench_local(|| {
        let mut inp = xs[i % xs.len()];
        inp.prev_phase = prev;
        let out = g.eval(divan::black_box(&inp)).unwrap();
        prev = if i % xs.len() == xs.len() - 1 {
            None
        } else {
            Some(out.phase)
        };
        i += 1;
        out
    });
}

/// One eval without a previous phase (whole-curve search, first contact).
#[divan::bench(args = [3, 6])]
fn eval_global(bencher: divan::Bencher, dofs: usize) {
    let (p, frame) = promp(dofs);
    let g = Guide::new(&p, Some(frame), &GuideConfig::default()).unwrap();
    let xs = samples(&g);
    let mut i = 0usize;
    bencher.bench_local(|| {
        let out = g.eval(divan::black_box(&xs[i % xs.len()])).unwrap();
        i += 1;
        out
    });
}

/// Building a guide (grid of 1001 phases).
#[divan::bench(args = [2, 6])]
fn construct(bencher: divan::Bencher, dofs: usize) {
    let (p, frame) = promp(dofs);
    bencher.bench_local(|| Guide::new(&p, Some(frame), &GuideConfig::default()).unwrap());
}

/// Two 2-D modes: the test ProMP and a copy whose y weights are 0.1 higher.
fn two_modes() -> (ProMp, Vec<proguide::guide::ModeCandidate>) {
    use proguide::guide::ModeCandidate;
    use proguide::mapping::Mode;
    let (p, _) = promp(2);
    let mut g = p.weights().clone();
    for (k, w) in g.mean.iter_mut().enumerate() {
        if k >= p.basis().n() {
            *w += 0.1;
        }
    }
    let q = p.with_weights(g).unwrap();
    let cand = |mode, name: &str, promp| ModeCandidate {
        mode: Mode(mode),
        name: name.into(),
        promp,
        solved: true,
    };
    let cands = vec![cand(0, "a", p.clone()), cand(1, "b", q)];
    (p, cands)
}

/// One eval of the acting guide plus the mode tracker's bookkeeping (two
/// modes; a position recorded and the modes' likelihoods updated every 10
/// calls, [`proguide::guide::ModeSelect`]): the 1 kHz loop of a served
/// multimodal mapping. Target: at most 5 µs.
#[divan::bench]
fn eval_with_mode_tracking(bencher: divan::Bencher) {
    use proguide::guide::{ModeSelect, ModeTracker};
    let (p, cands) = two_modes();
    let cfg = GuideConfig::default();
    let mut t = ModeTracker::new(cands, None, &cfg, ModeSelect::default(), []).unwrap();
    let g = Guide::new(&p, None, &cfg).unwrap();
    let xs = samples(&g);
    let mut i = 0usize;
    let mut prev = None;
    bencher.bench_local(|| {
        let mut inp = xs[i % xs.len()];
        inp.prev_phase = prev;
        let out = g.eval(divan::black_box(&inp)).unwrap();
        let _ = t.observe(&inp.position);
        prev = if i % xs.len() == xs.len() - 1 {
            None
        } else {
            Some(out.phase)
        };
        i += 1;
        out
    });
}

/// A mode taking over by the clear-ahead rule ([`ModeTracker::join`]): two
/// 2-D modes, a keep-out that no join clears (the worst case: every mode
/// at its closest and 8 later phases, then the guide of the best). Runs
/// when a mode takes over, off the 1 kHz loop.
///
/// [`ModeTracker::join`]: proguide::guide::ModeTracker::join
#[divan::bench]
fn join_two_modes_none_clear(bencher: divan::Bencher) {
    use proguide::guide::{JoinSettings, Keepout, ModeSelect, ModeTracker};
    let (p, cands) = two_modes();
    let cfg = GuideConfig::default();
    let t = ModeTracker::new(cands, None, &cfg, ModeSelect::default(), []).unwrap();
    let g = Guide::new(&p, None, &cfg).unwrap();
    let end = g.mean_position(1.0);
    let join = JoinSettings {
        keepouts: vec![Keepout {
            dofs: [0, 1],
            point: [end[0], end[1]],
            clearance: 1e3,
        }],
        ..JoinSettings::default()
    };
    let x = g.mean_position(0.3);
    bencher.bench_local(|| {
        let mut t = t.clone();
        t.join(divan::black_box(&x), None, &join, None, &cfg)
            .unwrap()
            .margin
    });
}
