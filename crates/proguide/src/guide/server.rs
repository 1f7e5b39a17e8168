//! The device endpoint: a UDP server answering poses with guide forces, and a
//! latency-measuring client ([`run_bench`]). Plain `std::net::UdpSocket`,
//! one thread serving, one worker thread for environment updates.
//!
//! # Behaviour
//! * **Poses** (kind 1) are answered at once with a force reply (kind 3),
//!   from the guide currently in place. A position-only guide ignores the
//!   quaternion; a 2-D guide uses `x, y` and replies `fz = 0`. The pose
//!   carries no velocity, so the server applies no damping.
//! * **Previous phase per client.** The server remembers the phase of the
//!   last reply for each client address (IP and port) and searches the next
//!   pose's phase near it, so several devices can share one server. A client
//!   silent for longer than [`ServerConfig::idle_reset`] (default 1 s) starts
//!   over with a search of the whole curve. At most
//!   [`ServerConfig::max_clients`] (default 1024) are remembered; beyond, the
//!   longest-silent one is forgotten. The phase is kept across a guide swap.
//! * **Environment updates** (kind 2) need a mapping (else error 7). They go
//!   to a worker thread (at most [`ServerConfig::max_pending`] waiting, else
//!   error 11) that infers the ProMP for the environment from the GP
//!   ([`crate::guide::infer_promp`]: exact posterior mean and variance, Eqs.
//!   6–7) and builds its guide; then the serving thread swaps it in and
//!   acknowledges with kind 5 (the new generation and the build time). Poses
//!   arriving meanwhile use the old guide. A failure is answered with error 10
//!   and the old guide stays.
//! * **Modes.** With a multimodal mapping the worker infers every mode
//!   (scored with the task the model records) and the server follows the
//!   one the device is in ([`super::ModeTracker`]: the likelihood of the
//!   device's recent positions under each mode, with hysteresis, recorded
//!   every [`super::ModeSelect::every`] poses so a pose still costs one guide
//!   evaluation plus a ring-buffer update). When the device moves into
//!   another mode, or an environment update arrives, the worker conditions
//!   the chosen mode's distribution on the device's last position (at the
//!   phase of its mean closest to it, at most 0.9) and the serving thread
//!   swaps the new guide in. Poses of all clients feed one tracker: serve
//!   one device per server when the mapping has modes.
//! * **Malformed datagrams** (short, long, wrong magic or kind, NaN/inf,
//!   wrong environment length, ...) are answered with an error (kind 4, codes
//!   in [`ErrorCode`]); the server keeps serving. A datagram from the server's
//!   own kinds (3, 4, 5) gets error 3.

use super::protocol::{
    self, decode_request, encode_env_ack, encode_error, encode_pose, encode_reply, DecodeError,
    EnvAckMsg, ErrorCode, Message, PoseMsg, ReplyMsg, MAX_DATAGRAM,
};
use super::{conditioned_guide, Guide, GuideConfig, GuideInput, GuideOutput, ModeTracker};
use crate::error::{Error, Result};
use crate::mapping::MappingModel;
use crate::pose::PoseFrame;
use crate::promp::ProMp;
use serde::Serialize;
use std::collections::HashMap;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Where the served distribution comes from.
#[derive(Debug, Clone)]
pub enum GuideSource {
    /// A fixed ProMP (environment updates are rejected with error 7).
    Fixed {
        /// The distribution.
        promp: ProMp,
        /// Reference orientation of a 6-D pose ProMP (`None` = identity).
        frame: Option<PoseFrame>,
    },
    /// A GP mapping and the initial environment.
    Mapping {
        /// The mapping model.
        model: Box<MappingModel>,
        /// The initial environment.
        env: Vec<f64>,
        /// Reference orientation of 6-D pose ProMPs (`None` = identity).
        frame: Option<PoseFrame>,
    },
}

