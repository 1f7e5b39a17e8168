//! The loop as a state machine (`LoopState`: take jobs, advance, commit, finish).

use super::*;

/// The state of [`run_loop`] between batches: the mapping, the environment
/// sequence, the pipelined inferences and the records so far. Drive it
/// with [`LoopState::take_jobs`], [`run_job`] and [`LoopState::commit`]
/// (what [`run_loop`] does, and what the Python package does with an
/// executor), then [`LoopState::finish`].
pub struct LoopState<'a> {
    pub(super) su: Setup<'a>,
    pub(super) cfg: LoopConfig,
    pub(super) mapping: ModalMapping,
    pub(super) seq: Vec<Vec<f64>>,
    pub(super) gpr_only: Vec<Metrics>,
    /// Inferences of the environments from `pos` on, up to date or not.
    pub(super) current: std::collections::VecDeque<ModalInference>,
    /// Start of the next inference batch, and its partial solves.
    pub(super) next_begin: usize,
    pub(super) next: Vec<ModalInference>,
    pub(super) pos: usize,
    /// Jobs handed out and not committed: their inference and pre-optimization metrics.
    pub(super) pending: Vec<(Job, ModalInference, Metrics)>,
    pub(super) records: Vec<EnvRecord>,
    pub(super) timing: LoopTiming,
    pub(super) jitter_events: usize,
    pub(super) t_start: Instant,
    /// When the pending jobs were handed out (their PRO time runs until
    /// they are committed).
    pub(super) handed_out: Option<Instant>,
}

impl std::fmt::Debug for LoopState<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopState")
            .field("task", &self.su.task.get().name())
            .field("done", &self.records.len())
            .field("total", &self.seq.len())
            .finish_non_exhaustive()
    }
}

