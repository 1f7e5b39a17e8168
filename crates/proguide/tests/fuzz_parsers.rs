//! Fuzzing every parser on stable Rust (a proptest-driven stand-in for
//! cargo-fuzz, which needs a nightly toolchain): demonstration CSV, JSON
//! dataset, NPY, ProMP JSON, mapping model JSON and task TOML.
//!
//! Inputs are valid documents from structure-aware generators, then mutated
//! (truncations, byte flips, inserted or replaced tokens: huge numbers,
//! NaN/inf strings, duplicated keys, wrong nesting, huge declared sizes, deep
//! nesting), plus raw bytes. For every input the parser must return, without
//! a panic (caught and reported with the input), without a huge allocation
//! (a counting allocator refuses any single allocation above 1 GiB, which
//! aborts the run with the size, and the peak is checked), within a time
//! bound per case (a watchdog aborts with the input if a case hangs), and
//! anything it accepts must hold finite values, as must what is computed
//! from it (a fit, a mean trajectory, a GP query, objective values).
//!
//! `PROGUIDE_FUZZ_CASES` sets the number of cases per parser (default 2000,
//! a few seconds in CI); `PROGUIDE_FUZZ_SEED` the seed (default fixed, so CI
//! runs are reproducible). For the long run:
//! `PROGUIDE_FUZZ_CASES=100000 cargo test --release -p proguide --test fuzz_parsers -- --nocapture`.

use proguide::io;
use proguide::limits::MAX_ABS_VALUE;
use proguide::{FitConfig, MappingModel, PhaseRule};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------
// Bounded memory: a counting allocator.

/// Largest single allocation allowed while fuzzing.
const MAX_ALLOCATION: usize = 1 << 30;
/// Largest total live allocation allowed (all parsers, threads included).
const MAX_LIVE: usize = 4 << 30;

struct Counting;
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    /// Largest single allocation on this thread since the last reset (per
    /// case; the parsers' tests run on parallel threads).
    static BIGGEST: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    /// Bytes allocated minus freed on this thread since the last reset, and
    /// the peak of that (per case).
    static CASE_LIVE: std::cell::Cell<(isize, isize)> = const { std::cell::Cell::new((0, 0)) };
}

fn note_alloc(size: usize) {
    let _ = BIGGEST.try_with(|b| b.set(b.get().max(size)));
    let _ = CASE_LIVE.try_with(|c| {
        let (live, peak) = c.get();
        let live = live + size as isize;
        c.set((live, peak.max(live)));
    });
}

fn note_free(size: usize) {
    let _ = CASE_LIVE.try_with(|c| {
        let (live, peak) = c.get();
        c.set((live - size as isize, peak));
    });
}
/// Largest single allocation one small fuzz input may cause.
const CASE_ALLOCATION: usize = 64 << 20;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if l.size() > MAX_ALLOCATION {
            // The caller gets null and aborts with "memory allocation of N
            // bytes failed": a parser asked for far more than any valid input needs.
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            note_alloc(l.size());
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        note_free(l.size());
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if new > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            note_free(l.size());
            note_alloc(new);
            if new >= l.size() {
                let now = LIVE.fetch_add(new - l.size(), Ordering::Relaxed) + new - l.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(l.size() - new, Ordering::Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

// ---------------------------------------------------------------------------
// No hang: a watchdog per parser.

/// Time bound of one case (generous: debug builds on a loaded 2-core machine).
const CASE_BOUND: Duration = Duration::from_secs(5);
/// A case running this long is a hang: the watchdog prints it and aborts.
const HANG_BOUND: Duration = Duration::from_secs(60);

struct Watchdog {
    start_ms: Arc<AtomicU64>,
    input: Arc<Mutex<Vec<u8>>>,
    done: Arc<AtomicBool>,
    epoch: Instant,
}

impl Watchdog {
    fn new(name: &'static str) -> Watchdog {
        let w = Watchdog {
            start_ms: Arc::new(AtomicU64::new(u64::MAX)),
            input: Arc::new(Mutex::new(Vec::new())),
            done: Arc::new(AtomicBool::new(false)),
            epoch: Instant::now(),
        };
        let (start, input, done, epoch) =
            (w.start_ms.clone(), w.input.clone(), w.done.clone(), w.epoch);
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let s = start.load(Ordering::Relaxed);
                let now = epoch.elapsed().as_millis() as u64;
                if s != u64::MAX && now.saturating_sub(s) > HANG_BOUND.as_millis() as u64 {
                    let bytes = input.lock().map(|b| b.clone()).unwrap_or_default();
                    eprintln!(
                        "fuzz {name}: a case ran for more than {HANG_BOUND:?}; input ({} bytes): {:?}",
                        bytes.len(),
                        String::from_utf8_lossy(&bytes)
                    );
                    std::process::abort();
                }
            }
        });
        w
    }
    fn begin(&self, bytes: &[u8]) {
        if let Ok(mut b) = self.input.lock() {
            b.clear();
            b.extend_from_slice(bytes);
        }
        self.start_ms
            .store(self.epoch.elapsed().as_millis() as u64, Ordering::Relaxed);
    }
    fn end(&self) {
        self.start_ms.store(u64::MAX, Ordering::Relaxed);
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
    }
}

