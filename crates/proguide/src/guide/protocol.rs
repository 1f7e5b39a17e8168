//! The guide's UDP wire format (`docs/guide-protocol.md` has the byte tables
//! and a Python client).
//!
//! Every datagram is little-endian and starts with `u32 magic =
//! 0x31445047` (the bytes `G P D 1`) and `u32 kind`:
//!
//! | kind | name | direction | length |
//! |---|---|---|---|
//! | 1 | pose | device -> server | 72: `u64 seq`, `f64 x, y, z`, `f64 qw, qx, qy, qz` |
//! | 2 | environment | device -> server | `24 + 8 n`: `u64 seq`, `u32 n`, `u32 0`, `n x f64` |
//! | 3 | force reply | server -> device | 80: `u64 seq`, `f64 fx, fy, fz, tx, ty, tz`, `f64 phase`, `f64 stiffness` |
//! | 4 | error | server -> device | `24 + len`: `u64 seq`, `u32 code`, `u32 len`, `len` bytes of UTF-8 |
//! | 5 | environment ack | server -> device | 32: `u64 seq`, `u64 generation`, `f64 seconds` |
//!
//! [`decode`] accepts every kind (servers answer kinds 3–5 with
//! [`ErrorCode::Kind`]); it never panics, whatever the bytes, and never
//! allocates except for the environment vector and an error's message.

/// First four bytes of every datagram (`b"GPD1"` little-endian).
pub const MAGIC: u32 = 0x3144_5047;
/// Kind of a pose datagram.
pub const KIND_POSE: u32 = 1;
/// Kind of an environment update.
pub const KIND_ENV: u32 = 2;
/// Kind of a force reply.
pub const KIND_REPLY: u32 = 3;
/// Kind of an error reply.
pub const KIND_ERROR: u32 = 4;
/// Kind of an environment acknowledgement.
pub const KIND_ENV_ACK: u32 = 5;
/// Length of a pose datagram.
pub const POSE_LEN: usize = 72;
/// Length of a force reply.
pub const REPLY_LEN: usize = 80;
/// Length of an environment update without its values.
pub const ENV_HEADER_LEN: usize = 24;
/// Length of an error reply without its message.
pub const ERROR_HEADER_LEN: usize = 24;
/// Length of an environment acknowledgement.
pub const ENV_ACK_LEN: usize = 32;
/// Longest error message a server sends (bytes; cut at a character boundary).
pub const MAX_MESSAGE: usize = 256;
/// Largest UDP payload over IPv4.
pub const MAX_DATAGRAM: usize = 65_507;

/// Error codes of kind-4 replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ErrorCode {
    /// Shorter than the 8-byte header.
    Short = 1,
    /// The first four bytes are not [`MAGIC`].
    Magic = 2,
    /// Unknown kind, or a kind the receiver does not accept (a server accepts 1 and 2).
    Kind = 3,
    /// Wrong length for the kind (including `n` or `len` disagreeing with the datagram's length).
    Length = 4,
    /// A NaN or infinite value.
    NonFinite = 5,
    /// The environment's length differs from the mapping's environment dimension.
    EnvLength = 6,
    /// An environment update, but the server serves a fixed ProMP (no mapping).
    NoMapping = 7,
    /// The orientation of a pose sent to a 6-D guide has (near) zero norm.
    Quaternion = 8,
    /// The reserved field of an environment update is not zero.
    Reserved = 9,
    /// Inferring the distribution for the environment, or building its guide, failed.
    Inference = 10,
    /// Too many environment updates are waiting; this one was dropped.
    Busy = 11,
    /// Evaluating the guide failed.
    Guide = 12,
}

impl ErrorCode {
    /// Every code, in order.
    pub const ALL: [ErrorCode; 12] = [
        ErrorCode::Short,
        ErrorCode::Magic,
        ErrorCode::Kind,
        ErrorCode::Length,
        ErrorCode::NonFinite,
        ErrorCode::EnvLength,
        ErrorCode::NoMapping,
        ErrorCode::Quaternion,
        ErrorCode::Reserved,
        ErrorCode::Inference,
        ErrorCode::Busy,
        ErrorCode::Guide,
    ];

    /// The code from its number.
    pub fn from_u32(v: u32) -> Option<ErrorCode> {
        ErrorCode::ALL.iter().copied().find(|c| *c as u32 == v)
    }

