//! `/api/query` of `proguide serve` at M = 1 000 environments: the HTTP
//! round trip on loopback (keep-alive, as the page's requests; 0 and 5
//! samples), and in-process the fast path the server uses and the exact GP
//! query for comparison. Then the default models the workbench trains on
//! its first start (`particle`, one mode; `arm`, two modes round the
//! cylinder, every one inferred by the fast path and scored by the task):
//! `/api/query` with 5 samples over HTTP, the same work in-process (fast
//! path and scoring), and `/api/guide` in a session (the mode tracker
//! following a path round the obstacle) and without one (the best mode's
//! guide). `PROGUIDE_SERVE_BIN` runs the HTTP benchmarks against another
//! build of the server (a baseline). Run with
//! `cargo bench -p proguide-cli --bench workbench`; the first run trains the
//! default models (a few minutes) and caches them in
//! `$TMPDIR/proguide-bench-workbench/defaults`.

#[path = "../tests/serve_support/mod.rs"]
mod serve_support;

use proguide::mapping::MappingModel;
use serve_support::{Conn, Server};
use std::path::PathBuf;
use std::sync::OnceLock;

const M: usize = 1000;

/// The particle model with M environments of the workbench tests
/// ([`serve_support::particle_model_with`]), cached in the temporary folder.
fn model_path() -> PathBuf {
    let dir = std::env::temp_dir().join("proguide-bench-workbench");
    let path = dir.join(format!("particle-{M}.json"));
    if MappingModel::load(&path).is_ok_and(|m| m.mapping.len() == M) {
        return path;
    }
    std::fs::create_dir_all(&dir).unwrap();
    serve_support::particle_model_with(&dir, M, &format!("particle-{M}"))
}

/// The server process (taken and dropped, i.e. killed, at the end of `main`).
static SERVER: std::sync::Mutex<Option<Server>> = std::sync::Mutex::new(None);

fn server_addr() -> std::net::SocketAddr {
    let mut s = SERVER.lock().unwrap();
    s.get_or_insert_with(|| {
        let path = model_path();
        let data = std::env::temp_dir().join("proguide-bench-workbench/data");
        Server::start(&[&path], &data)
    })
    .addr
}

fn body(i: usize, samples: usize) -> Vec<u8> {
    let x = 3.0 + (i % 40) as f64 * 0.1;
    format!(r#"{{"model":"particle-{M}","env":[{x},5.0,8.5,2.0],"samples":{samples}}}"#)
        .into_bytes()
}

#[divan::bench(args = [0, 5], sample_count = 300)]
fn http_query(bencher: divan::Bencher, samples: usize) {
    let mut conn = Conn::new(server_addr());
    let mut i = 0;
    bencher.bench_local(|| {
        i += 1;
        let r = conn
            .request("POST", "/api/query", &body(i, samples))
            .unwrap();
        assert_eq!(r.status, 200, "{}", r.body);
        r
    });
}

fn loaded() -> &'static MappingModel {
    static L: OnceLock<MappingModel> = OnceLock::new();
    L.get_or_init(|| {
        let m = MappingModel::load(&model_path()).unwrap();
        m.mapping.prepare_queries();
        m
    })
}

#[divan::bench(sample_count = 300)]
fn fast_path_query(bencher: divan::Bencher) {
    let fast = loaded()
        .mapping
        .as_single()
        .unwrap()
        .fast_path(1e-8)
        .unwrap();
    let mut i = 0;
    bencher.bench_local(|| {
        i += 1;
        fast.query(&[3.0 + (i % 40) as f64 * 0.1, 5.0, 8.5, 2.0])
            .unwrap()
    });
}

#[divan::bench(sample_count = 30)]
fn exact_query(bencher: divan::Bencher) {
    let m = &loaded().mapping;
    let mut i = 0;
    bencher.bench_local(|| {
        i += 1;
        m.query(&[3.0 + (i % 40) as f64 * 0.1, 5.0, 8.5, 2.0])
            .unwrap()
    });
}

/// The server of the default models (trained on the first run, then cached).
static DEFAULTS: std::sync::Mutex<Option<Server>> = std::sync::Mutex::new(None);

fn defaults_dir() -> PathBuf {
    std::env::temp_dir().join("proguide-bench-workbench/defaults")
}

fn defaults_addr() -> std::net::SocketAddr {
    let mut s = DEFAULTS.lock().unwrap();
    s.get_or_insert_with(|| Server::start(&[], &defaults_dir()))
        .addr
}

/// The `i`-th environment of a run of queries on a default model: the
/// obstacle moved a little each time (as a drag does).
fn default_env(model: &str, i: usize) -> [f64; 4] {
    let u = (i % 40) as f64;
    match model {
        "arm" => [0.55 + 0.001 * u, 0.0, 0.6, 0.25],
        _ => [3.0 + 0.1 * u, 5.0, 8.5, 2.0],
    }
}

#[divan::bench(args = ["particle", "arm"], sample_count = 300)]
fn http_query_default(bencher: divan::Bencher, model: &str) {
    let mut conn = Conn::new(defaults_addr());
    let mut i = 0;
    bencher.bench_local(|| {
        i += 1;
        let body = serde_json::json!({"model": model, "env": default_env(model, i), "samples": 5});
        let r = conn
            .request("POST", "/api/query", body.to_string().as_bytes())
            .unwrap();
        assert_eq!(r.status, 200, "{}", r.body);
        r
    });
}

