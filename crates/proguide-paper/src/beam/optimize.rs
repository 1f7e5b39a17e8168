//! PRO in two problems, positions then orientations (module docs, step 3), and the collision check of samples (step 4).

use super::*;

/// The PRO objectives of the position problem: distance to each via point
/// plus `beta_l` length plus `beta_j` jerk of the three position DoFs.
pub fn position_objectives(task: &BeamTask, settings: &BeamSettings) -> Vec<Objective> {
    let names = ["via_start", "via_before", "via_after", "via_end"];
    task.via_poses()
        .iter()
        .zip(names)
        .map(|(v, name)| Objective {
            name: name.to_string(),
            kind: Kind::Via {
                point: v.position.iter().copied().collect(),
                dofs: None,
            },
            add: smoothness_terms(settings),
        })
        .collect()
}

pub(crate) fn smoothness_terms(settings: &BeamSettings) -> Vec<Term> {
    vec![
        Term {
            weight: settings.beta_l,
            kind: Kind::Length { dofs: None },
        },
        Term {
            weight: settings.beta_j,
            kind: Kind::Jerk { dofs: None },
        },
    ]
}

/// The PRO objectives of the orientation problem: `|r(z_k) - r_k|` at the
/// given phases with the given rotation-vector targets, plus the same
/// smoothness terms on the three rotation DoFs.
pub fn orientation_objectives(
    phases: &[f64; 4],
    targets: &[[f64; 3]; 4],
    settings: &BeamSettings,
) -> Vec<Objective> {
    let names = [
        "orientation_start",
        "orientation_before",
        "orientation_after",
        "orientation_end",
    ];
    (0..4)
        .map(|k| Objective {
            name: names[k].to_string(),
            kind: Kind::ViaAt {
                point: targets[k].to_vec(),
                phase: phases[k],
            },
            add: smoothness_terms(settings),
        })
        .collect()
}

/// The objectives without their additive terms.
pub(crate) fn without_terms(objs: &[Objective]) -> Vec<Objective> {
    objs.iter()
        .map(|o| Objective {
            add: Vec::new(),
            ..o.clone()
        })
        .collect()
}

pub(crate) fn four(v: &[f64], scale: f64) -> [f64; 4] {
    [v[0] * scale, v[1] * scale, v[2] * scale, v[3] * scale]
}

/// The weights of DoFs `dofs` (a contiguous range) of a ProMP as a diagonal
/// Gaussian (PRO starts from the diagonal).
pub(crate) fn block(promp: &ProMp, dofs: std::ops::Range<usize>) -> Result<Gaussian> {
    let n = promp.basis().n();
    let r = dofs.start * n..dofs.end * n;
    let var = promp.weights().variances();
    Gaussian::new(
        promp.weights().mean[r.clone()].to_vec(),
        Covariance::Diag(var[r].to_vec()),
    )
}

/// The optimized ProMP and what led to it.
#[derive(Debug, Clone)]
pub struct BeamOptimization {
    /// The optimized 6-D ProMP (diagonal covariance).
    pub promp: ProMp,
    /// PRO on the position weights.
    pub positions: OptimResult,
    /// PRO on the rotation-vector weights.
    pub orientations: OptimResult,
    /// Per iteration: the four via-point distances of the mean (m), without
    /// the length and jerk terms.
    pub position_trace: Vec<[f64; 4]>,
    /// Per iteration: the four orientation errors of the mean (rad,
    /// rotation-vector distance), without the length and jerk terms.
    pub orientation_trace: Vec<[f64; 4]>,
    /// Phases at which the optimized mean position passes closest to each via point.
    pub phases: [f64; 4],
    /// Rotation-vector targets at those phases (relative to the frame's reference).
    pub orientation_targets: [[f64; 3]; 4],
    /// Seconds spent in both PRO runs.
    pub seconds: f64,
}

/// Phase `t / (T - 1)` of the step of a `T x 3` position trajectory closest to `p`.
pub(crate) fn closest_phase(traj: &[f64], p: &Vector3<f64>) -> f64 {
    let steps = traj.len() / 3;
    let (best, _) = traj
        .chunks(3)
        .enumerate()
        .map(|(t, r)| (t, (Vector3::new(r[0], r[1], r[2]) - p).norm()))
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    best as f64 / (steps - 1) as f64
}

