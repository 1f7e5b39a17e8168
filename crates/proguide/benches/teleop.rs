//! Re-inference latency of the teleoperated arm's guide: GP inference for a
//! new environment plus the guide rebuild (and the conditioning on the tool).
//! The mapping: the arm task's initial dataset (20 demonstrated environments
//! and the prior grid, M = 2 010, 20 weights, alpha = 1), which has the size of
//! a trained one.

use proguide::experiments::teleop::{
    detour, take_over, DetourSettings, GuideSource, MappingSource,
};
use proguide::guide::{Guide, GuideConfig};
use proguide::mapping::{GpConfig, Mapping, MappingModel};
use proguide::selfimprove::Task;
use proguide::tasks::arm::{arm_initial_dataset, ArmSettings, ArmTask};
use std::sync::OnceLock;

fn model() -> &'static MappingModel {
    static M: OnceLock<MappingModel> = OnceLock::new();
    M.get_or_init(|| {
        let task = ArmTask::new(ArmSettings::default()).unwrap();
        let (envs, means, vars, _, _) =
            arm_initial_dataset(0, &task.settings.fit_config()).unwrap();
        let gp = GpConfig {
            alpha: 1.0,
            ..GpConfig::default()
        };
        MappingModel::new(task.shape(), Mapping::fit(gp, envs, means, vars).unwrap()).unwrap()
    })
}

fn source() -> &'static MappingSource {
    static S: OnceLock<MappingSource> = OnceLock::new();
    S.get_or_init(|| MappingSource::new(model()).unwrap())
}

const ENV: [f64; 4] = [0.55, 0.02, 0.60, 0.30];

/// Fast-path inference (exact mean, low-rank variances) only.
#[divan::bench]
fn infer_fast_path() -> proguide::promp::ProMp {
    source().infer(divan::black_box(&ENV)).unwrap()
}

/// Fast-path inference plus the guide rebuild: what a change costs.
#[divan::bench]
fn reinfer_and_rebuild_guide() -> Guide {
    let p = source().infer(divan::black_box(&ENV)).unwrap();
    Guide::new(&p, None, &GuideConfig::default()).unwrap()
}

/// ... plus the take-over when the guide swaps in (conditioning on the
/// tool's position and on the target, guide rebuild): what a change costs
/// in the study.
#[divan::bench]
fn reinfer_condition_and_rebuild_guide() -> Guide {
    let cfg = GuideConfig::default();
    let p = source().infer(divan::black_box(&ENV)).unwrap();
    let g = Guide::new(&p, None, &cfg).unwrap();
    let (p, _) = take_over(&p, &g, [0.5, -0.1], [ENV[2], ENV[3]]).unwrap();
    Guide::new(&p, None, &cfg).unwrap()
}

/// ... plus the detour round a cylinder on the inferred mean's path (the
/// `detour` variant of the study): what a change costs with it.
#[divan::bench]
fn reinfer_condition_detour_and_rebuild_guide() -> Guide {
    let cfg = GuideConfig::default();
    let p = source().infer(divan::black_box(&ENV)).unwrap();
    let g = Guide::new(&p, None, &cfg).unwrap();
    let tool = [0.5, -0.1];
    let target = [ENV[2], ENV[3]];
    let (p, z) = take_over(&p, &g, tool, target).unwrap();
    // The cylinder where the mean is half way from the tool to the end, so
    // that the bend has something to do.
    let m = p.mean_trajectory();
    let k = ((z + 1.0) / 2.0 * (p.steps - 1) as f64) as usize;
    let cyl = [m[2 * k], m[2 * k + 1]];
    let (p, _) = detour(&p, z, tool, cyl, target, &DetourSettings::default()).unwrap();
    Guide::new(&p, None, &cfg).unwrap()
}

/// The exact GP query (means and variances, O(M^2 W)) for comparison.
#[divan::bench(sample_count = 10)]
fn infer_exact() -> (Vec<f64>, Vec<f64>) {
    model().mapping.query(divan::black_box(&ENV)).unwrap()
}

fn main() {
    divan::main();
}
