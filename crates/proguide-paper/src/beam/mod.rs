//! The beam through a window (paper §5.1, Fig. 6) and an assisted
//! teleoperation study.
//!
//! 1. **Trials.** The simulated operator ([`proguide::teleop`]) makes
//!    [`BeamSettings::fit_trials`] unguided trials of the
//!    [`BeamTask`]; their recorded poses are the demonstrations.
//! 2. **ProMP.** A 6-D pose ProMP `(x, y, z, rx, ry, rz)` is fitted to them
//!    ([`fit_pose_promp`]; the reference orientation is the trials' mean
//!    start orientation).
//! 3. **PRO in two problems** (paper §5.1). *Positions first:* the
//!    position weights are optimized with four objectives, the distance
//!    `min_t |tau(t) - p_k|` to each via point ([`BeamTask::via_poses`]: near
//!    the start, just before the window, just after it, near the end; the
//!    two window via points from the window's pose). *Then orientations:*
//!    the rotation-vector weights are optimized with the orientation error
//!    `|r(z_k) - r_k|` at the phases `z_k` where the optimized mean position
//!    passes closest to the via points (the beam's orientation at each via
//!    point: flat, upright, upright, flat). Every objective carries the
//!    additive terms `beta_l l + beta_j j` (length and mean jerk magnitude of
//!    the problem's three DoFs, finite differences) and the reward is
//!    `exp(-beta (o + beta_l l + beta_j j))`, `beta = 200`, `beta_l = 0.1`,
//!    `beta_j = 1e5`; 150 iterations of 200 samples each. Each problem is a
//!    PRO run on its three DoFs' weights only (the other three DoFs' weights
//!    are held: that is what "taking into consideration only the
//!    coordinates / only the orientation" makes of a weight a problem does
//!    not see). The two results form one diagonal 6-D ProMP.
//! 4. **Samples.** 200 trajectories from the optimized ProMP and 200 from
//!    the trials' ProMP are checked for collisions, every step and between
//!    steps ([`BeamTask::first_collision`]).
//! 5. **Study.** [`BeamSettings::study_trials`] trials without and with the
//!    virtual guide ([`Guide`] built from the optimized ProMP; the device feels
//!    the guide's force and torque added to the operator's). Trial `i` of both
//!    conditions uses the same random stream: the same operator
//!    misperceptions, timing and noise (a paired comparison).

mod conditions;
mod optimize;

pub use conditions::*;
pub use optimize::*;

use crate::summary::{completion_times, summarize_condition, TrialOutcome};
use nalgebra::Vector3;
use proguide::error::{Error, Result};
use proguide::gaussian::{Covariance, Gaussian};
use proguide::guide::{Guide, GuideConfig, GuideInput};
use proguide::objective::{Kind, Objective, Term, TrajectoryCost};
use proguide::optimizer::{optimize, Algo, IterationRecord, OptimConfig, OptimResult, Stopped};
use proguide::pose::{self, fit_pose_promp, Pose, PoseFrame, POSE_DOF_NAMES};
use proguide::promp::{Demo, FitConfig, ProMp};
use proguide::relevance::RelevanceConfig;
use proguide::tasks::beam::{interpolate, BeamTask, BEAM_HALF_EXTENTS};
use proguide::teleop::{Assist, Device, GuideAssist, OperatorModel, Trial, TrialConfig};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// `kr_max` (N m/rad) of the stronger rotational guide of the variants.
pub const STRONG_KR_MAX: f64 = 15.0;

/// `tau_max` (N m) of the stronger rotational guide of the variants: the
/// peak torque of the paper's Haption Virtuose 6D.
pub const STRONG_TAU_MAX: f64 = 3.0;

