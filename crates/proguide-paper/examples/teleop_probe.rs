//! Diagnostics of the teleoperated-arm study's guided condition: per trial,
//! which guides took over, where collisions happen and whether the guide's
//! mean passes the cylinder.
//!
//! ```text
//! cargo run --release -p proguide-paper --example teleop_probe -- results/arm/model.json SEEDS [TRIALS] [v]
//! ```
//!
//! `SEEDS` is a comma-separated list; `v` prints every guided trial that
//! collided or did not complete. The environment variables `PG_RETRY`
//! (`ModeSelect::retry`), `PG_CAPTURE` (`GuideConfig::end_capture`),
//! `PG_WITHHOLD` (`TeleopSettings::withhold_margin`) and `PG_DUMP` (a trial
//! whose guides' means and samples are printed) change the study's
//! settings.
use proguide::mapping::MappingModel;
use proguide::robot::Chain;
use proguide_paper::teleop_arm::{run_trials, summarize, MappingSource, TeleopSettings};

fn d2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap();
    let seeds: Vec<u64> = args
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    let verbose = args.next().is_some();
    let model = MappingModel::load(std::path::Path::new(&path)).unwrap();
    let source = MappingSource::new(&model).unwrap();
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let mut settings = TeleopSettings {
        trials: n,
        variants: false,
        withhold_margin: std::env::var("PG_WITHHOLD")
            .ok()
            .and_then(|v| v.parse().ok()),
        ..TeleopSettings::default()
    };
    if let Some(t) = settings.track_modes.as_mut() {
        t.retry = env("PG_RETRY", t.retry as f64) as usize;
    }
    settings.guide.end_capture = env("PG_CAPTURE", settings.guide.end_capture);
    let chain = Chain::iiwa14();
    let (mut cu, mut cg, mut pu, mut pg) = (0.0, 0.0, 0.0, 0.0);
    for seed in seeds {
        let un = run_trials(&settings, &chain, &source, seed, n, false).unwrap();
        let gu = run_trials(&settings, &chain, &source, seed, n, true).unwrap();
        let (su, sg) = (summarize(&un), summarize(&gu));
        println!(
            "seed {seed}: unguided {:.2}/{:.2} guided {:.2}/{:.2} ratio {:.2} switches {}",
            su.collision_rate,
            su.completion_rate,
            sg.collision_rate,
            sg.completion_rate,
            sg.collision_rate / su.collision_rate,
            gu.iter().map(|t| t.mode_switches).sum::<usize>()
        );
        cu += su.collision_rate;
        cg += sg.collision_rate;
        pu += su.completion_rate;
        pg += sg.completion_rate;
        if !verbose {
            continue;
        }
        for (u, g) in un.iter().zip(&gu) {
            if !g.collided && g.completed {
                continue;
            }
            println!(
                "  trial {} unguided coll {} compl {} | guided coll {:?} after_change {} compl {} minclear {:.3} switches {}",
                g.index,
                u.collided,
                u.completed,
                g.first_collision,
                g.collision_after_change,
                g.completed,
                g.min_clearance,
                g.mode_switches
            );
            for c in &g.changes {
                println!(
                    "    change t={:.2} {:?} skipped {} cyl ({:.3},{:.3}) tgt ({:.3},{:.3}) noticed {:?} swapped {:?}",
                    c.time, c.moved, c.skipped, c.scene.cylinder[0], c.scene.cylinder[1],
                    c.scene.target[0], c.scene.target[1], c.noticed, c.guide_swapped
                );
            }
            if env("PG_DUMP", -1.0) as usize == g.index {
                for r in &g.guides {
                    println!(
                        "    mean from {:.2}: {:?}",
                        r.from,
                        r.mean
                            .iter()
                            .step_by(5)
                            .map(|q| format!("({:.3},{:.3})", q[0], q[1]))
                            .collect::<Vec<_>>()
                    );
                    println!(
                        "    sd: {:?}",
                        r.sd.iter()
                            .step_by(10)
                            .map(|q| format!("({:.4},{:.4})", q[0], q[1]))
                            .collect::<Vec<_>>()
                    );
                }
                for s in g.samples.iter().step_by(20) {
                    println!(
                        "    t {:.2} tool ({:.3},{:.3}) intended ({:.3},{:.3}) force ({:.1},{:.1})",
                        s.t,
                        s.tool[0],
                        s.tool[1],
                        s.intended[0],
                        s.intended[1],
                        s.guide_force[0],
                        s.guide_force[1]
                    );
                }
            }
            for r in &g.guides {
                // Tool position when the guide took over.
                let s = g
                    .samples
                    .iter()
                    .min_by(|a, b| (a.t - r.from).abs().total_cmp(&(b.t - r.from).abs()))
                    .unwrap();
                let tool = [s.tool[0], s.tool[1]];
                let k0 = r
                    .mean
                    .iter()
                    .enumerate()
                    .min_by(|a, b| d2(*a.1, tool).total_cmp(&d2(*b.1, tool)))
                    .unwrap()
                    .0;
                let ahead = r.mean[k0..]
                    .iter()
                    .map(|&q| d2(q, r.scene.cylinder))
                    .fold(f64::INFINITY, f64::min);
                let end = *r.mean.last().unwrap();
                // Hook: closest approach to the target before the end.
                let (kc, dc) = r
                    .mean
                    .iter()
                    .enumerate()
                    .map(|(k, &q)| (k, d2(q, r.scene.target)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                let after: f64 = r.mean[kc..].windows(2).map(|w| d2(w[0], w[1])).sum();
                let maxaway = r.mean[kc..]
                    .iter()
                    .map(|&q| d2(q, r.scene.target))
                    .fold(0.0, f64::max);
                println!(
                    "    guide from {:.2}: tool ({:.3},{:.3}) phase0 {:.2} ahead-clear {:.3} end-tgt {:.3} closest-tgt {:.3}@{:.2} after {:.3} away {:.3}",
                    r.from, tool[0], tool[1], k0 as f64 / (r.mean.len() - 1) as f64, ahead,
                    d2(end, r.scene.target), dc, kc as f64 / (r.mean.len() - 1) as f64, after, maxaway
                );
            }
            if let Some(tc) = g.first_collision {
                let s = g
                    .samples
                    .iter()
                    .min_by(|a, b| (a.t - tc).abs().total_cmp(&(b.t - tc).abs()))
                    .unwrap();
                println!(
                    "    collision at {:.2}: tool ({:.3},{:.3}) force ({:.1},{:.1})",
                    tc, s.tool[0], s.tool[1], s.guide_force[0], s.guide_force[1]
                );
            }
            if !g.completed {
                let s = g.samples.last().unwrap();
                let tgt = g
                    .changes
                    .iter()
                    .rev()
                    .find(|c| !c.skipped)
                    .map_or(g.initial.target, |c| c.scene.target);
                println!(
                    "    end: tool ({:.3},{:.3}) target dist {:.3} force ({:.1},{:.1})",
                    s.tool[0],
                    s.tool[1],
                    d2([s.tool[0], s.tool[1]], tgt),
                    s.guide_force[0],
                    s.guide_force[1]
                );
            }
        }
    }
    println!("sum: unguided coll {cu:.2} compl {pu:.2}; guided coll {cg:.2} compl {pg:.2}");
}
