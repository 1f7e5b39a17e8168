//! The guide's UDP endpoint (`proguide::guide::server`) on an ephemeral
//! loopback port: valid and malformed datagrams, environment updates with a
//! mapping, several clients, and that it keeps answering.

use proguide::guide::protocol::{
    decode, encode_env, encode_pose, ErrorCode, Message, PoseMsg, ReplyMsg, MAGIC,
};
use proguide::guide::{
    run_bench, BenchConfig, Guide, GuideInput, GuideServer, GuideSource, ServerConfig,
};
use proguide::mapping::{GpConfig, Mapping, MappingModel, PrompShape};
use proguide::{Basis, Demo, FitConfig, ProMp};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

fn arc() -> ProMp {
    let demos: Vec<Demo> = [-0.01, 0.0, 0.01]
        .iter()
        .map(|&o| {
            let rows: Vec<Vec<f64>> = (0..100)
                .map(|i| {
                    let a = 2.0 * i as f64 / 99.0;
                    vec![0.3 * a.cos() + o, 0.3 * a.sin(), 0.1 * a + o]
                })
                .collect();
            Demo::from_rows(&rows).unwrap()
        })
        .collect();
    ProMp::fit(&demos, None, &FitConfig::default()).unwrap()
}

/// A 2-D mapping: environment `(a)` -> a line from (0, 0) to (1, a).
fn model() -> MappingModel {
    let basis = Basis::new(10, None).unwrap();
    let envs: Vec<Vec<f64>> = (0..5).map(|i| vec![i as f64 * 0.5]).collect();
    let means: Vec<Vec<f64>> = envs
        .iter()
        .map(|e| {
            let mut w: Vec<f64> = basis.centers().to_vec();
            w.extend(basis.centers().iter().map(|c| c * e[0]));
            w
        })
        .collect();
    let vars = vec![vec![1e-4; 20]; 5];
    let mapping = Mapping::fit(
        GpConfig {
            alpha: 1.0,
            var_floor: 1e-10,
        },
        envs,
        means,
        vars,
    )
    .unwrap();
    let shape = PrompShape {
        dofs: 2,
        dof_names: vec![],
        basis,
        steps: 100,
    };
    MappingModel::single(shape, mapping).unwrap()
}

fn client(server: SocketAddr) -> UdpSocket {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.connect(server).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s
}

fn ask(s: &UdpSocket, bytes: &[u8]) -> Message {
    s.send(bytes).unwrap();
    let mut buf = [0u8; 2048];
    let n = s.recv(&mut buf).expect("a reply");
    decode(&buf[..n]).expect("a valid reply")
}

fn pose(seq: u64, p: [f64; 3]) -> [u8; 72] {
    encode_pose(&PoseMsg {
        seq,
        position: p,
        orientation: [1.0, 0.0, 0.0, 0.0],
    })
}

fn reply(m: Message) -> ReplyMsg {
    match m {
        Message::Reply(r) => r,
        other => panic!("expected a force reply, got {other:?}"),
    }
}

fn error(m: Message) -> (u64, u32) {
    match m {
        Message::Error { seq, code, message } => {
            assert!(!message.is_empty());
            (seq, code)
        }
        other => panic!("expected an error, got {other:?}"),
    }
}