/// Settings of the beam experiment (defaults: the paper's §5.1 values and the
/// documented operator model).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BeamSettings {
    /// Unguided trials the ProMP is fitted to (10, as in the paper).
    pub fit_trials: usize,
    /// Trials per condition in the study.
    pub study_trials: usize,
    /// Basis functions per DoF.
    pub basis: usize,
    /// Time steps of the ProMP.
    pub steps: usize,
    /// Reward temperature `beta`.
    pub beta: f64,
    /// Weight of the length term `beta_l`.
    pub beta_l: f64,
    /// Weight of the jerk term `beta_j`.
    pub beta_j: f64,
    /// PRO iterations per problem.
    pub iterations: usize,
    /// Convergence threshold of PRO (default `f64::MIN_POSITIVE`: never met,
    /// so both problems run all their iterations, as in the paper).
    pub epsilon: f64,
    /// PRO samples per objective and iteration.
    pub samples: usize,
    /// Relevance settings (Algorithm 1) of the position problem.
    pub relevance: RelevanceConfig,
    /// Relevance settings of the orientation problem.
    pub orientation_relevance: RelevanceConfig,
    /// Length (m) by which the orientation problem multiplies rotation
    /// vectors: with a length `L` its objectives measure orientation errors,
    /// lengths and jerks as displacements of a point `L` from the beam's
    /// centre. Default 1: plain radians (a variant uses the beam's half
    /// length, 0.2 m).
    pub orientation_scale: f64,
    /// Trajectories drawn from each ProMP for the collision check.
    pub check_samples: usize,
    /// The simulated operator.
    pub operator: OperatorModel,
    /// The device.
    pub device: Device,
    /// The virtual guide (the defaults of `docs/guide-protocol.md`, with a
    /// grid of 1001 phases: the mean is smooth, and the default grid of
    /// `4 (T - 1) + 1` phases would scan four times as many nodes per call
    /// at `T = 1000`).
    pub guide: GuideConfig,
    /// Simulation step, s.
    pub dt: f64,
    /// Time limit of a trial, s.
    pub time_limit: f64,
    /// Recorded poses every this many steps.
    pub record_every: usize,
    /// Also run the sensitivity variants ([`VariantSummary`] per variant of the optimization,
    /// and the guided study with an operator that never yields).
    pub variants: bool,
}

impl Default for BeamSettings {
    fn default() -> Self {
        BeamSettings {
            fit_trials: 10,
            study_trials: 100,
            basis: 10,
            steps: 1000,
            beta: 200.0,
            beta_l: 0.1,
            beta_j: 1e5,
            iterations: 150,
            epsilon: f64::MIN_POSITIVE,
            samples: 200,
            relevance: RelevanceConfig::default(),
            orientation_relevance: RelevanceConfig {
                z_rel: 3.0,
                ..RelevanceConfig::default()
            },
            orientation_scale: 1.0,
            check_samples: 200,
            operator: operator_model(&BeamTask::paper()),
            device: Device::default(),
            guide: GuideConfig {
                grid: 1001,
                ..GuideConfig::default()
            },
            dt: 0.001,
            time_limit: 15.0,
            record_every: 10,
            variants: true,
        }
    }
}

/// The default operator model with the beam task's line of sight.
pub fn operator_model(task: &BeamTask) -> OperatorModel {
    let mut m = OperatorModel::default();
    m.perception.view_dir = task.view_dir().into();
    m
}

impl BeamSettings {
    /// The PRO settings of both problems.
    pub fn optim_config(&self) -> OptimConfig {
        OptimConfig {
            beta: self.beta,
            samples: self.samples,
            relevance: self.relevance,
            max_iterations: self.iterations,
            epsilon: self.epsilon,
            ..OptimConfig::default()
        }
    }

    /// The simulation settings of one trial.
    pub fn trial_config(&self, task: &BeamTask) -> TrialConfig {
        TrialConfig {
            dt: self.dt,
            time_limit: self.time_limit,
            record_every: self.record_every,
            goal: task.goal(),
            stop_at_goal: true,
        }
    }

    fn fit_config(&self) -> FitConfig {
        FitConfig {
            basis: self.basis,
            steps: self.steps,
            ..FitConfig::default()
        }
    }
}

/// Simulate trials `0..n` of the random-stream family `(seed, purpose)`,
/// without an assist or with a guide (each trial gets its own
/// [`GuideAssist`]). In parallel; the result does not depend on the number
/// of threads.
pub fn run_trials(
    task: &BeamTask,
    settings: &BeamSettings,
    guide: Option<&Guide>,
    seed: u64,
    purpose: &str,
    n: usize,
) -> Result<Vec<Trial>> {
    let plan = task.operator_plan();
    let cfg = settings.trial_config(task);
    (0..n)
        .into_par_iter()
        .map(|i| {
            let mut rng = proguide::rng::stream(seed, purpose, i as u64);
            let mut ga = guide.map(GuideAssist::new);
            settings.operator.simulate(
                &plan,
                &settings.device,
                task,
                ga.as_mut().map(|g| g as &mut dyn Assist),
                &cfg,
                &mut rng,
            )
        })
        .collect()
}

