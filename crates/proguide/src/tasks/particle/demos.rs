//! The particle's simulated demonstrations and initial dataset.

use super::*;

/// The synthetic demonstration set of the particle task (docs/tasks.md):
/// `n_envs` environments drawn with [`ParticleEnv::sample`] and, for each,
/// `per_env` demonstrations by [`Demonstrator::particle`].
///
/// A demonstration goes from [`START`] through the hole center `(xc, yc)`
/// to the goal. With probability [`EXIT_WAYPOINT_PROBABILITY`] it also has a
/// waypoint at the hole's exit `(xc + 1, yc)` after the center. Without
/// that waypoint, the path from the center goes straight to the goal and cuts
/// the corner of the 2-wide wall when the goal is far above or below the
/// hole. Humans make that mistake too, so a good part of the demonstrations
/// clip the wall (min signed distance < 0). The task asks for at least 30 %; the
/// measured fraction for 30 x 3 demonstrations is 0.34 to 0.49 for seeds
/// 0..10 (`examples/particle_demos.rs`; the tests check seeds 0..5).
///
/// The random draws, in order: the environment, then for each demonstration
/// the exit-waypoint coin and the demonstrator's draws. Deterministic given
/// the RNG.
pub fn particle_demonstrations(
    rng: &mut impl Rng,
    n_envs: usize,
    per_env: usize,
) -> Vec<(ParticleEnv, Vec<Vec<[f64; 2]>>)> {
    let demo = Demonstrator::particle();
    (0..n_envs)
        .map(|_| {
            let env = ParticleEnv::sample(rng);
            let demos = (0..per_env)
                .map(|_| {
                    let exit = rng.random_bool(EXIT_WAYPOINT_PROBABILITY);
                    let c = env.hole_center();
                    let mut wp = vec![START, c];
                    if exit {
                        wp.push([env.xc + WALL_HALF_WIDTH, env.yc]);
                    }
                    wp.push(env.goal());
                    demo.demonstrate(&wp, rng)
                })
                .collect();
            (env, demos)
        })
        .collect()
}

/// Probability that a simulated demonstration from a free start includes a
/// waypoint in front of the hole, `(xc - 1.5, yc)`, before the hole center
/// (see [`particle_demonstrations_layout`]).
pub const ENTRY_WAYPOINT_PROBABILITY: f64 = 0.5;

/// [`particle_demonstrations`] in either layout. The fixed layout gives
/// exactly [`particle_demonstrations`]' draws. With a free start the
/// environments come from [`ParticleEnv::sample_layout`] and each
/// demonstration starts at the environment's start; a start far above or
/// below the hole makes the straight approach to the hole center cut the
/// wall's front face, so with probability [`ENTRY_WAYPOINT_PROBABILITY`] the
/// demonstrator first aims at `(xc - 1.5, yc)` in front of the hole (the
/// draws per demonstration: the entry coin, the exit coin, then the
/// demonstrator's).
pub fn particle_demonstrations_layout(
    rng: &mut impl Rng,
    n_envs: usize,
    per_env: usize,
    layout: StartLayout,
) -> Vec<(ParticleEnv, Vec<Vec<[f64; 2]>>)> {
    if layout == StartLayout::Fixed {
        return particle_demonstrations(rng, n_envs, per_env);
    }
    let demo = Demonstrator::particle();
    (0..n_envs)
        .map(|_| {
            let env = ParticleEnv::sample_layout(rng, layout);
            let demos = (0..per_env)
                .map(|_| {
                    let entry = rng.random_bool(ENTRY_WAYPOINT_PROBABILITY);
                    let exit = rng.random_bool(EXIT_WAYPOINT_PROBABILITY);
                    let mut wp = vec![env.start];
                    if entry {
                        wp.push([env.xc - START_MARGIN, env.yc]);
                    }
                    wp.push(env.hole_center());
                    if exit {
                        wp.push([env.xc + WALL_HALF_WIDTH, env.yc]);
                    }
                    wp.push(env.goal());
                    demo.demonstrate(&wp, rng)
                })
                .collect();
            (env, demos)
        })
        .collect()
}

/// The raw particle demonstration set: per environment, its demonstrations as points.
pub type ParticleDemoSet = Vec<(ParticleEnv, Vec<Vec<[f64; 2]>>)>;

/// `(envs, means, vars, demos)`: the GP's initial dataset and the raw demonstrations.
pub type ParticleInitialDataset = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>, ParticleDemoSet);

/// The particle task's initial dataset (docs/tasks.md): 30 environments x 3
/// simulated demonstrations from `particle_demonstrations(&mut
/// stream(seed, "particle-demos", 0), 30, 3)`, fitted with `fit` and reduced
/// to per-environment weight means and variances by
/// [`crate::promp::environment_statistics`].
pub fn particle_initial_dataset(
    seed: u64,
    fit: &crate::promp::FitConfig,
) -> Result<ParticleInitialDataset> {
    particle_initial_dataset_layout(seed, fit, StartLayout::Fixed)
}

/// [`particle_initial_dataset`] in either layout (the demonstrations of
/// [`particle_demonstrations_layout`], environment vectors in `layout`).
pub fn particle_initial_dataset_layout(
    seed: u64,
    fit: &crate::promp::FitConfig,
    layout: StartLayout,
) -> Result<ParticleInitialDataset> {
    let demos = particle_demonstrations_layout(
        &mut crate::rng::stream(seed, "particle-demos", 0),
        30,
        3,
        layout,
    );
    let tagged: Vec<(Vec<f64>, Vec<crate::promp::Demo>)> = demos
        .iter()
        .map(|(e, ds)| {
            (
                e.to_layout(layout),
                ds.iter()
                    .map(|d| crate::promp::Demo::from_points2(d))
                    .collect(),
            )
        })
        .collect();
    let stats = crate::promp::environment_statistics(&tagged, fit)?;
    let mut envs = Vec::with_capacity(stats.len());
    let mut means = Vec::with_capacity(stats.len());
    let mut vars = Vec::with_capacity(stats.len());
    for (e, m, v) in stats {
        envs.push(e);
        means.push(m);
        vars.push(v);
    }
    Ok((envs, means, vars, demos))
}