// ---------------------------------------------------------------------------
// Mutations

#[derive(Debug, Clone)]
enum Mutation {
    Truncate(u32),
    Flip(u32, u8),
    Insert(u32, &'static str),
    ReplaceNumber(u32, &'static str),
    DuplicateKey(u32),
    Nest(u32, u16),
    Delete(u32, u16),
    Repeat(u32, u16),
    WrongNesting(u32),
}

/// Tokens that break parsers: huge and tiny numbers, non-finite spellings,
/// wrong types, size-like integers.
const TOKENS: &[&str] = &[
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e400",
    "-1e400",
    "1e-320",
    "1e-160",
    "0",
    "-0",
    "1",
    "2",
    "-1",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "null",
    "true",
    "\"x\"",
    "[]",
    "{}",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "4294967296",
    "4294967295",
    "1000000000",
    "100000",
    "2000",
    "1e19",
    "0.5",
    "3",
    "99999999999999999999999999",
    ",",
    ":",
    "]",
    "[",
    "}",
    "{",
    "\"",
    "\n",
    "\u{feff}",
    "\u{0}",
    "'",
    "(",
    ")",
    "L",
    "#",
    "=",
    "[[objective]]",
    "\"mean\": [1]",
    "\"dofs\": 1000000000",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    let tok = proptest::sample::select(TOKENS);
    prop_oneof![
        any::<u32>().prop_map(Mutation::Truncate),
        (any::<u32>(), any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
        (any::<u32>(), tok.clone()).prop_map(|(p, t)| Mutation::Insert(p, t)),
        (any::<u32>(), tok.clone()).prop_map(|(p, t)| Mutation::ReplaceNumber(p, t)),
        (any::<u32>(), tok).prop_map(|(p, t)| Mutation::ReplaceNumber(p, t)),
        any::<u32>().prop_map(Mutation::DuplicateKey),
        (any::<u32>(), 1u16..3000).prop_map(|(p, n)| Mutation::Nest(p, n)),
        (any::<u32>(), 1u16..64).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (any::<u32>(), 1u16..64).prop_map(|(p, n)| Mutation::Repeat(p, n)),
        any::<u32>().prop_map(Mutation::WrongNesting),
    ]
}

/// Start and end of the number tokens of a text.
fn number_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit()
            || (b[i] == b'-' && b.get(i + 1).is_some_and(|c| c.is_ascii_digit()))
        {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b"+-.".contains(&b[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn apply(mut b: Vec<u8>, ms: &[Mutation]) -> Vec<u8> {
    for m in ms {
        let at = |p: u32, len: usize| if len == 0 { 0 } else { p as usize % (len + 1) };
        match *m {
            Mutation::Truncate(p) => {
                let n = at(p, b.len());
                b.truncate(n);
            }
            Mutation::Flip(p, x) => {
                if !b.is_empty() {
                    let i = p as usize % b.len();
                    b[i] ^= x.max(1);
                }
            }
            Mutation::Insert(p, t) => {
                let i = at(p, b.len());
                b.splice(i..i, t.bytes());
            }
            Mutation::ReplaceNumber(p, t) => {
                let spans = number_spans(&b);
                if !spans.is_empty() {
                    let (s, e) = spans[p as usize % spans.len()];
                    b.splice(s..e, t.bytes());
                }
            }
            Mutation::DuplicateKey(p) => {
                // Repeat one `"key": value` member right after its object's `{`.
                let keys: Vec<usize> = (0..b.len()).filter(|&i| b[i] == b'"').collect();
                if !keys.is_empty() {
                    let s = keys[p as usize % keys.len()];
                    if let Some(e) = b[s..]
                        .iter()
                        .position(|&c| c == b',' || c == b'}')
                        .map(|e| s + e)
                    {
                        let member = b[s..e].to_vec();
                        if let Some(o) = b[..s].iter().rposition(|&c| c == b'{') {
                            let mut ins = member;
                            ins.push(b',');
                            b.splice(o + 1..o + 1, ins);
                        }
                    }
                }
            }
            Mutation::Nest(p, n) => {
                let i = at(p, b.len());
                let open = if p % 2 == 0 { "[" } else { "{\"a\":" };
                let s = open.repeat(n as usize);
                b.splice(i..i, s.bytes());
            }
            Mutation::Delete(p, n) => {
                let i = at(p, b.len());
                let e = (i + n as usize).min(b.len());
                b.drain(i..e);
            }
            Mutation::Repeat(p, n) => {
                let i = at(p, b.len());
                let e = (i + n as usize).min(b.len());
                let piece = b[i..e].to_vec();
                b.splice(e..e, piece);
            }
            Mutation::WrongNesting(p) => {
                let brackets: Vec<usize> =
                    (0..b.len()).filter(|&i| b"[]{}".contains(&b[i])).collect();
                if !brackets.is_empty() {
                    let i = brackets[p as usize % brackets.len()];
                    b[i] = match b[i] {
                        b'[' => b'{',
                        b'{' => b'[',
                        b']' => b'}',
                        _ => b']',
                    };
                }
            }
        }
    }
    b
}

/// Valid documents from `valid`, mutated by 0 to 3 mutations; or raw bytes.
fn inputs(valid: BoxedStrategy<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => valid.clone(),
        6 => (valid, proptest::collection::vec(mutation(), 1..4)).prop_map(|(b, ms)| apply(b, &ms)),
        1 => proptest::collection::vec(any::<u8>(), 0..600),
    ]
}

// ---------------------------------------------------------------------------
// Generators of valid documents

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -10.0f64..10.0,
        1 => -1e6f64..1e6,
        1 => Just(0.0),
    ]
}

fn fmt_nums(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn csv_doc() -> BoxedStrategy<Vec<u8>> {
    (
        1usize..4,
        proptest::collection::vec((2usize..12, any::<u64>()), 1..5),
    )
        .prop_flat_map(|(d, demos)| {
            let total: usize = demos.iter().map(|x| x.0).sum();
            (
                Just(d),
                Just(demos),
                proptest::collection::vec(num(), total * d),
                proptest::collection::vec(0.01f64..2.0, total),
            )
        })
        .prop_map(|(d, demos, vals, dts)| {
            let mut s = String::from("demo,t");
            for k in 0..d {
                s.push_str(&format!(",q{k}"));
            }
            s.push('\n');
            let (mut vi, mut ti) = (0, 0);
            for (id, (n, _)) in demos.iter().enumerate() {
                let mut t = 0.0;
                for _ in 0..*n {
                    t += dts[ti];
                    ti += 1;
                    s.push_str(&format!("{id},{t}"));
                    for _ in 0..d {
                        s.push_str(&format!(",{}", vals[vi]));
                        vi += 1;
                    }
                    s.push('\n');
                }
            }
            s.into_bytes()
        })
        .boxed()
}

fn dataset_doc() -> BoxedStrategy<Vec<u8>> {
    (
        1usize..3,
        1usize..3,
        proptest::collection::vec((1usize..4, 2usize..6), 1..5),
        any::<bool>(),
        any::<bool>(),
        any::<u64>(),
    )
        .prop_map(|(d, e, envs, names, times, seed)| {
            let mut g = seed | 1;
            let mut next = move || {
                g ^= g << 13;
                g ^= g >> 7;
                g ^= g << 17;
                (g % 2000) as f64 / 100.0 - 10.0
            };
            let mut s = String::from("{");
            if names {
                let n: Vec<String> = (0..d).map(|k| format!("\"d{k}\"")).collect();
                s.push_str(&format!("\"dof_names\": [{}], ", n.join(", ")));
            }
            s.push_str("\"environments\": [");
            for (m, (k, n)) in envs.iter().enumerate() {
                if m > 0 {
                    s.push_str(", ");
                }
                let env: Vec<f64> = (0..e).map(|_| (next() * 2.0).round() / 2.0).collect();
                s.push_str(&format!("{{\"env\": [{}], \"demos\": [", fmt_nums(&env)));
                for j in 0..*k {
                    if j > 0 {
                        s.push_str(", ");
                    }
                    let pts: Vec<String> = (0..*n)
                        .map(|_| {
                            format!(
                                "[{}]",
                                fmt_nums(&(0..d).map(|_| next()).collect::<Vec<_>>())
                            )
                        })
                        .collect();
                    s.push_str(&format!("[{}]", pts.join(", ")));
                }
                s.push(']');
                if times {
                    let ts: Vec<String> = (0..*k)
                        .map(|_| {
                            let mut t = 0.0;
                            let v: Vec<f64> = (0..*n)
                                .map(|_| {
                                    t += 0.1 + next().abs();
                                    t
                                })
                                .collect();
                            format!("[{}]", fmt_nums(&v))
                        })
                        .collect();
                    s.push_str(&format!(", \"times\": [{}]", ts.join(", ")));
                }
                s.push('}');
            }
            s.push_str("]}");
            s.into_bytes()
        })
        .boxed()
}

fn npy_doc() -> BoxedStrategy<Vec<u8>> {
    (
        1usize..4,
        2usize..8,
        1usize..4,
        any::<bool>(),
        any::<bool>(),
        1u8..4,
        any::<u64>(),
    )
        .prop_map(|(m, n, d, fortran, big, version, seed)| {
            let header = format!(
                "{{'descr': '{}f8', 'fortran_order': {}, 'shape': ({m}, {n}, {d}), }}",
                if big { ">" } else { "<" },
                if fortran { "True" } else { "False" }
            );
            let pre = if version == 1 { 10 } else { 12 };
            let mut h = header.into_bytes();
            while (pre + h.len() + 1) % 64 != 0 {
                h.push(b' ');
            }
            h.push(b'\n');
            let mut b = b"\x93NUMPY".to_vec();
            b.push(version);
            b.push(0);
            if version == 1 {
                b.extend((h.len() as u16).to_le_bytes());
            } else {
                b.extend((h.len() as u32).to_le_bytes());
            }
            b.extend(&h);
            let mut g = seed | 1;
            for _ in 0..m * n * d {
                g ^= g << 13;
                g ^= g >> 7;
                g ^= g << 17;
                let v = (g % 10_000) as f64 / 1000.0 - 5.0;
                b.extend(if big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            b
        })
        .boxed()
}

/// Header mutations that structure-aware NPY fuzzing needs: the length
/// field and the shape.
fn npy_inputs() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => inputs(npy_doc()),
        1 => (npy_doc(), any::<u32>()).prop_map(|(mut b, l)| {
            if b[6] == 1 { b[8..10].copy_from_slice(&(l as u16).to_le_bytes()); }
            else { b[8..12].copy_from_slice(&l.to_le_bytes()); }
            b
        }),
        1 => (npy_doc(), proptest::sample::select(TOKENS), 0usize..3).prop_map(|(b, t, k)| {
            // Replace one shape entry with a token (huge sizes, overflow).
            let s = String::from_utf8_lossy(&b).into_owned();
            match s.find("'shape': (") {
                Some(i) => {
                    let start = i + 10;
                    let end = s[start..].find(')').map(|e| start + e).unwrap_or(start);
                    let mut parts: Vec<String> = s[start..end].split(',').map(|x| x.trim().to_string()).collect();
                    let k = k % parts.len().max(1);
                    if k < parts.len() { parts[k] = t.to_string(); }
                    let mut out = b[..start].to_vec();
                    out.extend(parts.join(", ").bytes());
                    out.extend(&b[end..]);
                    out
                }
                None => b,
            }
        }),
    ]
}

fn promp_doc() -> BoxedStrategy<Vec<u8>> {
    (1usize..4, 2usize..6, 2usize..30, any::<bool>(), 0.01f64..1.0, any::<u64>(), any::<bool>())
        .prop_map(|(d, n, steps, diag, width, seed, names)| {
            let w = d * n;
            let mut g = seed | 1;
            let mut next = move || {
                g ^= g << 13;
                g ^= g >> 7;
                g ^= g << 17;
                (g % 2000) as f64 / 1000.0 - 1.0
            };
            let centers: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
            let mean: Vec<f64> = (0..w).map(|_| next() * 5.0).collect();
            let cov = if diag {
                format!("\"var\": [{}]", fmt_nums(&(0..w).map(|_| next().abs()).collect::<Vec<_>>()))
            } else {
                let a: Vec<f64> = (0..w * w).map(|_| next()).collect();
                let rows: Vec<String> = (0..w)
                    .map(|i| {
                        let r: Vec<f64> = (0..w)
                            .map(|j| (0..w).map(|k| a[i * w + k] * a[j * w + k]).sum())
                            .collect();
                        format!("[{}]", fmt_nums(&r))
                    })
                    .collect();
                format!("\"cov\": [{}]", rows.join(", "))
            };
            let names = if names {
                let v: Vec<String> = (0..d).map(|k| format!("\"n{k}\"")).collect();
                format!("\"dof_names\": [{}], ", v.join(", "))
            } else {
                String::new()
            };
            format!(
                "{{\"format\": \"proguide.promp.v1\", \"dofs\": {d}, {names}\"basis\": {{\"n\": {n}, \"width\": {width}, \"centers\": [{}]}}, \"steps\": {steps}, \"mean\": [{}], {cov}}}",
                fmt_nums(&centers),
                fmt_nums(&mean)
            )
            .into_bytes()
        })
        .boxed()
}

fn model_doc() -> BoxedStrategy<Vec<u8>> {
    (1usize..6, 1usize..3, 1usize..3, 2usize..4, 2usize..20, any::<u64>(), 0.01f64..2.0)
        .prop_map(|(m, e, d, n, steps, seed, alpha)| {
            let w = d * n;
            let mut g = seed | 1;
            let mut next = move || {
                g ^= g << 13;
                g ^= g >> 7;
                g ^= g << 17;
                (g % 2000) as f64 / 1000.0 - 1.0
            };
            let rows = |k: usize, f: &mut dyn FnMut() -> f64| -> String {
                (0..m)
                    .map(|_| format!("[{}]", fmt_nums(&(0..k).map(|_| f()).collect::<Vec<_>>())))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let envs = rows(e, &mut || next() * 5.0);
            let means = rows(w, &mut || next());
            let vars = rows(w, &mut || next().abs() * 0.1);
            let centers: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
            format!(
                "{{\"format\": \"proguide.mapping.v1\", \"alpha\": {alpha}, \"var_floor\": 1e-10, \"promp\": {{\"dofs\": {d}, \"basis\": {{\"n\": {n}, \"width\": 0.3, \"centers\": [{}]}}, \"steps\": {steps}}}, \"envs\": [{envs}], \"means\": [{means}], \"vars\": [{vars}]}}",
                fmt_nums(&centers)
            )
            .into_bytes()
        })
        .boxed()
}

fn task_doc() -> BoxedStrategy<Vec<u8>> {
    let objective = prop_oneof![
        Just("kind = \"start\"\npoint = [0.1, 0.2]\n".to_string()),
        Just(
            "kind = \"end\"\npoint = [0.9, 0.9]\nadd = [{ kind = \"length\", weight = 0.1 }]\n"
                .to_string()
        ),
        Just("kind = \"via\"\npoint = [0.5]\ndofs = [1]\n".to_string()),
        (0.0f64..1.0).prop_map(|z| format!("kind = \"via_at\"\npoint = [0.5, 0.5]\nphase = {z}\n")),
        Just("kind = \"walls\"\nenv = [5.0, 5.0, 8.0, 2.0]\n".to_string()),
        (0.01f64..1.0).prop_map(|c| format!(
            "kind = \"clearance\"\npoint = [0.3, 0.2]\nclip = {c}\ndofs = [0, 1]\n"
        )),
        Just("kind = \"jerk\"\n".to_string()),
        Just(
            "kind = \"direct_path\"\nfrom = [0.0, 0.0]\nto = [1.0, 1.0]\nname = \"straight\"\n"
                .to_string()
        ),
    ];
    (2usize..40, 0.1f64..50.0, proptest::collection::vec(objective, 1..4), any::<bool>())
        .prop_map(|(steps, beta, objs, extras)| {
            let mut s = format!("steps = {steps}\nbeta = {beta}\n");
            if extras {
                s.push_str("samples = 20\nrelevance_samples = 20\nsigma_rel2 = 1e-3\nz_rel = 0.0\nmax_iterations = 5\nepsilon = 1e-3\nvar_floor = 1e-10\n");
            }
            for o in objs {
                s.push_str("\n[[objective]]\n");
                s.push_str(&o);
            }
            s.into_bytes()
        })
        .boxed()
}

/// A task declared in a file (for `train --task-file`): the particle task
/// with varied bounds, names and objectives.
fn declared_doc() -> BoxedStrategy<Vec<u8>> {
    // Entry a has constant bounds; b and c may depend on a (and c on b).
    let lo = |deps: &'static [&'static str]| {
        let named: Vec<String> = deps.iter().map(|d| format!("\"{d} - 0.5\"")).collect();
        prop_oneof![
            3 => (-5.0f64..5.0).prop_map(|v| format!("{v}")),
            1 => proptest::sample::select(if named.is_empty() { vec!["0.0".to_string()] } else { named }),
        ]
    };
    let hi = |deps: &'static [&'static str]| {
        let named: Vec<String> = deps.iter().map(|d| format!("\"{d} + 1.5\"")).collect();
        prop_oneof![
            3 => (5.0f64..15.0).prop_map(|v| format!("{v}")),
            1 => proptest::sample::select(if named.is_empty() { vec!["10.0".to_string()] } else { named }),
        ]
    };
    let objective = prop_oneof![
        Just("kind = \"start\"\npoint = [0.5, 5.0]\nsuccess_max = 0.1\n".to_string()),
        Just("kind = \"end\"\npoint = [\"a\", \"b\"]\nsuccess_max = 0.1\n".to_string()),
        Just("kind = \"walls\"\nenv = [\"a\", \"b\", 0, 0]\nsuccess_max = 0.0\n".to_string()),
        Just(
            "kind = \"via\"\npoint = [\"c\", 1.0]\nadd = [{ kind = \"length\", weight = 0.1 }]\n"
                .to_string()
        ),
        Just("kind = \"direct_path\"\nfrom = [0.0, 0.0]\nto = [\"a\", \"c\"]\n".to_string()),
    ];
    let low = (lo(&[]), lo(&["a"]), lo(&["a", "b"])).prop_map(|(a, b, c)| vec![a, b, c]);
    let high = (hi(&[]), hi(&["a"]), hi(&["a", "b"])).prop_map(|(a, b, c)| vec![a, b, c]);
    (
        2usize..60,
        2usize..12,
        low,
        high,
        proptest::collection::vec(objective, 1..4),
    )
        .prop_map(|(steps, n, low, high, objs)| {
            let mut s = format!(
                "dofs = 2\nsteps = {steps}\nbasis = {n}\nbeta = 20.0\nsamples = 10\nmax_iterations = 3\nalpha = 1e-3\n\n[environment]\nnames = [\"a\", \"b\", \"c\"]\nlow = [{}]\nhigh = [{}]\n",
                low.join(", "),
                high.join(", ")
            );
            for o in objs {
                s.push_str("\n[[objective]]\n");
                s.push_str(&o);
            }
            s.into_bytes()
        })
        .boxed()
}

// ---------------------------------------------------------------------------
// Checks of what a parser accepts

fn finite(what: &str, v: &[f64]) -> Result<(), TestCaseError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(TestCaseError::fail(format!(
            "{what}[{i}] = {} accepted",
            v[i]
        )));
    }
    Ok(())
}

fn bounded(what: &str, v: &[f64]) -> Result<(), TestCaseError> {
    finite(what, v)?;
    if let Some(i) = v.iter().position(|x| x.abs() > MAX_ABS_VALUE) {
        return Err(TestCaseError::fail(format!(
            "{what}[{i}] = {} accepted",
            v[i]
        )));
    }
    Ok(())
}

fn check_error(e: &proguide::Error, file: &str) -> Result<(), TestCaseError> {
    let m = e.to_string();
    prop_assert!(
        !m.is_empty() && !m.contains('\n'),
        "error is not one line: {m:?}"
    );
    prop_assert!(m.contains(file), "error does not name the file: {m}");
    Ok(())
}

fn check_demos(set: &io::DemoSet) -> Result<(), TestCaseError> {
    prop_assert!(!set.demos.is_empty());
    for d in &set.demos {
        prop_assert_eq!(d.dofs, set.dof_names.len());
        bounded("points", &d.points)?;
        if let Some(t) = &d.times {
            bounded("times", t)?;
        }
    }
    let rule = if set.demos.iter().all(|d| d.times.is_some()) {
        PhaseRule::Time
    } else {
        PhaseRule::Index
    };
    let cfg = FitConfig {
        basis: 3,
        steps: 12,
        phase: rule,
        ..FitConfig::default()
    };
    if let Ok(p) = proguide::ProMp::fit(&set.demos, None, &cfg) {
        finite("fitted mean", &p.weights().mean)?;
        finite("fitted cov", &p.weights().full_cov())?;
        finite("mean trajectory", &p.mean_trajectory())?;
    }
    Ok(())
}

/// Run `cases` cases of `strategy` through `check`; panics are caught and
/// reported with the input; every case is timed.
fn fuzz(
    name: &'static str,
    strategy: impl Strategy<Value = Vec<u8>>,
    check: impl Fn(&[u8]) -> Result<bool, TestCaseError>,
) {
    let cases: u32 = std::env::var("PROGUIDE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let seed: u64 = std::env::var("PROGUIDE_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5EED_F022);
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed),
        max_shrink_iters: 2000,
        ..Config::default()
    });
    // faer's matrix product reserves a large scratch buffer once per thread
    // (about 1 GB of address space, not touched); reserve it before the
    // cases, on this thread and on the thread pool the GP uses, so that only
    // allocations caused by an input are measured.
    let warm = || {
        let basis = proguide::Basis::new(4, None).unwrap();
        let objs = vec![proguide::Objective::new(proguide::Kind::Length {
            dofs: None,
        })];
        let cost = proguide::TrajectoryCost::new(&basis, 50, 2, objs).unwrap();
        for s in [1usize, 30, 200] {
            let mut out = vec![0.0; s];
            proguide::CostModel::evaluate(&cost, 0, &vec![0.5; s * 8], &mut out, &mut Vec::new());
        }
    };
    warm();
    rayon::broadcast(|_| warm());
    let dog = Watchdog::new(name);
    let case_peak = AtomicUsize::new(0);
    let t0 = Instant::now();
    let accepted = AtomicUsize::new(0);
    let slowest = Mutex::new(Duration::ZERO);
    let result = runner.run(&strategy, |bytes| {
        dog.begin(&bytes);
        BIGGEST.with(|b| b.set(0));
        CASE_LIVE.with(|c| c.set((0, 0)));
        let start = Instant::now();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(&bytes)));
        let took = start.elapsed();
        dog.end();
        case_peak.fetch_max(
            CASE_LIVE.with(|c| c.get().1.max(0) as usize),
            Ordering::Relaxed,
        );
        if let Ok(mut s) = slowest.lock() {
            *s = (*s).max(took);
        }
        match r {
            Err(_) => Err(TestCaseError::fail(format!(
                "panic on input {:?}",
                String::from_utf8_lossy(&bytes)
            ))),
            Ok(Err(e)) => Err(e),
            Ok(Ok(was_accepted)) => {
                let big = BIGGEST.with(|b| b.get());
                if big > CASE_ALLOCATION {
                    return Err(TestCaseError::fail(format!(
                        "an allocation of {big} bytes on input {:?}",
                        String::from_utf8_lossy(&bytes)
                    )));
                }
                if took > CASE_BOUND {
                    return Err(TestCaseError::fail(format!(
                        "took {took:?} (bound {CASE_BOUND:?})"
                    )));
                }
                if was_accepted {
                    accepted.fetch_add(1, Ordering::Relaxed);
                }
                prop_assert!(
                    LIVE.load(Ordering::Relaxed) < MAX_LIVE,
                    "live memory {} bytes",
                    LIVE.load(Ordering::Relaxed)
                );
                Ok(())
            }
        }
    });
    drop(dog);
    eprintln!(
        "fuzz {name}: {cases} cases ({} accepted) in {:.2} s ({:.1} us/case, slowest {:?}), \
         largest growth of live memory in one case {} KB",
        accepted.load(Ordering::Relaxed),
        t0.elapsed().as_secs_f64(),
        t0.elapsed().as_secs_f64() * 1e6 / cases.max(1) as f64,
        slowest.lock().map(|s| *s).unwrap_or_default(),
        case_peak.load(Ordering::Relaxed) >> 10
    );
    if let Err(e) = result {
        panic!("fuzz {name}: {e}");
    }
}

