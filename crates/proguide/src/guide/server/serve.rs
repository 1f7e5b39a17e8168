//! The server: its socket loop, clients and worker jobs (`GuideServer`, `ServerHandle`).

use super::*;

/// Work for the worker thread.
pub(super) enum Job {
    /// An environment update: infer every mode, choose one from `history`.
    Env {
        addr: SocketAddr,
        seq: u64,
        env: Vec<f64>,
        history: Vec<[f64; 3]>,
    },
    /// The device moved into mode `mode` of `tracker` (or its guide is not
    /// clear and a retry is due): join it by the clear-ahead rule.
    Mode {
        tracker: Box<ModeTracker>,
        mode: usize,
        at: [f64; 3],
        join: Box<JoinSettings>,
    },
}

/// What the worker did.
pub(super) enum Done {
    Env {
        addr: SocketAddr,
        seq: u64,
        result: Result<(Guide, Option<(ModeTracker, JoinSettings)>)>,
        seconds: f64,
    },
    Mode {
        /// The tracker after the join (its current mode the joined one).
        tracker: Box<ModeTracker>,
        /// Its current mode before.
        before: usize,
        joined: Result<Joined>,
    },
}

pub(super) struct Worker {
    pub(super) jobs: SyncSender<Job>,
    pub(super) done: Receiver<Done>,
    pub(super) thread: JoinHandle<()>,
    pub(super) env_dim: usize,
}

/// A bound, ready-to-run guide server.
pub struct GuideServer {
    pub(super) socket: UdpSocket,
    pub(super) guide: Guide,
    pub(super) config: ServerConfig,
    pub(super) worker: Option<Worker>,
    /// The modes of the current environment (a multimodal mapping).
    pub(super) tracker: Option<ModeTracker>,
    /// How a mode joins the device in the current environment.
    pub(super) join: JoinSettings,
    /// A mode switch was handed to the worker and is not back yet.
    pub(super) switching: bool,
    /// The last position a pose carried.
    pub(super) last: Option<[f64; 3]>,
}

impl std::fmt::Debug for GuideServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GuideServer")
            .field("addr", &self.socket.local_addr().ok())
            .field("mapping", &self.worker.is_some())
            .finish()
    }
}

impl GuideServer {
    /// Build the initial guide and bind the socket (`127.0.0.1:0` picks an
    /// ephemeral port; see [`GuideServer::local_addr`]).
    pub fn bind(
        addr: impl ToSocketAddrs,
        source: GuideSource,
        config: ServerConfig,
    ) -> Result<GuideServer> {
        config.guide.validate()?;
        config.modes.validate()?;
        if config.max_clients == 0 || config.max_pending == 0 || config.poll.is_zero() {
            return Err(Error::invalid(
                "server",
                "max_clients, max_pending and poll must be positive",
            ));
        }
        let (guide, worker, tracker) = match source {
            GuideSource::Fixed { promp, frame } => {
                (Guide::new(&promp, frame, &config.guide)?, None, None)
            }
            GuideSource::Mapping { model, env, frame } => {
                let task = model.scoring_task()?;
                let (guide, tracker) =
                    env_guide(&model, task.as_deref(), &env, frame, &config, Vec::new())?;
                (guide, Some(spawn_worker(*model, frame, config)?), tracker)
            }
        };
        let (tracker, join) = match tracker {
            Some((t, j)) => (Some(t), j),
            None => (None, JoinSettings::default()),
        };
        let socket = UdpSocket::bind(addr).map_err(|e| Error::network("guide server socket", e))?;
        socket
            .set_read_timeout(Some(config.poll))
            .map_err(|e| Error::network("guide server socket", e))?;
        Ok(GuideServer {
            socket,
            guide,
            config,
            worker,
            tracker,
            join,
            switching: false,
            last: None,
        })
    }

    /// The modes of the current environment, when the mapping has several.
    pub fn tracker(&self) -> Option<&ModeTracker> {
        self.tracker.as_ref()
    }

