//! The point-particle task (docs/tasks.md, paper §5.2): a particle in the world
//! `[0, 10] x [0, 10]` moves from a start through the hole of a vertical
//! wall to a goal.
//!
//! An environment ([`ParticleEnv`]) places the wall
//! `x in [x_c - 1, x_c + 1]` over the full height, except the hole
//! `y in (y_c - 1, y_c + 1)`, and the goal `g = (x_g, y_g)`. Two layouts of
//! the environment vector ([`StartLayout`]):
//! - fixed start (the default): `e = (x_c, y_c, x_g, y_g)`, start
//!   `s = (0.5, 5)` ([`START`]);
//! - free start (the authors' own layout): `e = (x_s, y_s, x_c, y_c, x_g, y_g)`,
//!   the start drawn with `x_s in [0, x_c - 1.5]`, `y_s in [0, 10]`.

use crate::demonstrator::Demonstrator;
use crate::error::{check_finite, Error, Result};
use crate::geometry::WallWithHole;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The fixed start position `s` of the fixed-start layout.
pub const START: [f64; 2] = [0.5, 5.0];

pub use crate::geometry::{HOLE_HALF_HEIGHT, WALL_HALF_WIDTH};

/// Size of the square world `[0, WORLD] x [0, WORLD]`.
pub const WORLD: f64 = 10.0;

/// Smallest distance between a free start and the hole center in `x`
/// (`x_s <= x_c - 1.5`, half a unit in front of the wall).
pub const START_MARGIN: f64 = 1.5;

/// Which environment vector the particle task uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartLayout {
    /// `e = (x_c, y_c, x_g, y_g)`, start fixed at [`START`].
    #[default]
    Fixed,
    /// `e = (x_s, y_s, x_c, y_c, x_g, y_g)`, start drawn with the environment.
    Free,
}

impl StartLayout {
    /// `"fixed"` or `"free"`.
    pub fn name(&self) -> &'static str {
        match self {
            StartLayout::Fixed => "fixed",
            StartLayout::Free => "free",
        }
    }

    /// Length of the environment vector: 4 or 6.
    pub fn env_dim(&self) -> usize {
        match self {
            StartLayout::Fixed => 4,
            StartLayout::Free => 6,
        }
    }

    /// The names of the environment vector's entries, in order.
    pub fn env_names(&self) -> Vec<String> {
        let names: &[&str] = match self {
            StartLayout::Fixed => &["xc", "yc", "xg", "yg"],
            StartLayout::Free => &["xs", "ys", "xc", "yc", "xg", "yg"],
        };
        names.iter().map(|s| s.to_string()).collect()
    }

    /// The sampling range of each entry (for a free start, `x_s`'s upper
    /// bound depends on `x_c`: the widest range `[0, 8 - 1.5]` is given).
    pub fn env_ranges(&self) -> Vec<[f64; 2]> {
        let base = [[2.0, 8.0], [1.0, 9.0], [3.5, WORLD], [0.0, WORLD]];
        match self {
            StartLayout::Fixed => base.to_vec(),
            StartLayout::Free => {
                let mut v = vec![[0.0, 8.0 - START_MARGIN], [0.0, WORLD]];
                v.extend(base);
                v
            }
        }
    }
}

/// One environment of the particle task: start, hole center `(xc, yc)` and
/// goal `(xg, yg)`.
///
/// The environment vector used by the GP mapping (docs/math.md) is
/// `[xc, yc, xg, yg]` (fixed start) or `[xs, ys, xc, yc, xg, yg]` (free
/// start), see [`ParticleEnv::to_vec`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParticleEnv {
    /// The start `s` ([`START`] in the fixed layout).
    pub start: [f64; 2],
    /// x coordinate of the hole center (the wall's center line).
    pub xc: f64,
    /// y coordinate of the hole center.
    pub yc: f64,
    /// x coordinate of the goal.
    pub xg: f64,
    /// y coordinate of the goal.
    pub yg: f64,
}

