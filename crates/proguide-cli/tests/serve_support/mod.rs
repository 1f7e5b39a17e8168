//! Helpers for the workbench tests: a small model, a server process on a
//! free loopback port, and a tiny HTTP/1.1 client (no extra dependencies).
#![allow(dead_code)]

use proguide::mapping::{GpConfig, Mapping, MappingModel, TaskInfo};
use proguide::selfimprove::Task;
use proguide::tasks::particle::{particle_initial_dataset_layout, ParticleTask, StartLayout};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A fresh temporary folder.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proguide-serve-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A particle model from the task's initial dataset (30 environments x 3
/// simulated demonstrations), written to `dir/particle.json`.
pub fn particle_model(dir: &Path) -> PathBuf {
    particle_model_with(dir, 30, "particle")
}

/// A particle model with `m >= 30` environments, written to `dir/NAME.json`
/// (the model's name): the task's initial dataset, then random environments
/// with the initial GP's mean as their weights and variances 1e-3, as the
/// self-improvement loop would add them (seeded: the same model every time).
pub fn particle_model_with(dir: &Path, m: usize, name: &str) -> PathBuf {
    use proguide::tasks::particle::ParticleEnv;
    let task = ParticleTask::default();
    let (mut envs, mut means, mut vars, _) =
        particle_initial_dataset_layout(0, &task.fit_config(), StartLayout::Fixed).unwrap();
    if envs.len() < m {
        let base = Mapping::fit(
            GpConfig::default(),
            envs.clone(),
            means.clone(),
            vars.clone(),
        )
        .unwrap();
        let mut rng = proguide::rng::stream(1, "bench-workbench", 0);
        while envs.len() < m {
            let e = ParticleEnv::sample(&mut rng).to_vec();
            let (mu, _) = base.query(&e).unwrap();
            vars.push(vec![1e-3; mu.len()]);
            envs.push(e);
            means.push(mu);
        }
    }
    let mapping = Mapping::fit(GpConfig::default(), envs, means, vars).unwrap();
    let mut shape = task.shape();
    shape.dof_names = vec!["x".into(), "y".into()];
    let mut model = MappingModel::single(shape, mapping).unwrap();
    model.task = Some(TaskInfo {
        name: "particle".into(),
        layout: Some("fixed".into()),
        env_names: StartLayout::Fixed.env_names(),
        env_ranges: StartLayout::Fixed.env_ranges(),
        source: None,
    });
    let path = dir.join(format!("{name}.json"));
    model.save(&path).unwrap();
    path
}

/// A hand-made arm-shaped model (task "arm", env = (xp, yp, xg, yg), 2 DoFs
/// x, y on the table): straight reaches from (0.45, -0.30) to the target,
/// bent away from the cylinder, at 40 environments.
pub fn arm_model(dir: &Path) -> PathBuf {
    use proguide::{Demo, FitConfig, ProMp};
    let cfg = FitConfig::default();
    let mut envs = Vec::new();
    let mut means = Vec::new();
    let mut vars = Vec::new();
    let mut shape = None;
    for i in 0..40 {
        let u = i as f64 / 39.0;
        let (xp, yp) = (0.50 + 0.15 * ((i * 7) % 10) as f64 / 9.0, -0.1 + 0.2 * u);
        let (xg, yg) = (0.45 + 0.2 * ((i * 3) % 10) as f64 / 9.0, 0.25);
        let demos: Vec<Demo> = [-0.01, 0.0, 0.01]
            .iter()
            .map(|&dy| {
                let rows: Vec<Vec<f64>> = (0..100)
                    .map(|k| {
                        let s = k as f64 / 99.0;
                        let x = 0.45 + (xg - 0.45) * s;
                        let y = -0.30 + (yg + 0.30) * s;
                        // Bend away from the cylinder.
                        let bump = 0.08 * (std::f64::consts::PI * s).sin();
                        let side = if x < xp { -1.0 } else { 1.0 };
                        vec![x + side * bump + dy * s * (1.0 - s), y]
                    })
                    .collect();
                Demo::from_rows(&rows).unwrap()
            })
            .collect();
        let p = ProMp::fit(&demos, Some(vec!["x".into(), "y".into()]), &cfg).unwrap();
        let var: Vec<f64> = p
            .weights()
            .variances()
            .iter()
            .map(|v| v.max(1e-6))
            .collect();
        envs.push(vec![xp, yp, xg, yg]);
        means.push(p.weights().mean.clone());
        vars.push(var);
        shape = Some(proguide::mapping::PrompShape {
            dofs: 2,
            dof_names: vec!["x".into(), "y".into()],
            basis: p.basis().clone(),
            steps: p.steps(),
        });
    }
    let mapping = Mapping::fit(GpConfig::default(), envs, means, vars).unwrap();
    let mut model = MappingModel::single(shape.unwrap(), mapping).unwrap();
    model.task = Some(TaskInfo {
        name: "arm".into(),
        layout: None,
        env_names: vec!["x_p".into(), "y_p".into(), "x_g".into(), "y_g".into()],
        env_ranges: vec![[0.45, 0.65], [-0.2, 0.2], [0.45, 0.65], [0.15, 0.30]],
        source: None,
    });
    let path = dir.join("arm.json");
    model.save(&path).unwrap();
    path
}

