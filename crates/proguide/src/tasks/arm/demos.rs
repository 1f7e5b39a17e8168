//! The arm's simulated kinesthetic demonstrations and initial dataset.

use super::*;

/// The simulated kinesthetic demonstrator of the arm task: the particle
/// demonstrator's model (docs/tasks.md) in metres over a table about 0.3 × 0.7 m:
/// waypoints missed by 1.5 cm (5 % of the table's short side), start and
/// goal by 5 mm, 1 mm tremor, a time warp, 80–300 samples.
pub fn arm_demonstrator() -> Demonstrator {
    Demonstrator {
        waypoint_sd: 0.015,
        endpoint_sd: 0.005,
        tremor_sd: 0.001,
        warp: 0.2,
        min_samples: 80,
        max_samples: 300,
        via_speed: 0.5,
    }
}

/// How far from the cylinder's axis the demonstrator aims when it goes
/// around it (m), before its noise.
pub const DEMO_DETOUR: f64 = 0.15;

/// The demonstrator's waypoints for `env`: from [`START`] to the goal, and,
/// when the straight line passes within [`DEMO_DETOUR`] of the cylinder's
/// axis, a waypoint beside the cylinder on the shorter side (the side of the
/// straight line), [`DEMO_DETOUR`] from the axis.
pub fn demo_waypoints(env: &ArmEnv) -> Vec<[f64; 2]> {
    let (s, g, p) = (START, env.goal, env.obstacle);
    let d = [g[0] - s[0], g[1] - s[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let u = (((p[0] - s[0]) * d[0] + (p[1] - s[1]) * d[1]) / len2).clamp(0.0, 1.0);
    let foot = [s[0] + u * d[0], s[1] + u * d[1]];
    let off = [foot[0] - p[0], foot[1] - p[1]];
    let l = off[0].hypot(off[1]);
    if l >= DEMO_DETOUR {
        return vec![s, g];
    }
    // The unit normal from the axis towards the line (the shorter way round);
    // a cylinder exactly on the line is passed on the left of s -> g.
    let n = if l > 1e-9 {
        [off[0] / l, off[1] / l]
    } else {
        let dl = len2.sqrt();
        [-d[1] / dl, d[0] / dl]
    };
    vec![s, [p[0] + DEMO_DETOUR * n[0], p[1] + DEMO_DETOUR * n[1]], g]
}

/// The raw arm demonstration set: per environment, its demonstrations as tool-tip points.
pub type ArmDemoSet = Vec<(ArmEnv, Vec<Vec<[f64; 2]>>)>;

/// `n_envs` environments ([`ArmEnv::sample`]) with `per_env` demonstrations
/// each ([`arm_demonstrator`] through [`demo_waypoints`]). Draws, in order:
/// the environment, then each demonstration's draws. Deterministic given the RNG.
pub fn arm_demonstrations(rng: &mut impl Rng, n_envs: usize, per_env: usize) -> ArmDemoSet {
    let demo = arm_demonstrator();
    (0..n_envs)
        .map(|_| {
            let env = ArmEnv::sample(rng);
            let wp = demo_waypoints(&env);
            let demos = (0..per_env).map(|_| demo.demonstrate(&wp, rng)).collect();
            (env, demos)
        })
        .collect()
}

/// `(envs, means, vars, demos, grid_size)`: the GP's initial dataset
/// (demonstrated environments first, then the grid), the raw
/// demonstrations and the number of grid entries.
pub type ArmInitialDataset = (
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    ArmDemoSet,
    usize,
);

/// Per-environment weight statistics of demonstrations plus the
/// prior-knowledge grid (paper §5.3): each grid environment's mean is the
/// weights of its direct path, its variance the average over the
/// demonstrated environments of their per-weight variances.
pub fn dataset_with_prior(
    demo_stats: crate::mapping::Dataset,
    fit: &crate::promp::FitConfig,
) -> Result<(crate::mapping::Dataset, usize)> {
    let (mut envs, mut means, mut vars) = demo_stats;
    if vars.is_empty() {
        return Err(Error::invalid(
            "environments",
            "no demonstrated environments",
        ));
    }
    let w = vars[0].len();
    let mut avg = vec![0.0; w];
    for v in &vars {
        for (a, x) in avg.iter_mut().zip(v) {
            *a += x / vars.len() as f64;
        }
    }
    let fitter = crate::promp::WeightFitter::new(fit)?;
    let grid = prior_grid();
    let n = grid.len();
    for e in grid {
        let demo = crate::promp::Demo::from_points2(&e.direct_path(fit.steps));
        means.push(fitter.weights(&demo)?);
        vars.push(avg.clone());
        envs.push(e.to_vec());
    }
    Ok(((envs, means, vars), n))
}

/// The arm task's initial dataset: [`DEMO_ENVIRONMENTS`] × [`DEMOS_PER_ENVIRONMENT`]
/// demonstrations from `arm_demonstrations(&mut stream(seed, "arm-demos", 0), 20, 3)`,
/// reduced to per-environment weight means and variances, followed by the
/// prior grid ([`dataset_with_prior`]).
pub fn arm_initial_dataset(seed: u64, fit: &crate::promp::FitConfig) -> Result<ArmInitialDataset> {
    let demos = arm_demonstrations(
        &mut crate::rng::stream(seed, "arm-demos", 0),
        DEMO_ENVIRONMENTS,
        DEMOS_PER_ENVIRONMENT,
    );
    let tagged: Vec<(Vec<f64>, Vec<crate::promp::Demo>)> = demos
        .iter()
        .map(|(e, ds)| {
            (
                e.to_vec(),
                ds.iter()
                    .map(|d| crate::promp::Demo::from_points2(d))
                    .collect(),
            )
        })
        .collect();
    let stats = crate::promp::environment_statistics(&tagged, fit)?;
    let mut ds: crate::mapping::Dataset = (Vec::new(), Vec::new(), Vec::new());
    for (e, m, v) in stats {
        ds.0.push(e);
        ds.1.push(m);
        ds.2.push(v);
    }
    let ((envs, means, vars), n) = dataset_with_prior(ds, fit)?;
    Ok((envs, means, vars, demos, n))
}