/// Settings of a [`GuideServer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServerConfig {
    /// The guide's force law.
    pub guide: GuideConfig,
    /// A client silent longer than this starts over with a whole-curve phase search.
    pub idle_reset: Duration,
    /// Most clients whose phase is remembered.
    pub max_clients: usize,
    /// Most environment updates waiting for the worker.
    pub max_pending: usize,
    /// How long one blocking receive waits before checking the stop flag and
    /// the worker (default 5 ms; a finished update is also picked up after
    /// every datagram).
    pub poll: Duration,
    /// After each datagram the server busy-polls its socket (non-blocking
    /// receives, no sleep) for this long before it falls back to blocking
    /// receives (default zero: always block). A device streaming at 1 kHz
    /// keeps a spinning server in its busy phase, so a pose is picked up
    /// without the kernel's wake-up latency, at the price of one core while
    /// the device streams; an idle server costs no CPU either way. Whether
    /// it pays depends on the machine: see docs/guide-protocol.md.
    pub spin: Duration,
    /// How the mode of a multimodal mapping is followed (module docs).
    pub modes: super::ModeSelect,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            guide: GuideConfig::default(),
            idle_reset: Duration::from_secs(1),
            max_clients: 1024,
            max_pending: 4,
            poll: Duration::from_millis(5),
            spin: Duration::ZERO,
            modes: super::ModeSelect::default(),
        }
    }
}

/// Counters of a server run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ServerStats {
    /// Poses answered with a force.
    pub poses: u64,
    /// Error replies sent.
    pub errors: u64,
    /// Environment updates applied (guide swaps).
    pub swaps: u64,
    /// Generation of the guide in place at the end.
    pub generation: u64,
    /// Times the guide moved to another mode of the mapping within one
    /// environment (the device went the other way round).
    pub mode_switches: u64,
}

/// Work for the worker thread.
enum Job {
    /// An environment update: infer every mode, choose one from `history`.
    Env {
        addr: SocketAddr,
        seq: u64,
        env: Vec<f64>,
        history: Vec<[f64; 3]>,
    },
    /// The device moved into mode `mode` of `tracker`: its acting guide.
    Mode {
        tracker: Box<ModeTracker>,
        mode: usize,
        at: [f64; 3],
    },
}

/// What the worker did.
enum Done {
    Env {
        addr: SocketAddr,
        seq: u64,
        result: Result<(Guide, Option<ModeTracker>)>,
        seconds: f64,
    },
    Mode {
        tracker: Box<ModeTracker>,
        mode: usize,
        guide: Result<Guide>,
    },
}

struct Worker {
    jobs: SyncSender<Job>,
    done: Receiver<Done>,
    thread: JoinHandle<()>,
    env_dim: usize,
}

/// A bound, ready-to-run guide server.
pub struct GuideServer {
    socket: UdpSocket,
    guide: Guide,
    config: ServerConfig,
    worker: Option<Worker>,
    /// The modes of the current environment (a multimodal mapping).
    tracker: Option<ModeTracker>,
    /// A mode switch was handed to the worker and is not back yet.
    switching: bool,
    /// The last position a pose carried.
    last: Option<[f64; 3]>,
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
                let (guide, tracker) = env_guide(&model, &env, frame, &config, Vec::new())?;
                (guide, Some(spawn_worker(*model, frame, config)?), tracker)
            }
        };
        let socket = UdpSocket::bind(addr).map_err(|e| Error::io("guide server socket", e))?;
        socket
            .set_read_timeout(Some(config.poll))
            .map_err(|e| Error::io("guide server socket", e))?;
        Ok(GuideServer {
            socket,
            guide,
            config,
            worker,
            tracker,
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
            .map_err(|e| Error::io("guide server socket", e))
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
        let io = |e| Error::io("guide server socket", e);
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
            .map_err(|e| Error::io("guide server thread", e))?;
        Ok(ServerHandle { addr, stop, thread })
    }

    fn answer_pose(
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
                };
                // Full queue: the next recorded position asks again.
                if w.jobs.try_send(job).is_ok() {
                    self.switching = true;
                }
            }
        }
        Ok(())
    }

    fn queue_update(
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

    fn collect_updates(&mut self, stats: &mut ServerStats) {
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
                    self.tracker = tracker;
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
                    mode,
                    guide,
                } => {
                    self.switching = false;
                    // A newer environment replaced the tracker meanwhile: drop it.
                    let same = self.tracker.as_ref().is_some_and(|t| {
                        t.modes().len() == tracker.modes().len()
                            && t.modes().iter().zip(tracker.modes()).all(|(a, b)| {
                                a.mode == b.mode && a.promp.weights.mean == b.promp.weights.mean
                            })
                    });
                    if let (true, Ok(g)) = (same, guide) {
                        if tracker.take_over(mode).is_ok() {
                            // Keep the positions recorded since the job left.
                            if let Some(t) = self.tracker.take() {
                                let _ = tracker.adopt_history(&t);
                            }
                            self.tracker = Some(*tracker);
                            self.guide = g;
                            stats.mode_switches += 1;
                        }
                    }
                }
            }
        }
    }

    fn send_error(&self, addr: SocketAddr, e: &DecodeError, stats: &mut ServerStats) {
        stats.errors += 1;
        let _ = self
            .socket
            .send_to(&encode_error(e.seq, e.code as u32, &e.message), addr);
    }
}

