//! The acceptance numbers for Fig. 3 and Fig. 4, checked on the real
//! experiment code (small enough to run in the test suite).

use proguide_paper::{fig3, fig4};

#[test]
fn fig3_pro_keeps_irrelevant_variance_rwr_collapses_it() {
    let (s, runs) = fig3::run(20).unwrap();
    assert_eq!(s.seeds, 20);
    assert_eq!(runs.len(), 2 * fig3::VARIANTS.len() * 20);
    let v = &s.vertical;
    assert!(
        v.pro_threshold.var[1] >= 0.8,
        "pro_threshold var(w2) = {}",
        v.pro_threshold.var[1]
    );
    assert!(v.rwr.var[1] < 0.1, "rwr var(w2) = {}", v.rwr.var[1]);
    for (name, m) in [
        ("pro_threshold", &v.pro_threshold),
        ("pro_paper", &v.pro_paper),
        ("rwr", &v.rwr),
    ] {
        assert!((m.mean[0] - 2.0).abs() < 0.05, "{name}: m1 = {}", m.mean[0]);
    }
    // The paper-exact rule loses w2's variance through chance correlations (docs/math.md).
    assert!(
        v.pro_paper.var[1] < 0.2,
        "pro_paper var(w2) = {}",
        v.pro_paper.var[1]
    );
    // Rotated line: the diagonal limitation, every method collapses.
    let r = &s.rotated;
    for m in [&r.pro_threshold, &r.pro_paper, &r.rwr] {
        assert!(m.var[0] < 0.05 && m.var[1] < 0.05, "{m:?}");
        assert!((m.mean[0] + m.mean[1] - 2.0).abs() < 0.05, "{m:?}");
    }
}

#[test]
fn fig3_full_covariance_pro_keeps_the_variance_along_both_lines() {
    let (s, runs) = fig3::run(20).unwrap();
    let (v, r) = (&s.vertical, &s.rotated);
    // Beyond the paper: the variance along the line stays (median over 20
    // seeds; measured 1.000 for both thresholds on both lines) ...
    for (name, m) in [
        ("vertical pro_full", &v.pro_full),
        ("vertical pro_full_paper", &v.pro_full_paper),
    ] {
        assert!(m.var[1] >= 0.99, "{name}: var(w2) = {}", m.var[1]);
    }
    for (name, m) in [
        ("rotated pro_full", &r.pro_full),
        ("rotated pro_full_paper", &r.pro_full_paper),
    ] {
        assert!(m.var_along_line >= 0.9, "{name}: {m:?}");
        assert!(m.var_across_line < 1e-3, "{name}: {m:?}");
        // The variance lies along the line: w_1 and w_2 anti-correlated.
        assert!(m.cov_w1w2 < -0.4, "{name}: {m:?}");
    }
    // ... while the line is reached as closely as diagonal PRO reaches it
    // (medians 0.003-0.005 for every variant but pro_threshold's 0.0014 on
    // the rotated line, whose relevance stops once the mean is closer to the
    // line than the relevance perturbation).
    for (line, l) in [("vertical", v), ("rotated", r)] {
        let diag_worst = l.pro_threshold.line_distance.max(l.pro_paper.line_distance);
        for (name, m) in [
            ("pro_full", &l.pro_full),
            ("pro_full_paper", &l.pro_full_paper),
        ] {
            assert!(
                m.line_distance <= 1.5 * diag_worst && m.line_distance < 0.01,
                "{line} {name}: {} vs diagonal PRO {diag_worst}",
                m.line_distance
            );
        }
    }
    // Full-covariance RWR has a full covariance but no relevance: it collapses.
    assert!(
        v.rwr_full.var[1] < 0.1 && r.rwr_full.var_along_line < 0.1,
        "{s:?}"
    );
    // The per-seed rows agree with the medians' definitions.
    let along: Vec<f64> = runs
        .iter()
        .filter(|x| x.line == "rotated" && x.variant == "pro_full")
        .map(|x| x.var_along_line())
        .collect();
    assert_eq!(along.len(), 20);
    assert!(
        along.iter().filter(|&&a| a >= 0.9).count() >= 15,
        "{along:?}"
    );
}

#[test]
fn fig3_is_deterministic_and_thread_count_independent() {
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| fig3::run(4).unwrap().0);
    let b = two.install(|| fig3::run(4).unwrap().0);
    assert_eq!(a, b);
}

#[test]
fn fig4_pro_reaches_start_window_and_end() {
    let out = fig4::run(0, 5).unwrap();
    let p = &out.summary.pro;
    assert!(
        p.start_error < 0.01 && p.window_error < 0.01 && p.end_error < 0.01,
        "{p:?}"
    );
    // Every demonstration crosses the wall 0.08-0.2 away from the window center (docs/tasks.md).
    for d in &out.demos {
        assert!(proguide::tasks::fig4::crosses_in_band(d));
        for y in proguide::tasks::fig4::window_crossings(d) {
            assert!((y - 0.5).abs() >= 0.08, "crossing at y = {y}");
        }
    }
    assert_eq!(out.summary.relevance_samples, 200);
    // Full-covariance PRO, from the same variances, reaches the three targets too.
    let f = &out.summary.pro_full;
    assert!(
        f.start_error < 0.01 && f.window_error < 0.01 && f.end_error < 0.01,
        "{f:?}"
    );
    assert_eq!(out.results.len(), 4);
    // RWPO reports its relevance-learning time (compared in benchmarks, not here).
    assert!(out.summary.rwpo.relevance_seconds.is_some());
    assert_eq!(out.rwpo_relevance.len(), 3);
    // PRO's relevance: the start depends on the first weights, the end on the last.
    let n = 10;
    let start = &out.pro_relevance[0];
    let end = &out.pro_relevance[2];
    assert!(start[0] > start[n - 1] && start[n] > start[2 * n - 1]);
    assert!(end[n - 1] > end[0] && end[2 * n - 1] > end[n]);
}
