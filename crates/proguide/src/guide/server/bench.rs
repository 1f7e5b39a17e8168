//! The load benchmark of a running server (`run_bench`).

use super::*;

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
    let io = |e| Error::network("guide bench socket", e);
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