#[test]
fn serves_poses_and_rejects_malformed_datagrams() {
    let promp = arc();
    let cfg = ServerConfig::default();
    let server = GuideServer::bind(
        "127.0.0.1:0",
        GuideSource::Fixed {
            promp: promp.clone(),
            frame: None,
        },
        cfg,
    )
    .unwrap();
    let h = server.spawn().unwrap();
    let s = client(h.addr());
    let local = Guide::new(&promp, None, &cfg.guide).unwrap();

    // A valid pose: the reply is the guide's output.
    let m = local.mean_position(0.5);
    let x = [m[0] + 0.004, m[1], m[2]];
    let r = reply(ask(&s, &pose(1, x)));
    let want = local.eval(&GuideInput::at(&x).unwrap()).unwrap();
    assert_eq!(r.seq, 1);
    assert_eq!(r.force, want.force);
    assert_eq!(r.phase, want.phase);
    assert_eq!(r.stiffness, want.min_stiffness);
    assert_eq!(r.torque, [0.0; 3]);

    // Malformed datagrams: each gets its code; the server keeps answering.
    let good = pose(2, x);
    let mut bad_magic = good;
    bad_magic[0..4].copy_from_slice(&0xdeadbeefu32.to_le_bytes());
    let mut bad_kind = good;
    bad_kind[4..8].copy_from_slice(&77u32.to_le_bytes());
    let mut reply_kind = good;
    reply_kind[4..8].copy_from_slice(&3u32.to_le_bytes());
    let mut nan = good;
    nan[16..24].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut inf = good;
    inf[48..56].copy_from_slice(&f64::INFINITY.to_le_bytes());
    let mut long = good.to_vec();
    long.extend_from_slice(&[0; 8]);
    let cases: Vec<(Vec<u8>, ErrorCode, u64)> = vec![
        (vec![], ErrorCode::Short, 0),
        (vec![1, 2, 3], ErrorCode::Short, 0),
        (bad_magic.to_vec(), ErrorCode::Magic, 0),
        (bad_kind.to_vec(), ErrorCode::Kind, 2),
        (reply_kind.to_vec(), ErrorCode::Kind, 2),
        (good[..40].to_vec(), ErrorCode::Length, 2),
        (long, ErrorCode::Length, 2),
        (nan.to_vec(), ErrorCode::NonFinite, 2),
        (inf.to_vec(), ErrorCode::NonFinite, 2),
        (encode_env(5, &[1.0]), ErrorCode::NoMapping, 5),
    ];
    for (i, (bytes, code, seq)) in cases.iter().enumerate() {
        let (got_seq, got_code) = error(ask(&s, bytes));
        assert_eq!(got_code, *code as u32, "case {i}");
        assert_eq!(got_seq, *seq, "case {i}");
        // Still serving.
        let r = reply(ask(&s, &pose(100 + i as u64, x)));
        assert_eq!(r.seq, 100 + i as u64);
    }
    let stats = h.stop().unwrap();
    assert_eq!(stats.errors, 10);
    assert_eq!(stats.poses, 11);
}

#[test]
fn keeps_the_previous_phase_per_client() {
    // The nodal cubic crosses itself at phases 1/6 and 5/6.
    let demos: Vec<Demo> = [-0.01, 0.0, 0.01]
        .iter()
        .map(|&o| {
            let rows: Vec<Vec<f64>> = (0..300)
                .map(|i| {
                    let t = -1.5 + 3.0 * i as f64 / 299.0;
                    vec![t * t - 1.0 + o, t * t * t - t - o]
                })
                .collect();
            Demo::from_rows(&rows).unwrap()
        })
        .collect();
    let promp = ProMp::fit(
        &demos,
        None,
        &FitConfig {
            basis: 20,
            steps: 200,
            ..FitConfig::default()
        },
    )
    .unwrap();
    let cfg = ServerConfig::default();
    let local = Guide::new(&promp, None, &cfg.guide).unwrap();
    let h = GuideServer::bind(
        "127.0.0.1:0",
        GuideSource::Fixed { promp, frame: None },
        cfg,
    )
    .unwrap()
    .spawn()
    .unwrap();
    let a = client(h.addr());
    let b = client(h.addr());
    // Client a walks up to the first passage of the crossing, b to the second.
    let mut seq = 0;
    let walk = |s: &UdpSocket, z0: f64, z1: f64, seq: &mut u64| -> f64 {
        let mut last = 0.0;
        for i in 0..=50 {
            let z = z0 + (z1 - z0) * i as f64 / 50.0;
            let m = local.mean_position(z);
            *seq += 1;
            let r = reply(ask(s, &pose(*seq, m)));
            assert!((r.phase - z).abs() < 0.01, "phase {} at {z}", r.phase);
            last = r.phase;
        }
        last
    };
    walk(&a, 0.05, 1.0 / 6.0, &mut seq);
    walk(&b, 0.70, 5.0 / 6.0, &mut seq);
    // Both now send the same point (the crossing): each stays on its branch.
    let x = local.mean_position(1.0 / 6.0);
    let ra = reply(ask(&a, &pose(1000, x)));
    let rb = reply(ask(&b, &pose(1001, x)));
    assert!((ra.phase - 1.0 / 6.0).abs() < 0.02, "{}", ra.phase);
    assert!((rb.phase - 5.0 / 6.0).abs() < 0.02, "{}", rb.phase);
    h.stop().unwrap();
}

