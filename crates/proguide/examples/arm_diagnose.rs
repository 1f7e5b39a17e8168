//! Why the arm's held-out success stops near 0.85 (docs/arm.md, "What
//! falls short, and why"). Two measurements:
//!
//! - `MODE` = `paper` (default), `d2`, `w=X` or `order`: builds the initial
//!   dataset and mapping of `reproduce arm`, takes every 7th grid
//!   environment whose cylinder lies within 0.06 m of the straight segment
//!   from the start to the target, runs PRO from the GP's inference there
//!   and prints the mean path's distance to the cylinder's axis before and
//!   after, the inferred standard deviations, the iterations and the
//!   success test. `paper` uses the paper's objectives; `d2` keeps the
//!   direct-path term `d` only in `o2`; `w=X` weights `d` by `X` in all
//!   three; `order` runs the objectives as `o1, o3, o2`.
//! - `MODE` = `ceiling`: stores the noise-free demonstrator's path (around
//!   the cylinder on the shorter side) for every grid environment and
//!   evaluates the held-out set of `reproduce arm` for several kernel
//!   widths, first with `e = (x_p, y_p, x_g, y_g)` and then with a fifth
//!   input, `tanh(side / 0.01)` of the cylinder's signed distance from the
//!   line: what a GP over this grid can reach with perfect entries.
//!
//! ```text
//! cargo run --release -p proguide --example arm_diagnose [SEED] [COUNT] [MODE]
//! ```
use proguide::gaussian::{Covariance, Gaussian};
use proguide::mapping::{GpConfig, Mapping};
use proguide::optimizer::{optimize, Algo, NoObserver};
use proguide::promp::trajectory_from_design;
use proguide::selfimprove::Task;
use proguide::tasks::arm::{arm_initial_dataset, ArmEnv, ArmSettings, ArmTask, START};
use proguide::TrajectoryCost;