/// Fit the 6-D pose ProMP to trials' recorded poses.
pub fn fit_trials_promp(trials: &[Trial], settings: &BeamSettings) -> Result<(PoseFrame, ProMp)> {
    let demos = trials
        .iter()
        .map(|t| Demo::from_rows(&t.pose_rows()))
        .collect::<Result<Vec<_>>>()?;
    fit_pose_promp(&demos, &settings.fit_config())
}

/// The fitted trials' numbers in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct FitSummary {
    /// Unguided trials the ProMP was fitted to.
    pub trials: usize,
    /// How many of them touched the wall.
    pub collided: usize,
    /// How many reached the end pose.
    pub completed: usize,
}

/// The optimization's numbers in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct OptimSummary {
    /// PRO iterations run (positions, orientations).
    pub iterations: [usize; 2],
    /// Why each run stopped.
    pub stopped: [String; 2],
    /// Distances of the optimized mean to the four via points, m.
    pub via_distances_m: [f64; 4],
    /// Angles of the optimized mean orientation at the via-point phases to the targets, rad.
    pub orientation_errors_rad: [f64; 4],
    /// The via-point phases.
    pub phases: [f64; 4],
    /// Whether the optimized mean trajectory is collision-free.
    pub mean_collision_free: bool,
    /// Whether the trials' ProMP's mean trajectory is collision-free.
    pub trials_mean_collision_free: bool,
    /// Seconds of both PRO runs.
    pub seconds: f64,
}

/// A variant of the optimization settings, run on the same trials to show
/// what each choice of `docs/teleoperation.md` does.
#[derive(Debug, Clone, Serialize)]
pub struct VariantSummary {
    /// Short name.
    pub name: String,
    /// What differs from the default.
    pub description: String,
    /// Fraction of the sampled trajectories that are collision-free.
    pub optimized_samples_collision_free: f64,
    /// Whether the optimized mean trajectory is collision-free.
    pub mean_collision_free: bool,
    /// Largest distance of the optimized mean to a via point, m.
    pub max_via_distance_m: f64,
    /// Largest orientation error at a via-point phase, rad.
    pub max_orientation_error_rad: f64,
}

/// The optimization variants (each changes one setting of `base`).
pub fn variants(base: &BeamSettings) -> Vec<(String, String, BeamSettings)> {
    let mut out = Vec::new();
    let mut s = base.clone();
    s.orientation_relevance.z_rel = 0.0;
    out.push((
        "z_rel_0_both".to_string(),
        "the paper's relevance (z_rel = 0) in the orientation problem too".to_string(),
        s,
    ));
    let mut s = base.clone();
    s.relevance.z_rel = 3.0;
    s.orientation_relevance.z_rel = 3.0;
    out.push((
        "z_rel_3_both".to_string(),
        "thresholded relevance (z_rel = 3) in both problems".to_string(),
        s,
    ));
    let mut s = base.clone();
    s.orientation_scale = BEAM_HALF_EXTENTS[1];
    out.push((
        "orientation_at_beam_end".to_string(),
        "orientation objectives in metres at the beam's end (rotation vectors x 0.2 m)".to_string(),
        s,
    ));
    let mut s = base.clone();
    s.steps = 100;
    out.push((
        "steps_100".to_string(),
        "T = 100 steps (the library's default) instead of 1000".to_string(),
        s,
    ));
    out
}

/// Quality numbers of an optimized ProMP.
struct Quality {
    /// Distance of the mean to each via point.
    via: [f64; 4],
    /// Orientation error at each via-point phase.
    orientation: [f64; 4],
    /// Whether the mean is collision-free.
    free: bool,
}