/// A default model loaded as the server holds it: the fast paths of its
/// modes and the task that scores them.
struct Prepared {
    model: MappingModel,
    fast: proguide::mapping::ModalFastPath,
    task: Option<Box<dyn proguide::task::Task>>,
    scorer: proguide::modes::Scorer,
}

fn prepared(name: &str) -> &'static Prepared {
    static P: OnceLock<std::collections::BTreeMap<String, Prepared>> = OnceLock::new();
    let all = P.get_or_init(|| {
        // The server trains and caches the models.
        let _ = defaults_addr();
        ["particle", "arm"]
            .iter()
            .map(|n| {
                let model =
                    MappingModel::load(&defaults_dir().join(format!("models/{n}.json"))).unwrap();
                model.mapping.prepare_queries();
                let fast = model.mapping.fast_paths(1e-8).unwrap();
                let task = model.scoring_task().unwrap();
                let scorer =
                    proguide::modes::Scorer::new(&model.shape, Default::default()).unwrap();
                (
                    n.to_string(),
                    Prepared {
                        model,
                        fast,
                        task,
                        scorer,
                    },
                )
            })
            .collect()
    });
    &all[name]
}

/// What the server computes for a query besides sampling and JSON: every
/// mode by the fast path, scored by the task when there are several.
#[divan::bench(args = ["particle", "arm"], sample_count = 300)]
fn modes_in_process(bencher: divan::Bencher, model: &str) {
    let p = prepared(model);
    let mut i = 0;
    bencher.bench_local(|| {
        i += 1;
        let env = default_env(model, i);
        let q = p.fast.query(&env).unwrap();
        let scores = p.task.as_ref().map(|t| {
            let cands: Vec<_> = q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
            p.scorer.score(t.as_ref(), &env, &cands).unwrap()
        });
        (q, scores)
    });
}

/// The device's path of the guide benchmarks, forwards then backwards
/// (point `i % 100`): past the obstacle (the arm: round the cylinder on
/// the side the model does not rank first, so a session's tracker switches
/// modes).
fn guide_path(model: &str, env: &[f64; 4]) -> Vec<[f64; 2]> {
    let p = prepared(model);
    let path: Vec<[f64; 2]> = match model {
        "arm" => {
            let alts = p.model.alternatives(env).unwrap();
            let sign = if alts[0].name.ends_with("left") {
                -1.0
            } else {
                1.0
            };
            let (s, g) = ([0.45, -0.30], [env[2], env[3]]);
            let d = [g[0] - s[0], g[1] - s[1]];
            let l = d[0].hypot(d[1]);
            let n = [-d[1] / l, d[0] / l];
            let via = [env[0] + sign * 0.15 * n[0], env[1] + sign * 0.15 * n[1]];
            (0..=50)
                .map(|k| {
                    let u = k as f64 / 50.0;
                    [s[0] + u * (via[0] - s[0]), s[1] + u * (via[1] - s[1])]
                })
                .collect()
        }
        _ => (0..=50)
            .map(|k| {
                let u = k as f64 / 50.0;
                [0.5 + u * 4.0, 5.0]
            })
            .collect(),
    };
    (0..100)
        .map(|k| if k <= 50 { path[k] } else { path[100 - k] })
        .collect()
}

/// `/api/guide` in a session over HTTP (the mode tracker following the
/// device along [`guide_path`], a reset at each start of the path).
#[divan::bench(args = ["particle", "arm"], sample_count = 300)]
fn http_guide_session(bencher: divan::Bencher, model: &str) {
    let env = default_env(model, 0);
    let path = guide_path(model, &env);
    let mut conn = Conn::new(defaults_addr());
    let mut i = 0;
    bencher.bench_local(|| {
        let k = i % 100;
        let q = path[k];
        i += 1;
        let body = serde_json::json!({"model": model, "env": env, "pos": q,
                                      "session": "bench", "reset": k == 0});
        let r = conn
            .request("POST", "/api/guide", body.to_string().as_bytes())
            .unwrap();
        assert_eq!(r.status, 200, "{}", r.body);
        r
    });
}

/// `/api/guide` without a session (the best mode's guide, cached for the
/// environment: what the Teleoperate view used before it followed the
/// mode), along the same path.
#[divan::bench(args = ["particle", "arm"], sample_count = 300)]
fn http_guide_best(bencher: divan::Bencher, model: &str) {
    let env = default_env(model, 0);
    let path = guide_path(model, &env);
    let mut conn = Conn::new(defaults_addr());
    let mut i = 0;
    bencher.bench_local(|| {
        let q = path[i % 100];
        i += 1;
        let body = serde_json::json!({"model": model, "env": env, "pos": q});
        let r = conn
            .request("POST", "/api/guide", body.to_string().as_bytes())
            .unwrap();
        assert_eq!(r.status, 200, "{}", r.body);
        r
    });
}

fn main() {
    divan::main();
    drop(SERVER.lock().unwrap().take());
    drop(DEFAULTS.lock().unwrap().take());
}
