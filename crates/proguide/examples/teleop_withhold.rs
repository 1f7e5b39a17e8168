//! The teleoperated-arm study (docs/teleoperation.md) with and without
//! withholding guides whose mean passes close to the tracked cylinder
//! (`TeleopSettings::withhold_below`): prints both conditions' collision
//! and success rates for each threshold.
//!
//! ```text
//! cargo run --release -p proguide --example teleop_withhold -- results/arm/model.json [SEED]
//! ```
use proguide::experiments::teleop::{run, MappingSource, TeleopSettings};
use proguide::mapping::MappingModel;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "results/arm/model.json".into());
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let model = MappingModel::load(std::path::Path::new(&path))
        .unwrap_or_else(|e| panic!("{path}: {e} (run `proguide reproduce arm` first)"));
    let source = MappingSource::new(&model).unwrap();
    for withhold in [None, Some(0.06), Some(0.08), Some(0.10)] {
        let settings = TeleopSettings {
            withhold_below: withhold,
            variants: false,
            ..TeleopSettings::default()
        };
        let out = run(&settings, &source, seed).unwrap();
        let (u, g) = (&out.summary.unguided, &out.summary.guided);
        println!(
            "withhold below {withhold:?}: unguided collision {:.2} success {:.2}; guided collision {:.2} success {:.2} completion {:.2}",
            u.collision_rate, u.success_rate, g.collision_rate, g.success_rate, g.completion_rate
        );
    }
}
