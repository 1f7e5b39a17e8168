//! The workbench in a real headless browser (Debian's `chromium` and
//! `chromium-driver`, driven over WebDriver with fantoccini): drag the hole
//! and see the band move, drag the arm's cylinder, see a two-mode arm
//! model's other mode drawn faintly and the guide follow a mouse round the
//! cylinder on that side, teleoperate a scripted mouse path through the
//! wall with the guide on (no collision) and off (collisions), draw three
//! demonstrations, save them and train. Screenshots go to
//! `target/browser-artifacts/`.
//!
//! `docs/workbench_modes.png` is taken by the ignored test
//! `docs_screenshot_of_the_modes` (see there).

mod serve_support;

use fantoccini::actions::{InputSource, MouseActions, PointerAction, MOUSE_BUTTON_LEFT};
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{json, Value};
use serve_support::*;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| PathBuf::from(d).join(name))
        .find(|p| p.is_file())
}

struct Driver(Child);
impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn artifacts() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/browser-artifacts");
    std::fs::create_dir_all(&d).unwrap();
    d
}

async fn state(c: &Client) -> Value {
    let text = c
        .execute(
            "return document.getElementById('state').textContent;",
            vec![],
        )
        .await
        .unwrap();
    serde_json::from_str(text.as_str().unwrap()).unwrap()
}