#[test]
fn fuzz_demonstration_csv() {
    let p = Path::new("fuzz.csv");
    fuzz(
        "csv",
        inputs(csv_doc()),
        |b| match io::parse_demos_csv_bytes(b, p) {
            Ok(set) => check_demos(&set).map(|()| true),
            Err(e) => check_error(&e, "fuzz.csv").map(|()| false),
        },
    );
}

#[test]
fn fuzz_json_dataset() {
    let p = Path::new("fuzz.json");
    fuzz(
        "dataset",
        inputs(dataset_doc()),
        |b| match io::env_dataset_from_bytes(b, p) {
            Ok(set) => {
                for (env, _) in &set.envs {
                    bounded("env", env)?;
                }
                check_demos(&set.flatten())?;
                let cfg = FitConfig {
                    basis: 3,
                    steps: 12,
                    ..FitConfig::default()
                };
                if let Ok(st) =
                    proguide::promp::environment_statistics_with_floor(&set.envs, &cfg, Some(1e-6))
                {
                    for (_, m, v) in st {
                        finite("env mean", &m)?;
                        finite("env var", &v)?;
                    }
                }
                Ok(true)
            }
            Err(e) => check_error(&e, "fuzz.json").map(|()| false),
        },
    );
}

#[test]
fn fuzz_npy() {
    let p = Path::new("fuzz.npy");
    fuzz("npy", npy_inputs(), |b| match io::parse_demos_npy(b, p) {
        Ok(set) => check_demos(&set).map(|()| true),
        Err(e) => check_error(&e, "fuzz.npy").map(|()| false),
    });
}