/// The environment of [`two_sided_arm_model`]'s tests: the cylinder on the
/// straight line from the start (0.45, -0.30) to the target (0.6, 0.25),
/// half way.
pub const TWO_SIDED_ENV: [f64; 4] = [0.525, -0.025, 0.6, 0.25];

/// The unit normal to the left of the straight line from the arm's start
/// to `goal`.
pub fn left_normal(goal: [f64; 2]) -> [f64; 2] {
    let d = [goal[0] - 0.45, goal[1] + 0.30];
    let l = d[0].hypot(d[1]);
    [-d[1] / l, d[0] / l]
}

/// A two-mode arm model (task "arm", the 7-DoF arm's tool tip on the
/// table, env = (xp, yp, xg, yg)): at each of 27 environments (targets on a
/// 3 x 3 grid, the cylinder 40, 50 or 60 % of the way there) one noise-free
/// demonstration round each side of the cylinder (a via point 0.15 m from
/// it across the line), fitted into the modes `cylinder:left` and
/// `cylinder:right` (variances 1e-6); written to `dir/arm2.json`. The arm
/// task scores the modes (it is rebuilt from the task name).
pub fn two_sided_arm_model(dir: &Path) -> PathBuf {
    use proguide::mapping::ModalMapping;
    use proguide::tasks::arm::{arm_demonstrator, ArmEnv, ArmSettings, ArmTask, START};
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let fitter = proguide::promp::WeightFitter::new(&task.settings.fit_config()).unwrap();
    let demo = proguide::demonstrator::Demonstrator {
        waypoint_sd: 0.0,
        endpoint_sd: 0.0,
        tremor_sd: 0.0,
        warp: 0.0,
        ..arm_demonstrator()
    };
    let shape = task.shape();
    let design = shape.basis.design(shape.steps);
    let mut rng = proguide::rng::stream(0, "two-sided", 0);
    let (mut envs, mut means, mut vars, mut modes) = (vec![], vec![], vec![], vec![]);
    for gx in [0.55, 0.6, 0.65] {
        for gy in [0.2, 0.25, 0.3] {
            for f in [0.4, 0.5, 0.6] {
                let g = [gx, gy];
                let p = [
                    START[0] + f * (g[0] - START[0]),
                    START[1] + f * (g[1] - START[1]),
                ];
                let n = left_normal(g);
                let env = ArmEnv {
                    obstacle: p,
                    goal: g,
                };
                for s in [1.0, -1.0] {
                    let via = [p[0] + s * 0.15 * n[0], p[1] + s * 0.15 * n[1]];
                    let pts = demo.demonstrate(&[START, via, g], &mut rng);
                    let w = fitter.weights(&proguide::Demo::from_points2(&pts)).unwrap();
                    let traj = proguide::promp::trajectory_from_design(
                        &design,
                        shape.steps,
                        shape.basis.n(),
                        2,
                        &w,
                    );
                    modes.push(task.mode(&env.to_vec(), &traj));
                    vars.push(vec![1e-6; w.len()]);
                    envs.push(env.to_vec());
                    means.push(w);
                }
            }
        }
    }
    let mapping = ModalMapping::fit(
        GpConfig {
            alpha: 1.0,
            var_floor: 1e-10,
        },
        vec!["cylinder".into()],
        envs,
        means,
        vars,
        modes,
    )
    .unwrap();
    assert_eq!(mapping.modes().len(), 2);
    let mut shape = task.shape();
    shape.dof_names = vec!["x".into(), "y".into()];
    let mut model = MappingModel::new(shape, mapping).unwrap();
    model.task = Some(TaskInfo {
        name: "arm".into(),
        layout: None,
        env_names: ["xp", "yp", "xg", "yg"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        env_ranges: vec![[0.40, 0.70], [-0.35, 0.35], [0.40, 0.70], [-0.35, 0.35]],
        source: None,
    });
    let path = dir.join("arm2.json");
    model.save(&path).unwrap();
    path
}

/// A running `proguide serve`; killed on drop.
pub struct Server {
    child: Child,
    /// The address it listens on.
    pub addr: SocketAddr,
    /// Its data folder.
    pub data_dir: PathBuf,
}

impl Server {
    /// Start the binary with these models on a free loopback port: the
    /// crate's `proguide`, or the one `PROGUIDE_SERVE_BIN` names (the
    /// workbench bench's baseline runs against another build).
    pub fn start(models: &[&Path], data_dir: &Path) -> Server {
        let bin = std::env::var_os("PROGUIDE_SERVE_BIN")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_proguide")));
        let mut cmd = Command::new(bin);
        cmd.arg("serve").arg("--addr").arg("127.0.0.1:0");
        for m in models {
            cmd.arg("--model").arg(m);
        }
        cmd.arg("--data-dir").arg(data_dir);
        cmd.stdout(Stdio::piped()).stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("start proguide serve");
        let out = child.stdout.take().unwrap();
        let mut line = String::new();
        BufReader::new(out).read_line(&mut line).unwrap();
        let addr = line
            .trim()
            .strip_prefix("listening on http://")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .parse()
            .unwrap();
        Server {
            child,
            addr,
            data_dir: data_dir.to_path_buf(),
        }
    }

    /// The page's URL.
    pub fn url(&self, rest: &str) -> String {
        format!("http://{}{rest}", self.addr)
    }

    /// Whether the process is still running.
    pub fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A response: status and body.
pub struct Resp {
    /// HTTP status.
    pub status: u16,
    /// The body as text.
    pub body: String,
}

impl Resp {
    /// The body as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }
}

/// Send raw bytes as one HTTP/1.1 request and read the response.
pub fn raw(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> std::io::Result<Resp> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(20)))?;
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes())?;
    // A server may answer (413) before reading a large body; ignore a reset.
    let _ = s.write_all(body);
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf).into_owned();
    let (h, b) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = h
        .split_whitespace()
        .nth(1)
        .and_then(|x| x.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("no status line in {h:?}")))?;
    let body = if h
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        dechunk(b)
    } else {
        b.to_string()
    };
    Ok(Resp { status, body })
}

