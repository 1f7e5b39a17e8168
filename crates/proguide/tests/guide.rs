//! The virtual guide's force law (`proguide::guide::force`).

use nalgebra::Vector3;
use proguide::guide::{Guide, GuideConfig, GuideInput};
use proguide::pose::{self, PoseFrame, Quat};
use proguide::{Covariance, Demo, FitConfig, Gaussian, ProMp};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

// Count allocations of the current thread (tests run on several threads).
struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

/// Demonstrations from a curve family `f(s, k)` (k = 0..m), resampled at n points.
fn demos(m: usize, n: usize, f: impl Fn(f64, usize) -> Vec<f64>) -> Vec<Demo> {
    (0..m)
        .map(|k| {
            let rows: Vec<Vec<f64>> = (0..n).map(|i| f(i as f64 / (n - 1) as f64, k)).collect();
            Demo::from_rows(&rows).unwrap()
        })
        .collect()
}

fn fit(d: &[Demo], basis: usize, steps: usize) -> ProMp {
    ProMp::fit(
        d,
        None,
        &FitConfig {
            basis,
            steps,
            ..FitConfig::default()
        },
    )
    .unwrap()
}

/// A curved 2-D ProMP: an arc, offsets in y of a few mm.
fn arc2() -> ProMp {
    let off = [-0.01, -0.004, 0.0, 0.006, 0.012];
    fit(
        &demos(5, 120, |s, k| {
            let a = 2.5 * s;
            vec![0.3 * a.cos() + off[k] * s, 0.3 * a.sin() + off[k]]
        }),
        10,
        100,
    )
}

/// A curved 3-D ProMP: a helix segment.
fn helix3() -> ProMp {
    let off = [-0.01, -0.003, 0.002, 0.011];
    let offz = [0.004, -0.008, 0.006, -0.002];
    fit(
        &demos(4, 150, |s, k| {
            let a = 3.0 * s;
            vec![
                0.2 * a.cos() + off[k],
                0.2 * a.sin() + offz[k] * s,
                0.3 * s + off[k] * offz[k] * 50.0,
            ]
        }),
        12,
        100,
    )
}

/// The exact mean (from the basis) and its phase derivative at `z`.
fn exact(p: &ProMp, z: f64) -> (Vec<f64>, Vec<f64>) {
    let n = p.basis().n();
    let a = p.basis().activations(z);
    let da = p.basis().derivatives(z);
    let w = &p.weights().mean;
    let m = (0..p.dofs())
        .map(|d| (0..n).map(|i| a[i] * w[d * n + i]).sum())
        .collect();
    let dm = (0..p.dofs())
        .map(|d| (0..n).map(|i| da[i] * w[d * n + i]).sum())
        .collect();
    (m, dm)
}

/// Trajectory covariance block of the positions (p x p) at phase z.
fn pos_cov(pr: &ProMp, z: f64, p: usize) -> Vec<f64> {
    let n = pr.basis().n();
    let w = pr.num_weights();
    let a = pr.basis().activations(z);
    let c = pr.weights().full_cov();
    let mut out = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..p {
            let mut s = 0.0;
            for u in 0..n {
                for v in 0..n {
                    s += a[u] * c[(i * n + u) * w + j * n + v] * a[v];
                }
            }
            out[i * p + j] = s;
        }
    }
    out
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn unclamped() -> GuideConfig {
    GuideConfig {
        k_min: 0.0,
        k_max: 1e12,
        f_max: 1e12,
        sigma_floor: 1e-12,
        ..GuideConfig::default()
    }
}