#[test]
fn environment_updates_swap_the_guide() {
    let model = model();
    let cfg = ServerConfig::default();
    let h = GuideServer::bind(
        "127.0.0.1:0",
        GuideSource::Mapping {
            model: Box::new(model.clone()),
            env: vec![0.0],
            frame: None,
        },
        cfg,
    )
    .unwrap()
    .spawn()
    .unwrap();
    let s = client(h.addr());
    // The initial environment: the line y = 0; a point above it is pulled down.
    let r = reply(ask(&s, &pose(1, [0.5, 0.2, 0.0])));
    assert!(r.force[1] < 0.0, "{r:?}");
    // Wrong environment length, then NaN: errors, the old guide stays.
    assert_eq!(
        error(ask(&s, &encode_env(2, &[1.0, 2.0]))),
        (2, ErrorCode::EnvLength as u32)
    );
    let mut nan = encode_env(3, &[1.0]);
    nan[24..32].copy_from_slice(&f64::NAN.to_le_bytes());
    assert_eq!(error(ask(&s, &nan)), (3, ErrorCode::NonFinite as u32));
    let mut reserved = encode_env(4, &[1.0]);
    reserved[20] = 1;
    assert_eq!(error(ask(&s, &reserved)), (4, ErrorCode::Reserved as u32));
    // A valid update (a = 1: the line y = x) is acknowledged once in place.
    match ask(&s, &encode_env(5, &[1.0])) {
        Message::EnvAck(a) => {
            assert_eq!(a.seq, 5);
            assert_eq!(a.generation, 1);
            assert!(a.seconds >= 0.0);
        }
        other => panic!("expected an ack, got {other:?}"),
    }
    // Now the same point is pulled towards y = x (up and to the left), as
    // the guide of the inferred ProMP says.
    let g1 = Guide::new(&model.infer(&[1.0]).unwrap(), None, &cfg.guide).unwrap();
    let r = reply(ask(&s, &pose(6, [0.5, 0.2, 0.0])));
    let want = g1
        .eval(
            &GuideInput::at(&[0.5, 0.2])
                .unwrap()
                .with_prev_phase(Some(r.phase)),
        )
        .unwrap();
    assert!(r.force[1] > 0.0 && r.force[0] < 0.0, "{r:?}");
    for k in 0..2 {
        assert!((r.force[k] - want.force[k]).abs() < 1e-6 * (1.0 + want.force[k].abs()));
    }
    let stats = h.stop().unwrap();
    assert_eq!(stats.swaps, 1);
}

#[test]
fn bench_client_measures_round_trips() {
    let h = GuideServer::bind(
        "127.0.0.1:0",
        GuideSource::Fixed {
            promp: arc(),
            frame: None,
        },
        ServerConfig::default(),
    )
    .unwrap()
    .spawn()
    .unwrap();
    let rep = run_bench(
        h.addr(),
        &BenchConfig {
            rate: 500.0,
            seconds: 0.5,
            ..BenchConfig::default()
        },
        &|t| {
            (
                [0.3 * (2.0 * t).cos(), 0.3 * (2.0 * t).sin(), 0.2 * t],
                [1.0, 0.0, 0.0, 0.0],
            )
        },
    )
    .unwrap();
    assert_eq!(rep.sent, 250);
    assert!(rep.received >= 200, "{rep:?}");
    assert_eq!(rep.sent, rep.received + rep.lost);
    assert!(rep.p50_us > 0.0 && rep.p50_us <= rep.p99_us && rep.p99_us <= rep.max_us);
    assert!(run_bench(
        h.addr(),
        &BenchConfig {
            rate: 0.0,
            seconds: 1.0,
            spin: false,
        },
        &|_| ([0.0; 3], [1.0, 0.0, 0.0, 0.0])
    )
    .is_err());
    h.stop().unwrap();
    // The magic is the documented one.
    assert_eq!(&MAGIC.to_le_bytes(), b"GPD1");
}