    /// A short name (`"short"`, `"magic"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ErrorCode::Short => "short",
            ErrorCode::Magic => "magic",
            ErrorCode::Kind => "kind",
            ErrorCode::Length => "length",
            ErrorCode::NonFinite => "non-finite",
            ErrorCode::EnvLength => "env-length",
            ErrorCode::NoMapping => "no-mapping",
            ErrorCode::Quaternion => "quaternion",
            ErrorCode::Reserved => "reserved",
            ErrorCode::Inference => "inference",
            ErrorCode::Busy => "busy",
            ErrorCode::Guide => "guide",
        }
    }
}

/// A device pose (kind 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseMsg {
    /// Sequence number, echoed in the reply.
    pub seq: u64,
    /// Position `x, y, z` (a 2-D guide uses `x, y`).
    pub position: [f64; 3],
    /// Orientation `qw, qx, qy, qz` (ignored by position-only guides).
    pub orientation: [f64; 4],
}

/// A force reply (kind 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplyMsg {
    /// The pose's sequence number.
    pub seq: u64,
    /// Force `fx, fy, fz` (`fz = 0` for a 2-D guide).
    pub force: [f64; 3],
    /// Torque `tx, ty, tz` (zero for position-only guides).
    pub torque: [f64; 3],
    /// Phase `z*` on the mean.
    pub phase: f64,
    /// The smallest stiffness across the mean at `z*`.
    pub stiffness: f64,
}

/// An environment acknowledgement (kind 5): the guide for the environment of
/// update `seq` is in place; every later pose uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvAckMsg {
    /// The update's sequence number.
    pub seq: u64,
    /// Guide generation now served (the initial guide is 0, each swap adds 1).
    pub generation: u64,
    /// Seconds spent inferring the distribution and building the guide.
    pub seconds: f64,
}

/// Any datagram of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// Kind 1.
    Pose(PoseMsg),
    /// Kind 2: sequence number and environment vector.
    Env {
        /// Sequence number, echoed in the ack.
        seq: u64,
        /// The environment vector.
        env: Vec<f64>,
    },
    /// Kind 3.
    Reply(ReplyMsg),
    /// Kind 4.
    Error {
        /// Sequence number of the offending datagram (0 when unreadable).
        seq: u64,
        /// Error code (a number outside [`ErrorCode`] is kept as is).
        code: u32,
        /// Human-readable message.
        message: String,
    },
    /// Kind 5.
    EnvAck(EnvAckMsg),
}

/// Why a datagram was rejected: the code, the sequence number when it could
/// be read (else 0), and a message.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeError {
    /// Sequence number of the datagram, 0 if unreadable.
    pub seq: u64,
    /// The error code.
    pub code: ErrorCode,
    /// What is wrong.
    pub message: String,
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn u64_at(b: &[u8], o: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[o..o + 8]);
    u64::from_le_bytes(a)
}

fn f64_at(b: &[u8], o: usize) -> f64 {
    f64::from_bits(u64_at(b, o))
}

fn err(seq: u64, code: ErrorCode, message: impl Into<String>) -> DecodeError {
    DecodeError {
        seq,
        code,
        message: message.into(),
    }
}

fn finite<const N: usize>(seq: u64, what: &str, v: &[f64; N]) -> Result<(), DecodeError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(err(
            seq,
            ErrorCode::NonFinite,
            format!("{what}: value {i} is {}", v[i]),
        ));
    }
    Ok(())
}

fn exact_len(seq: u64, kind: u32, got: usize, want: usize) -> Result<(), DecodeError> {
    if got != want {
        return Err(err(
            seq,
            ErrorCode::Length,
            format!("kind {kind} has {want} bytes, got {got}"),
        ));
    }
    Ok(())
}

