//! The loop's shared setup: the initial mapping, the held-out set and the baseline.

use super::*;

/// The fixed parts of a loop run: the PRO settings, the mean-trajectory
/// computation, the mode scorer and the initial (GPR-only) mapping.
pub(super) struct Setup<'a> {
    pub(super) task: TaskRef<'a>,
    pub(super) shape: PrompShape,
    pub(super) optim: OptimConfig,
    pub(super) traj: Trajectories,
    pub(super) baseline: ModalMapping,
    /// Whether the mapping keeps modes (else everything is [`Mode::SINGLE`]).
    pub(super) modal: bool,
    /// The mode of each initial entry, in dataset order; `None` for an entry
    /// whose mean goes through an obstacle ([`Task::through_obstacle`]),
    /// which is kept out of the mapping.
    pub(super) labels: Vec<Option<Mode>>,
    pub(super) scorer: Scorer,
    /// The automatic choice of `alpha` ([`LoopConfig::auto_alpha`]).
    pub(super) kernel: Option<KernelTracker>,
}

pub(super) fn setup<'a>(
    task_ref: TaskRef<'a>,
    init: Dataset,
    cfg: &LoopConfig,
    timing: &mut LoopTiming,
) -> Result<Setup<'a>> {
    let task = task_ref.get();
    cfg.validate()?;
    let shape = task.shape();
    shape.validate()?;
    check_init(task, &shape, &init)?;
    let mut optim = task.optim_config();
    // The trace is not used here; skipping it changes no result.
    optim.trace_mean = false;
    optim.validate()?;
    let traj = Trajectories::new(&shape);
    let obstacles = match cfg.modes {
        ModeSetting::Task => task.obstacles(),
        ModeSetting::Single => Vec::new(),
    };
    let modal = !obstacles.is_empty();
    let t = Instant::now();
    let (envs, means, vars) = init;
    let labels: Vec<Option<Mode>> = if modal {
        envs.par_iter()
            .zip(means.par_iter())
            .map(|(e, m)| {
                let traj = traj.of(m);
                (!task.through_obstacle(e, &traj)).then(|| task.mode(e, &traj))
            })
            .collect()
    } else {
        vec![Some(Mode::SINGLE); envs.len()]
    };
    let kept = labels.iter().filter(|l| l.is_some()).count();
    if kept == 0 {
        return Err(Error::invalid(
            "init",
            format!(
                "every one of the {} initial entries passes through an obstacle of the {} task: \
                 no mode has data",
                envs.len(),
                task.name()
            ),
        ));
    }
    let auto = cfg.auto_alpha.as_ref();
    let (baseline, kernel) = if kept == envs.len() {
        let modes = labels.iter().map(|l| l.expect("kept")).collect();
        fit_modal(auto, cfg.gp, obstacles, envs, means, vars, modes)?
    } else {
        let (mut e2, mut m2, mut v2, mut l2) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (((e, m), v), l) in envs.into_iter().zip(means).zip(vars).zip(&labels) {
            if let Some(l) = l {
                e2.push(e);
                m2.push(m);
                v2.push(v);
                l2.push(*l);
            }
        }
        fit_modal(auto, cfg.gp, obstacles, e2, m2, v2, l2)?
    };
    timing.fit = t.elapsed().as_secs_f64();
    let scorer = Scorer::new(&shape, cfg.score)?;
    Ok(Setup {
        task: task_ref.clone(),
        shape,
        optim,
        traj,
        baseline,
        modal,
        labels,
        scorer,
        kernel,
    })
}