#[test]
fn force_is_zero_on_the_mean_at_every_phase() {
    for promp in [arc2(), helix3()] {
        let cfg = GuideConfig::default();
        let g = Guide::new(&promp, None, &cfg).unwrap();
        for i in 0..=997 {
            let z = i as f64 / 997.0; // mostly between grid nodes
            let (m, _) = exact(&promp, z);
            let inp = GuideInput::at(&m).unwrap().with_prev_phase(Some(z));
            let out = g.eval(&inp).unwrap();
            // k_max = 2000 N/m: 1e-5 N is a 5 nm offset from the curve.
            assert!(norm(out.force()) < 1e-5, "z = {z}: F = {:?}", out.force());
            assert!((out.phase - z).abs() < 1e-6, "z = {z}: phase {}", out.phase);
            assert!(out.distance < 1e-8);
            // At the grid nodes exactly (up to rounding).
            let zn = i as f64 / 1000.0;
            let (m, _) = exact(&promp, zn);
            let out = g
                .eval(&GuideInput::at(&m).unwrap().with_prev_phase(Some(zn)))
                .unwrap();
            assert!(norm(out.force()) < 1e-9, "node {zn}: {:?}", out.force());
        }
    }
}

#[test]
fn force_is_perpendicular_to_the_tangent() {
    for promp in [arc2(), helix3()] {
        let g = Guide::new(&promp, None, &GuideConfig::default()).unwrap();
        let p = g.positions();
        let mut k = 0;
        for i in 1..200 {
            let z = i as f64 / 200.0;
            let (m, dm) = exact(&promp, z);
            let t: Vec<f64> = dm.iter().map(|x| x / norm(&dm)).collect();
            // A displacement of ~5 mm in a pseudo-random direction.
            let dir: Vec<f64> = (0..p).map(|d| ((i * 7 + d * 13) as f64).sin()).collect();
            let x: Vec<f64> = (0..p).map(|d| m[d] + 0.005 * dir[d] / norm(&dir)).collect();
            let out = g
                .eval(&GuideInput::at(&x).unwrap().with_prev_phase(Some(z)))
                .unwrap();
            let f = out.force();
            let ot = &out.tangent[..p];
            assert!(
                dot(f, ot).abs() < 1e-9 * (1.0 + norm(f)),
                "F.t = {}",
                dot(f, ot)
            );
            // The guide's tangent is the mean's at the new phase.
            let (_, dm2) = exact(&promp, out.phase);
            let t2: Vec<f64> = dm2.iter().map(|x| x / norm(&dm2)).collect();
            assert!(norm(&(0..p).map(|d| ot[d] - t2[d]).collect::<Vec<_>>()) < 1e-6);
            // And the phase moved only a little.
            assert!((out.phase - z).abs() < 0.05);
            let _ = t;
            if norm(f) > 0.0 {
                k += 1;
            }
            // It pulls back: F . e < 0.
            let e: Vec<f64> = (0..p).map(|d| x[d] - out.mean[d]).collect();
            assert!(dot(f, &e) < 0.0);
        }
        assert!(k > 150);
    }
}