/// Decode one datagram. Never panics; every rejection carries an
/// [`ErrorCode`]. Values are checked for finiteness (code 5); lengths must
/// be exact (code 4).
pub fn decode(b: &[u8]) -> Result<Message, DecodeError> {
    if b.len() < 8 {
        return Err(err(
            0,
            ErrorCode::Short,
            format!("{} bytes, the header has 8", b.len()),
        ));
    }
    let magic = u32_at(b, 0);
    if magic != MAGIC {
        return Err(err(
            0,
            ErrorCode::Magic,
            format!("magic 0x{magic:08x}, expected 0x{MAGIC:08x}"),
        ));
    }
    let kind = u32_at(b, 4);
    let seq = if b.len() >= 16 { u64_at(b, 8) } else { 0 };
    let n = b.len();
    let arr = |o: usize| -> [f64; 3] { [f64_at(b, o), f64_at(b, o + 8), f64_at(b, o + 16)] };
    match kind {
        KIND_POSE => {
            exact_len(seq, kind, n, POSE_LEN)?;
            let position = arr(16);
            let orientation = [f64_at(b, 40), f64_at(b, 48), f64_at(b, 56), f64_at(b, 64)];
            finite(seq, "position", &position)?;
            finite(seq, "orientation", &orientation)?;
            Ok(Message::Pose(PoseMsg {
                seq,
                position,
                orientation,
            }))
        }
        KIND_ENV => {
            if n < ENV_HEADER_LEN {
                return Err(err(
                    seq,
                    ErrorCode::Length,
                    format!("kind 2 has at least {ENV_HEADER_LEN} bytes, got {n}"),
                ));
            }
            let count = u32_at(b, 16) as usize;
            let reserved = u32_at(b, 20);
            if !(n - ENV_HEADER_LEN).is_multiple_of(8) || (n - ENV_HEADER_LEN) / 8 != count {
                return Err(err(
                    seq,
                    ErrorCode::Length,
                    format!(
                        "kind 2 with n = {count} has {} bytes, got {n}",
                        ENV_HEADER_LEN as u128 + 8 * count as u128
                    ),
                ));
            }
            if reserved != 0 {
                return Err(err(
                    seq,
                    ErrorCode::Reserved,
                    format!("reserved field is {reserved}, must be 0"),
                ));
            }
            let env: Vec<f64> = (0..count)
                .map(|i| f64_at(b, ENV_HEADER_LEN + 8 * i))
                .collect();
            if let Some(i) = env.iter().position(|x| !x.is_finite()) {
                return Err(err(
                    seq,
                    ErrorCode::NonFinite,
                    format!("environment: value {i} is {}", env[i]),
                ));
            }
            Ok(Message::Env { seq, env })
        }
        KIND_REPLY => {
            exact_len(seq, kind, n, REPLY_LEN)?;
            let force = arr(16);
            let torque = arr(40);
            let rest = [f64_at(b, 64), f64_at(b, 72)];
            finite(seq, "force", &force)?;
            finite(seq, "torque", &torque)?;
            finite(seq, "phase and stiffness", &rest)?;
            Ok(Message::Reply(ReplyMsg {
                seq,
                force,
                torque,
                phase: rest[0],
                stiffness: rest[1],
            }))
        }
        KIND_ERROR => {
            if n < ERROR_HEADER_LEN {
                return Err(err(
                    seq,
                    ErrorCode::Length,
                    format!("kind 4 has at least {ERROR_HEADER_LEN} bytes, got {n}"),
                ));
            }
            let code = u32_at(b, 16);
            let len = u32_at(b, 20) as usize;
            if n - ERROR_HEADER_LEN != len {
                return Err(err(
                    seq,
                    ErrorCode::Length,
                    format!(
                        "kind 4 with len = {len} has {} bytes, got {n}",
                        ERROR_HEADER_LEN as u128 + len as u128
                    ),
                ));
            }
            let message = String::from_utf8_lossy(&b[ERROR_HEADER_LEN..]).into_owned();
            Ok(Message::Error { seq, code, message })
        }
        KIND_ENV_ACK => {
            exact_len(seq, kind, n, ENV_ACK_LEN)?;
            let seconds = f64_at(b, 24);
            finite(seq, "seconds", &[seconds])?;
            Ok(Message::EnvAck(EnvAckMsg {
                seq,
                generation: u64_at(b, 16),
                seconds,
            }))
        }
        k => Err(err(seq, ErrorCode::Kind, format!("unknown kind {k}"))),
    }
}