fn quality(task: &BeamTask, frame: &PoseFrame, opt: &BeamOptimization) -> Result<Quality> {
    let vias = task.via_poses();
    let mean_traj = opt.promp.mean_trajectory();
    let mean_poses = frame.poses(&mean_traj)?;
    let mut via_d = [0.0; 4];
    let mut orient_e = [0.0; 4];
    for k in 0..4 {
        via_d[k] = mean_poses
            .iter()
            .map(|p| (p.position - vias[k].position).norm())
            .fold(f64::INFINITY, f64::min);
        let step = (opt.phases[k] * (opt.promp.steps() - 1) as f64).round() as usize;
        orient_e[k] = pose::angle_between(&mean_poses[step].orientation, &vias[k].orientation);
    }
    Ok(Quality {
        via: via_d,
        orientation: orient_e,
        free: !task.trajectory_collides(&mean_poses),
    })
}

fn run_variant(
    task: &BeamTask,
    fit_trials: &[Trial],
    name: String,
    description: String,
    settings: &BeamSettings,
    seed: u64,
) -> Result<VariantSummary> {
    let (frame, promp) = fit_trials_promp(fit_trials, settings)?;
    let opt = optimize_beam(task, &frame, &promp, settings, seed)?;
    let (free, _) = samples_collision_free(
        task,
        &frame,
        &opt.promp,
        settings.check_samples,
        seed,
        "beam-check-optimized",
    )?;
    let q = quality(task, &frame, &opt)?;
    Ok(VariantSummary {
        name,
        description,
        optimized_samples_collision_free: free,
        mean_collision_free: q.free,
        max_via_distance_m: q.via.iter().copied().fold(0.0, f64::max),
        max_orientation_error_rad: q.orientation.iter().copied().fold(0.0, f64::max),
    })
}

/// `summary.json` of `reproduce beam`.
#[derive(Debug, Clone, Serialize)]
pub struct BeamSummary {
    /// Trials per condition in the study.
    pub trials: usize,
    /// Without the guide.
    pub unguided: ConditionSummary,
    /// With the guide.
    pub guided: ConditionSummary,
    /// With the guide and an operator that never yields to it
    /// (`yield_rate = 0`; only when the variants run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guided_no_yield: Option<ConditionSummary>,
    /// With a stronger rotational guide (`kr_max` 15 N m/rad, `tau_max`
    /// 3 N m, the peak torque of the paper's device; only when the variants
    /// run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guided_strong_rotation: Option<ConditionSummary>,
    /// Optimization variants on the same trials (only when they run).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<VariantSummary>,
    /// Guided collision rate divided by the unguided one.
    pub collision_rate_ratio: f64,
    /// Fraction of the sampled trajectories of the optimized ProMP that are collision-free.
    pub optimized_samples_collision_free: f64,
    /// The same for the ProMP of the unguided trials.
    pub trials_samples_collision_free: f64,
    /// Samples checked per ProMP.
    pub samples_checked: usize,
    /// Mean microseconds per guide evaluation (replayed guided-trial states).
    pub guide_call_us: f64,
    /// Guide evaluations timed.
    pub guide_calls_timed: usize,
    /// The trials the ProMP was fitted to.
    pub fit: FitSummary,
    /// The two PRO problems.
    pub optimization: OptimSummary,
    /// Wall-clock seconds of the whole experiment (library part).
    pub seconds: f64,
    /// Seed.
    pub seed: u64,
    /// The settings (PRO and the operator model).
    pub settings: BeamSettings,
}

/// Everything `reproduce beam` writes and plots.
#[derive(Debug, Clone)]
pub struct BeamOutput {
    /// The headline numbers.
    pub summary: BeamSummary,
    /// The task.
    pub task: BeamTask,
    /// The unguided trials the ProMP was fitted to.
    pub fit_trials: Vec<Trial>,
    /// The pose frame of the ProMPs.
    pub frame: PoseFrame,
    /// The ProMP of the trials.
    pub trials_promp: ProMp,
    /// The optimization.
    pub optimization: BeamOptimization,
    /// Samples drawn from the optimized ProMP for the collision check.
    pub optimized_samples: Vec<Vec<f64>>,
    /// Samples drawn from the trials' ProMP.
    pub trials_samples: Vec<Vec<f64>>,
    /// The study's unguided trials.
    pub unguided: Vec<Trial>,
    /// The study's guided trials.
    pub guided: Vec<Trial>,
}