#[test]
fn stiffness_is_inversely_proportional_to_the_standard_deviation() {
    for promp in [arc2(), helix3()] {
        let c: Vec<f64> = promp.weights().full_cov().iter().map(|x| 4.0 * x).collect();
        let wide = promp
            .with_weights(Gaussian::new(promp.weights().mean.clone(), Covariance::Full(c)).unwrap())
            .unwrap();
        let cfg = unclamped();
        let g1 = Guide::new(&promp, None, &cfg).unwrap();
        let g4 = Guide::new(&wide, None, &cfg).unwrap();
        let p = g1.positions();
        for i in 1..50 {
            let z = i as f64 / 50.0;
            let (m, _) = exact(&promp, z);
            let x: Vec<f64> = (0..p).map(|d| m[d] + 0.003 * (d as f64 - 0.7)).collect();
            let inp = GuideInput::at(&x).unwrap().with_prev_phase(Some(z));
            let a = g1.eval(&inp).unwrap();
            let b = g4.eval(&inp).unwrap();
            assert_eq!(a.n_stiffness, p - 1);
            assert!((a.phase - b.phase).abs() < 1e-12);
            for k in 0..p - 1 {
                let r = b.stiffness[k] / a.stiffness[k];
                assert!((r - 0.5).abs() < 1e-9, "ratio {r}");
            }
            assert!((b.min_stiffness / a.min_stiffness - 0.5).abs() < 1e-9);
            for d in 0..p {
                assert!((b.force[d] - 0.5 * a.force[d]).abs() < 1e-9 * (1.0 + a.force[d].abs()));
            }
        }
    }
    // The value itself, in 2-D: k = k_ref sigma_ref / sigma with sigma the
    // standard deviation across the tangent, at a grid phase.
    let promp = arc2();
    let cfg = unclamped();
    let g = Guide::new(&promp, None, &cfg).unwrap();
    for &z in &[0.25, 0.5, 0.75] {
        let (m, dm) = exact(&promp, z);
        let out = g
            .eval(&GuideInput::at(&m).unwrap().with_prev_phase(Some(z)))
            .unwrap();
        let t = [dm[0] / norm(&dm), dm[1] / norm(&dm)];
        let nrm = [-t[1], t[0]];
        let s = pos_cov(&promp, z, 2);
        let var =
            nrm[0] * (s[0] * nrm[0] + s[1] * nrm[1]) + nrm[1] * (s[2] * nrm[0] + s[3] * nrm[1]);
        let k = cfg.k_ref * cfg.sigma_ref / var.sqrt();
        assert!(
            (out.stiffness[0] / k - 1.0).abs() < 1e-6,
            "{} vs {k}",
            out.stiffness[0]
        );
        // The stiffness matrix has K t = 0 and n^T K n = k.
        let km = out.stiffness_matrix;
        let kt = [
            km[0][0] * t[0] + km[0][1] * t[1],
            km[1][0] * t[0] + km[1][1] * t[1],
        ];
        assert!(norm(&kt) < 1e-6 * k);
    }
}

#[test]
fn stiffness_clamps_hold() {
    let promp = arc2();
    let cfg = GuideConfig {
        k_min: 100.0,
        k_max: 150.0,
        ..GuideConfig::default()
    };
    let g = Guide::new(&promp, None, &cfg).unwrap();
    for i in 0..=100 {
        let z = i as f64 / 100.0;
        let (m, _) = exact(&promp, z);
        let out = g
            .eval(
                &GuideInput::at(&[m[0] + 0.001, m[1]])
                    .unwrap()
                    .with_prev_phase(Some(z)),
            )
            .unwrap();
        assert!((100.0..=150.0).contains(&out.min_stiffness));
    }
}

#[test]
fn displacement_along_the_tangent_gets_no_force() {
    // Straight mean: exactly none.
    let off = [-0.01, 0.0, 0.01];
    let line = fit(
        // Through the origin with offsets that average to zero: the fitted
        // mean is `b g(z)` for one fitted scalar `g`, exactly straight.
        &demos(3, 80, |s, k| vec![0.5 * s, 0.25 * s + off[k], -0.1 * s]),
        10,
        100,
    );
    let g = Guide::new(&line, None, &GuideConfig::default()).unwrap();
    let t = Vector3::new(0.5, 0.25, -0.1).normalize();
    for i in 2..98 {
        let z = i as f64 / 100.0;
        let (m, _) = exact(&line, z);
        for &eps in &[-0.01, -0.001, 0.001, 0.01] {
            let x = [m[0] + eps * t.x, m[1] + eps * t.y, m[2] + eps * t.z];
            let out = g
                .eval(&GuideInput::at(&x).unwrap().with_prev_phase(Some(z)))
                .unwrap();
            assert!(
                norm(out.force()) < 1e-6,
                "z {z} eps {eps}: {:?}",
                out.force()
            );
            assert!(out.phase != z || eps == 0.0);
        }
    }
    // Curved mean: only a second-order residual (|F| << k eps).
    let promp = helix3();
    let g = Guide::new(&promp, None, &GuideConfig::default()).unwrap();
    for i in 5..95 {
        let z = i as f64 / 100.0;
        let (m, dm) = exact(&promp, z);
        let eps = 0.001;
        let x: Vec<f64> = (0..3).map(|d| m[d] + eps * dm[d] / norm(&dm)).collect();
        let out = g
            .eval(&GuideInput::at(&x).unwrap().with_prev_phase(Some(z)))
            .unwrap();
        assert!(norm(out.force()) < 0.02 * 2000.0 * eps, "{:?}", out.force());
    }
}