fn segment_distance(e: &ArmEnv) -> f64 {
    let (s, g, p) = (START, e.goal, e.obstacle);
    let d = [g[0] - s[0], g[1] - s[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let u = (((p[0] - s[0]) * d[0] + (p[1] - s[1]) * d[1]) / l2).clamp(0.0, 1.0);
    (s[0] + u * d[0] - p[0]).hypot(s[1] + u * d[1] - p[1])
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let count: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20);
    let variant = args.next().unwrap_or_else(|| "paper".into());
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    if let Some(a) = variant.strip_prefix("side=") {
        side_loop(task, seed, a.parse().unwrap(), (count > 0).then_some(count));
        return;
    }
    if variant == "ceiling" {
        ceiling(&task, 0.0);
        ceiling(&task, 1.0);
        return;
    }
    let fit = task.settings.fit_config();
    let (envs, means, vars, _, _) = arm_initial_dataset(seed, &fit).unwrap();
    let gp = GpConfig {
        alpha: 1.0,
        ..Default::default()
    };
    let map = Mapping::fit(gp, envs.clone(), means, vars).unwrap();
    let shape = task.shape();
    let design = shape.basis.design(shape.steps);
    let path = |w: &[f64]| trajectory_from_design(&design, shape.steps, shape.basis.n(), 2, w);
    let axis = |e: &ArmEnv, w: &[f64]| {
        path(w)
            .chunks_exact(2)
            .map(|p| (p[0] - e.obstacle[0]).hypot(p[1] - e.obstacle[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let optim = task.optim_config();
    let mut solved = 0;
    let mut shown = 0;
    for (j, e) in envs.iter().enumerate().skip(20).step_by(7) {
        let env = ArmEnv::from_slice(e).unwrap();
        if segment_distance(&env) > 0.06 {
            continue;
        }
        let inf = map.infer_stored(j).unwrap();
        let sd_max = inf.var.iter().cloned().fold(0.0, f64::max).sqrt();
        let sd_min = inf.var.iter().cloned().fold(f64::INFINITY, f64::min).sqrt();
        let cost = TrajectoryCost::new(&shape.basis, shape.steps, 2, {
            let mut o = ArmTask::objectives_of(&env);
            match variant.as_str() {
                "d2" => {
                    o[0].add.clear();
                    o[2].add.clear();
                }
                w if w.starts_with("w=") => {
                    let w: f64 = w[2..].parse().unwrap();
                    o.iter_mut().for_each(|x| x.add[0].weight = w)
                }
                "order" => o.swap(1, 2),
                _ => {}
            }
            o
        })
        .unwrap();
        let start = Gaussian::new(inf.mean.clone(), Covariance::Diag(inf.var.clone())).unwrap();
        let mut rng = proguide::rng::stream(seed, "diag", j as u64);
        let res = optimize(&cost, &start, Algo::Pro, &optim, &mut rng, &mut NoObserver).unwrap();
        let m = task.metrics(e, &path(&res.distribution.mean));
        let ok = task.solved(&m);
        solved += ok as usize;
        let sd_end = res
            .distribution
            .variances()
            .iter()
            .cloned()
            .fold(0.0, f64::max)
            .sqrt();
        println!(
            "env {j} {:?} seg {:.3}: axis {:.3} -> {:.3}, sd {:.4}..{:.4} -> max {:.5}, it {} {:?} solved {ok}",
            e.iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
            segment_distance(&env),
            axis(&env, &inf.mean),
            axis(&env, &res.distribution.mean),
            sd_min,
            sd_max,
            sd_end,
            res.iterations,
            res.stopped,
        );
        if shown == 0 {
            let sd: Vec<String> = inf.var.iter().map(|v| format!("{:.4}", v.sqrt())).collect();
            println!("  inferred sd per weight (x then y): {}", sd.join(" "));
        }
        shown += 1;
        if shown == count {
            break;
        }
    }
    println!("solved {solved} of {shown}");
}

/// The GP's ceiling: every grid environment stored with the noise-free
/// demonstrator's path (around the cylinder on the shorter side), the
/// held-out set inferred for several kernel widths.
fn ceiling(task: &ArmTask, side_scale: f64) {
    use proguide::tasks::arm::{arm_demonstrator, demo_waypoints, prior_grid};
    let fit = task.settings.fit_config();
    let fitter = proguide::promp::WeightFitter::new(&fit).unwrap();
    let demo = proguide::demonstrator::Demonstrator {
        waypoint_sd: 0.0,
        endpoint_sd: 0.0,
        tremor_sd: 0.0,
        warp: 0.0,
        ..arm_demonstrator()
    };
    let mut rng = proguide::rng::stream(0, "ceiling", 0);
    let grid = prior_grid();
    let (mut envs, mut means, mut vars) = (Vec::new(), Vec::new(), Vec::new());
    let mut grid_ok = 0;
    for e in &grid {
        let pts = demo.demonstrate(&demo_waypoints(e), &mut rng);
        let w = fitter.weights(&proguide::Demo::from_points2(&pts)).unwrap();
        let m = task.metrics(
            &e.to_vec(),
            &trajectory_from_design(
                &task.shape().basis.design(100),
                100,
                task.shape().basis.n(),
                2,
                &w,
            ),
        );
        grid_ok += task.solved(&m) as usize;
        envs.push(feat(&e.to_vec(), side_scale));
        means.push(w);
        vars.push(vec![1e-6; 20]);
    }
    println!(
        "noise-free demonstrator solves {grid_ok} of {} grid environments",
        grid.len()
    );
    let held: Vec<Vec<f64>> = (0..200)
        .map(|i| task.sample_env(&mut proguide::rng::stream(12345, "held-out", i as u64)))
        .collect();
    let shape = task.shape();
    let design = shape.basis.design(shape.steps);
    for alpha in [1.0, 10.0, 30.0, 100.0, 300.0, 1000.0] {
        let gp = GpConfig {
            alpha,
            ..Default::default()
        };
        let map = Mapping::fit(gp, envs.clone(), means.clone(), vars.clone()).unwrap();
        let ok = held
            .iter()
            .filter(|e| {
                let w = map.query_mean(&feat(e, side_scale)).unwrap();
                let p = trajectory_from_design(&design, shape.steps, shape.basis.n(), 2, &w);
                task.solved(&task.metrics(e, &p))
            })
            .count();
        println!(
            "alpha {alpha}: held-out success {:.3} (jitter {:.1e})",
            ok as f64 / 200.0,
            map.jitter()
        );
    }
}

/// `e` with, when `scale > 0`, a fifth entry `scale * tanh(side / 0.01)`:
/// the signed distance of the cylinder's axis from the line s -> g.
fn feat(e: &[f64], scale: f64) -> Vec<f64> {
    let mut v = e.to_vec();
    if scale > 0.0 {
        let (s, p, g) = (START, [e[0], e[1]], [e[2], e[3]]);
        let d = [g[0] - s[0], g[1] - s[1]];
        let side = (d[0] * (p[1] - s[1]) - d[1] * (p[0] - s[0])) / d[0].hypot(d[1]);
        v.push(scale * (side / 0.01).tanh());
    }
    v
}

/// The arm task over `e` extended by the side input of [`feat`]: the loop,
/// the GP and the held-out set see 5 values, the objectives and the success
/// test the first 4.
struct SideTask {
    inner: ArmTask,
    scale: f64,
}

impl Task for SideTask {
    fn name(&self) -> &str {
        "arm"
    }
    fn env_dim(&self) -> usize {
        5
    }
    fn sample_env(&self, rng: &mut proguide::rng::Rng) -> Vec<f64> {
        feat(&self.inner.sample_env(rng), self.scale)
    }
    fn objectives(&self, env: &[f64]) -> proguide::Result<Vec<proguide::Objective>> {
        self.inner.objectives(&env[..4])
    }
    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> proguide::task::Metrics {
        self.inner.metrics(&env[..4], mean_traj)
    }
    fn solved(&self, m: &proguide::task::Metrics) -> bool {
        self.inner.solved(m)
    }
    fn optim_config(&self) -> proguide::OptimConfig {
        self.inner.optim_config()
    }
    fn shape(&self) -> proguide::PrompShape {
        self.inner.shape()
    }
    fn value_names(&self) -> Vec<String> {
        self.inner.value_names()
    }
}

/// The refinement loop of `reproduce arm` on the task with the side input.
fn side_loop(task: ArmTask, seed: u64, alpha: f64, iterations: Option<usize>) {
    use proguide::selfimprove::{run_refine_loop, LoopConfig, NoLoopObserver};
    let fit = task.settings.fit_config();
    let (envs, means, vars, _, _) = arm_initial_dataset(seed, &fit).unwrap();
    let m = envs.len();
    let envs: Vec<Vec<f64>> = envs.iter().map(|e| feat(e, 1.0)).collect();
    let st = SideTask {
        inner: task,
        scale: 1.0,
    };
    let lc = LoopConfig {
        iterations: iterations.unwrap_or(m),
        seed,
        held_out: 200,
        gp: GpConfig {
            alpha,
            ..Default::default()
        },
        ..LoopConfig::default()
    };
    let t = std::time::Instant::now();
    let r = run_refine_loop(&st, (envs, means, vars), &lc, &mut NoLoopObserver).unwrap();
    println!(
        "side input, alpha {alpha}: {} of {} solved; held-out success GPR+PRO {:.3}, GPR only {:.3} ({:.0} s)",
        r.solved,
        r.records.len(),
        r.gpr_pro.success_rate,
        r.gpr_only.success_rate,
        t.elapsed().as_secs_f64()
    );
}