impl ParticleEnv {
    /// An environment with the fixed start [`START`].
    pub const fn fixed(xc: f64, yc: f64, xg: f64, yg: f64) -> Self {
        ParticleEnv {
            start: START,
            xc,
            yc,
            xg,
            yg,
        }
    }

    /// Build from an environment vector in the given layout:
    /// `[xc, yc, xg, yg]` or `[xs, ys, xc, yc, xg, yg]`.
    ///
    /// Errors (field `env`) if the length does not match the layout or a
    /// value is not finite. The values are not required to lie in the
    /// sampling ranges.
    pub fn from_layout(e: &[f64], layout: StartLayout) -> Result<Self> {
        if e.len() != layout.env_dim() {
            return Err(Error::invalid(
                "env",
                format!(
                    "the particle task with a {} start needs {} values [{}], got {}",
                    layout.name(),
                    layout.env_dim(),
                    layout.env_names().join(", "),
                    e.len()
                ),
            ));
        }
        check_finite("env", e)?;
        Ok(match layout {
            StartLayout::Fixed => ParticleEnv::fixed(e[0], e[1], e[2], e[3]),
            StartLayout::Free => ParticleEnv {
                start: [e[0], e[1]],
                xc: e[2],
                yc: e[3],
                xg: e[4],
                yg: e[5],
            },
        })
    }

    /// Build from an environment vector `[xc, yc, xg, yg]` (fixed start).
    ///
    /// Errors (field `env`) if the length is not 4 or a value is not finite.
    pub fn from_slice(e: &[f64]) -> Result<Self> {
        Self::from_layout(e, StartLayout::Fixed)
    }

    /// The environment vector `[xc, yc, xg, yg]` (the fixed layout; the
    /// start is left out).
    pub fn to_vec(&self) -> Vec<f64> {
        vec![self.xc, self.yc, self.xg, self.yg]
    }

    /// The environment vector in `layout`.
    pub fn to_layout(&self, layout: StartLayout) -> Vec<f64> {
        match layout {
            StartLayout::Fixed => self.to_vec(),
            StartLayout::Free => vec![
                self.start[0],
                self.start[1],
                self.xc,
                self.yc,
                self.xg,
                self.yg,
            ],
        }
    }

    /// The goal `g = (xg, yg)`.
    pub fn goal(&self) -> [f64; 2] {
        [self.xg, self.yg]
    }

    /// The center of the hole `c = (xc, yc)`.
    pub fn hole_center(&self) -> [f64; 2] {
        [self.xc, self.yc]
    }

    /// The wall with its hole ([`WallWithHole`], half sizes
    /// [`WALL_HALF_WIDTH`] and [`HOLE_HALF_HEIGHT`]).
    #[inline]
    pub fn wall(&self) -> WallWithHole {
        WallWithHole {
            xc: self.xc,
            yc: self.yc,
            half_width: WALL_HALF_WIDTH,
            hole_half_height: HOLE_HALF_HEIGHT,
        }
    }

    /// Signed distance of `p` to the wall ([`WallWithHole::signed_distance`],
    /// the authors' definition). Positive is free space, negative is inside
    /// the wall.
    #[inline]
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        self.wall().signed_distance(p)
    }

    /// Draw an environment uniformly from the ranges of docs/tasks.md:
    /// `2 <= xc <= 8`, `1 <= yc <= 9`, `xc + 1.5 <= xg <= 10`, `0 <= yg <= 10`
    /// (`xg` uniform given `xc`), start [`START`]. Consumes four uniform
    /// draws, in the order `xc, yc, xg, yg`.
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let xc = rng.random_range(2.0..=8.0);
        let yc = rng.random_range(1.0..=9.0);
        let xg = rng.random_range((xc + 1.5)..=WORLD);
        let yg = rng.random_range(0.0..=WORLD);
        ParticleEnv::fixed(xc, yc, xg, yg)
    }

    /// Draw an environment in `layout`: [`ParticleEnv::sample`], then for a
    /// free start two more uniform draws `xs in [0, xc - 1.5]`,
    /// `ys in [0, 10]`.
    pub fn sample_layout<R: Rng + ?Sized>(rng: &mut R, layout: StartLayout) -> Self {
        let mut e = Self::sample(rng);
        if layout == StartLayout::Free {
            let xs = rng.random_range(0.0..=(e.xc - START_MARGIN));
            let ys = rng.random_range(0.0..=WORLD);
            e.start = [xs, ys];
        }
        e
    }

    /// The two wall boxes as `(x0, y0, x1, y1)` clipped to the world
    /// `[0, 10]^2`, for plotting: `[lower box, upper box]`. A box may be
    /// degenerate (zero height) when the hole touches the world's border.
    pub fn wall_boxes(&self) -> [[f64; 4]; 2] {
        self.wall().boxes_within(0.0, WORLD)
    }
}