/// The nodal cubic `(t^2 - 1, t^3 - t)`, `t in [-1.5, 1.5]`: it crosses
/// itself at the origin at `t = -1` and `t = 1` (phases 1/6 and 5/6).
fn crossing() -> ProMp {
    let off = [-0.01, 0.0, 0.01];
    fit(
        &demos(3, 300, |s, k| {
            let t = -1.5 + 3.0 * s;
            vec![t * t - 1.0 + off[k], t * t * t - t - off[k]]
        }),
        20,
        200,
    )
}

#[test]
fn phase_follows_a_device_along_a_self_crossing_path() {
    // With and without re-acquisition: a device on the mean (here within
    // 0.01 of it) is never farther than the re-acquisition distance, so the
    // phase does not jump at the crossing either way.
    for reacquire in [0.0, 0.05] {
        follows_through_the_crossing(&GuideConfig {
            reacquire,
            ..GuideConfig::default()
        });
    }
}

fn follows_through_the_crossing(cfg: &GuideConfig) {
    let promp = crossing();
    let g = Guide::new(&promp, None, cfg).unwrap();
    // The crossing point is reached twice.
    let (a, _) = exact(&promp, 1.0 / 6.0);
    let (b, _) = exact(&promp, 5.0 / 6.0);
    assert!(norm(&[a[0] - b[0], a[1] - b[1]]) < 0.02, "{a:?} {b:?}");
    // Forward, back to the middle, forward to the end and back to the start,
    // with a small wobble across the path; 0.002 phase per sample.
    let mut plan = Vec::new();
    let legs: [(f64, f64); 4] = [(0.0, 1.0), (1.0, 0.5), (0.5, 1.0), (1.0, 0.0)];
    for (z0, z1) in legs {
        let n = (z1 - z0).abs() / 0.002;
        for i in 0..=n as usize {
            plan.push(z0 + (z1 - z0) * i as f64 / n);
        }
    }
    let mut prev = None;
    let mut worst: f64 = 0.0;
    for (i, &z) in plan.iter().enumerate() {
        let (m, dm) = exact(&promp, z);
        let nrm = [-dm[1] / norm(&dm), dm[0] / norm(&dm)];
        let wob = 0.01 * (i as f64 * 0.37).sin();
        let x = [m[0] + wob * nrm[0], m[1] + wob * nrm[1]];
        let out = g
            .eval(&GuideInput::at(&x).unwrap().with_prev_phase(prev))
            .unwrap();
        worst = worst.max((out.phase - z).abs());
        assert!(
            (out.phase - z).abs() < 0.01,
            "sample {i}: device at phase {z}, guide says {}",
            out.phase
        );
        prev = Some(out.phase);
    }
    assert!(worst < 0.01);
    // Without the window, a point at the crossing may go to either branch;
    // with it, the branch is the one the device is on.
    let (m, _) = exact(&promp, 5.0 / 6.0);
    let out = g
        .eval(&GuideInput::at(&m).unwrap().with_prev_phase(Some(0.16)))
        .unwrap();
    assert!((out.phase - 1.0 / 6.0).abs() < 0.02, "{}", out.phase);
    let out = g
        .eval(&GuideInput::at(&m).unwrap().with_prev_phase(Some(0.84)))
        .unwrap();
    assert!((out.phase - 5.0 / 6.0).abs() < 0.02, "{}", out.phase);
}