#[test]
fn fuzz_promp_json() {
    let p = Path::new("fuzz_promp.json");
    fuzz(
        "promp",
        inputs(promp_doc()),
        |b| match io::promp_from_bytes(b, p) {
            Ok(pr) => {
                finite("mean", &pr.weights().mean)?;
                finite("cov", &pr.weights().full_cov())?;
                finite("mean trajectory", &pr.mean_trajectory())?;
                finite("std trajectory", &pr.std_trajectory())?;
                let mut rng = proguide::rng::stream(0, "fuzz", 0);
                if let Ok(t) = pr.sample_trajectories(2, &mut rng) {
                    for x in t {
                        finite("sample", &x)?;
                    }
                }
                Ok(true)
            }
            Err(e) => check_error(&e, "fuzz_promp.json").map(|()| false),
        },
    );
}

#[test]
fn fuzz_mapping_model_json() {
    let p = Path::new("fuzz_model.json");
    fuzz(
        "model",
        inputs(model_doc()),
        |b| match MappingModel::from_bytes(b, p) {
            Ok(m) => {
                let env = m.mapping.modes()[0].1.envs()[0].clone();
                if let Ok(q) = m.mapping.query(&env) {
                    for (_, mean, var) in q {
                        finite("query mean", &mean)?;
                        finite("query var", &var)?;
                    }
                }
                Ok(true)
            }
            Err(e) => check_error(&e, "fuzz_model.json").map(|()| false),
        },
    );
}

