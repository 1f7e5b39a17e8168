//! The loop's view of a declared task ([`Task`]): sampling, objectives,
//! metrics, the success test and the obstacles of the modes.

use super::*;
use crate::mapping::PrompShape;
use crate::objective::objectives_from_specs;
use crate::optimizer::OptimConfig;
use crate::rng::Rng;
use crate::task::Metrics;
use rand::RngExt;

impl Task for DeclaredTask {
    fn name(&self) -> &str {
        &self.name
    }

    /// The task's name, the environment's names and ranges, and the file's
    /// text (to rebuild the task where the model is used).
    fn task_info(&self) -> Option<crate::mapping::TaskInfo> {
        Some(crate::mapping::TaskInfo {
            name: self.name.clone(),
            layout: None,
            env_names: self.env_names.clone(),
            env_ranges: self.ranges.clone(),
            source: Some(self.source.clone()),
        })
    }

    fn env_dim(&self) -> usize {
        self.env_names.len()
    }

    /// Uniform draws in the draw order (one `random_range(lo..=hi)` per entry).
    fn sample_env(&self, rng: &mut Rng) -> Vec<f64> {
        let mut env = vec![0.0; self.env_names.len()];
        for &i in &self.order {
            let lo = self.low[i].value(&env);
            let hi = self.high[i].value(&env);
            env[i] = if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            };
        }
        env
    }

    fn objectives(&self, env: &[f64]) -> Result<Vec<Objective>> {
        self.check_env(env)?;
        let specs: Vec<ObjectiveSpec> = self
            .templates
            .iter()
            .map(|t| {
                let mut spec = t.spec.clone();
                for s in &t.subst {
                    match s.term {
                        None => set_coord(&mut spec, s.slot, s.coord, env[s.entry]),
                        Some(j) => {
                            if let Some(a) = spec.add.get_mut(j) {
                                set_coord(a, s.slot, s.coord, env[s.entry]);
                            }
                        }
                    }
                }
                spec
            })
            .collect();
        let objs = objectives_from_specs(&specs)?;
        for (i, o) in objs.iter().enumerate() {
            o.kind.validate(self.dofs, &format!("objective[{i}]"))?;
            for (j, t) in o.add.iter().enumerate() {
                t.kind
                    .validate(self.dofs, &format!("objective[{i}].add[{j}]"))?;
            }
        }
        Ok(objs)
    }

    /// `values`: every objective's value on the trajectory (with its
    /// additive terms). `start_error`, `end_error`: the main term of the
    /// first `start` / `end` objective; `clearance`: minus the first
    /// `walls` or `clearance` objective's main term (NaN when the task has
    /// no such objective).
    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> Metrics {
        let Ok(objs) = self.objectives(env) else {
            return Metrics::nan();
        };
        let mut m = Metrics::nan();
        let main =
            |o: &Objective| Objective::new(o.kind.clone()).eval_trajectory(mean_traj, self.dofs);
        for o in &objs {
            match o.kind {
                Kind::Start { .. } if m.start_error.is_nan() => m.start_error = main(o),
                Kind::End { .. } if m.end_error.is_nan() => m.end_error = main(o),
                Kind::Walls { .. } | Kind::Clearance { .. } if m.clearance.is_nan() => {
                    m.clearance = -main(o)
                }
                _ => {}
            }
        }
        m.values = objs
            .iter()
            .map(|o| o.eval_trajectory(mean_traj, self.dofs))
            .collect();
        m
    }

    fn solved(&self, m: &Metrics) -> bool {
        m.values.len() == self.templates.len()
            && self
                .templates
                .iter()
                .zip(&m.values)
                .all(|(t, v)| t.success_max.is_none_or(|max| *v <= max))
    }

    fn optim_config(&self) -> OptimConfig {
        self.pro.optim_config()
    }

    fn shape(&self) -> PrompShape {
        self.fit.shape(self.dof_names.clone())
    }

    fn value_names(&self) -> Vec<String> {
        self.objective_names.clone()
    }

    /// Every `clearance` objective over two DoFs is an obstacle, named by
    /// the objective's name.
    fn obstacles(&self) -> Vec<String> {
        self.obstacle_objectives
            .iter()
            .map(|&i| self.objective_names[i].clone())
            .collect()
    }

    /// The side of each obstacle's point the trajectory passes on, in the
    /// objective's two DoFs ([`crate::task::side_of`]).
    fn mode(&self, env: &[f64], traj: &[f64]) -> crate::mapping::Mode {
        let obstacles: Vec<crate::task::PointObstacle> = self
            .obstacle_points(env)
            .into_iter()
            .map(|(o, _)| o)
            .collect();
        crate::task::modes_of(traj, self.dofs, &obstacles)
    }

    /// Each obstacle's point at `env` with the clearance its objective's
    /// `success_max` asks for ([`DeclaredTask::obstacle_clearances`]; 0 for
    /// an obstacle the success test asks nothing of, which is then never
    /// bent around).
    fn point_obstacles(&self, env: &[f64]) -> Vec<(crate::task::PointObstacle, f64)> {
        self.obstacle_points(env)
    }

    /// Closer to an obstacle's point than its clearance
    /// ([`DeclaredTask::obstacle_clearances`]) at some time step: the
    /// obstacle's objective then fails its `success_max`.
    fn through_obstacle(&self, env: &[f64], traj: &[f64]) -> bool {
        let d = self.dofs;
        self.obstacle_points(env).iter().any(|(o, c)| {
            let [a, b] = o.dofs;
            *c > 0.0
                && traj
                    .chunks_exact(d)
                    .any(|q| (q[a] - o.point[0]).hypot(q[b] - o.point[1]) < *c)
        })
    }
}
