//! The worker thread that rebuilds guides off the socket loop.

use super::*;

pub(super) fn evict(
    clients: &mut HashMap<SocketAddr, (f64, Instant)>,
    now: Instant,
    idle: Duration,
) {
    clients.retain(|_, (_, t)| now.duration_since(*t) <= idle);
    let max = clients.len();
    if max > 0 {
        if let Some(oldest) = clients.iter().min_by_key(|(_, (_, t))| *t).map(|(a, _)| *a) {
            clients.remove(&oldest);
        }
    }
}

/// Condition mode `k` of `tracker` on the device at `at` (at most at
/// phase 0.9, 0.1 mm observation standard deviation) and build its guide.
pub(super) fn mode_guide(
    tracker: &ModeTracker,
    k: usize,
    at: Option<[f64; 3]>,
    frame: Option<PoseFrame>,
    config: &ServerConfig,
) -> Result<Guide> {
    let m = &tracker.modes()[k];
    match at {
        Some(x) => Ok(conditioned_guide(m, &x, 0.9, 1e-8, frame, &config.guide)?.1),
        None => Guide::new(&m.promp, frame, &config.guide),
    }
}

/// The guide for `env` and, when the model has several modes, its tracker
/// (initial mode from `history`, the guide conditioned on its last position).
pub(super) fn env_guide(
    model: &MappingModel,
    env: &[f64],
    frame: Option<PoseFrame>,
    config: &ServerConfig,
    history: Vec<[f64; 3]>,
) -> Result<(Guide, Option<ModeTracker>)> {
    let mut modes = model.infer_all(env)?;
    if modes.len() == 1 {
        let p = modes.swap_remove(0).promp;
        return Ok((Guide::new(&p, frame, &config.guide)?, None));
    }
    let cands = modes
        .into_iter()
        .map(|m| crate::guide::ModeCandidate {
            mode: m.mode(),
            solved: m.score.solved,
            promp: m.promp,
            name: m.name,
        })
        .collect::<Vec<_>>();
    let last = history.last().copied();
    let t = ModeTracker::new(cands, frame, &config.guide, config.modes, history)?;
    let g = mode_guide(&t, t.current(), last, frame, config)?;
    Ok((g, Some(t)))
}

pub(super) fn spawn_worker(
    model: MappingModel,
    frame: Option<PoseFrame>,
    config: ServerConfig,
) -> Result<Worker> {
    let (jobs, jobs_rx) = mpsc::sync_channel::<Job>(config.max_pending);
    let (done_tx, done) = mpsc::channel::<Done>();
    let env_dim = model.mapping.env_dim();
    let thread = std::thread::Builder::new()
        .name("proguide-guide-env".into())
        .spawn(move || {
            while let Ok(job) = jobs_rx.recv() {
                let d = match job {
                    Job::Env {
                        addr,
                        seq,
                        env,
                        history,
                    } => {
                        let t0 = Instant::now();
                        let result = env_guide(&model, &env, frame, &config, history);
                        Done::Env {
                            addr,
                            seq,
                            result,
                            seconds: t0.elapsed().as_secs_f64(),
                        }
                    }
                    Job::Mode { tracker, mode, at } => Done::Mode {
                        guide: mode_guide(&tracker, mode, Some(at), frame, &config),
                        tracker,
                        mode,
                    },
                };
                if done_tx.send(d).is_err() {
                    break;
                }
            }
        })
        .map_err(|e| Error::network("guide environment worker thread", e))?;
    Ok(Worker {
        jobs,
        done,
        thread,
        env_dim,
    })
}