fn evict(clients: &mut HashMap<SocketAddr, (f64, Instant)>, now: Instant, idle: Duration) {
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
fn mode_guide(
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
fn env_guide(
    model: &MappingModel,
    env: &[f64],
    frame: Option<PoseFrame>,
    config: &ServerConfig,
    history: Vec<[f64; 3]>,
) -> Result<(Guide, Option<ModeTracker>)> {
    let alts = model.alternatives(env)?;
    if alts.len() == 1 {
        let p = model
            .shape
            .promp(alts[0].mean.clone(), alts[0].var.clone())?;
        return Ok((Guide::new(&p, frame, &config.guide)?, None));
    }
    let cands = alts
        .into_iter()
        .map(|a| {
            Ok(super::ModeCandidate {
                mode: a.mode(),
                solved: a.score.solved,
                promp: model.shape.promp(a.mean, a.var)?,
                name: a.name,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let last = history.last().copied();
    let t = ModeTracker::new(cands, frame, &config.guide, config.modes, history)?;
    let g = mode_guide(&t, t.current(), last, frame, config)?;
    Ok((g, Some(t)))
}

fn spawn_worker(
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
        .map_err(|e| Error::io("guide environment worker thread", e))?;
    Ok(Worker {
        jobs,
        done,
        thread,
        env_dim,
    })
}

/// A server running on its own thread.
#[derive(Debug)]
pub struct ServerHandle {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Result<ServerStats>>,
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
            .map_err(|_| Error::Numerical("the guide server thread panicked".into()))?
    }
}

/// Settings of [`run_bench`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchConfig {
    /// Poses per second (`> 0`).
    pub rate: f64,
    /// Duration of the run in seconds (`> 0`).
    pub seconds: f64,
    /// Wait for each reply by busy-polling a non-blocking socket instead of
    /// a blocking receive with a timeout (the default). Busy-polling keeps
    /// the client's own wake-up latency out of the round trip, but on a
    /// 2-core machine the spinning client competes with the server for the
    /// cores and a few replies in a thousand come too late.
    pub spin: bool,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            rate: 1000.0,
            seconds: 5.0,
            spin: false,
        }
    }
}

/// Round-trip latency statistics of [`run_bench`] (microseconds).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BenchReport {
    /// Poses sent.
    pub sent: u64,
    /// Force replies received in time.
    pub received: u64,
    /// Poses without a reply before the next pose was due.
    pub lost: u64,
    /// Replies that arrived after their deadline (counted in `lost` too).
    pub late: u64,
    /// Error replies received.
    pub errors: u64,
    /// Requested rate (poses per second).
    pub rate: f64,
    /// Achieved send rate.
    pub achieved_rate: f64,
    /// Median round trip.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest round trip.
    pub max_us: f64,
    /// Mean round trip.
    pub mean_us: f64,
}

/// Send poses to a guide server at a fixed rate and measure the round-trip
/// latency of each reply. Pose `i` is `path(i as f64 / (rate * seconds))`
/// (position and `(w, x, y, z)` orientation for a normalized time in
/// `[0, 1)`). Each pose waits for its reply until the next pose is due (at
/// most one period): a reply not in by then counts as lost.
pub fn run_bench(
    addr: SocketAddr,
    config: &BenchConfig,
    path: &dyn Fn(f64) -> ([f64; 3], [f64; 4]),
) -> Result<BenchReport> {
    if !(config.rate.is_finite() && config.rate > 0.0 && config.rate <= 1e6) {
        return Err(Error::invalid(
            "rate",
            format!("must be in (0, 1e6] poses per second, got {}", config.rate),
        ));
    }
    if !(config.seconds.is_finite() && config.seconds > 0.0 && config.seconds <= 3600.0) {
        return Err(Error::invalid(
            "seconds",
            format!("must be in (0, 3600], got {}", config.seconds),
        ));
    }
    if config.rate * config.seconds > 1e7 {
        return Err(Error::invalid(
            "seconds",
            "rate * seconds must be at most 10 million poses",
        ));
    }
    let io = |e| Error::io("guide bench socket", e);
    let bind: SocketAddr = if addr.is_ipv4() {
        "0.0.0.0:0".parse().expect("address")
    } else {
        "[::]:0".parse().expect("address")
    };
    let sock = UdpSocket::bind(bind).map_err(io)?;
    sock.connect(addr).map_err(io)?;
    sock.set_nonblocking(config.spin).map_err(io)?;
    let total = (config.rate * config.seconds).round().max(1.0) as u64;
    let period = Duration::from_secs_f64(1.0 / config.rate);
    let mut rtts: Vec<f64> = Vec::with_capacity(total as usize);
    let mut report = BenchReport {
        rate: config.rate,
        ..BenchReport::default()
    };
    let mut buf = [0u8; 2048];
    let start = Instant::now();
    for i in 0..total {
        let due = start + period * (i as u32);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let (position, orientation) = path(i as f64 / total as f64);
        let msg = encode_pose(&PoseMsg {
            seq: i,
            position,
            orientation,
        });
        let t0 = Instant::now();
        sock.send(&msg).map_err(io)?;
        report.sent += 1;
        let deadline = t0 + period;
        let mut answered = false;
        loop {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            if !config.spin {
                sock.set_read_timeout(Some(deadline - now)).map_err(io)?;
            }
            match sock.recv(&mut buf) {
                Ok(n) => match protocol::decode(&buf[..n]) {
                    Ok(Message::Reply(r)) if r.seq == i => {
                        rtts.push(t0.elapsed().as_secs_f64() * 1e6);
                        answered = true;
                        break;
                    }
                    Ok(Message::Reply(_)) => report.late += 1,
                    Ok(Message::Error { seq, .. }) => {
                        report.errors += 1;
                        if seq == i {
                            break;
                        }
                    }
                    _ => {}
                },
                Err(e) if config.spin && e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::hint::spin_loop();
                    continue;
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    break
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(io(e)),
            }
        }
        if answered {
            report.received += 1;
        } else {
            report.lost += 1;
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    report.achieved_rate = report.sent as f64 / elapsed.max(1e-9);
    if !rtts.is_empty() {
        rtts.sort_by(f64::total_cmp);
        let q = |p: f64| rtts[(((rtts.len() - 1) as f64) * p).round() as usize];
        report.p50_us = q(0.5);
        report.p90_us = q(0.9);
        report.p99_us = q(0.99);
        report.max_us = *rtts.last().expect("non-empty");
        report.mean_us = rtts.iter().sum::<f64>() / rtts.len() as f64;
    }
    Ok(report)
}
