//! `proguide guide eval|serve|bench`: the virtual guide for assisted
//! teleoperation (paper §5.1, §5.4) from the command line, and its UDP device
//! endpoint (`docs/guide-protocol.md`).

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use proguide::guide::{
    run_bench, BenchConfig, Guide, GuideConfig, GuideInput, GuideServer, GuideSource, ServerConfig,
};
use proguide::mapping::MappingModel;
use proguide::pose::{quat_from_wxyz, PoseFrame};
use proguide::{Demo, FitConfig, ProMp};
use serde_json::json;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// `proguide guide`
#[derive(Args, Debug)]
pub struct GuideArgs {
    #[command(subcommand)]
    pub command: GuideCommand,
}

#[derive(Subcommand, Debug)]
pub enum GuideCommand {
    /// Evaluate the guide once: force, torque, phase and stiffness as JSON on stdout.
    Eval(EvalArgs),
    /// Serve the guide to haptic devices over UDP (docs/guide-protocol.md).
    Serve(ServeArgs),
    /// Measure the round-trip latency of a guide server (JSON on stdout).
    Bench(BenchArgs),
}

/// The distribution a guide is built from: a ProMP file, or a mapping model
/// and an environment.
#[derive(Args, Debug, Clone)]
pub struct SourceArgs {
    /// ProMP JSON (2-D, 3-D, or 6-D pose x, y, z, rx, ry, rz).
    pub promp: Option<PathBuf>,
    /// Mapping model JSON instead of a ProMP (needs --env).
    #[arg(long, conflicts_with = "promp")]
    pub model: Option<PathBuf>,
    /// Environment vector for --model, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub env: Option<Vec<f64>>,
    /// Reference orientation w,x,y,z of a 6-D pose ProMP's rotation vectors
    /// (default: the ProMP file's optional "orientation_ref" field, else identity).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q_ref: Option<Vec<f64>>,
}

/// Force-law settings (defaults in docs/guide-protocol.md; SI units).
#[derive(Args, Debug, Clone, Default)]
pub struct LawArgs {
    /// Stiffness across the mean where the standard deviation is --sigma-ref [500 N/m].
    #[arg(long, allow_hyphen_values = true)]
    pub k_ref: Option<f64>,
    /// Standard deviation at which the stiffness is --k-ref [0.01 m].
    #[arg(long, allow_hyphen_values = true)]
    pub sigma_ref: Option<f64>,
    /// Stiffness floor [10 N/m].
    #[arg(long, allow_hyphen_values = true)]
    pub k_min: Option<f64>,
    /// Stiffness ceiling [2000 N/m].
    #[arg(long, allow_hyphen_values = true)]
    pub k_max: Option<f64>,
    /// Damping across the mean [5 N s/m].
    #[arg(long, allow_hyphen_values = true)]
    pub damping: Option<f64>,
    /// Force saturation [10 N].
    #[arg(long, allow_hyphen_values = true)]
    pub f_max: Option<f64>,
    /// Rotational stiffness at --sigma-r-ref [1 N m/rad].
    #[arg(long, allow_hyphen_values = true)]
    pub kr_ref: Option<f64>,
    /// Orientation standard deviation at which the stiffness is --kr-ref [0.1 rad].
    #[arg(long, allow_hyphen_values = true)]
    pub sigma_r_ref: Option<f64>,
    /// Torque saturation [1 N m].
    #[arg(long, allow_hyphen_values = true)]
    pub tau_max: Option<f64>,
    /// Half-width of the phase search window around the previous phase [0.1].
    #[arg(long, allow_hyphen_values = true)]
    pub window: Option<f64>,
    /// Re-acquisition distance: farther than this from the mean in the
    /// window, the phase may jump to a point on the whole mean less than
    /// half as far [0 = off; position units].
    #[arg(long, allow_hyphen_values = true)]
    pub reacquire: Option<f64>,
    /// End capture distance: closer than this to the mean's end, the phase
    /// is 1 (the guide pulls onto the end) [0 = off; position units].
    #[arg(long, allow_hyphen_values = true)]
    pub end_capture: Option<f64>,
}