#[test]
fn fuzz_task_toml() {
    let p = Path::new("fuzz_task.toml");
    fuzz(
        "task",
        inputs(task_doc()),
        |b| match io::TaskFile::from_bytes(b, p) {
            Ok(task) => {
                // Evaluate the objectives on a small 2-DoF ProMP of the task's
                // steps (the sizes are the harness's choice, not the file's).
                if task.steps > 2000 {
                    return Ok(true);
                }
                let basis = proguide::Basis::new(4, None).unwrap();
                let g = proguide::Gaussian::new(
                    (0..8).map(|i| i as f64 / 8.0).collect(),
                    proguide::Covariance::Diag(vec![1e-2; 8]),
                )
                .unwrap();
                let pr = proguide::ProMp::new(basis, task.steps, vec!["x".into(), "y".into()], g)
                    .unwrap();
                let objs = match task.objectives_for(&pr, p) {
                    Ok(o) => o,
                    Err(e) => return check_error(&e, "fuzz_task.toml").map(|()| false),
                };
                let cost = match proguide::TrajectoryCost::new(pr.basis(), pr.steps(), 2, objs) {
                    Ok(c) => c,
                    Err(_) => return Ok(true),
                };
                finite("objective values", &cost.evaluate_all(&pr.weights().mean))?;
                let mut cfg = task.optim_config().relevance;
                cfg.samples = cfg.samples.min(30);
                let mut rng = proguide::rng::stream(0, "fuzz", 0);
                if let Ok(proguide::relevance::Relevance::Weights(f)) =
                    proguide::relevance::try_relevance(&cost, 0, &pr.weights().mean, &cfg, &mut rng)
                {
                    finite("relevance", &f)?;
                }
                Ok(true)
            }
            Err(e) => check_error(&e, "fuzz_task.toml").map(|()| false),
        },
    );
}