impl Setup<'_> {
    /// The pre-optimization metrics of the best mode and the job for
    /// environment `i` from the inferred `(mode, mean, var)` of every mode:
    /// PRO from the best mode, and from the second too when the two are
    /// within the margin.
    pub(super) fn job(
        &self,
        cfg: &LoopConfig,
        i: usize,
        env: &[f64],
        cands: &[(Mode, &[f64], &[f64])],
    ) -> Result<(Metrics, Job)> {
        let bend = |k: usize| -> Option<Vec<f64>> {
            (self.modal && cfg.mode_start > 0.0)
                .then(|| {
                    crate::modes::bend_into_mode(
                        self.task.get(),
                        &self.shape,
                        env,
                        cands[k].0,
                        cands[k].1,
                        cands[k].2,
                        cfg.mode_start,
                    )
                })
                .flatten()
        };
        let run = |k: usize, mean: Vec<f64>, purpose: &str| JobRun {
            mode: cands[k].0,
            mean,
            var: cands[k].2.to_vec(),
            purpose: purpose.into(),
        };
        let (pre, runs) = if cands.len() == 1 {
            let pre = self.task.get().metrics(env, &self.traj.of(cands[0].1));
            (pre, vec![run(0, cands[0].1.to_vec(), "pro")])
        } else {
            let scored = self.scorer.score(self.task.get(), env, cands)?;
            let at = |m: Mode| {
                cands
                    .iter()
                    .position(|c| c.0 == m)
                    .expect("a scored mode is a candidate")
            };
            let (b, s) = (at(scored[0].mode), at(scored[1].mode));
            let mut runs = Vec::with_capacity(3);
            // The best mode; a start that goes through an obstacle or
            // passes it on the wrong side is bent into its mode, and PRO
            // runs from the inference as it is too.
            let bent = bend(b);
            let best_bent = bent.is_some();
            match bent {
                Some(m) => {
                    runs.push(run(b, m, "pro"));
                    runs.push(run(b, cands[b].1.to_vec(), "pro-plain"));
                }
                None => runs.push(run(b, cands[b].1.to_vec(), "pro")),
            }
            // The second mode when it scores within the margin, or when the
            // best one had to be bent (the obstacle stands in the way: both
            // ways round are worth trying).
            if best_bent || within_margin(&scored[0], &scored[1], self.optim.beta, cfg.mode_margin)
            {
                let m = bend(s).unwrap_or_else(|| cands[s].1.to_vec());
                runs.push(run(s, m, "pro-alt"));
            }
            (scored[0].metrics.clone(), runs)
        };
        Ok((
            pre,
            Job {
                index: i,
                seed: cfg.seed,
                env: env.to_vec(),
                runs,
            },
        ))
    }

    /// Judge one run's outcome, started from `run.var`: the success test on
    /// its mean trajectory and, when solved, the entry to store (see
    /// [`StoredVariance`]) and its mode.
    pub(super) fn judge_run(
        &self,
        cfg: &LoopConfig,
        env: &[f64],
        run: &JobRun,
        o: RunOutcome,
        with_cost: bool,
    ) -> Result<ProOutcome> {
        if o.error.is_some() || o.mean.len() != run.mean.len() {
            return Ok(ProOutcome {
                optimized: Metrics::nan(),
                solved: false,
                iterations: o.iterations,
                stopped: o.stopped,
                error: o
                    .error
                    .or_else(|| Some("PRO returned no distribution".into())),
                store: None,
                capped_weights: 0,
                start_mode: run.mode,
                mode: run.mode,
                cost: f64::INFINITY,
            });
        }
        let traj = self.traj.of(&o.mean);
        let post = self.task.get().metrics(env, &traj);
        let solved = self.task.get().solved(&post);
        let mode = if self.modal {
            self.task.get().mode(env, &traj)
        } else {
            Mode::SINGLE
        };
        let cost = if with_cost {
            self.scorer.cost(self.task.get(), env, &traj)?
        } else {
            f64::NAN
        };
        let mut capped_weights = 0;
        let store = solved.then(|| {
            let var: Vec<f64> = o
                .var
                .iter()
                .zip(&run.var)
                .map(|(&v, &vi)| match cfg.stored_variance {
                    StoredVariance::CapAtInferred if v > vi => {
                        capped_weights += 1;
                        vi
                    }
                    _ => v,
                })
                .map(|v| v.max(cfg.gp.var_floor))
                .collect();
            (o.mean.clone(), var)
        });
        Ok(ProOutcome {
            optimized: post,
            solved,
            iterations: o.iterations,
            stopped: o.stopped,
            error: None,
            store,
            capped_weights,
            start_mode: run.mode,
            mode,
            cost,
        })
    }

    /// Judge a job's outcome and keep the better run (solved first, then
    /// the lower sum of objectives on the optimized mean).
    pub(super) fn judge(
        &self,
        cfg: &LoopConfig,
        job: &Job,
        out: JobOutcome,
    ) -> Result<(ProOutcome, usize)> {
        let (best, _, n) = self.judge_all(cfg, job, out)?;
        Ok((best, n))
    }

    /// [`Setup::judge`], also returning the other solved runs whose results
    /// lie in other modes than the kept one (one per mode, the better first).
    pub(super) fn judge_all(
        &self,
        cfg: &LoopConfig,
        job: &Job,
        out: JobOutcome,
    ) -> Result<(ProOutcome, Vec<ProOutcome>, usize)> {
        if out.runs.len() != job.runs.len() || out.index != job.index {
            return Err(Error::invalid(
                "outcome",
                format!(
                    "the outcome of job {} has {} runs, the job {}",
                    out.index,
                    out.runs.len(),
                    job.runs.len()
                ),
            ));
        }
        let n = job.runs.len();
        let mut judged: Vec<ProOutcome> = job
            .runs
            .iter()
            .zip(out.runs)
            .map(|(r, o)| self.judge_run(cfg, &job.env, r, o, n > 1))
            .collect::<Result<_>>()?;
        if n == 1 {
            return Ok((judged.pop().expect("one run"), Vec::new(), 1));
        }
        let best = (0..n)
            .reduce(|a, b| {
                let (x, y) = (&judged[a], &judged[b]);
                let cx = if x.cost.is_finite() {
                    x.cost
                } else {
                    f64::INFINITY
                };
                let cy = if y.cost.is_finite() {
                    y.cost
                } else {
                    f64::INFINITY
                };
                if y.solved && !x.solved || (y.solved == x.solved && cy < cx) {
                    b
                } else {
                    a
                }
            })
            .expect("two runs");
        let kept = judged.swap_remove(best);
        let mut others: Vec<ProOutcome> = judged
            .into_iter()
            .filter(|j| j.solved && j.mode != kept.mode)
            .collect();
        let key = |c: f64| if c.is_finite() { c } else { f64::INFINITY };
        others.sort_by(|a, b| key(a.cost).total_cmp(&key(b.cost)));
        let mut seen = vec![kept.mode];
        others.retain(|o| {
            let fresh = !seen.contains(&o.mode);
            seen.push(o.mode);
            fresh
        });
        Ok((kept, others, n))
    }

    /// The best mode's metrics of a modal mapping at each environment of
    /// `seq`, and the chosen modes: for one mode, the mean's metrics (one
    /// mean query each); for several, every mode scored ([`Scorer`]) with
    /// the fast path's variances.
    pub(super) fn best_metrics(
        &self,
        map: &ModalMapping,
        seq: &[Vec<f64>],
    ) -> Result<(Vec<Metrics>, Vec<Mode>)> {
        if let Some(single) = map.as_single() {
            let mode = map.modes()[0].0;
            let ms: Vec<Metrics> = seq
                .par_iter()
                .map(|e| {
                    Ok(self
                        .task
                        .get()
                        .metrics(e, &self.traj.of(&single.query_mean(e)?)))
                })
                .collect::<Result<_>>()?;
            return Ok((ms, vec![mode; seq.len()]));
        }
        let fast = map.fast_paths(SCORE_FAST_TOL)?;
        let per: Vec<(Metrics, Mode)> = seq
            .par_iter()
            .map(|e| {
                let q = fast.query(e)?;
                let cands: Vec<(Mode, &[f64], &[f64])> =
                    q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
                let best = self
                    .scorer
                    .score(self.task.get(), e, &cands)?
                    .swap_remove(0);
                Ok((best.metrics, best.mode))
            })
            .collect::<Result<_>>()?;
        Ok(per.into_iter().unzip())
    }

    /// Evaluate both mappings on the held-out set and assemble the result.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn finish(
        self,
        cfg: &LoopConfig,
        records: Vec<EnvRecord>,
        mapping: ModalMapping,
        mut timing: LoopTiming,
        jitter_events: usize,
        t_start: Instant,
    ) -> Result<LoopResult> {
        let task_ref = self.task.clone();
        let task = task_ref.get();
        let kernel = self.kernel.as_ref().map(|k| k.report(&mapping));
        let t = Instant::now();
        let held_out_envs: Vec<Vec<f64>> = (0..cfg.held_out)
            .map(|i| task.sample_env(&mut stream(cfg.held_out_seed, "held-out", i as u64)))
            .collect();
        let (held_out_gpr_pro, held_out_modes) = self.best_metrics(&mapping, &held_out_envs)?;
        let (held_out_gpr_only, _) = self.best_metrics(&self.baseline, &held_out_envs)?;
        timing.held_out = t.elapsed().as_secs_f64();
        let solved_fn = |m: &Metrics| task.solved(m);
        let solved = records.iter().filter(|r| r.solved).count();
        Ok(LoopResult {
            solved,
            unsolved: records.len() - solved,
            records,
            gpr_pro: HeldOut::from_metrics(&held_out_gpr_pro, solved_fn),
            gpr_only: HeldOut::from_metrics(&held_out_gpr_only, solved_fn),
            mapping,
            baseline: self.baseline,
            held_out_envs,
            held_out_gpr_pro,
            held_out_gpr_only,
            held_out_modes,
            seconds: t_start.elapsed().as_secs_f64(),
            timing,
            jitter_events,
            kernel,
        })
    }

    /// After an entry of `mode` was added or replaced: the automatic choice
    /// of `alpha` counts it and re-chooses (refits) that mode when due.
    pub(super) fn stored(
        &mut self,
        mapping: &mut ModalMapping,
        mode: Mode,
        i: usize,
    ) -> Result<()> {
        match self.kernel.as_mut() {
            Some(k) => k.changed(mapping, mode, i),
            None => Ok(()),
        }
    }
}

/// The record of environment `i` after PRO.
pub(super) fn record(
    i: usize,
    env: &[f64],
    pre: Metrics,
    gpr_only: Metrics,
    o: ProOutcome,
    pro_runs: usize,
    mapping: &ModalMapping,
) -> EnvRecord {
    EnvRecord {
        index: i,
        env: env.to_vec(),
        gpr_pro: pre,
        gpr_only,
        optimized: o.optimized,
        solved: o.solved,
        pro_iterations: o.iterations,
        pro_stopped: o.stopped,
        pro_error: o.error,
        capped_weights: o.capped_weights,
        jitter: mapping.jitter(),
        dataset_size: mapping.len(),
        start_mode: o.start_mode,
        mode: o.mode,
        pro_runs,
    }
}

/// The `(mode, mean, var)` candidates of a modal inference.
pub(super) fn candidates(inf: &ModalInference) -> Vec<(Mode, &[f64], &[f64])> {
    inf.modes
        .iter()
        .map(|(m, i)| (*m, &i.mean[..], &i.var[..]))
        .collect()
}