impl LawArgs {
    /// The guide settings: the library's defaults, with the model's task's
    /// re-acquisition and end-capture lengths for `--model` (the arm: 0.03
    /// and 0.05 m, those of the teleoperation study), then the flags.
    fn config(&self, src: Option<&GuideSource>) -> Result<GuideConfig> {
        let mut c = match src {
            Some(GuideSource::Mapping { model, .. }) => {
                GuideConfig::default().with_lengths(model.guide_lengths())
            }
            _ => GuideConfig::default(),
        };
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        set(&mut c.k_ref, self.k_ref);
        set(&mut c.sigma_ref, self.sigma_ref);
        set(&mut c.k_min, self.k_min);
        set(&mut c.k_max, self.k_max);
        set(&mut c.damping, self.damping);
        set(&mut c.f_max, self.f_max);
        set(&mut c.kr_ref, self.kr_ref);
        set(&mut c.sigma_r_ref, self.sigma_r_ref);
        set(&mut c.tau_max, self.tau_max);
        set(&mut c.window, self.window);
        set(&mut c.reacquire, self.reacquire);
        set(&mut c.end_capture, self.end_capture);
        c.validate().map_err(|e| match e {
            proguide::Error::Invalid { field, message } => {
                anyhow::anyhow!("--{}: {message}", field.replace('_', "-"))
            }
            other => other.into(),
        })?;
        Ok(c)
    }
}

/// `proguide guide eval`
#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Device position x,y[,z].
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub pos: Vec<f64>,
    /// Device orientation w,x,y,z (needed by a 6-D pose guide).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub quat: Option<Vec<f64>>,
    /// Device velocity x,y[,z] (for damping across the mean).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub vel: Option<Vec<f64>>,
    /// Phase of the previous evaluation: search only near it.
    #[arg(long, allow_hyphen_values = true)]
    pub prev_phase: Option<f64>,
    #[command(flatten)]
    pub law: LawArgs,
}

/// `proguide guide serve`
#[derive(Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// UDP address to listen on (a non-loopback address gets a warning).
    #[arg(long, default_value = "127.0.0.1:7710")]
    pub addr: String,
    /// Stop after this many seconds (default: serve until interrupted).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Busy-poll the socket for this many milliseconds after each datagram
    /// before blocking again (0, the default: always block). Try 20 where
    /// waking a blocked thread is slow; it costs one core while a device streams.
    #[arg(long, default_value_t = 0.0)]
    pub spin_ms: f64,
    #[command(flatten)]
    pub law: LawArgs,
}

/// `proguide guide bench`
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Server to measure; without it an in-process server is started on an
    /// ephemeral loopback port, serving PROMP / --model (or a built-in 3-D arc).
    #[arg(long)]
    pub addr: Option<String>,
    #[command(flatten)]
    pub source: SourceArgs,
    /// Poses per second.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Duration in seconds.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Busy-poll for each reply instead of a blocking receive: leaves the
    /// client's wake-up latency out, but competes with the server for the
    /// cores on a small machine.
    #[arg(long)]
    pub spin: bool,
}

pub fn run(a: GuideArgs) -> Result<()> {
    match a.command {
        GuideCommand::Eval(a) => eval(a),
        GuideCommand::Serve(a) => serve(a),
        GuideCommand::Bench(a) => bench(a),
    }
}

fn coords(flag: &str, v: &[f64], lens: &[usize]) -> Result<()> {
    if !lens.contains(&v.len()) {
        let want: Vec<String> = lens.iter().map(|n| n.to_string()).collect();
        bail!(
            "{flag}: expected {} comma-separated values, got {}",
            want.join(" or "),
            v.len()
        );
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        bail!("{flag}: value {} is not finite ({})", i + 1, v[i]);
    }
    Ok(())
}

/// The optional `"orientation_ref": [w, x, y, z]` of a ProMP file.
fn file_q_ref(path: &Path) -> Result<Option<Vec<f64>>> {
    Ok(proguide::io::read_orientation_ref(path)?.map(|q| q.to_vec()))
}

fn frame(q: Option<Vec<f64>>, what: &str) -> Result<Option<PoseFrame>> {
    let Some(q) = q else { return Ok(None) };
    coords(what, &q, &[4])?;
    let q = quat_from_wxyz([q[0], q[1], q[2], q[3]]).map_err(|e| anyhow::anyhow!("{what}: {e}"))?;
    Ok(Some(PoseFrame::new(q)))
}