async fn wait_for(c: &Client, what: &str, secs: u64, mut ok: impl FnMut(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let s = state(c).await;
        if ok(&s) {
            return s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(secs),
            "timed out waiting for {what}; state: {}",
            &s.to_string()[..s.to_string().len().min(600)]
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn shot(c: &Client, name: &str) {
    let png = c.screenshot().await.unwrap();
    std::fs::write(artifacts().join(name), png).unwrap();
}

/// Viewport coordinates of a world point on the canvas.
async fn viewport(c: &Client, p: [f64; 2]) -> (f64, f64) {
    let v = c
        .execute(
            "const r = document.getElementById('world').getBoundingClientRect(); const q = window.wb.toPx(arguments[0]); return [r.left + q[0], r.top + q[1]];",
            vec![json!(p)],
        )
        .await
        .unwrap();
    (v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

/// A pointer gesture through world points: move to the first, press, move
/// through the rest (each move `step_ms` long), release.
async fn gesture(c: &Client, pts: &[[f64; 2]], step_ms: u64, press: bool) {
    let mut a = MouseActions::new("mouse".into());
    let (x, y) = viewport(c, pts[0]).await;
    a = a.then(PointerAction::MoveTo {
        duration: None,
        x: x.round(),
        y: y.round(),
    });
    if press {
        a = a.then(PointerAction::Down {
            button: MOUSE_BUTTON_LEFT,
        });
    }
    for p in &pts[1..] {
        let (x, y) = viewport(c, *p).await;
        a = a.then(PointerAction::MoveTo {
            duration: Some(Duration::from_millis(step_ms)),
            x: x.round(),
            y: y.round(),
        });
    }
    if press {
        a = a.then(PointerAction::Up {
            button: MOUSE_BUTTON_LEFT,
        });
    }
    c.perform_actions(a).await.unwrap();
}

fn line(a: [f64; 2], b: [f64; 2], n: usize) -> Vec<[f64; 2]> {
    (0..=n)
        .map(|i| {
            let u = i as f64 / n as f64;
            [a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u]
        })
        .collect()
}

/// The mean path's y where it crosses x = x0 (first crossing).
fn y_at(mean: &Value, x0: f64) -> f64 {
    let pts: Vec<(f64, f64)> = mean
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    for w in pts.windows(2) {
        let ((x1, y1), (x2, y2)) = (w[0], w[1]);
        if (x1 - x0) * (x2 - x0) <= 0.0 && x1 != x2 {
            return y1 + (y2 - y1) * (x0 - x1) / (x2 - x1);
        }
    }
    panic!("the mean never crosses x = {x0}");
}

/// Open `url` (a particle model's Adapt view with the hole at y = 4), drag
/// the hole to y = 6.5 in 25 moves and wait for the band of the new
/// environment; checks that the mean at the wall followed (by more than 1)
/// and that the band was redrawn during the drag. The page states before and after.
async fn drag_hole(c: &Client, url: &str, model: &str) -> (Value, Value) {
    c.goto(url).await.unwrap();
    let before = wait_for(c, "the first distribution", 10, |s| {
        s["model"] == model && s["mean"].as_array().is_some_and(|m| m.len() == 200)
    })
    .await;
    if model == "particle" {
        shot(c, "adapt-before.png").await;
    }
    gesture(c, &line([5.0, 4.0], [5.0, 6.5], 25), 16, true).await;
    let after = wait_for(c, "the band after the drag", 10, |s| {
        s["dist_env"]
            .as_array()
            .is_some_and(|e| (e[1].as_f64().unwrap() - 6.5).abs() < 0.05)
    })
    .await;
    let (y0, y1) = (y_at(&before["mean"], 5.0), y_at(&after["mean"], 5.0));
    assert!(
        y1 - y0 > 1.0,
        "{model}: the mean at the wall moved from y = {y0} to {y1}"
    );
    assert!(
        after["queries"].as_u64().unwrap() >= 3,
        "{model}: redrawn during the drag: {}",
        after["queries"]
    );
    (before, after)
}

/// One teleoperation run: the guide on or off, the master put at `path[0]`,
/// *Start*, the mouse along `path` (50 ms a move), held at its end for
/// 0.5 s; the page state once the run is over (at the goal, or stopped
/// after 8 s).
async fn teleoperate(c: &Client, guide: bool, path: &[[f64; 2]]) -> Value {
    let checked = c
        .execute("return document.getElementById('guideon').checked;", vec![])
        .await
        .unwrap();
    if checked.as_bool().unwrap() != guide {
        c.find(Locator::Id("guideon"))
            .await
            .unwrap()
            .click()
            .await
            .unwrap();
    }
    // Put the master at the start, then press Start.
    gesture(c, &[path[0], path[0]], 10, false).await;
    c.find(Locator::Id("start"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    wait_for(c, "the run to start", 5, |s| s["tele"]["running"] == true).await;
    let mut path = path.to_vec();
    path.extend(std::iter::repeat_n(*path.last().unwrap(), 10));
    gesture(c, &path, 50, false).await;
    let s = wait_for(c, "the run to end", 15, |s| {
        s["tele"]["done"] == true || s["tele"]["time"].as_f64().unwrap_or(0.0) > 8.0
    })
    .await;
    if s["tele"]["done"] != true {
        c.find(Locator::Id("stop"))
            .await
            .unwrap()
            .click()
            .await
            .unwrap();
    }
    wait_for(c, "the result", 5, |s| s["tele"]["done"] == true).await
}

/// Headless Chromium under chromedriver (both killed when the driver drops).
async fn browser() -> (Driver, Client) {
    let (Some(chromium), Some(chromedriver)) = (which("chromium"), which("chromedriver")) else {
        panic!("chromium and chromedriver are needed for the browser tests: install them with `apt-get install -y chromium chromium-driver` (.ci/run does this when they are missing)");
    };
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let driver = Driver(
        Command::new(&chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver"),
    );
    let caps: serde_json::Map<String, Value> = serde_json::from_value(json!({
        "goog:chromeOptions": {
            "binary": chromium,
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1100,840", "--disable-dev-shm-usage"]
        }
    }))
    .unwrap();
    let t0 = Instant::now();
    let c = loop {
        match ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(caps.clone())
            .connect(&format!("http://127.0.0.1:{port}"))
            .await
        {
            Ok(c) => break c,
            Err(e) => {
                assert!(
                    t0.elapsed() < Duration::from_secs(20),
                    "chromedriver did not come up: {e}"
                );
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    };
    (driver, c)
}

/// A path from the arm's start round `env`'s cylinder on one side (`sign`
/// 1: left, -1: right) to the target: straight to a via point 0.15 m across
/// the start-to-target line from the cylinder, then straight to the target.
fn round_the_cylinder(env: &[f64], sign: f64, n: usize) -> Vec<[f64; 2]> {
    let (p, g) = ([env[0], env[1]], [env[2], env[3]]);
    let nrm = left_normal(g);
    let via = [p[0] + sign * 0.15 * nrm[0], p[1] + sign * 0.15 * nrm[1]];
    let mut path = line([0.45, -0.30], via, n);
    path.extend(line(via, g, n).into_iter().skip(1));
    path
}

#[tokio::test(flavor = "current_thread")]
async fn workbench_in_headless_chromium() {
    let t_start = Instant::now();
    let dir = tmp("browser");
    let model = particle_model(&dir);
    let arm = arm_model(&dir);
    let arm2 = two_sided_arm_model(&dir);
    let big = particle_model_with(&dir, 1000, "particle-1000");
    let server = Server::start(&[&model, &arm, &arm2, &big], &dir.join("data"));
    let (_driver, c) = browser().await;
    let mut report = Vec::new();

    // ---- Adapt: drag the hole up by 2.5; the band follows.
    let (before, after) = drag_hole(
        &c,
        &server.url("/?model=particle&view=adapt&env=5,4,8.5,2"),
        "particle",
    )
    .await;
    assert!(
        (after["env"][1].as_f64().unwrap() - 6.5).abs() < 0.05,
        "{}",
        after["env"]
    );
    assert_ne!(before["band"], after["band"]);
    let lat = after["latency_median_ms"].as_f64().unwrap();
    report.push(format!("adapt: mean at x=5 moved {:.2} -> {:.2}; {} redraws, round trip median {lat:.2} ms, last redraw {:.2} ms (M = 30)", y_at(&before["mean"], 5.0), y_at(&after["mean"], 5.0), after["queries"], after["draw_ms"].as_f64().unwrap_or(f64::NAN)));
    shot(&c, "adapt-after.png").await;

    // ---- The same drag at M = 1 000 environments; the page's round trip is
    // reported (timing is a benchmark's business, not asserted).
    let (_, big) = drag_hole(
        &c,
        &server.url("/?model=particle-1000&view=adapt&env=5,4,8.5,2"),
        "particle-1000",
    )
    .await;
    report.push(format!(
        "adapt at M = 1000: {} redraws, round trip median {:.2} ms, last redraw {:.2} ms",
        big["queries"],
        big["latency_median_ms"].as_f64().unwrap_or(f64::NAN),
        big["draw_ms"].as_f64().unwrap_or(f64::NAN)
    ));

    // ---- The arm's table: drag the cylinder.
    c.goto(&server.url("/?model=arm&view=adapt&env=0.55,0.0,0.6,0.25"))
        .await
        .unwrap();
    let a0 = wait_for(&c, "the arm distribution", 10, |s| {
        s["task"] == "arm" && s["mean"].as_array().is_some_and(|m| !m.is_empty())
    })
    .await;
    gesture(&c, &line([0.55, 0.0], [0.62, 0.05], 10), 16, true).await;
    let a1 = wait_for(&c, "the arm band after the drag", 10, |s| {
        s["dist_env"]
            .as_array()
            .is_some_and(|e| (e[0].as_f64().unwrap() - 0.62).abs() < 0.005)
    })
    .await;
    assert_ne!(a0["mean"], a1["mean"]);
    // A model of one mode draws no alternative.
    assert_eq!(a1["modes"].as_array().unwrap().len(), 1);
    assert_eq!(a1["alternatives_drawn"], 0);
    shot(&c, "arm-adapt.png").await;

    // ---- A two-mode arm model: the best mode drawn, the other faintly,
    // both named with their scores in the legend.
    let env2 = TWO_SIDED_ENV;
    let q: Vec<String> = env2.iter().map(|v| v.to_string()).collect();
    c.goto(&server.url(&format!("/?model=arm2&view=adapt&env={}", q.join(","))))
        .await
        .unwrap();
    let m = wait_for(&c, "the two modes", 10, |s| {
        s["model"] == "arm2" && s["modes"].as_array().is_some_and(|m| m.len() == 2)
    })
    .await;
    let best = m["modes"][0]["name"].as_str().unwrap().to_string();
    let other = m["modes"][1]["name"].as_str().unwrap().to_string();
    assert_eq!(m["alternatives_drawn"], 1, "{}", m["modes"]);
    assert_eq!(m["active_mode"], best.as_str());
    assert_eq!(m["mean"], m["modes"][0]["mean"]);
    assert_ne!(m["modes"][1]["mean"], m["modes"][0]["mean"]);
    let legend = c
        .find(Locator::Id("modes"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let lines: Vec<&str> = legend.lines().collect();
    assert_eq!(lines.len(), 2, "{legend:?}");
    assert!(
        lines[0].contains(&best) && lines[0].contains("(best)") && lines[1].contains(&other),
        "{legend:?}"
    );
    assert!(
        lines
            .iter()
            .all(|l| l.contains("cost ") && (l.contains(" solved") || l.contains("not solved"))),
        "{legend:?}"
    );
    shot(&c, "arm-modes.png").await;
    report.push(format!(
        "two-mode arm model: {best} drawn, {other} faintly; legend {legend:?}"
    ));

    // ---- Teleoperate it round the cylinder on the other mode's side: the
    // guide takes that mode over and the page names it.
    c.goto(&server.url(&format!(
        "/?model=arm2&view=teleoperate&env={}",
        q.join(",")
    )))
    .await
    .unwrap();
    wait_for(&c, "the two modes", 10, |s| {
        s["modes"].as_array().is_some_and(|m| m.len() == 2)
    })
    .await;
    let sign = if other.ends_with("left") { 1.0 } else { -1.0 };
    let t = teleoperate(&c, true, &round_the_cylinder(&env2, sign, 25)).await;
    shot(&c, "arm-modes-teleop.png").await;
    report.push(format!(
        "two-mode arm teleoperation round the {other} side: mode {} after {} switch(es), {} collisions in {} s ({})",
        t["tele"]["mode"], t["tele"]["mode_switches"], t["tele"]["collisions"], t["tele"]["time"],
        t["tele"]["result"]["reason"]
    ));
    assert_eq!(t["tele"]["mode"], other.as_str(), "{}", t["tele"]["result"]);
    assert_eq!(t["tele"]["mode_switches"], 1);
    assert_eq!(t["active_mode"], other.as_str());
    assert_eq!(t["tele"]["collisions"], 0, "{}", t["tele"]["result"]);
    // The slave went round on that side (half way, past the cylinder).
    let path = t["tele"]["path"].as_array().unwrap();
    let widest = path
        .iter()
        .map(|p| {
            let n = left_normal([env2[2], env2[3]]);
            (p[0].as_f64().unwrap() - env2[0]) * n[0] + (p[1].as_f64().unwrap() - env2[1]) * n[1]
        })
        .fold(0.0f64, |a, d| if (sign * d) > (sign * a) { d } else { a });
    assert!(
        sign * widest > 0.08,
        "the slave's widest excursion {widest} m"
    );

    // ---- Teleoperate: guide on (collision-free), guide off (collides).
    // An environment of the model's data where the straight line from the
    // start to the goal runs through the wall.
    let env = teleop_env(&model);
    let goal = [env[2], env[3]];
    let q: Vec<String> = env.iter().map(|v| v.to_string()).collect();
    c.goto(&server.url(&format!(
        "/?model=particle&view=teleoperate&env={}",
        q.join(",")
    )))
    .await
    .unwrap();
    wait_for(&c, "the distribution", 10, |s| {
        s["mean"].as_array().is_some_and(|m| m.len() == 200)
    })
    .await;
    // A straight mouse path from the start to the goal, through the wall: 3 s.
    let path = line([0.5, 5.0], goal, 60);
    let on = teleoperate(&c, true, &path).await;
    shot(&c, "teleop-guide-on.png").await;
    let off = teleoperate(&c, false, &path).await;
    shot(&c, "teleop-guide-off.png").await;
    report.push(format!(
        "teleoperate (env {env:?}): guide on {} collisions in {} s ({}), guide off {} collisions in {} s ({})",
        on["tele"]["collisions"],
        on["tele"]["time"],
        on["tele"]["result"]["reason"],
        off["tele"]["collisions"],
        off["tele"]["time"],
        off["tele"]["result"]["reason"]
    ));
    assert_eq!(
        on["tele"]["collisions"], 0,
        "guide on: {}",
        on["tele"]["result"]
    );
    assert!(on["tele"]["path"].as_array().unwrap().len() > 50);
    assert!(
        off["tele"]["collisions"].as_u64().unwrap() >= 1,
        "guide off: {}",
        off["tele"]["result"]
    );

    // ---- Demonstrate: three demonstrations through the hole, save, train.
    c.goto(&server.url("/?model=particle&view=demonstrate&env=5,6,8.5,3"))
        .await
        .unwrap();
    wait_for(&c, "the distribution", 10, |s| {
        s["mean"].as_array().is_some_and(|m| m.len() == 200)
    })
    .await;
    for dy in [-0.3, 0.0, 0.3] {
        let mut pts = line([0.5, 5.0], [4.0, 6.0 + dy], 12);
        pts.extend(line([6.0, 6.0 + dy], [8.5, 3.0], 10));
        gesture(&c, &pts, 10, true).await;
    }
    let s = wait_for(&c, "three demonstrations", 5, |s| s["demos"] == 3).await;
    assert_eq!(s["demos"], 3);
    shot(&c, "demonstrate.png").await;
    c.find(Locator::Id("save"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let s = wait_for(&c, "the save", 10, |s| !s["saved"].is_null()).await;
    assert_eq!(s["saved"]["demos"], 3);
    let set =
        proguide::io::read_env_dataset(&server.data_dir.join("datasets/particle.json")).unwrap();
    assert_eq!(set.envs.len(), 1);
    assert_eq!(set.envs[0].0, [5.0, 6.0, 8.5, 3.0]);
    assert_eq!(set.envs[0].1.len(), 3);
    assert!(set.envs[0].1.iter().all(|d| d.len() >= 10));
    // Train a few iterations from the page; progress arrives on the WebSocket.
    c.execute("document.getElementById('iterations').value = '3';", vec![])
        .await
        .unwrap();
    c.find(Locator::Id("train"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let s = wait_for(&c, "the training job", 90, |s| {
        s["job"]["state"] == "done" || s["job"]["state"] == "failed"
    })
    .await;
    assert_eq!(s["job"]["state"], "done", "{}", s["job"]);
    assert!(!s["curve"].as_array().unwrap().is_empty());
    shot(&c, "train.png").await;
    report.push(format!(
        "demonstrate: 3 demonstrations saved, job {} trained",
        s["job"]["job"]
    ));

    c.close().await.unwrap();
    report.push(format!(
        "browser test total {:.1} s",
        t_start.elapsed().as_secs_f64()
    ));
    std::fs::write(artifacts().join("report.txt"), report.join("\n") + "\n").unwrap();
    eprintln!("{}", report.join("\n"));
}

/// The screenshot `docs/workbench_modes.png`: the Adapt view of the default
/// arm model (the one `proguide serve` trains on its first start) with both
/// modes round the cylinder. Train and cache the default models first with
/// the release binary (`proguide serve --data-dir DIR`; stop it once it
/// prints `listening on`), then
/// `PROGUIDE_DOCS_DATA=DIR cargo test -p proguide-cli --test serve_browser -- --ignored docs_screenshot`
/// (`PROGUIDE_DOCS_ENV=xp,yp,xg,yg` for another environment).
#[tokio::test(flavor = "current_thread")]
#[ignore = "writes docs/workbench_modes.png from the cached default models in PROGUIDE_DOCS_DATA"]
async fn docs_screenshot_of_the_modes() {
    let data = PathBuf::from(std::env::var("PROGUIDE_DOCS_DATA").expect(
        "PROGUIDE_DOCS_DATA: the data folder of a `proguide serve` that trained the default models",
    ));
    assert!(
        data.join("models/arm.json").exists(),
        "{}: no models/arm.json (start `proguide serve --data-dir` there once)",
        data.display()
    );
    let env = std::env::var("PROGUIDE_DOCS_ENV").unwrap_or_else(|_| "0.55,0.0,0.6,0.25".into());
    let server = Server::start(&[], &data);
    let (_driver, c) = browser().await;
    c.goto(&server.url(&format!("/?model=arm&view=adapt&env={env}")))
        .await
        .unwrap();
    wait_for(&c, "the arm model's modes", 20, |s| {
        s["model"] == "arm" && s["modes"].as_array().is_some_and(|m| m.len() >= 2)
    })
    .await;
    // The first query of a fresh server is a cold one (lazy set-up, the
    // page's first WebSocket round trip): ask for the same environment 20
    // more times, 100 ms apart, so that the latency line shows the warm
    // round trip (its median over every query).
    for _ in 0..20 {
        c.execute("requestQuery();", vec![]).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let s = wait_for(&c, "the queries", 10, |s| {
        s["queries"].as_u64().is_some_and(|n| n >= 21)
    })
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let png = c.screenshot().await.unwrap();
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/workbench_modes.png");
    std::fs::write(&out, png).unwrap();
    eprintln!(
        "wrote {}: env {env}, round trip median {} ms over {} queries, modes {:?}",
        out.display(),
        s["latency_median_ms"],
        s["queries"],
        s["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| format!("{} solved {} cost {}", m["name"], m["solved"], m["cost"]))
            .collect::<Vec<_>>()
    );
    c.close().await.unwrap();
}
