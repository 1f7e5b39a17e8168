//! The whole loop in one call (`run_loop`, `run_refine_loop`).

use super::*;

/// Run the self-improvement loop (docs/math.md) for `task`, starting from the
/// dataset `init = (envs, means, vars)` (demonstrations plus prior
/// knowledge; per-environment weight means and variances), and evaluate
/// both methods on the held-out set. See the [module documentation](crate::selfimprove).
pub fn run_loop(
    task: &dyn Task,
    init: Dataset,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<LoopResult> {
    let mut state = LoopState::new(task, init, cfg)?;
    let optim = state.su.optim.clone();
    while state.remaining() > 0 {
        let jobs = state.take_jobs(cfg.batch)?;
        // The batch's PRO runs beside the next inferences' solves
        // (rayon::join), which are brought up to date just before use: a
        // core that finishes its PRO run early works on them.
        let (outcomes, ()) = rayon::join(
            || -> Result<Vec<JobOutcome>> {
                if jobs.len() == 1 {
                    Ok(vec![run_job(task, &optim, &jobs[0])?])
                } else {
                    jobs.par_iter().map(|j| run_job(task, &optim, j)).collect()
                }
            },
            || state.advance(),
        );
        let outcomes = outcomes?;
        state.commit(outcomes, observer)?;
    }
    state.finish()
}

/// Where an entry of the initial dataset now lives: its mode and its index
/// in that mode's GP (`None`: in no GP, see [`Task::through_obstacle`]).
pub(super) type Location = Option<(Mode, usize)>;

/// The refinement loop of the arm experiment (paper §5.3): one inference per
/// environment **of the initial dataset**, in a seeded random order
/// (a permutation from `stream(seed, "refine-order", pass)`, a new one for
/// every pass over the dataset when `cfg.iterations` exceeds its size), PRO
/// from each inference (`stream(seed, "pro", i)`), and, when the task's
/// success test passes, the result **replaces** that environment's entry
/// (mean, variance capped as [`StoredVariance`] says) without refitting
/// ([`crate::mapping::Mapping::replace_inferred`]). With modes, every mode
/// is inferred at the entry's environment (its own mode at the stored
/// entry, the others as at any environment), PRO starts from the best (and
/// the second within the margin), and a result whose mean is in another
/// mode moves the entry to that mode's GP
/// ([`crate::mapping::Mapping::remove`], then an add). The GPR-only baseline
/// (metrics of the initial mapping's inference for the same environments)
/// and the held-out evaluation are those of [`run_loop`].
/// `EnvRecord::dataset_size` stays the dataset's size. With
/// [`LoopConfig::batch`] `B > 1`, `B` entries are inferred from one state,
/// their PRO runs go in parallel and the replacements follow in order.
///
/// Each inference at a stored environment costs a forward substitution over
/// the factors' trailing rows and each replacement a structured rewrite of
/// them (see [`StoredInference`]); deterministic for any number of threads.
pub fn run_refine_loop(
    task: &dyn Task,
    init: Dataset,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<LoopResult> {
    let t_start = Instant::now();
    let mut timing = LoopTiming::default();
    let init_envs = init.0.clone();
    let mut su = setup(task.into(), init, cfg, &mut timing)?;
    let mut mapping = su.baseline.clone();
    let m = init_envs.len();
    // Where each initial entry lives: the modal fit keeps each mode's
    // entries in dataset order.
    let mut loc: Vec<Location> = Vec::with_capacity(m);
    {
        let mut counts: std::collections::BTreeMap<Mode, usize> = Default::default();
        for label in &su.labels {
            loc.push(label.map(|mode| {
                let c = counts.entry(mode).or_insert(0);
                *c += 1;
                (mode, *c - 1)
            }));
        }
    }

    // The order: seeded permutations of the stored environments.
    let mut order = Vec::with_capacity(cfg.iterations);
    let mut pass = 0u64;
    while order.len() < cfg.iterations {
        let mut perm: Vec<usize> = (0..m).collect();
        let mut rng = stream(cfg.seed, "refine-order", pass);
        for i in (1..m).rev() {
            let j = rand::RngExt::random_range(&mut rng, 0..=i);
            perm.swap(i, j);
        }
        order.extend(perm.into_iter().take(cfg.iterations - order.len()));
        pass += 1;
    }
    let seq: Vec<Vec<f64>> = order.iter().map(|&j| init_envs[j].clone()).collect();

    let t = Instant::now();
    let (gpr_only, _) = su.best_metrics(&su.baseline, &seq)?;
    timing.baseline = t.elapsed().as_secs_f64();

    let mut records = Vec::with_capacity(cfg.iterations);
    let mut jitter_events = 0;
    let mut i = 0;
    while i < order.len() {
        let end = (i + cfg.batch).min(order.len());
        // Infer every entry of the batch from the current state.
        let t = Instant::now();
        let mut batch = Vec::with_capacity(end - i);
        for (k, &j) in order.iter().enumerate().take(end).skip(i) {
            let infs = match loc[j] {
                Some((mode, q)) => {
                    debug_assert_eq!(
                        mapping.get(mode).map(|g| g.envs()[q].as_slice()),
                        Some(init_envs[j].as_slice()),
                        "entry {j} is not where the loop thinks"
                    );
                    mapping.infer_at_stored(mode, q)?
                }
                None => mapping
                    .infer(&seq[k])?
                    .modes
                    .into_iter()
                    .map(|(m, i)| (m, ModeInference::Plain(i)))
                    .collect(),
            };
            let cands: Vec<(Mode, &[f64], &[f64])> =
                infs.iter().map(|(m, x)| (*m, x.mean(), x.var())).collect();
            let (pre, job) = su.job(cfg, k, &seq[k], &cands)?;
            batch.push((j, job, infs, pre));
        }
        timing.infer += t.elapsed().as_secs_f64();

        let t = Instant::now();
        let outcomes: Vec<JobOutcome> = if batch.len() == 1 {
            vec![run_job(task, &su.optim, &batch[0].1)?]
        } else {
            batch
                .par_iter()
                .map(|(_, job, _, _)| run_job(task, &su.optim, job))
                .collect::<Result<_>>()?
        };
        timing.pro += t.elapsed().as_secs_f64();

        for ((j, job, infs, pre), out) in batch.into_iter().zip(outcomes) {
            let k = job.index;
            let (mut o, extras, runs) = su.judge_all(cfg, &job, out)?;
            // Solutions in other modes than the kept one join their modes' GPs.
            for mut x in extras {
                if let Some((mean, var)) = x.store.take() {
                    mapping.add(x.mode, seq[k].clone(), mean, var)?;
                    su.stored(&mut mapping, x.mode, k)?;
                }
            }
            if let Some((mean, var)) = o.store.take() {
                let t = Instant::now();
                let level = mapping.jitter();
                match loc[j] {
                    Some((from, q)) if o.mode == from => {
                        let stored = infs.into_iter().find_map(|(m, x)| match x {
                            ModeInference::Stored(s) if m == from && s.index == q => Some(s),
                            _ => None,
                        });
                        let stored: StoredInference = match stored {
                            Some(s) => s,
                            None => mapping
                                .get(from)
                                .expect("the entry's mode exists")
                                .infer_stored(q)?,
                        };
                        mapping.replace_inferred(from, stored, mean, var)?;
                    }
                    other => {
                        if let Some((from, q)) = other {
                            mapping.remove(from, q)?;
                            for l in loc.iter_mut().flatten() {
                                if l.0 == from && l.1 > q {
                                    l.1 -= 1;
                                }
                            }
                        }
                        let to_len = mapping.get(o.mode).map_or(0, |g| g.len());
                        let plain = infs.into_iter().find_map(|(m, x)| match x {
                            ModeInference::Plain(p) if m == o.mode => Some(p),
                            _ => None,
                        });
                        match plain {
                            Some(p) => mapping.add_inferred(o.mode, Some(p), mean, var)?,
                            None => mapping.add(o.mode, seq[k].clone(), mean, var)?,
                        }
                        loc[j] = Some((o.mode, to_len));
                    }
                }
                if mapping.jitter() > level {
                    jitter_events += 1;
                }
                timing.add += t.elapsed().as_secs_f64();
                su.stored(&mut mapping, o.mode, k)?;
            }
            let rec = record(k, &seq[k], pre, gpr_only[k].clone(), o, runs, &mapping);
            observer.on_env(&rec, k + 1, cfg.iterations);
            records.push(rec);
        }
        i = end;
    }
    su.finish(cfg, records, mapping, timing, jitter_events, t_start)
}
