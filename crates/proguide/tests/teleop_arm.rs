//! The teleoperated arm in a changing scene: real behaviour with numbers.

use proguide::error::Result;
use proguide::experiments::teleop::*;
use proguide::gaussian::{Covariance, Gaussian};
use proguide::promp::{default_dof_names, Demo, FitConfig, ProMp, WeightFitter};
use proguide::robot::Chain;

/// A hand-built guide distribution: a smooth path from the start around the
/// cylinder (0.13 m from its axis, the shorter side) to the target, with a
/// standard deviation of about 1 cm per weight.
fn hand_source(env: &[f64]) -> Result<ProMp> {
    let (p, g) = ([env[0], env[1]], [env[2], env[3]]);
    let wps = operator_waypoints(START, p, g, 0.13, None);
    let mut pts = vec![START];
    pts.extend(wps);
    // Piecewise-linear through the points, 100 steps, then the ProMP's fit smooths it.
    let mut lens = vec![0.0];
    for w in pts.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        lens.push(lens.last().unwrap() + l);
    }
    let total = *lens.last().unwrap();
    let traj: Vec<[f64; 2]> = (0..100)
        .map(|k| {
            let s = total * k as f64 / 99.0;
            let j = (1..lens.len()).find(|&j| lens[j] >= s).unwrap_or(lens.len() - 1);
            let u = ((s - lens[j - 1]) / (lens[j] - lens[j - 1]).max(1e-12)).clamp(0.0, 1.0);
            [
                pts[j - 1][0] + u * (pts[j][0] - pts[j - 1][0]),
                pts[j - 1][1] + u * (pts[j][1] - pts[j - 1][1]),
            ]
        })
        .collect();
    let cfg = FitConfig {
        basis: 10,
        steps: 100,
        ..FitConfig::default()
    };
    let fitter = WeightFitter::new(&cfg)?;
    let w = fitter.weights(&Demo::from_points2(&traj))?;
    let n = w.len();
    ProMp::new(
        fitter.basis().clone(),
        100,
        default_dof_names(2),
        Gaussian::new(w, Covariance::Diag(vec![1e-4; n]))?,
    )
}

#[test]
fn explore() {
    let mut s = TeleopSettings::default();
    s.trials = std::env::var("TRIALS").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let t0 = std::time::Instant::now();
    let out = run(&s, &hand_source, 0).unwrap();
    println!("{:#?}", out.summary.unguided);
    println!("{:#?}", out.summary.guided);
    println!("{:?} {:.1}s", out.summary.reinfer_ms, t0.elapsed().as_secs_f64());
    for (u, g) in out.unguided.iter().zip(&out.guided) {
        println!(
            "{:2} U coll {} {:?} done {:?} minc {:.3} | G coll {} done {:?} minc {:.3} | ch {} depth {:.3}",
            u.index, u.collided, u.first_collision, u.completion_time, u.min_clearance,
            g.collided, g.completion_time, g.min_clearance, u.changes.len(), u.cylinder_depth_error
        );
    }
    let _ = Chain::iiwa14();
}

#[test]
fn explore_one() {
    let Ok(i) = std::env::var("TRIAL").map(|v| v.parse::<usize>().unwrap()) else { return };
    let s = TeleopSettings::default();
    let chain = Chain::iiwa14();
    for guided in [false, true] {
        let t = simulate_trial(&s, &chain, &hand_source, 0, i, guided).unwrap();
        println!("guided {guided} init {:?} coll {:?} done {:?}", t.initial, t.first_collision, t.completion_time);
        for c in &t.changes { println!("  change {:?}", c); }
        for g in &t.guides { println!("  guide from {:.3} mean start {:?} mid {:?} end {:?}", g.from, g.mean[0], g.mean[50], g.mean[99]); }
        for sm in t.samples.iter().step_by(10) {
            println!("  t {:.2} dev {:.3?} tool {:.3?} int {:.3?} clr {:.3} f {:.2?}", sm.t, sm.device, sm.tool, sm.intended, sm.clearance, sm.guide_force);
        }
    }
}