/// Decode a datagram sent to a server: like [`decode`], but only kinds 1
/// (pose) and 2 (environment) are accepted; the server's own kinds 3–5 get
/// [`ErrorCode::Kind`] whatever their length.
pub fn decode_request(b: &[u8]) -> Result<Message, DecodeError> {
    if b.len() >= 8 && u32_at(b, 0) == MAGIC {
        let kind = u32_at(b, 4);
        if matches!(kind, KIND_REPLY | KIND_ERROR | KIND_ENV_ACK) {
            let seq = if b.len() >= 16 { u64_at(b, 8) } else { 0 };
            return Err(err(
                seq,
                ErrorCode::Kind,
                format!(
                    "kind {kind} is a reply; a server accepts kinds 1 (pose) and 2 (environment)"
                ),
            ));
        }
    }
    decode(b)
}

fn header(out: &mut [u8], kind: u32, seq: u64) {
    out[0..4].copy_from_slice(&MAGIC.to_le_bytes());
    out[4..8].copy_from_slice(&kind.to_le_bytes());
    out[8..16].copy_from_slice(&seq.to_le_bytes());
}

fn put_f64s(out: &mut [u8], o: usize, v: &[f64]) {
    for (i, x) in v.iter().enumerate() {
        out[o + 8 * i..o + 8 * i + 8].copy_from_slice(&x.to_le_bytes());
    }
}

/// Encode a pose (kind 1) into a fixed buffer.
pub fn encode_pose(m: &PoseMsg) -> [u8; POSE_LEN] {
    let mut b = [0u8; POSE_LEN];
    header(&mut b, KIND_POSE, m.seq);
    put_f64s(&mut b, 16, &m.position);
    put_f64s(&mut b, 40, &m.orientation);
    b
}

/// Encode a force reply (kind 3) into a fixed buffer.
pub fn encode_reply(m: &ReplyMsg) -> [u8; REPLY_LEN] {
    let mut b = [0u8; REPLY_LEN];
    header(&mut b, KIND_REPLY, m.seq);
    put_f64s(&mut b, 16, &m.force);
    put_f64s(&mut b, 40, &m.torque);
    put_f64s(&mut b, 64, &[m.phase, m.stiffness]);
    b
}

/// Encode an environment acknowledgement (kind 5).
pub fn encode_env_ack(m: &EnvAckMsg) -> [u8; ENV_ACK_LEN] {
    let mut b = [0u8; ENV_ACK_LEN];
    header(&mut b, KIND_ENV_ACK, m.seq);
    b[16..24].copy_from_slice(&m.generation.to_le_bytes());
    put_f64s(&mut b, 24, &[m.seconds]);
    b
}

/// Encode an environment update (kind 2).
pub fn encode_env(seq: u64, env: &[f64]) -> Vec<u8> {
    let mut b = vec![0u8; ENV_HEADER_LEN + 8 * env.len()];
    header(&mut b, KIND_ENV, seq);
    b[16..20].copy_from_slice(&(env.len() as u32).to_le_bytes());
    put_f64s(&mut b, ENV_HEADER_LEN, env);
    b
}

/// Encode an error reply (kind 4); the message is cut to [`MAX_MESSAGE`]
/// bytes at a character boundary.
pub fn encode_error(seq: u64, code: u32, message: &str) -> Vec<u8> {
    let mut cut = message.len().min(MAX_MESSAGE);
    while !message.is_char_boundary(cut) {
        cut -= 1;
    }
    let msg = &message.as_bytes()[..cut];
    let mut b = vec![0u8; ERROR_HEADER_LEN + msg.len()];
    header(&mut b, KIND_ERROR, seq);
    b[16..20].copy_from_slice(&code.to_le_bytes());
    b[20..24].copy_from_slice(&(msg.len() as u32).to_le_bytes());
    b[ERROR_HEADER_LEN..].copy_from_slice(msg);
    b
}

/// Encode any message (allocates; the server's hot path uses the fixed-size
/// encoders). An error message longer than [`MAX_MESSAGE`] is cut.
pub fn encode(m: &Message) -> Vec<u8> {
    match m {
        Message::Pose(p) => encode_pose(p).to_vec(),
        Message::Env { seq, env } => encode_env(*seq, env),
        Message::Reply(r) => encode_reply(r).to_vec(),
        Message::Error { seq, code, message } => encode_error(*seq, *code, message),
        Message::EnvAck(a) => encode_env_ack(a).to_vec(),
    }
}