/// A device that cuts across the loop of the nodal cubic at its crossing
/// (from phase 1/6 straight on along the last branch, phases 5/6 to 1):
/// with re-acquisition the phase picks the mean up on the last branch and
/// follows the device to the end; without it the phase stays behind on the
/// loop, where the guide pulls the device back.
#[test]
fn reacquisition_picks_the_mean_up_after_a_cut_across_a_loop() {
    let promp = crossing();
    let mut device: Vec<f64> = (0..=83).map(|i| i as f64 * 0.002).collect(); // to phase 1/6
    device.extend((0..=83).map(|i| 5.0 / 6.0 + i as f64 * 0.002)); // the last branch
    let run = |reacquire: f64| -> Vec<(f64, f64, [f64; 2])> {
        let cfg = GuideConfig {
            reacquire,
            ..GuideConfig::default()
        };
        let g = Guide::new(&promp, None, &cfg).unwrap();
        let mut prev = None;
        device
            .iter()
            .map(|&z| {
                let (m, _) = exact(&promp, z);
                let out = g
                    .eval(&GuideInput::at(&m).unwrap().with_prev_phase(prev))
                    .unwrap();
                prev = Some(out.phase);
                (z, out.phase, [out.force[0], out.force[1]])
            })
            .collect()
    };
    let with = run(0.05);
    let (z_end, phase_end, f_end) = with[with.len() - 1];
    assert!(
        (phase_end - z_end).abs() < 0.01,
        "ends at phase {phase_end}"
    );
    assert!(
        norm(&f_end) < 1e-3,
        "force on the mean at the end: {f_end:?}"
    );
    // Once the device is 0.05 beyond the crossing, the phase is its own.
    for &(z, phase, _) in with.iter().filter(|r| r.0 > 5.0 / 6.0 + 0.05) {
        assert!((phase - z).abs() < 0.01, "device at {z}, phase {phase}");
    }
    let without = run(0.0);
    let (_, phase_end, f_end) = without[without.len() - 1];
    assert!(
        phase_end < 0.7,
        "without re-acquisition the phase is {phase_end}"
    );
    assert!(norm(&f_end) > 1.0, "and the guide pulls back: {f_end:?}");
}

#[test]
fn saturation_holds() {
    let promp = helix3();
    let cfg = GuideConfig::default();
    let g = Guide::new(&promp, None, &cfg).unwrap();
    for i in 0..50 {
        let z = i as f64 / 49.0;
        let (m, _) = exact(&promp, z);
        let x = [m[0] + 0.5, m[1] - 0.3, m[2] + 0.2];
        let out = g
            .eval(
                &GuideInput::at(&x)
                    .unwrap()
                    .with_prev_phase(Some(z))
                    .with_velocity([3.0, -1.0, 2.0]),
            )
            .unwrap();
        assert!(norm(out.force()) <= cfg.f_max * (1.0 + 1e-12));
        assert!(out.saturated);
        assert!((norm(out.force()) - cfg.f_max).abs() < 1e-9);
    }
}

#[test]
fn damping_acts_across_the_mean_only() {
    let promp = arc2();
    let cfg = GuideConfig::default();
    let g = Guide::new(&promp, None, &cfg).unwrap();
    let z = 0.4;
    let (m, dm) = exact(&promp, z);
    let t = [dm[0] / norm(&dm), dm[1] / norm(&dm)];
    let base = GuideInput::at(&m).unwrap().with_prev_phase(Some(z));
    let along = g
        .eval(&base.with_velocity([0.2 * t[0], 0.2 * t[1], 0.0]))
        .unwrap();
    assert!(norm(along.force()) < 1e-6, "{:?}", along.force());
    let across = g
        .eval(&base.with_velocity([-0.1 * t[1], 0.1 * t[0], 0.0]))
        .unwrap();
    let want = [cfg.damping * 0.1 * t[1], -cfg.damping * 0.1 * t[0]];
    assert!(norm(&[across.force[0] - want[0], across.force[1] - want[1]]) < 1e-6);
}