/// Run the whole experiment (module docs).
pub fn run(seed: u64, settings: &BeamSettings) -> Result<BeamOutput> {
    let t0 = Instant::now();
    let task = BeamTask::paper();
    let fit_trials = run_trials(
        &task,
        settings,
        None,
        seed,
        "beam-fit-trials",
        settings.fit_trials,
    )?;
    let (frame, trials_promp) = fit_trials_promp(&fit_trials, settings)?;
    let opt = optimize_beam(&task, &frame, &trials_promp, settings, seed)?;
    let (opt_free, optimized_samples) = samples_collision_free(
        &task,
        &frame,
        &opt.promp,
        settings.check_samples,
        seed,
        "beam-check-optimized",
    )?;
    let (trials_free, trials_samples) = samples_collision_free(
        &task,
        &frame,
        &trials_promp,
        settings.check_samples,
        seed,
        "beam-check-trials",
    )?;
    let guide = Guide::new(&opt.promp, Some(frame), &settings.guide)?;
    let unguided = run_trials(
        &task,
        settings,
        None,
        seed,
        "beam-study",
        settings.study_trials,
    )?;
    let guided = run_trials(
        &task,
        settings,
        Some(&guide),
        seed,
        "beam-study",
        settings.study_trials,
    )?;
    let mean_poses = frame.poses(&opt.promp.mean_trajectory())?;
    let u = summarize(&unguided, &mean_poses);
    let g = summarize(&guided, &mean_poses);
    let (guide_us, calls) = time_guide_calls(&guide, &guided)?;
    let q = quality(&task, &frame, &opt)?;
    let (guided_no_yield, guided_strong_rotation, variant_rows) = if settings.variants {
        let mut s = settings.clone();
        s.operator.arm.yield_rate = 0.0;
        let stubborn = run_trials(
            &task,
            &s,
            Some(&guide),
            seed,
            "beam-study",
            settings.study_trials,
        )?;
        let strong_cfg = GuideConfig {
            kr_max: STRONG_KR_MAX,
            tau_max: STRONG_TAU_MAX,
            ..settings.guide
        };
        let strong_guide = Guide::new(&opt.promp, Some(frame), &strong_cfg)?;
        let strong = run_trials(
            &task,
            settings,
            Some(&strong_guide),
            seed,
            "beam-study",
            settings.study_trials,
        )?;
        let rows = variants(settings)
            .into_par_iter()
            .map(|(name, description, vs)| {
                run_variant(&task, &fit_trials, name, description, &vs, seed)
            })
            .collect::<Result<Vec<_>>>()?;
        (
            Some(summarize(&stubborn, &mean_poses)),
            Some(summarize(&strong, &mean_poses)),
            rows,
        )
    } else {
        (None, None, Vec::new())
    };
    let stopped = |r: &OptimResult| match r.stopped {
        Stopped::Converged => "converged".to_string(),
        Stopped::MaxIterations => "max_iterations".to_string(),
    };
    let trials_mean = frame.poses(&trials_promp.mean_trajectory())?;
    let summary = BeamSummary {
        trials: settings.study_trials,
        collision_rate_ratio: g.collision_rate / u.collision_rate,
        unguided: u,
        guided: g,
        guided_no_yield,
        guided_strong_rotation,
        variants: variant_rows,
        optimized_samples_collision_free: opt_free,
        trials_samples_collision_free: trials_free,
        samples_checked: settings.check_samples,
        guide_call_us: guide_us,
        guide_calls_timed: calls,
        fit: FitSummary {
            trials: fit_trials.len(),
            collided: fit_trials.iter().filter(|t| t.collided).count(),
            completed: fit_trials.iter().filter(|t| t.completed).count(),
        },
        optimization: OptimSummary {
            iterations: [opt.positions.iterations, opt.orientations.iterations],
            stopped: [stopped(&opt.positions), stopped(&opt.orientations)],
            via_distances_m: q.via,
            orientation_errors_rad: q.orientation,
            phases: opt.phases,
            mean_collision_free: q.free,
            trials_mean_collision_free: !task.trajectory_collides(&trials_mean),
            seconds: opt.seconds,
        },
        seconds: t0.elapsed().as_secs_f64(),
        seed,
        settings: settings.clone(),
    };
    Ok(BeamOutput {
        summary,
        task,
        fit_trials,
        frame,
        trials_promp,
        optimization: opt,
        optimized_samples,
        trials_samples,
        unguided,
        guided,
    })
}
