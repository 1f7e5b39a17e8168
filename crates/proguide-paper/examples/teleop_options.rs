//! Options of the teleoperated-arm study (docs/teleoperation.md) beyond the
//! paper's guide (every guide as inferred, without the study's bend round
//! the cylinder), on the arm model `reproduce arm` writes:
//!
//! 1. withholding guides whose mean passes close to the tracked cylinder
//!    (`TeleopSettings::withhold_below`) at several distances;
//! 2. the guide refined online: after every re-inference from the GP
//!    mapping, PRO (the arm task's objectives and settings) optimizes the
//!    distribution before it becomes the guide, with and without
//!    withholding. Shows how a [`GuideSource`] wraps another one.
//!
//! Measured (seed 0, 100 trials, the arm model of `reproduce all`): guided
//! collision rate 0.64 with every guide, 0.27 / 0.31 / 0.31 withheld below
//! 0.06 / 0.08 / 0.10 m (unguided 0.30); refined 0.55 (about 8-10 ms per
//! re-inference instead of 1.5 ms), refined and withheld at 0.06 m 0.29.
//!
//! ```text
//! cargo run --release -p proguide-paper --example teleop_options -- results/arm/model.json [SEED]
//! ```
use proguide::mapping::MappingModel;
use proguide::optimizer::NoObserver;
use proguide::robot::Chain;
use proguide::task::Task;
use proguide::tasks::arm::{ArmSettings, ArmTask};
use proguide::{optimize, Algo, ProMp, Result, TrajectoryCost};
use proguide_paper::teleop_arm::{
    run_trials, summarize, GuideSource, Latency, MappingSource, TeleopSettings,
};

/// A mapping whose inferences PRO refines for the environment they are for.
struct Refined<'a> {
    inner: &'a MappingSource,
    task: ArmTask,
    seed: u64,
}

impl GuideSource for Refined<'_> {
    fn infer(&self, env: &[f64]) -> Result<ProMp> {
        let p = self.inner.infer(env)?;
        let cost = TrajectoryCost::new(p.basis(), p.steps(), p.dofs(), self.task.objectives(env)?)?;
        // A seed per environment, so the result does not depend on the
        // order the trials (threads) ask in.
        let mut key = 0u64;
        for v in env {
            key = key.rotate_left(17) ^ v.to_bits();
        }
        let mut rng = proguide::rng::stream(self.seed, "teleop-refine", key);
        let cfg = self.task.optim_config();
        let res = optimize(
            &cost,
            p.weights(),
            Algo::Pro,
            &cfg,
            &mut rng,
            &mut NoObserver,
        )?;
        p.with_weights(res.distribution)
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "results/arm/model.json".into());
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let model = MappingModel::load(std::path::Path::new(&path))
        .unwrap_or_else(|e| panic!("{path}: {e} (run `proguide reproduce arm` first)"));
    let source = MappingSource::new(&model).unwrap();
    let refined = Refined {
        inner: &source,
        task: ArmTask::new(ArmSettings::default()).unwrap(),
        seed,
    };
    let runs: [(&str, &dyn GuideSource, Option<f64>); 6] = [
        ("mapping", &source, None),
        ("mapping", &source, Some(0.06)),
        ("mapping", &source, Some(0.08)),
        ("mapping", &source, Some(0.10)),
        ("refined", &refined, None),
        ("refined", &refined, Some(0.06)),
    ];
    // The guides as inferred (no bend), so that the options act alone. The
    // unguided condition does not depend on the guide's options: once.
    let base = TeleopSettings {
        variants: false,
        ..TeleopSettings::default().as_inferred()
    };
    let chain = Chain::iiwa14();
    let u = summarize(&run_trials(&base, &chain, &source, seed, base.trials, false).unwrap());
    println!(
        "unguided: collision {:.2} success {:.2} completion {:.2}",
        u.collision_rate, u.success_rate, u.completion_rate
    );
    for (name, src, withhold) in runs {
        let settings = TeleopSettings {
            withhold_below: withhold,
            ..base.clone()
        };
        let t = std::time::Instant::now();
        let trials = run_trials(&settings, &chain, src, seed, settings.trials, true).unwrap();
        let g = summarize(&trials);
        let lat: Vec<f64> = trials.iter().flat_map(|t| t.reinfer_ms.clone()).collect();
        println!(
            "{name}, withheld below {withhold:?} m: guided collision {:.2} success {:.2} completion {:.2}; re-inference median {:.2} ms; {:.1} s",
            g.collision_rate,
            g.success_rate,
            g.completion_rate,
            Latency::of(&lat).median,
            t.elapsed().as_secs_f64()
        );
    }
}