#[test]
fn non_finite_input_is_an_error_not_nan() {
    let g = Guide::new(&helix3(), None, &GuideConfig::default()).unwrap();
    let ok = GuideInput::at(&[0.1, 0.1, 0.1]).unwrap();
    assert!(g.eval(&ok).is_ok());
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut a = ok;
        a.position[1] = bad;
        assert!(g.eval(&a).is_err());
        assert!(g.eval(&ok.with_prev_phase(Some(bad))).is_err());
        assert!(g.eval(&ok.with_velocity([0.0, bad, 0.0])).is_err());
    }
    assert!(g.eval(&ok.with_prev_phase(Some(1.5))).is_err());
    assert!(g.eval(&ok.with_prev_phase(Some(-0.1))).is_err());
    assert!(GuideInput::at(&[1.0]).is_err());
    // A 2-D guide ignores z, even when it is not finite.
    let g2 = Guide::new(&arc2(), None, &GuideConfig::default()).unwrap();
    let mut a = GuideInput::at(&[0.1, 0.1]).unwrap();
    a.position[2] = f64::NAN;
    let out = g2.eval(&a).unwrap();
    assert!(out.force().iter().all(|f| f.is_finite()) && out.force().len() == 2);
    assert!(out.torque().is_empty());
}

#[test]
fn bad_guides_and_settings_are_errors() {
    let p1 = fit(&demos(2, 20, |s, k| vec![s + k as f64 * 0.01]), 5, 50);
    assert!(Guide::new(&p1, None, &GuideConfig::default()).is_err());
    let p4 = fit(&demos(2, 20, |s, k| vec![s, s, s, k as f64]), 5, 50);
    let e = Guide::new(&p4, None, &GuideConfig::default()).unwrap_err();
    assert!(e.to_string().contains("DoFs"), "{e}");
    let promp = arc2();
    for cfg in [
        GuideConfig {
            k_ref: -1.0,
            ..GuideConfig::default()
        },
        GuideConfig {
            sigma_ref: 0.0,
            ..GuideConfig::default()
        },
        GuideConfig {
            k_min: 10.0,
            k_max: 5.0,
            ..GuideConfig::default()
        },
        GuideConfig {
            window: 0.0,
            ..GuideConfig::default()
        },
        GuideConfig {
            window: 1.5,
            ..GuideConfig::default()
        },
        GuideConfig {
            f_max: f64::NAN,
            ..GuideConfig::default()
        },
        GuideConfig {
            grid: 1,
            ..GuideConfig::default()
        },
        GuideConfig {
            reacquire: -0.01,
            ..GuideConfig::default()
        },
    ] {
        assert!(Guide::new(&promp, None, &cfg).is_err(), "{cfg:?}");
    }
}

#[test]
fn a_mean_that_does_not_move_is_a_spring_in_every_direction() {
    let off = [-0.01, 0.0, 0.02];
    let still = fit(
        &demos(3, 20, |_, k| vec![0.5 + off[k], 0.5 - off[k] * 0.5]),
        5,
        50,
    );
    let g = Guide::new(&still, None, &GuideConfig::default()).unwrap();
    let out = g.eval(&GuideInput::at(&[0.52, 0.49]).unwrap()).unwrap();
    assert_eq!(out.n_stiffness, 2);
    assert!(out.force[0] < 0.0 && out.force[1] > 0.0);
    assert!(out.stiffness[0] <= out.stiffness[1]);
}

#[test]
fn eval_does_not_allocate() {
    let g = Guide::new(&helix3(), None, &GuideConfig::default()).unwrap();
    let g6 = pose_guide().1;
    let mut prev = None;
    let before = allocs();
    let mut acc = 0.0;
    for i in 0..1000 {
        let z = i as f64 / 999.0;
        let inp = GuideInput::at(&[0.2 * (3.0 * z).cos(), 0.2 * (3.0 * z).sin(), 0.3 * z])
            .unwrap()
            .with_prev_phase(prev)
            .with_velocity([0.01, 0.0, 0.0]);
        let out = g.eval(&inp).unwrap();
        prev = Some(out.phase);
        acc += out.force[0];
        let q = pose::exp(&Vector3::new(0.0, 0.0, 1.5 * z));
        let inp6 = GuideInput::at(&[z, 0.0, 0.0])
            .unwrap()
            .with_orientation([q.w, q.i, q.j, q.k]);
        acc += g6.eval(&inp6).unwrap().torque[2];
    }
    assert_eq!(allocs() - before, 0, "eval allocated");
    assert!(acc.is_finite());
}

