//! The workbench's JSON API and WebSocket, against the `proguide serve`
//! binary on a free loopback port: every endpoint, every malformed input.

mod serve_support;

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use serve_support::*;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

fn server(name: &str) -> Server {
    let dir = tmp(name);
    let model = particle_model(&dir);
    let arm = arm_model(&dir);
    Server::start(&[&model, &arm], &dir.join("data"))
}

fn error_of(r: &Resp) -> String {
    let v = r.json();
    let e = v["error"]
        .as_str()
        .unwrap_or_else(|| panic!("no error in {v}"));
    assert!(!e.contains('\n'), "one line: {e}");
    e.to_string()
}

fn expect_error(r: Resp, status: u16, needle: &str) {
    assert_eq!(r.status, status, "{}", r.body);
    let e = error_of(&r);
    assert!(e.contains(needle), "{e:?} should mention {needle:?}");
}

#[test]
fn models_query_guide_and_errors() {
    let s = server("api");
    let a = s.addr;
    // GET /api/models
    let r = get(a, "/api/models");
    assert_eq!(r.status, 200, "{}", r.body);
    let models = r.json();
    let names: Vec<&str> = models
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["arm", "particle"]);
    let p = &models[1];
    assert_eq!(p["task"], "particle");
    assert_eq!(p["env_names"], json!(["xc", "yc", "xg", "yg"]));
    assert_eq!(p["env_ranges"].as_array().unwrap().len(), 4);
    assert_eq!(p["dofs"], 2);
    assert_eq!(p["steps"], 200);
    assert_eq!(models[0]["task"], "arm");

    // The page and its assets.
    let page = get(a, "/");
    assert_eq!(page.status, 200);
    assert!(page.body.contains("<canvas id=\"world\""));
    assert_eq!(get(a, "/app.js").status, 200);
    assert_eq!(get(a, "/style.css").status, 200);
    expect_error(get(a, "/nope"), 404, "no such page");

    // POST /api/query
    let q = post(
        a,
        "/api/query",
        &json!({"model": "particle", "env": [5.0, 5.0, 8.0, 2.0], "samples": 3}),
    );
    assert_eq!(q.status, 200, "{}", q.body);
    let v = q.json();
    assert_eq!(v["mean"].as_array().unwrap().len(), 200);
    assert_eq!(v["mean"][0].as_array().unwrap().len(), 2);
    assert_eq!(v["std"].as_array().unwrap().len(), 200);
    assert_eq!(v["samples"].as_array().unwrap().len(), 3);
    assert_eq!(v["samples"][2].as_array().unwrap().len(), 200);
    // The mean starts near the fixed start and ends near the goal.
    let m0 = &v["mean"][0];
    let m1 = &v["mean"][199];
    assert!(
        (m0[0].as_f64().unwrap() - 0.5).abs() < 0.5 && (m0[1].as_f64().unwrap() - 5.0).abs() < 0.5,
        "{m0}"
    );
    assert!(
        (m1[0].as_f64().unwrap() - 8.0).abs() < 0.7 && (m1[1].as_f64().unwrap() - 2.0).abs() < 0.7,
        "{m1}"
    );
    // Exact and fast path agree on the mean.
    let e = post(
        a,
        "/api/query",
        &json!({"model": "particle", "env": [5.0, 5.0, 8.0, 2.0], "exact": true}),
    )
    .json();
    for t in [0, 100, 199] {
        for d in 0..2 {
            let (x, y) = (
                e["mean"][t][d].as_f64().unwrap(),
                v["mean"][t][d].as_f64().unwrap(),
            );
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
            let (x, y) = (
                e["std"][t][d].as_f64().unwrap(),
                v["std"][t][d].as_f64().unwrap(),
            );
            assert!((x - y).abs() < 1e-3 * x.max(1e-3), "{x} vs {y}");
        }
    }
    // The arm model answers in its own units.
    let q = post(
        a,
        "/api/query",
        &json!({"model": "arm", "env": [0.55, 0.0, 0.6, 0.25]}),
    );
    assert_eq!(q.status, 200, "{}", q.body);

    // Malformed queries.
    expect_error(
        post(
            a,
            "/api/query",
            &json!({"model": "nope", "env": [5, 5, 8, 2]}),
        ),
        404,
        "unknown model \"nope\"",
    );
    expect_error(
        post(
            a,
            "/api/query",
            &json!({"model": "particle", "env": [5, 5, 8]}),
        ),
        400,
        "expects 4 values, got 3",
    );
    expect_error(
        post(
            a,
            "/api/query",
            &json!({"model": "particle", "env": [5, 5, 8, 2], "extra": 1}),
        ),
        400,
        "unknown field `extra`",
    );
    expect_error(
        post(
            a,
            "/api/query",
            &json!({"model": "particle", "env": [5, 5, 8, 2], "samples": 1000}),
        ),
        400,
        "samples: at most 100",
    );
    expect_error(
        post(
            a,
            "/api/query",
            &json!({"model": "particle", "env": [5, 5, 8, 2e300]}),
        ),
        400,
        "env[3]: must be a finite number",
    );
    expect_error(
        post(
            a,
            "/api/query",
            &json!({"model": "particle", "env": "5,5,8,2"}),
        ),
        400,
        "invalid type",
    );
    expect_error(
        post(a, "/api/query", &json!({"env": [5, 5, 8, 2]})),
        400,
        "missing field `model`",
    );
    for body in [
        &br#"{"model": "particle", "env": [NaN, 5, 8, 2]}"#[..],
        br#"{"model": "particle", "env": [1e400, 5, 8, 2]}"#,
        br#"{"model": "particle", "env": [Infinity, 5, 8, 2]}"#,
        br#"{"model": "particle", "#,
        b"\xff\xfe",
        b"",
    ] {
        let r = raw(a, "POST", "/api/query", body).unwrap();
        expect_error(r, 400, "invalid request");
    }
    let big = format!(
        r#"{{"model": "particle", "env": [5, 5, 8, 2], "pad": "{}"}}"#,
        "x".repeat(1 << 20)
    );
    expect_error(
        raw(a, "POST", "/api/query", big.as_bytes()).unwrap(),
        413,
        "over 1048576 bytes",
    );
    expect_error(get(a, "/api/query"), 405, "method GET is not allowed");

    // POST /api/guide
    let g = post(
        a,
        "/api/guide",
        &json!({"model": "particle", "env": [5, 5, 8, 2], "pos": [3.0, 6.0]}),
    );
    assert_eq!(g.status, 200, "{}", g.body);
    let gv = g.json();
    assert_eq!(gv["force"].as_array().unwrap().len(), 2);
    let z = gv["phase"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&z));
    assert!(gv["stiffness"][0].as_f64().unwrap() > 0.0);
    let g2 = post(
        a,
        "/api/guide",
        &json!({"model": "particle", "env": [5, 5, 8, 2], "pos": [3.0, 6.0], "prev_phase": z}),
    )
    .json();
    assert_eq!(g2["phase"], gv["phase"]);
    expect_error(
        post(
            a,
            "/api/guide",
            &json!({"model": "particle", "env": [5, 5, 8, 2], "pos": [3.0]}),
        ),
        400,
        "pos: the model \"particle\" guides 2 position values, got 1",
    );
    expect_error(
        post(
            a,
            "/api/guide",
            &json!({"model": "particle", "env": [5, 5, 8, 2], "pos": [3.0, 6.0], "prev_phase": 2.0}),
        ),
        400,
        "prev_phase",
    );
    expect_error(
        post(
            a,
            "/api/guide",
            &json!({"model": "particle", "env": [5, 5], "pos": [3.0, 6.0]}),
        ),
        400,
        "expects 4 values",
    );
    expect_error(
        post(
            a,
            "/api/guide",
            &json!({"model": "particle", "env": [5, 5, 8, 2], "pos": [3.0, 6.0], "force": 1}),
        ),
        400,
        "unknown field `force`",
    );
    expect_error(
        post(
            a,
            "/api/guide",
            &json!({"model": "x", "env": [5, 5, 8, 2], "pos": [3.0, 6.0]}),
        ),
        404,
        "unknown model",
    );
}