/// Optimize a 6-D beam ProMP with PRO in two problems (module docs, step 3).
pub fn optimize_beam(
    task: &BeamTask,
    frame: &PoseFrame,
    promp: &ProMp,
    settings: &BeamSettings,
    seed: u64,
) -> Result<BeamOptimization> {
    if promp.dofs() != 6 {
        return Err(Error::invalid(
            "promp.dofs",
            format!(
                "the beam task needs a 6-D pose ProMP, got {} DoFs",
                promp.dofs()
            ),
        ));
    }
    let t0 = Instant::now();
    let cfg = settings.optim_config();
    let (basis, steps) = (promp.basis(), promp.steps());
    let pos_objs = position_objectives(task, settings);
    let pos_raw = TrajectoryCost::new(basis, steps, 3, without_terms(&pos_objs))?;
    let pos_cost = TrajectoryCost::new(basis, steps, 3, pos_objs)?;
    let mut rng = proguide::rng::stream(seed, "beam-pro", 0);
    let mut position_trace = Vec::with_capacity(settings.iterations);
    let positions = optimize(
        &pos_cost,
        &block(promp, 0..3)?,
        Algo::Pro,
        &cfg,
        &mut rng,
        &mut |r: &IterationRecord<'_>| {
            position_trace.push(four(&pos_raw.evaluate_all(r.mean), 1.0))
        },
    )?;
    // Phases where the optimized mean position passes the via points.
    let pos_promp = ProMp::new(
        basis.clone(),
        steps,
        POSE_DOF_NAMES[..3].iter().map(|s| s.to_string()).collect(),
        positions.distribution.clone(),
    )?;
    let pos_mean = pos_promp.mean_trajectory();
    let vias = task.via_poses();
    let mut phases = [0.0; 4];
    for (k, v) in vias.iter().enumerate() {
        phases[k] = closest_phase(&pos_mean, &v.position);
    }
    // Orientation targets as rotation vectors, on the branch nearest the
    // trials' mean orientation at that phase.
    let scale = settings.orientation_scale;
    let rot_init = block(promp, 3..6)?;
    let rot_promp0 = ProMp::new(
        basis.clone(),
        steps,
        POSE_DOF_NAMES[3..].iter().map(|s| s.to_string()).collect(),
        rot_init.clone(),
    )?;
    let mut targets = [[0.0; 3]; 4];
    for k in 0..4 {
        let a = basis.activations(phases[k]);
        let n = basis.n();
        let cur = Vector3::from_fn(|d, _| {
            (0..n)
                .map(|i| a[i] * rot_promp0.weights().mean[d * n + i])
                .sum()
        });
        targets[k] = frame.rotvec_near(&vias[k].orientation, &cur).into();
    }
    let scaled_targets = targets.map(|t| t.map(|v| v * scale));
    let rot_scaled = Gaussian::new(
        rot_init.mean.iter().map(|v| v * scale).collect(),
        Covariance::Diag(
            rot_init
                .variances()
                .iter()
                .map(|v| v * scale * scale)
                .collect(),
        ),
    )?;
    let rot_objs = orientation_objectives(&phases, &scaled_targets, settings);
    let rot_raw = TrajectoryCost::new(basis, steps, 3, without_terms(&rot_objs))?;
    let rot_cost = TrajectoryCost::new(basis, steps, 3, rot_objs)?;
    let mut orientation_trace = Vec::with_capacity(settings.iterations);
    let mut rng = proguide::rng::stream(seed, "beam-pro", 1);
    let rot_cfg = OptimConfig {
        relevance: settings.orientation_relevance,
        ..cfg.clone()
    };
    let orientations = optimize(
        &rot_cost,
        &rot_scaled,
        Algo::Pro,
        &rot_cfg,
        &mut rng,
        &mut |r: &IterationRecord<'_>| {
            orientation_trace.push(four(&rot_raw.evaluate_all(r.mean), 1.0 / scale))
        },
    )?;
    let mut mean = positions.distribution.mean.clone();
    mean.extend(orientations.distribution.mean.iter().map(|v| v / scale));
    let mut var = positions.distribution.variances();
    var.extend(
        orientations
            .distribution
            .variances()
            .iter()
            .map(|v| v / (scale * scale)),
    );
    let out = ProMp::new(
        basis.clone(),
        steps,
        promp.dof_names().to_vec(),
        Gaussian::new(mean, Covariance::Diag(var))?,
    )?;
    Ok(BeamOptimization {
        promp: out,
        positions,
        orientations,
        position_trace,
        orientation_trace,
        phases,
        orientation_targets: targets,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Fraction of `n` trajectories sampled from a 6-D ProMP that never touch
/// the wall (checked at every step and between steps), and the samples.
pub fn samples_collision_free(
    task: &BeamTask,
    frame: &PoseFrame,
    promp: &ProMp,
    n: usize,
    seed: u64,
    purpose: &str,
) -> Result<(f64, Vec<Vec<f64>>)> {
    let mut rng = proguide::rng::stream(seed, purpose, 0);
    let samples = promp.sample_trajectories(n, &mut rng)?;
    let free = samples
        .par_iter()
        .map(|s| Ok(!task.trajectory_collides(&frame.poses(s)?)))
        .collect::<Result<Vec<bool>>>()?;
    let k = free.iter().filter(|&&f| f).count();
    Ok((k as f64 / n.max(1) as f64, samples))
}

/// Distance from `p` to the polyline through `pts`, with the index of the
/// nearest segment and the parameter along it.
pub(crate) fn polyline_nearest(p: &Vector3<f64>, pts: &[Vector3<f64>]) -> (f64, usize, f64) {
    let mut best = (f64::INFINITY, 0, 0.0);
    for i in 0..pts.len().saturating_sub(1) {
        let (a, b) = (pts[i], pts[i + 1]);
        let ab = b - a;
        let l2 = ab.norm_squared();
        let s = if l2 > 0.0 {
            ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (p - (a + ab * s)).norm();
        if d < best.0 {
            best = (d, i, s);
        }
    }
    best
}
