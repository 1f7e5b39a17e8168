//! The kernel choice by leave-one-out on the initial datasets of the
//! particle task (fixed and free start) and the arm (per side of the
//! cylinder), beside the paper's fixed values (docs/experiments.md). Run with
//! `cargo run --release -p proguide --example alpha_choice [seed]`.

use proguide::mapping::{select_alpha, AlphaGrid, Mode};
use proguide::selfimprove::Task;
use proguide::tasks::arm::{arm_initial_dataset, ArmSettings, ArmTask};
use proguide::tasks::particle::{particle_initial_dataset_layout, ParticleTask, StartLayout};

type Table = Vec<Vec<f64>>;

fn show(name: &str, paper: f64, envs: &Table, means: &Table, vars: &Table) {
    let t = std::time::Instant::now();
    let s = select_alpha(envs, means, vars, 1e-10, &AlphaGrid::default()).unwrap();
    let paper_ll = proguide::mapping::loo_log_likelihood(envs, means, vars, paper, 1e-10).unwrap();
    println!(
        "{name}: M = {}, chosen alpha {:.4e} (LOO {:.1}); paper's {paper:e} has LOO {paper_ll:.1}; \
         {} candidates on all entries{} in {:.2} s",
        envs.len(),
        s.alpha,
        s.loo_log_likelihood,
        s.tried.len(),
        if s.coarse.is_empty() {
            String::new()
        } else {
            format!(", {} on a subsample of {}", s.coarse.len(), s.coarse_entries)
        },
        t.elapsed().as_secs_f64()
    );
    let mut tried = s.coarse.clone();
    tried.extend(s.tried.iter().copied());
    tried.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (a, l) in tried {
        println!("    alpha {a:.4e}: LOO {l:.2}");
    }
}

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0);
    for layout in [StartLayout::Fixed, StartLayout::Free] {
        let task = ParticleTask {
            start: layout,
            ..ParticleTask::default()
        };
        let (e, m, v, _) =
            particle_initial_dataset_layout(seed, &task.fit_config(), layout).unwrap();
        show(
            &format!("particle ({} start)", layout.name()),
            1e-3,
            &e,
            &m,
            &v,
        );
    }
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let (e, m, v, _, _) = arm_initial_dataset(seed, &task.settings.fit_config()).unwrap();
    show("arm (one GP)", 1.0, &e, &m, &v);
    // Per side of the cylinder, as the loop's modes (entries through it left out).
    let shape = task.shape();
    let design = shape.basis.design(shape.steps);
    let mut per: std::collections::BTreeMap<Mode, (Table, Table, Table)> = Default::default();
    for ((env, mu), var) in e.iter().zip(&m).zip(&v) {
        let traj =
            proguide::promp::trajectory_from_design(&design, shape.steps, shape.basis.n(), 2, mu);
        if task.through_obstacle(env, &traj) {
            continue;
        }
        let g = per.entry(task.mode(env, &traj)).or_default();
        g.0.push(env.clone());
        g.1.push(mu.clone());
        g.2.push(var.clone());
    }
    for (mode, (e, m, v)) in &per {
        show(
            &format!("arm, mode {}", mode.name(&task.obstacles())),
            1.0,
            e,
            m,
            v,
        );
    }
}
