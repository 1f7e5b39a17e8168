//! Re-inference latency of the teleoperated arm's guide: GP inference for a
//! new environment plus the guide rebuild (and the conditioning on the tool).
//! The mapping: the arm task's initial dataset (20 demonstrated environments
//! and the prior grid, M = 2 010, 20 weights, alpha = 1), which has the size of
//! a trained one.

use proguide::guide::{Guide, GuideConfig};
use proguide::mapping::{GpConfig, Mapping, MappingModel};
use proguide::selfimprove::Task;
use proguide::tasks::arm::{arm_initial_dataset, ArmSettings, ArmTask};
use proguide_paper::teleop_arm::{
    swap_in, take_over, ArmScene, GuideSource, MappingSource, TeleopSettings,
};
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
        MappingModel::single(task.shape(), Mapping::fit(gp, envs, means, vars).unwrap()).unwrap()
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

/// The scene of the take-over benchmarks, the tool at `TOOL`.
fn scene() -> ArmScene {
    ArmScene {
        cylinder: [ENV[0], ENV[1]],
        target: [ENV[2], ENV[3]],
    }
}

const TOOL: [f64; 2] = [0.5, -0.1];

/// ... plus the take-over when the guide swaps in (conditioning on the
/// tool's position and on the target, guide rebuild; [`swap_in`] without
/// the bend, the `as_inferred` variant): what a change costs the paper's
/// way.
#[divan::bench]
fn reinfer_condition_and_rebuild_guide() -> Guide {
    let s = TeleopSettings::default().as_inferred();
    let p = source().infer(divan::black_box(&ENV)).unwrap();
    let g = Guide::new(&p, None, &s.guide).unwrap();
    swap_in(&s, p, g, TOOL, &scene()).unwrap().1
}

/// A cylinder on the taken-over mean half way from the tool to the end, so
/// that the detour has something to mend.
fn cylinder_in_the_way() -> [f64; 2] {
    static C: OnceLock<[f64; 2]> = OnceLock::new();
    *C.get_or_init(|| {
        let s = TeleopSettings::default();
        let p = source().infer(&ENV).unwrap();
        let g = Guide::new(&p, None, &s.guide).unwrap();
        let (p, z) = take_over(&p, &g, TOOL, scene().target).unwrap();
        let m = p.mean_trajectory();
        let k = ((z + 1.0) / 2.0 * (p.steps() - 1) as f64) as usize;
        [m[2 * k], m[2 * k + 1]]
    })
}

/// ... plus the detour round that cylinder (the study's guided
/// condition): what a change costs with it.
#[divan::bench]
fn reinfer_condition_detour_and_rebuild_guide(bencher: divan::Bencher) {
    let s = TeleopSettings::default();
    let sc = ArmScene {
        cylinder: cylinder_in_the_way(),
        ..scene()
    };
    bencher.bench(|| {
        let p = source().infer(divan::black_box(&ENV)).unwrap();
        let g = Guide::new(&p, None, &s.guide).unwrap();
        swap_in(&s, p, g, TOOL, &sc).unwrap().1
    });
}

/// The exact GP query (means and variances, O(M^2 W)) for comparison.
#[divan::bench(sample_count = 10)]
fn infer_exact() -> (Vec<f64>, Vec<f64>) {
    model()
        .mapping
        .as_single()
        .unwrap()
        .query(divan::black_box(&ENV))
        .unwrap()
}

fn main() {
    divan::main();
}