fn dechunk(mut b: &str) -> String {
    let mut out = String::new();
    while let Some((len, rest)) = b.split_once("\r\n") {
        let n = usize::from_str_radix(len.trim(), 16).unwrap_or(0);
        if n == 0 || rest.len() < n {
            break;
        }
        out.push_str(&rest[..n]);
        b = rest[n..].trim_start_matches("\r\n");
    }
    out
}

/// POST a JSON value.
pub fn post(addr: SocketAddr, path: &str, v: &serde_json::Value) -> Resp {
    raw(addr, "POST", path, v.to_string().as_bytes()).unwrap()
}

/// GET a path.
pub fn get(addr: SocketAddr, path: &str) -> Resp {
    raw(addr, "GET", path, b"").unwrap()
}

/// A keep-alive HTTP/1.1 connection (reconnects when the server closed it).
pub struct Conn {
    addr: SocketAddr,
    stream: Option<BufReader<TcpStream>>,
}

impl Conn {
    /// A connection to `addr` (opened on first use).
    pub fn new(addr: SocketAddr) -> Conn {
        Conn { addr, stream: None }
    }

    /// One request; the connection is reused unless the server closes it.
    pub fn request(&mut self, method: &str, path: &str, body: &[u8]) -> std::io::Result<Resp> {
        if self.stream.is_none() {
            let s = TcpStream::connect(self.addr)?;
            s.set_read_timeout(Some(Duration::from_secs(30)))?;
            s.set_nodelay(true)?;
            self.stream = Some(BufReader::new(s));
        }
        let r = self.exchange(method, path, body);
        if r.is_err() {
            self.stream = None;
        }
        r
    }