#[test]
fn busy_polling_and_blocking_servers_answer_every_pose() {
    // An always-blocking server (the default, spin = 0) and one with a busy
    // phase of 20 ms after each datagram, each measured by a busy-polling and
    // a blocking client: every mode answers the poses without an error.
    // Counts are checked, not latencies (the machines are shared).
    let path = |t: f64| {
        (
            [0.3 * (2.0 * t).cos(), 0.3 * (2.0 * t).sin(), 0.2 * t],
            [1.0, 0.0, 0.0, 0.0],
        )
    };
    for spin_ms in [0u64, 20] {
        let h = GuideServer::bind(
            "127.0.0.1:0",
            GuideSource::Fixed {
                promp: arc(),
                frame: None,
            },
            ServerConfig {
                spin: std::time::Duration::from_millis(spin_ms),
                ..ServerConfig::default()
            },
        )
        .unwrap()
        .spawn()
        .unwrap();
        for spin_client in [true, false] {
            let rep = run_bench(
                h.addr(),
                &BenchConfig {
                    rate: 200.0,
                    seconds: 0.5,
                    spin: spin_client,
                },
                &path,
            )
            .unwrap();
            assert_eq!(
                rep.sent, 100,
                "server spin {spin_ms} ms, client spin {spin_client}"
            );
            // Replies that miss their 5 ms slot count as lost: a spinning
            // client can starve a blocking server on a loaded 2-core machine
            // (22 of 100 lost in one CI run), so only some must come in time;
            // none may be an error.
            assert!(
                rep.received >= 20 && rep.errors == 0,
                "server spin {spin_ms} ms, client spin {spin_client}: {rep:?}"
            );
        }
        // The server answered every pose it was sent, late or not.
        let stats = h.stop().unwrap();
        assert!(stats.poses >= 195 && stats.errors == 0, "{stats:?}");
    }
}