#[test]
fn demos_and_training_with_hot_swap() {
    let mut s = server("demos");
    let a = s.addr;
    let env = [5.0, 6.0, 8.5, 3.0];
    let demo = |dy: f64| -> Vec<[f64; 2]> {
        (0..60)
            .map(|i| {
                let u = i as f64 / 59.0;
                // start -> hole center -> goal, piecewise linear
                if u < 0.5 {
                    let w = u / 0.5;
                    [0.5 + (5.0 - 0.5) * w, 5.0 + (6.0 + dy - 5.0) * w]
                } else {
                    let w = (u - 0.5) / 0.5;
                    [5.0 + (8.5 - 5.0) * w, 6.0 + dy + (3.0 - 6.0 - dy) * w]
                }
            })
            .collect()
    };
    let r = post(
        a,
        "/api/demos",
        &json!({"model": "particle", "env": env, "demos": [demo(-0.2), demo(0.0), demo(0.2)]}),
    );
    assert_eq!(r.status, 200, "{}", r.body);
    let v = r.json();
    assert_eq!(v["dataset"], "particle.json");
    assert_eq!(v["environments"], 1);
    assert_eq!(v["demos"], 3);
    let path = s.data_dir.join("datasets/particle.json");
    assert!(path.exists());
    // A second environment; the file stays a valid dataset (the documented format).
    let env2 = [5.0, 4.0, 8.0, 6.0];
    let r = post(
        a,
        "/api/demos",
        &json!({"model": "particle", "env": env2, "demos": [demo(-2.1), demo(-1.9), demo(-2.0)]}),
    );
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!(r.json()["demos"], 6);
    let set = proguide::io::read_env_dataset(&path).unwrap();
    assert_eq!(set.envs.len(), 2);
    assert_eq!(set.envs[0].1.len(), 3);
    assert_eq!(set.dof_names, ["x", "y"]);

    expect_error(
        post(
            a,
            "/api/demos",
            &json!({"model": "particle", "env": env, "demos": [[[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]]}),
        ),
        400,
        "demos[0][0]: has 3 values, the model has 2 DoFs",
    );
    expect_error(
        post(
            a,
            "/api/demos",
            &json!({"model": "particle", "env": env, "demos": [[[1.0, 2.0]]]}),
        ),
        400,
        "need 2 to 5000 points",
    );
    expect_error(
        post(
            a,
            "/api/demos",
            &json!({"model": "particle", "env": env, "demos": []}),
        ),
        400,
        "need 1 to 20",
    );
    expect_error(
        post(
            a,
            "/api/demos",
            &json!({"model": "../etc", "env": env, "demos": [demo(0.0)]}),
        ),
        404,
        "unknown model",
    );
    expect_error(
        post(
            a,
            "/api/demos",
            &json!({"model": "particle", "env": env, "demos": [demo(0.0)], "path": "/tmp/x"}),
        ),
        400,
        "unknown field `path`",
    );

    // Training: malformed requests.
    for (body, status, needle) in [
        (
            json!({"task": "particle", "dataset": "../../etc/passwd", "iterations": 3}),
            400,
            "not a dataset name",
        ),
        (
            json!({"task": "particle", "dataset": "/etc/passwd", "iterations": 3}),
            400,
            "not a dataset name",
        ),
        (
            json!({"task": "particle", "dataset": "missing", "iterations": 3}),
            404,
            "no dataset \"missing\"",
        ),
        (
            json!({"task": "beam", "dataset": "particle", "iterations": 3}),
            400,
            "cannot be trained",
        ),
        (
            json!({"task": "particle", "dataset": "particle", "iterations": 0}),
            400,
            "iterations: must be 1 to 5000",
        ),
        (
            json!({"task": "particle", "dataset": "particle", "iterations": 3, "model": "a/b"}),
            400,
            "not a model name",
        ),
        (
            json!({"task": "particle", "dataset": "particle"}),
            400,
            "missing field `iterations`",
        ),
    ] {
        expect_error(post(a, "/api/train", &body), status, needle);
    }
    expect_error(get(a, "/api/jobs/99"), 404, "no job 99");
    expect_error(get(a, "/api/jobs/x"), 400, "not a number");

    // A job: progress on the WebSocket, the model swapped in at the end.
    let before = get(a, "/api/models").json();
    let envs_before = before[1]["environments"].as_u64().unwrap();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (mut ws, _) = rt
        .block_on(tokio_tungstenite::connect_async(format!("ws://{a}/ws")))
        .unwrap();
    let r = post(
        a,
        "/api/train",
        &json!({"task": "particle", "dataset": "particle", "iterations": 4, "model": "mine"}),
    );
    assert_eq!(r.status, 202, "{}", r.body);
    let id = r.json()["job"].as_u64().unwrap();
    let t0 = Instant::now();
    let mut progress = 0;
    let mut done: Option<Value> = None;
    let mut swapped = false;
    while done.is_none() || !swapped {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "job did not finish"
        );
        let msg = rt
            .block_on(async { tokio::time::timeout(Duration::from_secs(120), ws.next()).await })
            .unwrap()
            .unwrap()
            .unwrap();
        let v: Value = serde_json::from_str(msg.to_text().unwrap()).unwrap();
        match v["type"].as_str().unwrap() {
            "job" => {
                assert_eq!(v["job"], id);
                match v["state"].as_str().unwrap() {
                    "running" => progress += 1,
                    "done" => done = Some(v),
                    other => panic!("job {other}: {v}"),
                }
            }
            "models" => swapped = true,
            _ => {}
        }
    }
    assert!(progress >= 4, "{progress} progress messages");
    let done = done.unwrap();
    assert_eq!(done["model"], "mine");
    let after = get(a, "/api/models").json();
    let mine = after
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "mine")
        .expect("new model listed");
    assert!(mine["environments"].as_u64().unwrap() >= 2);
    assert_eq!(get(a, &format!("/api/jobs/{id}")).json()["state"], "done");
    assert!(s.data_dir.join("models/mine.json").exists());
    let q = post(a, "/api/query", &json!({"model": "mine", "env": env}));
    assert_eq!(q.status, 200, "{}", q.body);
    // The particle model is untouched.
    assert_eq!(after[2]["environments"].as_u64().unwrap(), envs_before);
    // Nothing was written outside the data folder's datasets/ and models/.
    let mut top: Vec<String> = std::fs::read_dir(&s.data_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    top.sort();
    assert_eq!(top, ["datasets", "models"]);
    assert!(s.alive());
}