/// Minimum over `t` of the signed distance to the wall along a trajectory
/// given as separate x and y slices (the clearance `min_t sd(tau(t))`); see
/// [`WallWithHole::min_signed_distance`].
///
/// # Panics
/// If `xs` and `ys` have different lengths.
#[track_caller]
pub fn min_signed_distance(env: &ParticleEnv, xs: &[f64], ys: &[f64]) -> f64 {
    env.wall().min_signed_distance(xs, ys)
}

/// [`min_signed_distance`] for a trajectory given as points (e.g. a
/// demonstration from [`particle_demonstrations`]). Not meant for hot loops.
pub fn min_signed_distance_points(env: &ParticleEnv, points: &[[f64; 2]]) -> f64 {
    env.wall().min_signed_distance_points(points)
}

/// Probability that a simulated demonstration includes the waypoint at the
/// hole's exit `(xc + 1, yc)` (see [`particle_demonstrations`]).
pub const EXIT_WAYPOINT_PROBABILITY: f64 = 0.3;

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

/// Which objective plays the role of the paper's `o_2` (docs/tasks.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParticleObjective {
    /// `walls`: minus the minimum signed distance to the wall (the authors'
    /// implementation of `o_2`; the default).
    #[default]
    Walls,
    /// `via(c)`: the minimum distance to the hole center (the paper's text).
    HoleCenter,
}

impl ParticleObjective {
    /// `"walls"` or `"hole_center"`, as in reports.
    pub fn name(&self) -> &'static str {
        match self {
            ParticleObjective::Walls => "walls",
            ParticleObjective::HoleCenter => "hole_center",
        }
    }
}

/// The particle task of docs/tasks.md for the self-improvement loop
/// ([`crate::task::Task`]): objectives `start(s)`, `walls(e)` (or
/// `via(c)`), `end(g)`; metrics start error, end error and clearance; solved
/// when both errors are at most [`ParticleTask::tolerance`] and the clearance
/// is at least [`ParticleTask::min_clearance`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ParticleTask {
    /// Time steps `T` (200).
    pub steps: usize,
    /// Basis functions per DoF `N` (10).
    pub basis: usize,
    /// Reward temperature `beta` (20, paper §5.2).
    pub beta: f64,
    /// Samples per objective per PRO iteration `S` (100).
    pub samples: usize,
    /// Maximum PRO iterations (200).
    pub max_iterations: usize,
    /// Relevance samples `S_rel` (100, docs/math.md default).
    pub relevance_samples: usize,
    /// Relevance perturbation variance `sigma_rel^2` (`1e-5`).
    pub sigma_rel2: f64,
    /// Chance-correlation threshold `z_rel` (0: the paper's Algorithm 1;
    /// docs/choices.md explains why the loop needs it).
    pub z_rel: f64,
    /// The `o_2` variant.
    pub objective: ParticleObjective,
    /// Success tolerance on the start and end errors (0.1).
    pub tolerance: f64,
    /// Minimum clearance for success (0).
    pub min_clearance: f64,
    /// Fixed start (`e = (xc, yc, xg, yg)`) or free start
    /// (`e = (xs, ys, xc, yc, xg, yg)`).
    pub start: StartLayout,
    /// Width of the basis functions (phase units; default `0.7 / (N - 1)`).
    pub width: Option<f64>,
    /// Ridge of the demonstration fit (default `1e-6`).
    pub ridge: f64,
    /// How demonstrations are resampled to `steps` (sample index or time stamps).
    pub phase: crate::promp::PhaseRule,
    /// The covariance PRO learns: diagonal (the paper's, default) or full
    /// (docs/math.md, "Full-covariance PRO"); the loop stores its diagonal.
    pub cov: crate::optimizer::CovChoice,
}