    fn exchange(&mut self, method: &str, path: &str, body: &[u8]) -> std::io::Result<Resp> {
        let addr = self.addr;
        let s = self.stream.as_mut().unwrap();
        let head = format!(
            "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
            body.len()
        );
        let mut req = head.into_bytes();
        req.extend_from_slice(body);
        // The server may answer and close before reading all of a big body.
        let _ = s.get_mut().write_all(&req);
        let mut status_line = String::new();
        s.read_line(&mut status_line)?;
        let status: u16 = status_line
            .split_whitespace()
            .nth(1)
            .and_then(|x| x.parse().ok())
            .ok_or_else(|| std::io::Error::other(format!("bad status line {status_line:?}")))?;
        let mut len = 0usize;
        let mut close = false;
        loop {
            let mut l = String::new();
            s.read_line(&mut l)?;
            let t = l.trim_end();
            if t.is_empty() {
                break;
            }
            let low = t.to_ascii_lowercase();
            if let Some(v) = low.strip_prefix("content-length:") {
                len = v.trim().parse().unwrap_or(0);
            }
            if low.starts_with("connection:") && low.contains("close") {
                close = true;
            }
        }
        let mut buf = vec![0u8; len];
        s.read_exact(&mut buf)?;
        if close {
            self.stream = None;
        }
        Ok(Resp {
            status,
            body: String::from_utf8_lossy(&buf).into_owned(),
        })
    }
}

/// An environment of the model's data for a teleoperation test: the
/// straight line from the start to the goal runs through the wall (at least
/// `0.5` deep), and the model's mean trajectory clears it; the one with the
/// largest clearance of the mean.
pub fn teleop_env(model: &Path) -> Vec<f64> {
    use proguide::tasks::particle::{min_signed_distance_points, ParticleEnv};
    let m = MappingModel::load(model).unwrap();
    let mut best: Option<(f64, Vec<f64>)> = None;
    for e in m.mapping.as_single().unwrap().envs() {
        let env = ParticleEnv::from_slice(e).unwrap();
        let line: Vec<[f64; 2]> = (0..=200)
            .map(|i| {
                let u = i as f64 / 200.0;
                [0.5 + (env.xg - 0.5) * u, 5.0 + (env.yg - 5.0) * u]
            })
            .collect();
        if min_signed_distance_points(&env, &line) > -0.5 {
            continue;
        }
        let p = m.infer(e).unwrap();
        let pts: Vec<[f64; 2]> = p
            .mean_trajectory()
            .chunks(2)
            .map(|c| [c[0], c[1]])
            .collect();
        let clearance = min_signed_distance_points(&env, &pts);
        if best.as_ref().is_none_or(|(c, _)| clearance > *c) {
            best = Some((clearance, e.clone()));
        }
    }
    let (c, e) = best.expect("an environment whose straight line hits the wall");
    assert!(c > 0.2, "best mean clearance only {c}");
    e
}
