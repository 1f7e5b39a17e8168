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

/// Join a mode of `tracker` to the device at `at` by the clear-ahead rule
/// ([`ModeTracker::join`], preferring `prefer`) and build its guide.
pub(super) fn mode_guide(
    tracker: &mut ModeTracker,
    prefer: Option<usize>,
    at: [f64; 3],
    join: &JoinSettings,
    frame: Option<PoseFrame>,
    config: &ServerConfig,
) -> Result<Joined> {
    tracker.join(&at, prefer, join, frame, &config.guide)
}

/// [`crate::guide::env_guide`] with the server's force law and mode choice.
pub(super) fn env_guide(
    model: &MappingModel,
    task: Option<&dyn crate::task::Task>,
    env: &[f64],
    frame: Option<PoseFrame>,
    config: &ServerConfig,
    history: Vec<[f64; 3]>,
) -> Result<(Guide, Option<(ModeTracker, JoinSettings)>)> {
    crate::guide::modal::env_guide(
        model,
        task,
        env,
        frame,
        &config.guide,
        config.modes,
        history,
    )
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
            // The task that scores the modes also names their obstacles
            // (none for a model of one mode).
            let task = model.scoring_task().ok().flatten();
            while let Ok(job) = jobs_rx.recv() {
                let d = match job {
                    Job::Env {
                        addr,
                        seq,
                        env,
                        history,
                    } => {
                        let t0 = Instant::now();
                        let result =
                            env_guide(&model, task.as_deref(), &env, frame, &config, history);
                        Done::Env {
                            addr,
                            seq,
                            result,
                            seconds: t0.elapsed().as_secs_f64(),
                        }
                    }
                    Job::Mode {
                        mut tracker,
                        mode,
                        at,
                        join,
                    } => {
                        let before = tracker.current();
                        let joined =
                            mode_guide(&mut tracker, Some(mode), at, &join, frame, &config);
                        Done::Mode {
                            tracker,
                            before,
                            joined,
                        }
                    }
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