impl Default for ParticleTask {
    fn default() -> Self {
        ParticleTask {
            steps: 200,
            basis: 10,
            beta: 20.0,
            samples: 100,
            max_iterations: 200,
            relevance_samples: 100,
            sigma_rel2: 1e-5,
            z_rel: 0.0,
            objective: ParticleObjective::Walls,
            tolerance: 0.1,
            min_clearance: 0.0,
            start: StartLayout::Fixed,
            width: None,
            ridge: crate::promp::FitConfig::default().ridge,
            phase: crate::promp::PhaseRule::Index,
            cov: crate::optimizer::CovChoice::Diag,
        }
    }
}

impl ParticleTask {
    /// Check every field (docs/choices.md: errors name the field): `steps >= 2`,
    /// `basis >= 2`, the PRO settings (`beta > 0`, `samples >= 2`,
    /// `max_iterations >= 1`, `relevance_samples >= 3`, `sigma_rel2 > 0`,
    /// `z_rel >= 0`), `tolerance > 0` and a finite `min_clearance`.
    pub fn validate(&self) -> Result<()> {
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        self.basis_functions()?;
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::invalid(
                "ridge",
                format!("must be a non-negative number, got {}", self.ridge),
            ));
        }
        use crate::task::Task;
        self.optim_config().validate()?;
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::invalid(
                "tolerance",
                format!("must be a positive number, got {}", self.tolerance),
            ));
        }
        if !self.min_clearance.is_finite() {
            return Err(Error::invalid(
                "min_clearance",
                format!("must be a finite number, got {}", self.min_clearance),
            ));
        }
        Ok(())
    }

    /// The basis of this task's ProMPs (`N = basis`, `width`).
    pub fn basis_functions(&self) -> Result<crate::basis::Basis> {
        crate::basis::Basis::new(self.basis, self.width)
    }

    /// The demonstration fit settings matching this task (`T`, `N`, width
    /// and ridge).
    pub fn fit_config(&self) -> crate::promp::FitConfig {
        crate::promp::FitConfig {
            basis: self.basis,
            width: self.width,
            ridge: self.ridge,
            steps: self.steps,
            phase: self.phase,
        }
    }

    /// The environment of a vector in this task's layout.
    pub fn env(&self, e: &[f64]) -> Result<ParticleEnv> {
        ParticleEnv::from_layout(e, self.start)
    }

    /// Metrics of a trajectory given as points (e.g. a raw demonstration).
    pub fn metrics_points(&self, env: &ParticleEnv, points: &[[f64; 2]]) -> crate::task::Metrics {
        let flat: Vec<f64> = points.iter().flatten().copied().collect();
        particle_metrics(env, &flat)
    }
}

/// Start error `|tau(0) - s|`, end error `|tau(T-1) - g|` and clearance
/// `min_t sd(tau(t))` of a trajectory (`T x 2` row-major) in `env`
/// (docs/tasks.md), `s` being the environment's start. An empty trajectory gives
/// NaN errors.
pub fn particle_metrics(env: &ParticleEnv, traj: &[f64]) -> crate::task::Metrics {
    let t = traj.len() / 2;
    if t == 0 {
        return crate::task::Metrics::nan();
    }
    let g = env.goal();
    let xs: Vec<f64> = traj.chunks_exact(2).map(|p| p[0]).collect();
    let ys: Vec<f64> = traj.chunks_exact(2).map(|p| p[1]).collect();
    crate::task::Metrics {
        start_error: (xs[0] - env.start[0]).hypot(ys[0] - env.start[1]),
        end_error: (xs[t - 1] - g[0]).hypot(ys[t - 1] - g[1]),
        clearance: min_signed_distance(env, &xs, &ys),
        values: Vec::new(),
    }
}