#[test]
fn websocket_queries_and_bad_frames_close_only_that_connection() {
    let mut s = server("ws");
    let a = s.addr;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let url = format!("ws://{a}/ws");
        let (mut good, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let ask = json!({"type": "query", "id": 7, "model": "particle", "env": [5, 5, 8, 2], "samples": 2});
        good.send(Message::text(ask.to_string())).await.unwrap();
        let v: Value = serde_json::from_str(good.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
        assert_eq!(v["type"], "query");
        assert_eq!(v["id"], 7);
        assert_eq!(v["mean"].as_array().unwrap().len(), 200);
        // A request the API rejects: an error reply, the connection stays.
        good.send(Message::text(json!({"type": "query", "id": 8, "model": "particle", "env": [5]}).to_string())).await.unwrap();
        let v: Value = serde_json::from_str(good.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
        assert_eq!(v["type"], "error");
        assert_eq!(v["id"], 8);
        assert!(v["error"].as_str().unwrap().contains("expects 4 values"));
        // guide over the socket
        good.send(Message::text(json!({"type": "guide", "id": "g", "model": "particle", "env": [5, 5, 8, 2], "pos": [2, 5]}).to_string())).await.unwrap();
        let v: Value = serde_json::from_str(good.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
        assert_eq!(v["type"], "guide");
        assert_eq!(v["force"].as_array().unwrap().len(), 2);

        // Each malformed frame closes its own connection.
        let bad_frames: Vec<Message> = vec![
            Message::text("not json"),
            Message::text("[1, 2]"),
            Message::text(r#"{"type": "shell", "id": 1}"#),
            Message::binary(vec![0u8, 1, 2]),
            Message::text(format!(r#"{{"type": "query", "pad": "{}"}}"#, "x".repeat(100_000))),
        ];
        for frame in bad_frames {
            let (mut bad, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
            let _ = bad.send(frame).await;
            let closed = tokio::time::timeout(Duration::from_secs(5), async {
                loop {
                    match bad.next().await {
                        None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return true,
                        Some(Ok(_)) => continue,
                    }
                }
            })
            .await
            .unwrap();
            assert!(closed);
        }
        // Rate limit: a flood closes the flooding connection.
        let (mut flood, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let small = json!({"type": "query", "id": 1, "model": "particle", "env": [5]}).to_string();
        let mut closed = false;
        for _ in 0..3000 {
            if flood.send(Message::text(small.clone())).await.is_err() {
                closed = true;
                break;
            }
        }
        if !closed {
            closed = tokio::time::timeout(Duration::from_secs(10), async {
                loop {
                    match flood.next().await {
                        None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return true,
                        Some(Ok(_)) => continue,
                    }
                }
            })
            .await
            .unwrap();
        }
        assert!(closed, "a flood of 3000 messages was not cut off");

        // The first connection still works.
        good.send(Message::text(ask.to_string())).await.unwrap();
        let v: Value = serde_json::from_str(good.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
        assert_eq!(v["id"], 7);
    });
    assert!(s.alive());
    assert_eq!(get(a, "/api/models").status, 200);
}

#[test]
fn binding_elsewhere_warns_and_models_need_task_info() {
    let dir = tmp("bind");
    let model = particle_model(&dir);
    // A model without task info is refused with one line.
    let text = std::fs::read_to_string(&model).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("task");
    let bare = dir.join("bare.json");
    std::fs::write(&bare, v.to_string()).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_proguide"))
        .args(["serve", "--addr", "127.0.0.1:0", "--model"])
        .arg(&bare)
        .arg("--data-dir")
        .arg(dir.join("d"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no \"task\" object"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");

    // Not loopback: a warning on stderr.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_proguide"))
        .args(["serve", "--addr", "0.0.0.0:0", "--model"])
        .arg(&model)
        .arg("--data-dir")
        .arg(dir.join("d"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    use std::io::BufRead;
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("listening on http://0.0.0.0:"), "{line}");
    child.kill().unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning:") && err.contains("not loopback"),
        "{err}"
    );
}

/// The mean of a query's mode as points.
fn points(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

/// The signed distance of `q` from the cylinder along the left normal of
/// the straight start-to-target line (positive: left of the cylinder).
fn leftward(env: &[f64; 4], q: [f64; 2]) -> f64 {
    let n = left_normal([env[2], env[3]]);
    (q[0] - env[0]) * n[0] + (q[1] - env[1]) * n[1]
}

#[test]
fn query_returns_every_mode_best_first() {
    let dir = tmp("modes");
    let arm2 = two_sided_arm_model(&dir);
    let particle = particle_model(&dir);
    let s = Server::start(&[&arm2, &particle], &dir.join("data"));
    let a = s.addr;
    let env = TWO_SIDED_ENV;
    let v = post(
        a,
        "/api/query",
        &json!({"model": "arm2", "env": env, "samples": 3}),
    )
    .json();
    assert_eq!(v["obstacles"], json!(["cylinder"]));
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 2, "{}", v["modes"]);
    // The independent reference: the model file's exact inference of every
    // mode, scored by the arm task (ModalQuery::exact), best first.
    let model = proguide::mapping::MappingModel::load(&arm2).unwrap();
    let alts = model.alternatives(&env).unwrap();
    let names: Vec<&str> = modes.iter().map(|m| m["name"].as_str().unwrap()).collect();
    let want: Vec<&str> = alts.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, want);
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(sorted, ["cylinder:left", "cylinder:right"]);
    for (m, alt) in modes.iter().zip(&alts) {
        assert_eq!(m["mode"], alt.score.mode.0);
        assert_eq!(m["solved"], alt.score.solved, "{}", m["name"]);
        // The served costs use the fast path's variances in the samples.
        let c = m["cost"].as_f64().unwrap();
        assert!(
            (c - alt.score.cost).abs() <= 1e-3 * alt.score.cost.abs().max(1e-9),
            "{}: cost {c} vs exact {}",
            m["name"],
            alt.score.cost
        );
        // Each mode's mean is the exact posterior mean's trajectory, and it
        // passes the cylinder on its side (half way, where the detour is widest).
        let mean = points(&m["mean"]);
        let reference = model
            .shape
            .promp(alt.mean.clone(), alt.var.clone())
            .unwrap()
            .mean_trajectory();
        assert_eq!(mean.len(), model.shape.steps);
        for (t, q) in mean.iter().enumerate() {
            for d in 0..2 {
                assert!((q[d] - reference[2 * t + d]).abs() < 1e-9, "step {t}");
            }
        }
        let side = leftward(&env, mean[mean.len() / 2]);
        let left = alt.name.ends_with("left");
        assert!(
            if left { side > 0.05 } else { side < -0.05 },
            "{}: {side} m from the cylinder across the line",
            alt.name
        );
        assert_eq!(m["std"].as_array().unwrap().len(), model.shape.steps);
    }
    // The best mode's fields are as before: mean, std, samples and the name.
    assert_eq!(v["mode"], want[0]);
    assert_eq!(v["mean"], modes[0]["mean"]);
    assert_eq!(v["std"], modes[0]["std"]);
    assert_eq!(v["samples"].as_array().unwrap().len(), 3);
    // The WebSocket's query answers the same modes.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let w: Value = rt.block_on(async {
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{a}/ws"))
            .await
            .unwrap();
        let ask = json!({"type": "query", "id": 1, "model": "arm2", "env": env});
        ws.send(Message::text(ask.to_string())).await.unwrap();
        serde_json::from_str(ws.next().await.unwrap().unwrap().to_text().unwrap()).unwrap()
    });
    assert_eq!(w["type"], "query");
    assert_eq!(w["modes"], v["modes"]);
    // A model of one mode: one, unscored.
    let p = post(
        a,
        "/api/query",
        &json!({"model": "particle", "env": [5.0, 5.0, 8.0, 2.0]}),
    )
    .json();
    assert_eq!(p["obstacles"], json!([]));
    assert_eq!(p["mode"], "single");
    let pm = p["modes"].as_array().unwrap();
    assert_eq!(pm.len(), 1);
    assert_eq!(pm[0]["name"], "single");
    assert!(pm[0]["solved"].is_null() && pm[0]["cost"].is_null());
    assert_eq!(pm[0]["mean"], p["mean"]);
}

/// A mouse path from the arm's start towards the detour round `env`'s
/// cylinder on one side (`sign` 1: left, -1: right): `n + 1` points, the
/// first 80 % of the straight approach to the via point 0.15 m across the line.
fn detour(env: &[f64; 4], sign: f64, n: usize) -> Vec<[f64; 2]> {
    let nrm = left_normal([env[2], env[3]]);
    let via = [env[0] + sign * 0.15 * nrm[0], env[1] + sign * 0.15 * nrm[1]];
    (0..=n)
        .map(|k| {
            let u = 0.8 * k as f64 / n as f64;
            [0.45 + u * (via[0] - 0.45), -0.30 + u * (via[1] + 0.30)]
        })
        .collect()
}

#[test]
fn the_guide_follows_the_side_the_mouse_takes() {
    let dir = tmp("guide-modes");
    let arm2 = two_sided_arm_model(&dir);
    let s = Server::start(&[&arm2], &dir.join("data"));
    let a = s.addr;
    let env = TWO_SIDED_ENV;
    let model = proguide::mapping::MappingModel::load(&arm2).unwrap();
    let best = model.alternatives(&env).unwrap()[0].name.clone();
    let n = left_normal([env[2], env[3]]);
    let mut conn = Conn::new(a);
    let mut ask = |body: Value| -> Value {
        let r = conn
            .request("POST", "/api/guide", body.to_string().as_bytes())
            .unwrap();
        assert_eq!(r.status, 200, "{}", r.body);
        r.json()
    };
    for (side, sign) in [("left", 1.0), ("right", -1.0)] {
        // 40 requests along the detour at the page's rate (one per 20 ms of
        // its loop; the time between them does not matter).
        let path = detour(&env, sign, 40);
        let session = format!("test-{side}");
        let mut modes = Vec::new();
        let mut phase: Option<f64> = None;
        for (k, q) in path.iter().enumerate() {
            let g = ask(
                json!({"model": "arm2", "env": env, "pos": q, "prev_phase": phase,
                               "session": session, "reset": k == 0}),
            );
            assert!(g["force"]
                .as_array()
                .unwrap()
                .iter()
                .all(|f| f.as_f64().unwrap().is_finite()));
            phase = g["phase"].as_f64();
            modes.push(g["mode"].as_str().unwrap().to_string());
        }
        // It starts on the best-scored mode (every mode starts at the start)
        // and ends on the side taken, switching once at most (hysteresis).
        assert_eq!(modes[0], best, "{side}");
        assert!(modes.last().unwrap().ends_with(side), "{side}: {modes:?}");
        let changes = modes.windows(2).filter(|w| w[0] != w[1]).count();
        let want = if best.ends_with(side) { 0 } else { 1 };
        assert_eq!(changes, want, "{side}: {modes:?}");
        // A probe 2 cm further out on that side: the guide pulls back in
        // towards its side's path, not across the cylinder to the other.
        let last = *path.last().unwrap();
        let probe = [last[0] + sign * 0.02 * n[0], last[1] + sign * 0.02 * n[1]];
        let g = ask(
            json!({"model": "arm2", "env": env, "pos": probe, "prev_phase": phase,
                           "session": session}),
        );
        let f = [
            g["force"][0].as_f64().unwrap(),
            g["force"][1].as_f64().unwrap(),
        ];
        assert!(
            sign * (f[0] * n[0] + f[1] * n[1]) < 0.0,
            "{side}: the force {f:?} does not pull the device back to its side's path"
        );
        assert_eq!(g["mode_switches"], want as u64);
        // The guide's mean at the phase is on that side of the cylinder.
        let m = [
            g["mean"][0].as_f64().unwrap(),
            g["mean"][1].as_f64().unwrap(),
        ];
        assert!(sign * leftward(&env, m) > 0.05, "{side}: mean {m:?}");
        // Without a session every request is on the best mode.
        let g = ask(json!({"model": "arm2", "env": env, "pos": probe}));
        assert_eq!(g["mode"], best);
        assert_eq!(g["mode_switches"], 0);
        // A reset starts the session over on the best mode.
        let g = ask(
            json!({"model": "arm2", "env": env, "pos": path[0], "session": session,
                           "reset": true}),
        );
        assert_eq!(g["mode"], best);
        assert_eq!(g["mode_switches"], 0);
    }
    // The master (the mouse) chooses the mode when the guided slave lags:
    // the slave held at the start, the master along the other side.
    let other = if best.ends_with("left") { -1.0 } else { 1.0 };
    let mut last = Value::Null;
    for (k, q) in detour(&env, other, 40).iter().enumerate() {
        last = ask(
            json!({"model": "arm2", "env": env, "pos": [0.45, -0.30], "master": q,
                          "session": "master", "reset": k == 0}),
        );
    }
    assert_ne!(last["mode"], best);
    assert_eq!(last["mode_switches"], 1);

    // Over the WebSocket the connection is the session.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let url = format!("ws://{a}/ws");
        let (mut ws, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let mut mode = Value::Null;
        for (k, q) in detour(&env, other, 40).iter().enumerate() {
            let ask = json!({"type": "guide", "id": k, "model": "arm2", "env": env, "pos": q});
            ws.send(Message::text(ask.to_string())).await.unwrap();
            let v: Value =
                serde_json::from_str(ws.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
            assert_eq!(v["type"], "guide", "{v}");
            mode = v["mode"].clone();
        }
        assert_ne!(mode, best);
        // Another connection starts on the best mode (at the start, where
        // every mode is).
        let (mut ws2, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let ask = json!({"type": "guide", "id": 0, "model": "arm2", "env": env,
                         "pos": [0.45, -0.30]});
        ws2.send(Message::text(ask.to_string())).await.unwrap();
        let v: Value =
            serde_json::from_str(ws2.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
        assert_eq!(v["mode"], best);
    });

    // Malformed sessions and master positions.
    for (body, needle) in [
        (
            json!({"model": "arm2", "env": env, "pos": [0.45, -0.3], "session": "../x"}),
            "session: \"../x\" is not a session name",
        ),
        (
            json!({"model": "arm2", "env": env, "pos": [0.45, -0.3], "session": ""}),
            "is not a session name",
        ),
        (
            json!({"model": "arm2", "env": env, "pos": [0.45, -0.3], "master": [1.0]}),
            "master: expected 2 values, got 1",
        ),
        (
            json!({"model": "arm2", "env": env, "pos": [0.45, -0.3], "master": [1.0, 2e300]}),
            "master[1]: must be a finite number",
        ),
        (
            json!({"model": "arm2", "env": env, "pos": [0.45, -0.3], "reset": "yes"}),
            "invalid type",
        ),
    ] {
        expect_error(post(a, "/api/guide", &body), 400, needle);
    }
}