    /// The bound address.
    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.socket
            .local_addr()
            .map_err(|e| Error::network("guide server socket", e))
    }

    /// The guide in place at start.
    pub fn guide(&self) -> &Guide {
        &self.guide
    }

    /// Serve until `stop` becomes true (checked at least every
    /// [`ServerConfig::poll`]). Returns the counters.
    pub fn run(mut self, stop: &AtomicBool) -> Result<ServerStats> {
        let mut buf = vec![0u8; MAX_DATAGRAM + 1];
        let mut clients: HashMap<SocketAddr, (f64, Instant)> = HashMap::new();
        let mut stats = ServerStats::default();
        let mut out = GuideOutput::default();
        let io = |e| Error::network("guide server socket", e);
        // Busy phase: non-blocking receives until `spin` after the last datagram.
        let mut last_datagram: Option<Instant> = None;
        let mut nonblocking = false;
        while !stop.load(Ordering::Relaxed) {
            let hot = last_datagram.is_some_and(|t| t.elapsed() < self.config.spin);
            if hot != nonblocking {
                self.socket.set_nonblocking(hot).map_err(io)?;
                nonblocking = hot;
            }
            let got = self.socket.recv_from(&mut buf);
            self.collect_updates(&mut stats);
            let (len, addr) = match got {
                Ok(x) => {
                    last_datagram = Some(Instant::now());
                    x
                }
                Err(e) if nonblocking && e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::hint::spin_loop();
                    continue;
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                            // An ICMP "port unreachable" from an earlier reply.
                            | std::io::ErrorKind::ConnectionReset
                            | std::io::ErrorKind::ConnectionRefused
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(io(e)),
            };
            match decode_request(&buf[..len]) {
                Ok(Message::Pose(p)) => match self.answer_pose(&p, addr, &mut clients, &mut out) {
                    Ok(()) => stats.poses += 1,
                    Err(e) => {
                        self.send_error(addr, &e, &mut stats);
                    }
                },
                Ok(Message::Env { seq, env }) => {
                    if let Err(e) = self.queue_update(addr, seq, env) {
                        self.send_error(addr, &e, &mut stats);
                    }
                }
                Ok(_) => {
                    // decode_request only returns poses and environments.
                    let e = DecodeError {
                        seq: 0,
                        code: ErrorCode::Kind,
                        message: "the server accepts kinds 1 (pose) and 2 (environment)".into(),
                    };
                    self.send_error(addr, &e, &mut stats);
                }
                Err(e) => self.send_error(addr, &e, &mut stats),
            }
        }
        stats.generation = stats.swaps;
        if let Some(w) = self.worker.take() {
            drop(w.jobs);
            let _ = w.thread.join();
        }
        Ok(stats)
    }

    /// Run on a new thread; the handle stops it.
    pub fn spawn(self) -> Result<ServerHandle> {
        let addr = self.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("proguide-guide-server".into())
            .spawn(move || self.run(&s2))
            .map_err(|e| Error::network("guide server thread", e))?;
        Ok(ServerHandle { addr, stop, thread })
    }

    pub(super) fn answer_pose(
        &mut self,
        p: &PoseMsg,
        addr: SocketAddr,
        clients: &mut HashMap<SocketAddr, (f64, Instant)>,
        out: &mut GuideOutput,
    ) -> std::result::Result<(), DecodeError> {
        let now = Instant::now();
        let prev = clients
            .get(&addr)
            .filter(|(_, t)| now.duration_since(*t) <= self.config.idle_reset)
            .map(|(z, _)| *z);
        let mut input = GuideInput {
            position: p.position,
            prev_phase: prev,
            ..GuideInput::default()
        };
        if self.guide.has_orientation() {
            let q = p.orientation;
            let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
            if !(n >= crate::pose::MIN_QUAT_NORM) {
                return Err(DecodeError {
                    seq: p.seq,
                    code: ErrorCode::Quaternion,
                    message: format!("quaternion norm {n} is not an orientation"),
                });
            }
            input.orientation = Some(q);
        }
        self.guide.eval_into(&input, out).map_err(|e| DecodeError {
            seq: p.seq,
            code: ErrorCode::Guide,
            message: e.to_string(),
        })?;
        if clients.len() >= self.config.max_clients && !clients.contains_key(&addr) {
            evict(clients, now, self.config.idle_reset);
        }
        clients.insert(addr, (out.phase, now));
        let r = ReplyMsg {
            seq: p.seq,
            force: out.force,
            torque: out.torque,
            phase: out.phase,
            stiffness: out.min_stiffness,
        };
        // A send failure (e.g. the client went away) is not the server's problem.
        let _ = self.socket.send_to(&encode_reply(&r), addr);
        self.last = Some(p.position);
        if let (Some(t), false, Some(w)) = (&mut self.tracker, self.switching, &self.worker) {
            if let Some(k) = t.observe(&p.position) {
                let job = Job::Mode {
                    tracker: Box::new(t.clone()),
                    mode: k,
                    at: p.position,
                    join: Box::new(self.join.clone()),
                };
                // Full queue: the next recorded position asks again.
                if w.jobs.try_send(job).is_ok() {
                    self.switching = true;
                }
            }
        }
        Ok(())
    }

    pub(super) fn queue_update(
        &self,
        addr: SocketAddr,
        seq: u64,
        env: Vec<f64>,
    ) -> std::result::Result<(), DecodeError> {
        let Some(w) = &self.worker else {
            return Err(DecodeError {
                seq,
                code: ErrorCode::NoMapping,
                message: "this server serves a fixed ProMP; start it with a mapping model".into(),
            });
        };
        if env.len() != w.env_dim {
            return Err(DecodeError {
                seq,
                code: ErrorCode::EnvLength,
                message: format!(
                    "the mapping expects {} environment values, got {}",
                    w.env_dim,
                    env.len()
                ),
            });
        }
        let history = self
            .tracker
            .as_ref()
            .map(|t| t.history().collect())
            .unwrap_or_else(|| self.last.into_iter().collect());
        match w.jobs.try_send(Job::Env {
            addr,
            seq,
            env,
            history,
        }) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => Err(DecodeError {
                seq,
                code: ErrorCode::Busy,
                message: format!(
                    "{} environment updates are already waiting",
                    self.config.max_pending
                ),
            }),
        }
    }

    pub(super) fn collect_updates(&mut self, stats: &mut ServerStats) {
        loop {
            let done = match &self.worker {
                Some(w) => match w.done.try_recv() {
                    Ok(d) => d,
                    Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => return,
                },
                None => return,
            };
            match done {
                Done::Env {
                    addr,
                    seq,
                    result: Ok((g, tracker)),
                    seconds,
                } => {
                    self.guide = g;
                    let (tracker, join) = match tracker {
                        Some((t, j)) => (Some(t), j),
                        None => (None, JoinSettings::default()),
                    };
                    self.tracker = tracker;
                    self.join = join;
                    self.switching = false;
                    stats.swaps += 1;
                    let ack = EnvAckMsg {
                        seq,
                        generation: stats.swaps,
                        seconds,
                    };
                    let _ = self.socket.send_to(&encode_env_ack(&ack), addr);
                }
                Done::Env {
                    addr,
                    seq,
                    result: Err(e),
                    ..
                } => {
                    let e = DecodeError {
                        seq,
                        code: ErrorCode::Inference,
                        message: e.to_string(),
                    };
                    self.send_error(addr, &e, stats);
                }
                Done::Mode {
                    mut tracker,
                    before,
                    joined,
                } => {
                    self.switching = false;
                    // A newer environment replaced the tracker meanwhile: drop it.
                    let same = self.tracker.as_ref().is_some_and(|t| {
                        t.modes().len() == tracker.modes().len()
                            && t.modes().iter().zip(tracker.modes()).all(|(a, b)| {
                                a.mode == b.mode && a.promp.weights.mean == b.promp.weights.mean
                            })
                    });
                    if let (true, Ok(j)) = (same, joined) {
                        // Keep the positions recorded since the job left.
                        if let Some(t) = self.tracker.take() {
                            let _ = tracker.adopt_history(&t);
                        }
                        self.tracker = Some(*tracker);
                        self.guide = j.guide;
                        if j.mode != before {
                            stats.mode_switches += 1;
                        }
                    }
                }
            }
        }
    }

    pub(super) fn send_error(&self, addr: SocketAddr, e: &DecodeError, stats: &mut ServerStats) {
        stats.errors += 1;
        let _ = self
            .socket
            .send_to(&encode_error(e.seq, e.code as u32, &e.message), addr);
    }
}

/// A server running on its own thread.
#[derive(Debug)]
pub struct ServerHandle {
    pub(super) addr: SocketAddr,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) thread: JoinHandle<Result<ServerStats>>,
}

impl ServerHandle {
    /// The server's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stop the server and wait for it (at most one poll period).
    pub fn stop(self) -> Result<ServerStats> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .join()
            .map_err(|_| Error::network("guide server thread", std::io::Error::other("panicked")))?
    }
}