/// Resolve the source into a guide source (None when nothing was given).
fn source(s: &SourceArgs) -> Result<Option<GuideSource>> {
    match (&s.promp, &s.model) {
        (Some(path), None) => {
            if s.env.is_some() {
                bail!("--env: only with --model (a ProMP file has no environment)");
            }
            let promp = proguide::io::read_promp(path)?;
            let f = match &s.q_ref {
                Some(q) => frame(Some(q.clone()), "--q-ref")?,
                None => frame(
                    file_q_ref(path)?,
                    &format!("{}: orientation_ref", path.display()),
                )?,
            };
            Ok(Some(GuideSource::Fixed { promp, frame: f }))
        }
        (None, Some(path)) => {
            let Some(env) = &s.env else {
                bail!("--env: required with --model (the initial environment)");
            };
            let model = MappingModel::load(path)?;
            if env.len() != model.mapping.env_dim() {
                bail!(
                    "--env: the model {} expects {} values, got {}",
                    path.display(),
                    model.mapping.env_dim(),
                    env.len()
                );
            }
            coords("--env", env, &[env.len()])?;
            Ok(Some(GuideSource::Mapping {
                model: Box::new(model),
                env: env.clone(),
                frame: frame(s.q_ref.clone(), "--q-ref")?,
            }))
        }
        (None, None) => {
            if s.env.is_some() {
                bail!("--env: only with --model");
            }
            Ok(None)
        }
        (Some(_), Some(_)) => bail!("give either PROMP or --model, not both"),
    }
}

fn build(src: &GuideSource, cfg: &GuideConfig) -> Result<Guide> {
    Ok(match src {
        GuideSource::Fixed { promp, frame } => Guide::new(promp, *frame, cfg)?,
        GuideSource::Mapping { model, env, frame } => Guide::new(&model.infer(env)?, *frame, cfg)?,
    })
}

fn eval(a: EvalArgs) -> Result<()> {
    // Bad flags are reported before the model is read.
    a.law.config(None)?;
    let Some(src) = source(&a.source)? else {
        bail!("give a ProMP file or --model MODEL --env V1,...");
    };
    let cfg = a.law.config(Some(&src))?;
    let guide = build(&src, &cfg)?;
    let p = guide.positions();
    coords("--pos", &a.pos, &[p])?;
    let mut input = GuideInput::at(&a.pos)?.with_prev_phase(a.prev_phase);
    if let Some(z) = a.prev_phase {
        if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
            bail!("--prev-phase: must be a phase in [0, 1], got {z}");
        }
    }
    if let Some(v) = &a.vel {
        coords("--vel", v, &[p])?;
        let mut vv = [0.0; 3];
        vv[..p].copy_from_slice(v);
        input = input.with_velocity(vv);
    }
    match (&a.quat, guide.has_orientation()) {
        (Some(q), true) => {
            coords("--quat", q, &[4])?;
            quat_from_wxyz([q[0], q[1], q[2], q[3]]).map_err(|e| anyhow::anyhow!("--quat: {e}"))?;
            input = input.with_orientation([q[0], q[1], q[2], q[3]]);
        }
        (None, true) => bail!("--quat: required by a 6-D pose guide (w,x,y,z)"),
        (Some(_), false) => eprintln!(
            "warning: --quat ignored: a {}-D guide has no orientation",
            p
        ),
        (None, false) => {}
    }
    let out = guide.eval(&input)?;
    let n = out.n_stiffness;
    let v = json!({
        "force": out.force(),
        "torque": out.torque(),
        "phase": out.phase,
        "stiffness": out.stiffness(),
        "min_stiffness": out.min_stiffness,
        "directions": out.directions[..n].iter().map(|d| d[..p].to_vec()).collect::<Vec<_>>(),
        "stiffness_matrix": out.stiffness_matrix[..p].iter().map(|r| r[..p].to_vec()).collect::<Vec<_>>(),
        "rot_stiffness": if guide.has_orientation() { out.rot_stiffness.to_vec() } else { vec![] },
        "mean": &out.mean[..p],
        "tangent": &out.tangent[..p],
        "distance": out.distance,
        "angle": out.angle,
        "saturated": out.saturated,
    });
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

fn parse_addr(s: &str) -> Result<SocketAddr> {
    use std::net::ToSocketAddrs;
    s.to_socket_addrs()
        .with_context(|| format!("--addr: cannot resolve {s:?} (expected HOST:PORT)"))?
        .next()
        .with_context(|| format!("--addr: {s:?} resolves to no address"))
}