impl crate::task::Task for ParticleTask {
    fn name(&self) -> &str {
        "particle"
    }

    fn env_dim(&self) -> usize {
        self.start.env_dim()
    }

    fn sample_env(&self, rng: &mut crate::rng::Rng) -> Vec<f64> {
        ParticleEnv::sample_layout(rng, self.start).to_layout(self.start)
    }

    fn objectives(&self, env: &[f64]) -> Result<Vec<crate::objective::Objective>> {
        use crate::objective::{Kind, Objective};
        let e = self.env(env)?;
        let o2 = match self.objective {
            ParticleObjective::Walls => Kind::Walls { wall: e.wall() },
            ParticleObjective::HoleCenter => Kind::Via {
                point: e.hole_center().to_vec(),
                dofs: None,
            },
        };
        Ok(vec![
            Objective::new(Kind::Start {
                point: e.start.to_vec(),
            }),
            Objective::new(o2),
            Objective::new(Kind::End {
                point: e.goal().to_vec(),
            }),
        ])
    }

    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> crate::task::Metrics {
        match self.env(env) {
            Ok(e) => particle_metrics(&e, mean_traj),
            Err(_) => crate::task::Metrics::nan(),
        }
    }

    fn solved(&self, m: &crate::task::Metrics) -> bool {
        m.start_error <= self.tolerance
            && m.end_error <= self.tolerance
            && m.clearance >= self.min_clearance
    }

    fn optim_config(&self) -> crate::optimizer::OptimConfig {
        crate::optimizer::OptimConfig {
            beta: self.beta,
            samples: self.samples,
            relevance: crate::relevance::RelevanceConfig {
                samples: self.relevance_samples,
                sigma2: self.sigma_rel2,
                z_rel: self.z_rel,
            },
            max_iterations: self.max_iterations,
            full_covariance: self.cov.is_full(),
            trace_mean: false,
            ..Default::default()
        }
    }

    fn shape(&self) -> crate::mapping::PrompShape {
        crate::mapping::PrompShape {
            dofs: 2,
            dof_names: vec!["x".into(), "y".into()],
            basis: self
                .basis_functions()
                .unwrap_or_else(|_| crate::basis::Basis::new(2, None).expect("2 basis functions")),
            steps: self.steps,
        }
    }