impl<'a> LoopState<'a> {
    /// Set up the loop of [`run_loop`]: validate, fit the initial mapping,
    /// draw the environment sequence and compute the GPR-only baseline.
    pub fn new(
        task: impl Into<TaskRef<'a>>,
        init: Dataset,
        cfg: &LoopConfig,
    ) -> Result<LoopState<'a>> {
        let t_start = Instant::now();
        let mut timing = LoopTiming::default();
        let su = setup(task.into(), init, cfg, &mut timing)?;
        let task = su.task.get();
        let mapping = su.baseline.clone();
        // The environment sequence, shared by both methods.
        let seq: Vec<Vec<f64>> = (0..cfg.iterations)
            .map(|i| task.sample_env(&mut stream(cfg.seed, "env", i as u64)))
            .collect();
        // GPR-only baseline: the dataset stays the demonstrations.
        let t = Instant::now();
        let (gpr_only, _) = su.best_metrics(&su.baseline, &seq)?;
        timing.baseline = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let n_env = seq.len();
        let batch_end = INFER_BATCH.min(n_env);
        let current = mapping.infer_many(&seq[..batch_end])?.into();
        let next =
            mapping.start_inferences(&seq[batch_end..(batch_end + INFER_BATCH).min(n_env)])?;
        timing.infer += t.elapsed().as_secs_f64();
        Ok(LoopState {
            su,
            cfg: cfg.clone(),
            mapping,
            seq,
            gpr_only,
            current,
            next_begin: batch_end,
            next,
            pos: 0,
            pending: Vec::new(),
            records: Vec::with_capacity(cfg.iterations),
            timing,
            jitter_events: 0,
            t_start,
            handed_out: None,
        })
    }

    /// Environments not yet handed out as jobs.
    pub fn remaining(&self) -> usize {
        self.seq.len() - self.pos
    }

    /// The PRO settings jobs run with.
    pub fn optim(&self) -> &OptimConfig {
        &self.su.optim
    }

    /// The mapping as it is now.
    pub fn mapping(&self) -> &ModalMapping {
        &self.mapping
    }

    /// The next `n` environments' jobs (fewer at the end), all inferred from
    /// the mapping's current state (`1 <= n <= MAX_BATCH`). Commit them with [`LoopState::commit`]
    /// before asking for more.
    pub fn take_jobs(&mut self, n: usize) -> Result<Vec<Job>> {
        if n == 0 || n > MAX_BATCH {
            return Err(Error::invalid(
                "n",
                format!("jobs per batch must be between 1 and {MAX_BATCH}, got {n}"),
            ));
        }
        if !self.pending.is_empty() {
            return Err(Error::invalid(
                "jobs",
                "commit the outcomes of the jobs handed out before taking more",
            ));
        }
        let n = n.min(self.remaining());
        let mut jobs = Vec::with_capacity(n);
        for _ in 0..n {
            let i = self.pos;
            let t = Instant::now();
            if self.current.is_empty() {
                self.refill()?;
            }
            let mut inference = self
                .current
                .pop_front()
                .expect("one inference per environment");
            self.mapping.update_inference(&mut inference)?;
            self.timing.infer += t.elapsed().as_secs_f64();
            let env = self.seq[i].clone();
            let (pre, job) = self.su.job(&self.cfg, i, &env, &candidates(&inference))?;
            jobs.push(job.clone());
            self.pending.push((job, inference, pre));
            self.pos += 1;
        }
        self.handed_out = Some(Instant::now());
        Ok(jobs)
    }

    /// Move the next inference batch in (its solves are brought up to date
    /// when used) and start the one after it.
    pub(super) fn refill(&mut self) -> Result<()> {
        let n_env = self.seq.len();
        self.current = std::mem::take(&mut self.next).into();
        self.next_begin = (self.next_begin + INFER_BATCH).min(n_env);
        self.next = self.mapping.start_inferences(
            &self.seq[self.next_begin..(self.next_begin + INFER_BATCH).min(n_env)],
        )?;
        Ok(())
    }

    /// Extend the next batch's solves by a share of the rows still to do
    /// (what [`run_loop`] does beside each batch of PRO runs): the rows left
    /// divided by the number of batches of the jobs handed out (at least
    /// one) until those solves are needed. Only when the work is done
    /// changes, never its result.
    pub fn advance(&mut self) {
        let per_batch = self.pending.len().max(1);
        let left = self.current.len().div_ceil(per_batch) + 1;
        let (mapping, next) = (&self.mapping, &mut self.next);
        mapping.advance_inferences(next, |gp, done| {
            gp.len().saturating_sub(done).div_ceil(left)
        });
    }

    /// Judge the outcomes of the jobs handed out (any order; matched by
    /// index) and add the solved results to the mapping in environment
    /// order, each to the GP of its mean's mode. The time since the jobs
    /// were handed out counts as PRO time ([`LoopTiming::pro`]).
    pub fn commit(
        &mut self,
        mut outcomes: Vec<JobOutcome>,
        observer: &mut dyn LoopObserver,
    ) -> Result<()> {
        if outcomes.len() != self.pending.len() {
            return Err(Error::invalid(
                "outcomes",
                format!(
                    "{} outcomes for {} jobs handed out",
                    outcomes.len(),
                    self.pending.len()
                ),
            ));
        }
        if let Some(t) = self.handed_out.take() {
            self.timing.pro += t.elapsed().as_secs_f64();
        }
        outcomes.sort_by_key(|o| o.index);
        let pending = std::mem::take(&mut self.pending);
        for ((job, mut inference, pre), out) in pending.into_iter().zip(outcomes) {
            let i = job.index;
            let (mut o, runs) = self.su.judge(&self.cfg, &job, out)?;
            if let Some((mean, var)) = o.store.take() {
                let t = Instant::now();
                let level = self.mapping.jitter();
                match inference.take(o.mode) {
                    Some(inf) => self.mapping.add_inferred(o.mode, Some(inf), mean, var)?,
                    None => self.mapping.add(o.mode, job.env.clone(), mean, var)?,
                }
                if self.mapping.jitter() > level {
                    self.jitter_events += 1;
                }
                self.timing.add += t.elapsed().as_secs_f64();
                self.su.stored(&mut self.mapping, o.mode, i)?;
            }
            let rec = record(
                i,
                &job.env,
                pre,
                self.gpr_only[i].clone(),
                o,
                runs,
                &self.mapping,
            );
            observer.on_env(&rec, i + 1, self.seq.len());
            self.records.push(rec);
        }
        Ok(())
    }

    /// Evaluate both mappings on the held-out set and return everything.
    pub fn finish(self) -> Result<LoopResult> {
        if !self.pending.is_empty() || self.pos < self.seq.len() {
            return Err(Error::invalid(
                "jobs",
                format!(
                    "{} of {} environments are not committed",
                    self.seq.len() - self.records.len(),
                    self.seq.len()
                ),
            ));
        }
        self.su.finish(
            &self.cfg,
            self.records,
            self.mapping,
            self.timing,
            self.jitter_events,
            self.t_start,
        )
    }
}