/// An arm model with both ways round the cylinder: for cylinders on the
/// line from the start to a target, the noise-free demonstrator's detour
/// 0.15 m to the left and to the right, each stored in its mode.
fn two_sided_arm_model() -> MappingModel {
    use proguide::mapping::{ModalMapping, TaskInfo};
    use proguide::selfimprove::Task;
    use proguide::tasks::arm::{ArmEnv, ArmSettings, ArmTask, START};
    let task = ArmTask::new(ArmSettings::default()).unwrap();
    let fitter = proguide::promp::WeightFitter::new(&task.settings.fit_config()).unwrap();
    let demo = proguide::demonstrator::Demonstrator {
        waypoint_sd: 0.0,
        endpoint_sd: 0.0,
        tremor_sd: 0.0,
        warp: 0.0,
        ..proguide::tasks::arm::arm_demonstrator()
    };
    let mut rng = proguide::rng::stream(0, "two-sided", 0);
    let (mut envs, mut means, mut vars, mut modes) = (vec![], vec![], vec![], vec![]);
    let design = task.shape().basis.design(100);
    for gx in [0.55, 0.6, 0.65] {
        for gy in [0.2, 0.25, 0.3] {
            for f in [0.4, 0.5, 0.6] {
                let g = [gx, gy];
                let p = [
                    START[0] + f * (g[0] - START[0]),
                    START[1] + f * (g[1] - START[1]),
                ];
                let d = [g[0] - START[0], g[1] - START[1]];
                let l = d[0].hypot(d[1]);
                let n = [-d[1] / l, d[0] / l];
                let env = ArmEnv {
                    obstacle: p,
                    goal: g,
                };
                for s in [1.0, -1.0] {
                    let via = [p[0] + s * 0.15 * n[0], p[1] + s * 0.15 * n[1]];
                    let pts = demo.demonstrate(&[START, via, g], &mut rng);
                    let w = fitter.weights(&Demo::from_points2(&pts)).unwrap();
                    let traj = proguide::promp::trajectory_from_design(&design, 100, 10, 2, &w);
                    modes.push(task.mode(&env.to_vec(), &traj));
                    envs.push(env.to_vec());
                    means.push(w);
                    vars.push(vec![1e-6; 20]);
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
    let mut model = MappingModel::new(task.shape(), mapping).unwrap();
    model.task = Some(TaskInfo {
        name: "arm".into(),
        layout: None,
        env_names: ["xp", "yp", "xg", "yg"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        env_ranges: vec![],
        source: None,
    });
    model
}

#[test]
fn the_served_guide_follows_the_side_the_device_is_on() {
    // The cylinder on the line from the start (0.45, -0.3) to the target
    // (0.6, 0.25); a device moving along the left detour, or the right one,
    // from the start: the served guide follows that side (the force pulls
    // the device towards it, not across the cylinder to the other).
    let model = two_sided_arm_model();
    let env = vec![0.525, -0.025, 0.6, 0.25];
    let alts = model.alternatives(&env).unwrap();
    assert_eq!(alts.len(), 2);
    for (side, sign) in [("left", 1.0), ("right", -1.0)] {
        let server = GuideServer::bind(
            "127.0.0.1:0",
            GuideSource::Mapping {
                model: Box::new(model.clone()),
                env: env.clone(),
                frame: None,
            },
            ServerConfig::default(),
        )
        .unwrap();
        let h = server.spawn().unwrap();
        let c = client(h.addr());
        // The device's path: the noise-free detour on this side, 0.2 s of
        // it at 1 kHz (the first 40 % of the way), then a probe 2 cm outside.
        let (s, g, p): ([f64; 2], [f64; 2], [f64; 2]) =
            ([0.45, -0.3], [0.6, 0.25], [0.525, -0.025]);
        let d = [g[0] - s[0], g[1] - s[1]];
        let l: f64 = d[0].hypot(d[1]);
        let n = [-d[1] / l, d[0] / l];
        let via = [p[0] + sign * 0.15 * n[0], p[1] + sign * 0.15 * n[1]];
        let mut last = [0.0; 2];
        for k in 0..=400 {
            let u = k as f64 / 400.0 * 0.8;
            // start -> via, a straight approach
            let q = [s[0] + u * (via[0] - s[0]), s[1] + u * (via[1] - s[1])];
            last = q;
            let r = reply(ask(&c, &pose(k, [q[0], q[1], 0.0])));
            assert!(r.force.iter().all(|f| f.is_finite()));
        }
        // Offset the device 2 cm further out on its side: the guide pulls it
        // back in, towards the cylinder's side of its own detour, i.e. the
        // force points against the offset.
        let probe = [last[0] + sign * 0.02 * n[0], last[1] + sign * 0.02 * n[1]];
        let r = reply(ask(&c, &pose(999, [probe[0], probe[1], 0.0])));
        let along_n = r.force[0] * n[0] + r.force[1] * n[1];
        assert!(
            sign * along_n < 0.0,
            "{side}: the force {:?} does not pull the device back to its side's path",
            r.force
        );
        let stats = h.stop().unwrap();
        assert_eq!(stats.errors, 0);
        // The server starts on the best-scored mode; on the other side it
        // switched once (and only once: hysteresis).
        let switched = if alts[0].name.ends_with(side) { 0 } else { 1 };
        assert_eq!(stats.mode_switches, switched, "{side}: {stats:?}");
    }
}

#[test]
fn the_guide_in_the_callers_loop_follows_the_side_as_the_server_does() {
    // MappedGuide (the Python package's guide from a mapping) on the same
    // two-sided model and device paths as the server test above: the same
    // side, the same switches, a force back towards that side's path; and
    // after the target moves (set_env) the device's side is kept.
    use proguide::guide::{GuideConfig, GuideInput, MappedGuide, ModeSelect};
    let model = two_sided_arm_model();
    let env = vec![0.525, -0.025, 0.6, 0.25];
    let best = model.alternatives(&env).unwrap()[0].name.clone();
    let (s, g, p): ([f64; 2], [f64; 2], [f64; 2]) = ([0.45, -0.3], [0.6, 0.25], [0.525, -0.025]);
    let d = [g[0] - s[0], g[1] - s[1]];
    let l: f64 = d[0].hypot(d[1]);
    let n = [-d[1] / l, d[0] / l];
    for (side, sign) in [("left", 1.0), ("right", -1.0)] {
        let mut mg = MappedGuide::new(
            std::sync::Arc::new(model.clone()),
            &env,
            None,
            GuideConfig::default(),
            ModeSelect::default(),
        )
        .unwrap();
        assert_eq!(mg.mode_names().len(), 2);
        assert_eq!(mg.current_mode(), best);
        let via = [p[0] + sign * 0.15 * n[0], p[1] + sign * 0.15 * n[1]];
        let mut last = [0.0; 2];
        for k in 0..=400 {
            let u = k as f64 / 400.0 * 0.8;
            last = [s[0] + u * (via[0] - s[0]), s[1] + u * (via[1] - s[1])];
            let out = mg.eval(&GuideInput::at(&last).unwrap()).unwrap();
            assert!(out.force().iter().all(|f| f.is_finite()));
        }
        assert!(mg.current_mode().ends_with(side), "{side}: {mg:?}");
        assert_eq!(mg.switches(), usize::from(!best.ends_with(side)), "{side}");
        let probe = [last[0] + sign * 0.02 * n[0], last[1] + sign * 0.02 * n[1]];
        let f = mg
            .eval(&GuideInput::at(&probe).unwrap())
            .unwrap()
            .force()
            .to_vec();
        assert!(sign * (f[0] * n[0] + f[1] * n[1]) < 0.0, "{side}: {f:?}");
        // The target moves a little: every mode is inferred again and the
        // device's recent positions keep it on its side.
        mg.set_env(&[0.525, -0.025, 0.62, 0.26]).unwrap();
        assert!(
            mg.current_mode().ends_with(side),
            "{side} after the move: {mg:?}"
        );
        let f = mg
            .eval(&GuideInput::at(&probe).unwrap())
            .unwrap()
            .force()
            .to_vec();
        assert!(
            sign * (f[0] * n[0] + f[1] * n[1]) < 0.0,
            "{side} after the move: {f:?}"
        );
    }
    // Bad input is an error, not a NaN force.
    let mut mg = MappedGuide::new(
        std::sync::Arc::new(model),
        &env,
        None,
        GuideConfig::default(),
        ModeSelect::default(),
    )
    .unwrap();
    assert!(mg.set_env(&[0.5, 0.0]).is_err());
    let nan = GuideInput {
        position: [f64::NAN, 0.0, 0.0],
        ..GuideInput::at(&[0.5, 0.0]).unwrap()
    };
    assert!(mg.eval(&nan).is_err());
    assert!(mg.eval(&GuideInput::at(&[0.5, 0.0]).unwrap()).is_ok());
}

#[test]
fn infer_all_gives_every_mode_as_a_promp_best_first_and_infer_is_the_first() {
    // The two-sided arm model: both ways round the cylinder, each as the
    // ProMP of its GP posterior; the first is what `infer` answers, and
    // the two detours are on opposite sides of the line start -> target.
    let model = two_sided_arm_model();
    let env = vec![0.525, -0.025, 0.6, 0.25];
    let all = model.infer_all(&env).unwrap();
    assert_eq!(all.len(), 2);
    assert_ne!(all[0].mode(), all[1].mode());
    let best = model.infer(&env).unwrap();
    assert_eq!(best.weights().mean, all[0].promp.weights().mean);
    let alts = model.alternatives(&env).unwrap();
    for (a, m) in alts.iter().zip(&all) {
        assert_eq!(a.name, m.name);
        assert_eq!(a.mean, m.promp.weights().mean);
        assert_eq!(a.var, m.promp.weights().variances());
    }
    // Mid-motion, the two means pass the cylinder on opposite sides.
    let (s, g) = ([0.45, -0.3], [0.6, 0.25]);
    let side = |p: &ProMp| {
        let t = p.mean_trajectory();
        let mid = &t[50 * 2..50 * 2 + 2];
        (g[0] - s[0]) * (mid[1] - s[1]) - (g[1] - s[1]) * (mid[0] - s[0])
    };
    assert!(side(&all[0].promp) * side(&all[1].promp) < 0.0);
}
