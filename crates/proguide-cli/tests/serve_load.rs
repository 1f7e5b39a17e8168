//! Load test of the workbench: 100 concurrent keep-alive clients send a mix
//! of valid and malformed requests for a bounded time (30 s by default;
//! `PROGUIDE_LOAD_SECS=N` for a shorter run, 1 to 30) and at most 5000 requests
//! each. Every valid request must be answered 200, every malformed one with
//! a 4xx JSON error, and the server must keep serving afterwards.

mod serve_support;

use serde_json::json;
use serve_support::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const CLIENTS: usize = 100;
const MAX_PER_CLIENT: usize = 5000;

#[test]
fn hundred_clients_valid_and_malformed() {
    let secs: u64 = std::env::var("PROGUIDE_LOAD_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30)
        .clamp(1, 30);
    let dir = tmp("load");
    let model = particle_model(&dir);
    let mut server = Server::start(&[&model], &dir.join("data"));
    let addr = server.addr;
    let valid_ok = Arc::new(AtomicUsize::new(0));
    let malformed_4xx = Arc::new(AtomicUsize::new(0));
    let failures = Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let latencies = Arc::new(std::sync::Mutex::new(Vec::<f64>::new()));
    let deadline = Instant::now() + Duration::from_secs(secs);
    let big = format!(
        r#"{{"model": "particle", "env": [5, 5, 8, 2], "pad": "{}"}}"#,
        "x".repeat((1 << 20) + 10)
    );
    let big = Arc::new(big);
    let t0 = Instant::now();
    let handles: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (valid_ok, malformed_4xx, failures, latencies, big) = (
                valid_ok.clone(),
                malformed_4xx.clone(),
                failures.clone(),
                latencies.clone(),
                big.clone(),
            );
            std::thread::spawn(move || {
                let mut conn = Conn::new(addr);
                let mut lat = Vec::new();
                for i in 0..MAX_PER_CLIENT {
                    if Instant::now() >= deadline {
                        break;
                    }
                    let k = (c * 7 + i) % 10;
                    let x = 2.0 + (i % 60) as f64 / 10.0;
                    let (method, path, body, valid): (&str, &str, Vec<u8>, bool) = match k {
                        0..=3 => ("POST", "/api/query", json!({"model": "particle", "env": [x, 5.0, 8.5, 2.0], "samples": i % 3}).to_string().into_bytes(), true),
                        4 => ("POST", "/api/guide", json!({"model": "particle", "env": [x, 5.0, 8.5, 2.0], "pos": [x, 4.0]}).to_string().into_bytes(), true),
                        5 => ("GET", "/api/models", Vec::new(), true),
                        6 => ("POST", "/api/query", br#"{"model": "particle", "env": [NaN, 5, 8, 2]}"#.to_vec(), false),
                        7 => ("POST", "/api/query", json!({"model": "particle", "env": [x, 5.0], "oops": 1}).to_string().into_bytes(), false),
                        8 => ("POST", "/api/guide", json!({"model": "ghost", "env": [x], "pos": [0]}).to_string().into_bytes(), false),
                        _ => {
                            if i % 50 == 9 {
                                ("POST", "/api/query", big.as_bytes().to_vec(), false)
                            } else {
                                ("POST", "/api/demos", b"{\"model\": \"particle\", \"env\": [1,2,3,4], \"demos\": [[[1".to_vec(), false)
                            }
                        }
                    };
                    let t = Instant::now();
                    match conn.request(method, path, &body) {
                        Ok(r) => {
                            let is_json_error = serde_json::from_str::<serde_json::Value>(&r.body)
                                .ok()
                                .and_then(|v| v.get("error").map(|e| e.is_string()))
                                .unwrap_or(false);
                            if valid && r.status == 200 {
                                valid_ok.fetch_add(1, Ordering::Relaxed);
                                lat.push(t.elapsed().as_secs_f64() * 1e3);
                            } else if !valid && (400..500).contains(&r.status) && is_json_error {
                                malformed_4xx.fetch_add(1, Ordering::Relaxed);
                            } else {
                                failures.lock().unwrap().push(format!("{method} {path} valid={valid}: {} {}", r.status, &r.body[..r.body.len().min(200)]));
                            }
                        }
                        Err(e) => failures.lock().unwrap().push(format!("{method} {path} valid={valid}: {e}")),
                    }
                }
                latencies.lock().unwrap().extend(lat);
            })
        })
        .collect();
    for h in handles {
        h.join().unwrap();
    }
    let wall = t0.elapsed().as_secs_f64();
    let failures = failures.lock().unwrap();
    let mut lat = latencies.lock().unwrap().clone();
    lat.sort_by(f64::total_cmp);
    let pct = |p: f64| lat[((lat.len() - 1) as f64 * p) as usize];
    let (ok, bad) = (
        valid_ok.load(Ordering::Relaxed),
        malformed_4xx.load(Ordering::Relaxed),
    );
    eprintln!(
        "load: {CLIENTS} clients, {wall:.1} s: {ok} valid requests answered 200, {bad} malformed answered 4xx, {} failures; valid latency median {:.2} ms, p99 {:.2} ms, max {:.2} ms; {:.0} requests/s",
        failures.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0),
        (ok + bad) as f64 / wall
    );
    assert!(
        failures.is_empty(),
        "{} failures, e.g. {:?}",
        failures.len(),
        &failures[..failures.len().min(5)]
    );
    assert!(ok > 1000 && bad > 500, "{ok} valid, {bad} malformed");
    assert!(server.alive());
    assert_eq!(get(addr, "/api/models").status, 200);
    assert!(wall < secs as f64 + 20.0);
}
