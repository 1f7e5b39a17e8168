//! `/api/query` of `proguide serve` at M = 1 000 environments: the HTTP
//! round trip on loopback (keep-alive, as the page's requests; 0 and 5
//! samples), and in-process the fast path the server uses and the exact GP
//! query for comparison. Run with `cargo bench -p proguide-cli --bench workbench`.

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

fn main() {
    divan::main();
    drop(SERVER.lock().unwrap().take());
}