    /// The name `particle`, the start layout and the environment's names and ranges.
    fn task_info(&self) -> Option<crate::mapping::TaskInfo> {
        Some(crate::mapping::TaskInfo {
            name: "particle".into(),
            layout: Some(self.start.name().into()),
            env_names: self.start.env_names(),
            env_ranges: self.start.env_ranges(),
            source: None,
        })
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn clip_fraction(set: &[(ParticleEnv, Vec<Vec<[f64; 2]>>)]) -> f64 {
        let (mut clipped, mut total) = (0usize, 0usize);
        for (env, demos) in set {
            for d in demos {
                total += 1;
                if min_signed_distance_points(env, d) < 0.0 {
                    clipped += 1;
                }
            }
        }
        clipped as f64 / total as f64
    }

    const E: ParticleEnv = ParticleEnv::fixed(5.0, 5.0, 8.0, 2.0);

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// docs/tasks.md's definition transcribed case by case (independent of the
    /// branch-free form in `signed_distance`).
    fn reference_sd(e: &ParticleEnv, p: [f64; 2]) -> f64 {
        let (x, y) = (p[0], p[1]);
        let (x0, x1, ylo, yhi) = (e.xc - 1.0, e.xc + 1.0, e.yc - 1.0, e.yc + 1.0);
        let in_hole_y = y > ylo && y < yhi;
        if x <= x0 {
            if !in_hole_y {
                x0 - x
            } else {
                (x0 - x).hypot(y - ylo).min((x0 - x).hypot(yhi - y))
            }
        } else if x >= x1 {
            if !in_hole_y {
                x - x1
            } else {
                (x - x1).hypot(y - ylo).min((x - x1).hypot(yhi - y))
            }
        } else if y >= yhi {
            yhi - y
        } else if y <= ylo {
            y - ylo
        } else {
            (yhi - y).min(y - ylo)
        }
    }

    #[test]
    fn signed_distance_hand_computed_values() {
        // Wall x in [4, 6], hole y in (4, 6).
        let cases: [([f64; 2], f64); 17] = [
            // left of the wall, outside the hole's y-range
            ([1.0, 8.0], 3.0),
            ([3.0, 0.0], 1.0),
            ([2.0, 6.0], 2.0),
            // left, level with the hole: nearer corner (4, 4) or (4, 6)
            ([1.0, 5.0], 10f64.sqrt()),
            ([3.5, 5.8], 0.29f64.sqrt()),
            // right of the wall
            ([9.0, 7.0], 3.0),
            ([7.0, 4.5], 1.25f64.sqrt()),
            ([6.0, 3.0], 0.0),
            // inside the wall's x-range, above / below the hole (negative)
            ([5.0, 8.0], -2.0),
            ([4.5, 6.5], -0.5),
            ([5.5, 1.0], -3.0),
            // in the hole (positive)
            ([5.0, 5.0], 1.0),
            ([4.2, 5.7], 0.3),
            ([5.9, 4.25], 0.25),
            // hole corners
            ([4.0, 6.0], 0.0),
            ([6.0, 4.0], 0.0),
            ([4.0, 5.0], 1.0),
        ];
        for (p, want) in cases {
            let got = E.signed_distance(p);
            assert!((got - want).abs() < 1e-12, "sd({p:?}) = {got}, want {want}");
            assert!(close(got, reference_sd(&E, p)));
        }
    }

    #[test]
    fn signed_distance_matches_reference_on_random_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for _ in 0..200 {
            let env = ParticleEnv::sample(&mut rng);
            for _ in 0..100 {
                let p = [rng.random_range(-1.0..11.0), rng.random_range(-1.0..11.0)];
                let (a, b) = (env.signed_distance(p), reference_sd(&env, p));
                assert!(close(a, b), "{env:?} {p:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn signed_distance_continuity_and_the_documented_jump() {
        let eps = 1e-9;
        let sd = |x: f64, y: f64| E.signed_distance([x, y]);
        // Across the hole's edges y = 4 and y = 6, at every x (left, inside, right).
        for x in [1.0, 3.9, 4.0, 4.5, 5.0, 5.99, 6.0, 7.5] {
            for y in [4.0, 6.0] {
                assert!(
                    (sd(x, y - eps) - sd(x, y + eps)).abs() < 1e-6,
                    "x = {x}, y = {y}"
                );
            }
        }
        // Across the wall faces inside the hole: both formulas give the hole's margin.
        for y in [4.3, 5.0, 5.6] {
            let m = (y - 4.0f64).min(6.0 - y);
            for x in [4.0, 6.0] {
                assert!((sd(x - eps, y) - m).abs() < 1e-6);
                assert!((sd(x + eps, y) - m).abs() < 1e-6);
            }
        }
        // Approaching a wall face outside the hole from free space: sd -> 0, and
        // the face itself (x = xc - 1 belongs to "left") is 0.
        assert!(close(sd(4.0, 8.0), 0.0) && close(sd(6.0, 1.0), 0.0));
        assert!(sd(4.0 - eps, 8.0).abs() < 1e-6);
        // Just inside, the authors' definition jumps to the vertical depth.
        assert!((sd(4.0 + eps, 8.0) + 2.0).abs() < 1e-12);
        assert!((sd(6.0 - eps, 1.0) + 3.0).abs() < 1e-12);
    }

    #[test]
    fn min_signed_distance_matches_pointwise_minimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for len in 1..14 {
            for _ in 0..50 {
                let env = ParticleEnv::sample(&mut rng);
                let xs: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..10.0)).collect();
                let ys: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..10.0)).collect();
                let want = xs
                    .iter()
                    .zip(&ys)
                    .map(|(&x, &y)| reference_sd(&env, [x, y]))
                    .fold(f64::INFINITY, f64::min);
                let got = min_signed_distance(&env, &xs, &ys);
                assert!((got - want).abs() < 1e-12, "len {len}: {got} vs {want}");
            }
        }
        // Hand-computed: a straight line y = 8 from x = 0 to 10 crosses the upper
        // box; the deepest sample is at depth 8 - 6 = 2.
        let xs: Vec<f64> = (0..=100).map(|i| i as f64 / 10.0).collect();
        let ys = vec![8.0; xs.len()];
        assert!(close(min_signed_distance(&E, &xs, &ys), -2.0));
        // Through the hole center on y = 5: the closest approach is 1 (in the hole).
        let ys = vec![5.0; xs.len()];
        assert!(close(min_signed_distance(&E, &xs, &ys), 1.0));
        assert_eq!(min_signed_distance(&E, &[], &[]), f64::INFINITY);
        assert!(min_signed_distance(&E, &[1.0, f64::NAN, 2.0], &[5.0; 3]).is_nan());
        assert!(min_signed_distance(&E, &[1.0; 5], &[5.0, 5.0, 5.0, 5.0, f64::INFINITY]).is_nan());
        assert!(close(
            min_signed_distance_points(&E, &[[1.0, 8.0], [5.0, 8.0]]),
            -2.0
        ));
    }

    #[test]
    #[should_panic(expected = "same length")]
    fn min_signed_distance_rejects_ragged_input() {
        min_signed_distance(&E, &[1.0, 2.0], &[1.0]);
    }

    #[test]
    fn sample_respects_ranges() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let envs: Vec<ParticleEnv> = (0..10_000).map(|_| ParticleEnv::sample(&mut rng)).collect();
        for e in &envs {
            assert!((2.0..=8.0).contains(&e.xc), "{e:?}");
            assert!((1.0..=9.0).contains(&e.yc), "{e:?}");
            assert!(e.xg >= e.xc + 1.5 && e.xg <= 10.0, "{e:?}");
            assert!((0.0..=10.0).contains(&e.yg), "{e:?}");
        }
        let stat = |f: fn(&ParticleEnv) -> f64| {
            let v: Vec<f64> = envs.iter().map(f).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            (lo, mean, hi)
        };
        // Uniform: the extremes reach the bounds and the means are the midpoints.
        let (lo, mean, hi) = stat(|e| e.xc);
        assert!(
            lo < 2.01 && hi > 7.99 && (mean - 5.0).abs() < 0.05,
            "xc {lo} {mean} {hi}"
        );
        let (lo, mean, hi) = stat(|e| e.yc);
        assert!(
            lo < 1.01 && hi > 8.99 && (mean - 5.0).abs() < 0.07,
            "yc {lo} {mean} {hi}"
        );
        let (lo, mean, hi) = stat(|e| e.yg);
        assert!(
            lo < 0.01 && hi > 9.99 && (mean - 5.0).abs() < 0.09,
            "yg {lo} {mean} {hi}"
        );
        // xg is uniform on [xc + 1.5, 10] given xc: its relative position in
        // that interval is U(0, 1) (mean 0.5, standard error 0.003 here).
        let (lo, mean, hi) = stat(|e| (e.xg - e.xc - 1.5) / (8.5 - e.xc));
        assert!(
            lo < 0.001 && hi > 0.999 && (mean - 0.5).abs() < 0.015,
            "xg {lo} {mean} {hi}"
        );
        let (_, _, hi) = stat(|e| e.xg);
        assert!(hi > 9.99);
        let (lo, _, _) = stat(|e| e.xg - e.xc);
        assert!(lo < 1.51);
    }

    #[test]
    fn from_slice_validates_and_round_trips() {
        let e = ParticleEnv::from_slice(&[3.0, 4.0, 7.0, 1.0]).unwrap();
        assert_eq!(e, ParticleEnv::fixed(3.0, 4.0, 7.0, 1.0));
        assert_eq!(e.to_vec(), vec![3.0, 4.0, 7.0, 1.0]);
        assert_eq!(e.goal(), [7.0, 1.0]);
        assert_eq!(e.hole_center(), [3.0, 4.0]);
        for bad in [
            &[1.0, 2.0, 3.0][..],
            &[1.0, 2.0, 3.0, 4.0, 5.0][..],
            &[][..],
        ] {
            let msg = ParticleEnv::from_slice(bad).unwrap_err().to_string();
            assert!(msg.starts_with("env:") && msg.contains("4 values"), "{msg}");
            assert!(msg.contains(&format!("got {}", bad.len())), "{msg}");
        }
        let msg = ParticleEnv::from_slice(&[1.0, f64::NAN, 3.0, 4.0])
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("env:") && msg.contains("index 1"), "{msg}");
        assert!(ParticleEnv::from_slice(&[1.0, 2.0, f64::INFINITY, 4.0]).is_err());
    }

    #[test]
    fn wall_boxes_are_clipped_to_the_world() {
        assert_eq!(
            E.wall_boxes(),
            [[4.0, 0.0, 6.0, 4.0], [4.0, 6.0, 6.0, 10.0]]
        );
        let low = ParticleEnv::fixed(2.0, 1.0, 5.0, 5.0);
        assert_eq!(
            low.wall_boxes(),
            [[1.0, 0.0, 3.0, 0.0], [1.0, 2.0, 3.0, 10.0]]
        );
        let odd = ParticleEnv::fixed(9.5, 9.5, 10.0, 5.0);
        assert_eq!(
            odd.wall_boxes(),
            [[8.5, 0.0, 10.0, 8.5], [8.5, 10.0, 10.0, 10.0]]
        );
        // Points inside a box have negative signed distance, its center included.
        for b in E.wall_boxes() {
            let c = [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0];
            assert!(E.signed_distance(c) < 0.0);
        }
    }

    #[test]
    fn particle_demos_clip_often_and_start_and_end_near_targets() {
        for seed in 0..5 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let set = particle_demonstrations(&mut rng, 30, 3);
            assert_eq!(set.len(), 30);
            for (env, demos) in &set {
                assert_eq!(demos.len(), 3);
                for d in demos {
                    assert!((80..=300).contains(&d.len()));
                    let s = d[0];
                    let e = d[d.len() - 1];
                    let g = env.goal();
                    assert!(
                        (s[0] - START[0]).hypot(s[1] - START[1]) < 0.5,
                        "start {s:?}"
                    );
                    assert!(
                        (e[0] - g[0]).hypot(e[1] - g[1]) < 0.5,
                        "end {e:?} goal {g:?}"
                    );
                }
            }
            let f = clip_fraction(&set);
            assert!(f >= 0.3, "seed {seed}: clip fraction {f}");
            // Imperfect, not hopeless: most demonstrations get through.
            assert!(f <= 0.65, "seed {seed}: clip fraction {f}");
        }
    }

    #[test]
    fn particle_demos_are_deterministic() {
        let a = particle_demonstrations(&mut ChaCha8Rng::seed_from_u64(1), 4, 3);
        let b = particle_demonstrations(&mut ChaCha8Rng::seed_from_u64(1), 4, 3);
        assert_eq!(a, b);
        let c = particle_demonstrations(&mut ChaCha8Rng::seed_from_u64(2), 4, 3);
        assert_ne!(a[0].0, c[0].0);
    }
}