/// A 6-D pose guide: moving along x while turning about z by up to 1.5 rad,
/// with spread in y and in the angle; reference orientation `q_ref`.
fn pose_guide() -> (ProMp, Guide, PoseFrame) {
    let q_ref = Quat::from_euler_angles(0.3, 0.2, -0.4);
    let frame = PoseFrame::new(q_ref);
    let off = [-0.01, -0.003, 0.004, 0.009];
    let d7 = demos(4, 100, |s, k| {
        let q = q_ref * pose::exp(&Vector3::new(0.0, 0.0, (1.5 + 5.0 * off[k]) * s));
        vec![s, off[k], 0.0, q.w, q.i, q.j, q.k]
    });
    let d6 = frame.demos_to_6d(&d7).unwrap();
    let promp = fit(&d6, 10, 100);
    let g = Guide::new(&promp, Some(frame), &GuideConfig::default()).unwrap();
    (promp, g, frame)
}

#[test]
fn pose_guide_torque_pulls_towards_the_mean_orientation() {
    let (promp, g, frame) = pose_guide();
    assert!(g.has_orientation());
    for i in 1..20 {
        let z = i as f64 / 20.0;
        let (m, _) = exact(&promp, z);
        let q_mu = frame.orientation(&Vector3::new(m[3], m[4], m[5]));
        let at = |q: Quat| {
            GuideInput::at(&m[..3])
                .unwrap()
                .with_prev_phase(Some(z))
                .with_orientation([q.w, q.i, q.j, q.k])
        };
        // On the mean: no force, no torque.
        let out = g.eval(&at(q_mu)).unwrap();
        assert!(
            norm(&out.torque) < 1e-6 && norm(out.force()) < 1e-5,
            "{out:?}"
        );
        assert!(out.angle < 1e-6);
        // The sign of the quaternion does not matter.
        let qf = Quat::new_unchecked(-q_mu.into_inner());
        assert!(norm(&g.eval(&at(qf)).unwrap().torque) < 1e-6);
        // Rotated by 0.05 rad about a world axis: the torque turns it back.
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            let qd = pose::exp(&(axis * 0.05)) * q_mu;
            let out = g.eval(&at(qd)).unwrap();
            let tq = Vector3::from(out.torque);
            assert!(tq.dot(&axis) < 0.0, "axis {axis:?}: torque {tq:?}");
            assert!((out.angle - 0.05).abs() < 1e-9);
            let k = out.rot_stiffness;
            assert!(k[0] <= k[1] && k[1] <= k[2]);
            assert!(tq.norm() <= k[2] * 0.05 * 1.0001 + 1e-12);
            assert!(tq.norm() >= k[0] * 0.05 * 0.9999 - 1e-12);
        }
    }
    // The orientation is required, and must be a quaternion.
    let inp = GuideInput::at(&[0.5, 0.0, 0.0]).unwrap();
    assert!(g.eval(&inp).is_err());
    assert!(g.eval(&inp.with_orientation([0.0; 4])).is_err());
    assert!(g
        .eval(&inp.with_orientation([1.0, f64::NAN, 0.0, 0.0]))
        .is_err());
    // The torque saturates.
    let q = pose::exp(&Vector3::new(2.0, 0.0, 0.0));
    let out = g.eval(&inp.with_orientation([q.w, q.i, q.j, q.k])).unwrap();
    assert!(norm(&out.torque) <= g.config().tau_max * (1.0 + 1e-12));
}