fn serve(a: ServeArgs) -> Result<()> {
    // Bad flags are reported before the model is read.
    a.law.config(None)?;
    let Some(src) = source(&a.source)? else {
        bail!("give a ProMP file or --model MODEL --env V1,...");
    };
    let cfg = a.law.config(Some(&src))?;
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration: must be a positive number of seconds, got {d}");
        }
    }
    if !(a.spin_ms.is_finite() && (0.0..=60_000.0).contains(&a.spin_ms)) {
        bail!(
            "--spin-ms: must be between 0 and 60000 milliseconds, got {}",
            a.spin_ms
        );
    }
    let addr = parse_addr(&a.addr)?;
    if !addr.ip().is_loopback() {
        eprintln!(
            "warning: listening on {addr}, not a loopback address: any host that can reach it can send poses and environment updates"
        );
    }
    let mapping = matches!(src, GuideSource::Mapping { .. });
    let server = GuideServer::bind(
        addr,
        src,
        ServerConfig {
            guide: cfg,
            spin: std::time::Duration::from_secs_f64(a.spin_ms / 1e3),
            ..ServerConfig::default()
        },
    )
    .with_context(|| format!("serving on {addr}"))?;
    let g = server.guide();
    eprintln!(
        "proguide guide: serving a {}-D{} guide ({} phases{}) on udp://{} (protocol: docs/guide-protocol.md)",
        g.positions(),
        if g.has_orientation() { " pose" } else { "" },
        g.grid_len(),
        if mapping { ", environment updates on" } else { "" },
        server.local_addr()?
    );
    let stats = match a.duration {
        None => server.run(&AtomicBool::new(false))?,
        Some(d) => {
            let h = server.spawn()?;
            std::thread::sleep(Duration::from_secs_f64(d));
            h.stop()?
        }
    };
    eprintln!(
        "proguide guide: {} poses, {} errors, {} environment swaps",
        stats.poses, stats.errors, stats.swaps
    );
    Ok(())
}

/// The built-in distribution of `guide bench` without a source: a 3-D arc.
fn builtin_promp() -> Result<ProMp> {
    let demos: Vec<Demo> = [-0.01, 0.0, 0.01]
        .iter()
        .map(|&o| {
            let rows: Vec<Vec<f64>> = (0..100)
                .map(|i| {
                    let a = 2.0 * i as f64 / 99.0;
                    vec![0.3 * a.cos() + o, 0.3 * a.sin(), 0.1 * a - o]
                })
                .collect();
            Demo::from_rows(&rows).map_err(anyhow::Error::from)
        })
        .collect::<Result<_>>()?;
    Ok(ProMp::fit(&demos, None, &FitConfig::default())?)
}

fn bench(a: BenchArgs) -> Result<()> {
    let cfg = BenchConfig {
        rate: a.rate,
        seconds: a.seconds,
        spin: a.spin,
    };
    if !(a.rate.is_finite() && a.rate > 0.0) {
        bail!(
            "--rate: must be a positive number of poses per second, got {}",
            a.rate
        );
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        bail!("--seconds: must be positive, got {}", a.seconds);
    }
    let src = match source(&a.source)? {
        Some(s) => s,
        None => GuideSource::Fixed {
            promp: builtin_promp()?,
            frame: None,
        },
    };
    // Poses sweep the mean back and forth with a 5 mm wobble.
    let guide = build(&src, &GuideConfig::default())?;
    let path = |t: f64| {
        let z = 1.0 - (2.0 * t - 1.0).abs();
        let m = guide.mean_position(z);
        let w = 0.005 * (t * 997.0).sin();
        let q = guide.mean_orientation(z);
        ([m[0] + w, m[1] - w, m[2] + w], [q.w, q.i, q.j, q.k])
    };
    let (report, server) = match &a.addr {
        Some(s) => {
            let addr = parse_addr(s)?;
            (run_bench(addr, &cfg, &path)?, addr.to_string())
        }
        None => {
            let h = GuideServer::bind("127.0.0.1:0", src, ServerConfig::default())?.spawn()?;
            let addr = h.addr();
            let r = run_bench(addr, &cfg, &path);
            h.stop()?;
            (r?, format!("in-process {addr}"))
        }
    };
    let mut v = serde_json::to_value(report)?;
    v["server"] = json!(server);
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}
