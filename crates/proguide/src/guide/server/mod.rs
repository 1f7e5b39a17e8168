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
//!   ([`crate::mapping::MappingModel::infer`]: exact posterior mean and variance, Eqs.
//!   6–7) and builds its guide; then the serving thread swaps it in and
//!   acknowledges with kind 5 (the new generation and the build time). Poses
//!   arriving meanwhile use the old guide. A failure is answered with error 10
//!   and the old guide stays.
//! * **Modes.** With a multimodal mapping the worker infers every mode
//!   (scored with the task the model records) and the server follows the
//!   one the device is in ([`crate::guide::ModeTracker`]: the likelihood of the
//!   device's recent positions under each mode, with hysteresis, recorded
//!   every [`crate::guide::ModeSelect::every`] poses so a pose still costs one guide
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

use crate::error::{Error, Result};
use crate::guide::protocol::{
    self, decode_request, encode_env_ack, encode_error, encode_pose, encode_reply, DecodeError,
    EnvAckMsg, ErrorCode, Message, PoseMsg, ReplyMsg, MAX_DATAGRAM,
};
use crate::guide::{
    Guide, GuideConfig, GuideInput, GuideOutput, JoinSettings, Joined, ModeTracker,
};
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
    pub modes: crate::guide::ModeSelect,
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
            modes: crate::guide::ModeSelect::default(),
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

mod bench;
mod serve;
mod worker;
pub use bench::*;
pub use serve::*;
use worker::*;