#[test]
fn rotational_stiffness_is_inversely_proportional_too() {
    let (promp, _, frame) = pose_guide();
    let c: Vec<f64> = promp.weights().full_cov().iter().map(|x| 4.0 * x).collect();
    let wide = promp
        .with_weights(Gaussian::new(promp.weights().mean.clone(), Covariance::Full(c)).unwrap())
        .unwrap();
    let cfg = GuideConfig {
        kr_min: 0.0,
        kr_max: 1e12,
        tau_max: 1e12,
        sigma_r_floor: 1e-12,
        ..unclamped()
    };
    let g1 = Guide::new(&promp, Some(frame), &cfg).unwrap();
    let g4 = Guide::new(&wide, Some(frame), &cfg).unwrap();
    let z = 0.5;
    let (m, _) = exact(&promp, z);
    // Turned about the mean's own (body) z axis, the direction of the spread.
    let q = frame.orientation(&Vector3::new(m[3], m[4], m[5]))
        * pose::exp(&Vector3::new(0.0, 0.0, 0.02));
    let inp = GuideInput::at(&m[..3])
        .unwrap()
        .with_prev_phase(Some(z))
        .with_orientation([q.w, q.i, q.j, q.k]);
    let a = g1.eval(&inp).unwrap();
    let b = g4.eval(&inp).unwrap();
    // The largest orientation spread (about z) is resolved; the other two
    // directions have (near) zero variance and hit the sigma floor in both.
    assert!((b.rot_stiffness[0] / a.rot_stiffness[0] - 0.5).abs() < 1e-6);
    assert!(
        (b.torque[2] / a.torque[2] - 0.5).abs() < 1e-3,
        "{:?} {:?}",
        a.torque,
        b.torque
    );
}

#[test]
fn end_capture_holds_the_end_of_a_mean_that_hooks_past_it() {
    // A 2-D mean from (0, 0) that overshoots to (1.05, 0) and hooks back
    // to end near (1.0, 0.04): a device at (0.97, 0.005), 4-5 cm from the
    // end, is closest to the outgoing stretch, where the guide would hold
    // it across the mean, short of the end.
    let d = demos(3, 200, |s, k| {
        let dy = 0.001 * k as f64;
        if s <= 0.8 {
            vec![1.05 * s / 0.8, dy]
        } else {
            let u = (s - 0.8) / 0.2;
            vec![1.05 - 0.05 * u, 0.04 * u + dy]
        }
    });
    let p = fit(&d, 12, 100);
    let end = p.mean_trajectory_at(1.0);
    let x = [0.97, 0.005];
    let r = (end[0] - x[0]).hypot(end[1] - x[1]);
    assert!(r > 0.03 && r < 0.05, "{r} {end:?}");
    let plain = Guide::new(&p, None, &GuideConfig::default()).unwrap();
    let zp = plain.closest_phase(&[x[0], x[1], 0.0], None);
    assert!(
        zp < 0.85,
        "without the capture the device sits at phase {zp}"
    );
    let cfg = GuideConfig {
        end_capture: 0.05,
        ..GuideConfig::default()
    };
    let g = Guide::new(&p, None, &cfg).unwrap();
    let out = g.eval(&GuideInput::at(&x).unwrap()).unwrap();
    assert_eq!(out.phase, 1.0);
    // The force pulls towards the end point's side of the final direction.
    let f = out.force();
    let to_end = [end[0] - x[0], end[1] - x[1]];
    assert!(dot(f, &to_end) > 0.0, "{f:?} {to_end:?}");
    // Farther than the capture distance nothing changes.
    let far = [end[0] - 0.2, end[1]];
    assert_eq!(
        g.closest_phase(&[far[0], far[1], 0.0], None),
        plain.closest_phase(&[far[0], far[1], 0.0], None)
    );
    // A negative distance is an error naming the field.
    let bad = GuideConfig {
        end_capture: -1.0,
        ..GuideConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("end_capture"));
}