#[test]
fn fuzz_declared_task_toml() {
    use proguide::task::Task;
    let p = Path::new("fuzz_declared.toml");
    fuzz("declared task", inputs(declared_doc()), |b| {
        match proguide::tasks::declared::DeclaredTask::from_bytes(b, p) {
            Ok(task) => {
                // Every environment it draws satisfies its bounds and builds
                // objectives whose values on a straight line are finite.
                for i in 0..5 {
                    let e = task.sample_env(&mut proguide::rng::stream(0, "fuzz", i));
                    finite("env", &e)?;
                    for (k, r) in task.env_ranges().iter().enumerate() {
                        prop_assert!(e[k] >= r[0] && e[k] <= r[1], "env {e:?} outside {r:?}");
                    }
                    let objs = task
                        .objectives(&e)
                        .map_err(|e| TestCaseError::fail(e.to_string()))?;
                    let steps = task.fit.steps.min(200);
                    let traj: Vec<f64> = (0..steps)
                        .flat_map(|t| {
                            let z = t as f64 / (steps - 1) as f64;
                            [z, 2.0 * z]
                        })
                        .collect();
                    for o in &objs {
                        finite("objective", &[o.eval_trajectory(&traj, 2)])?;
                    }
                }
                Ok(true)
            }
            Err(e) => check_error(&e, "fuzz_declared.toml").map(|()| false),
        }
    });
}
