//! The teleoperated arm in a changing scene: real behaviour with numbers.

use proguide::robot::Chain;
use proguide_paper::teleop_arm::*;

/// The study's settings with 6 s trials and the guides as their source
/// gives them (no bend): what most tests here look at.
fn settings() -> TeleopSettings {
    TeleopSettings {
        time_limit: 6.0,
        ..TeleopSettings::default().as_inferred()
    }
}

fn min_axis_distance(mean: &[[f64; 2]], c: [f64; 2]) -> f64 {
    mean.iter()
        .map(|m| (m[0] - c[0]).hypot(m[1] - c[1]))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn reinference_moves_the_guide_clear_of_a_moved_cylinder() {
    use proguide::guide::{Guide, GuideConfig, GuideInput};
    let before = [0.62, -0.02, 0.52, 0.30];
    let p0 = reference_guide(&before).unwrap();
    let m0: Vec<[f64; 2]> = p0
        .mean_trajectory()
        .chunks(2)
        .map(|r| [r[0], r[1]])
        .collect();
    // The second person puts the cylinder onto the old guide's mean.
    let cyl = m0[45];
    let after = [cyl[0], cyl[1], 0.52, 0.30];
    let p1 = reference_guide(&after).unwrap();
    let m1: Vec<[f64; 2]> = p1
        .mean_trajectory()
        .chunks(2)
        .map(|r| [r[0], r[1]])
        .collect();
    let old = min_axis_distance(&m0, cyl);
    let new = min_axis_distance(&m1, cyl);
    assert!(
        old < 0.01,
        "the old mean runs through the new cylinder: {old}"
    );
    assert!(
        new > 0.10,
        "the new mean passes the cylinder {new} m from its axis"
    );
    // An operator on the old mean next to the cylinder is pushed away from it.
    let g = Guide::new(&p1, None, &GuideConfig::default()).unwrap();
    let x = [cyl[0] + 0.05, cyl[1], 0.0];
    let out = g.eval(&GuideInput::at(&x[..2]).unwrap()).unwrap();
    let away = (x[0] - cyl[0]) * out.force[0] + (x[1] - cyl[1]) * out.force[1];
    let mean = g.mean_position(out.phase);
    assert!(out.force[0].hypot(out.force[1]) > 1.0, "{:?}", out.force);
    assert!(
        away > 0.0 || (mean[0] - cyl[0]).hypot(mean[1] - cyl[1]) > 0.1,
        "force {:?} at {x:?}, cylinder {cyl:?}",
        out.force
    );
}

#[test]
fn the_tool_follows_the_device_and_both_conditions_share_the_scene() {
    let s = settings();
    let chain = Chain::iiwa14();
    let u = simulate_trial(&s, &chain, &reference_guide, 0, 2, false).unwrap();
    let g = simulate_trial(&s, &chain, &reference_guide, 0, 2, true).unwrap();
    for t in [&u, &g] {
        assert!(t.completed, "trial {} guided {}", t.index, t.guided);
        assert!(t.rms_tracking_error < 0.005, "{}", t.rms_tracking_error);
        assert!(t.max_tracking_error < 0.03, "{}", t.max_tracking_error);
        // The recorded tool stays at the fixed height.
        assert!(t
            .samples
            .iter()
            .all(|s| (s.tool[2] - TOOL_HEIGHT).abs() < 0.005));
        // The tool is where the device commands it, within the tracking bound.
        for s in &t.samples {
            let e = (s.tool[0] - s.device[0]).hypot(s.tool[1] - s.device[1]);
            assert!(e < 0.03, "t {}: {e}", s.t);
        }
    }
    assert_eq!(u.initial, g.initial);
    assert!(!u.changes.is_empty());
    let times = |t: &TeleopTrial| t.changes.iter().map(|c| c.time).collect::<Vec<_>>();
    assert_eq!(times(&u), times(&g));
    // The guided trial re-inferred the guide after every change it made.
    let made = g
        .changes
        .iter()
        .filter(|c| !c.skipped && c.time < g.duration - s.reinfer_latency)
        .count();
    assert_eq!(g.guides.len(), 1 + made);
    assert!(u.guides.is_empty() && u.guide_effort == 0.0 && g.guide_effort > 0.0);
}

#[test]
fn with_an_ideal_guide_the_operator_keeps_farther_from_the_cylinder() {
    // Measured (seed 0, 20 trials, the hand-built distribution): unguided 3
    // collisions, guided 4; mean smallest clearance 0.022 m unguided, 0.033 m
    // guided. The guide keeps the tool farther from the cylinder on average
    // but does not lower the collision count on this set (see
    // docs/teleoperation.md, "Teleoperated arm").
    let s = settings();
    let chain = Chain::iiwa14();
    let n = 20;
    let u = run_trials(&s, &chain, &reference_guide, 0, n, false).unwrap();
    let g = run_trials(&s, &chain, &reference_guide, 0, n, true).unwrap();
    let cu = u.iter().filter(|t| t.collided).count();
    let cg = g.iter().filter(|t| t.collided).count();
    println!(
        "collisions: unguided {cu}, guided {cg} of {n}; clearance {} {}",
        summarize(&u).extra.min_clearance_mean,
        summarize(&g).extra.min_clearance_mean
    );
    assert!(cu >= 2, "the unguided operator collides sometimes: {cu}");
    assert!(cg <= n / 2, "guided {cg}");
    let su = summarize(&u);
    let sg = summarize(&g);
    assert!(sg.extra.min_clearance_mean > su.extra.min_clearance_mean);
}

/// What must not depend on the thread count (the latencies are wall clock).
fn key(t: &TeleopTrial) -> (bool, Option<f64>, Option<f64>, Vec<Sample>, usize) {
    (
        t.collided,
        t.first_collision,
        t.completion_time,
        t.samples.clone(),
        t.guides.len(),
    )
}

#[test]
fn same_seed_same_trials_for_any_thread_count() {
    let s = settings();
    let chain = Chain::iiwa14();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_trials(&s, &chain, &reference_guide, 7, 3, true).unwrap())
    };
    let a: Vec<_> = run(1).iter().map(key).collect();
    let b: Vec<_> = run(2).iter().map(key).collect();
    assert!(a == b);
}

#[test]
fn a_replan_stops_the_movement_and_keeps_the_path_continuous() {
    use nalgebra::UnitQuaternion;
    use proguide::pose::Pose;
    use proguide::teleop::{OperatorModel, Plan, Waypoint};
    let m = OperatorModel::default();
    let id = UnitQuaternion::identity();
    let start = Pose::new([0.45, -0.3, 0.25], id);
    let plan = Plan {
        start,
        waypoints: vec![Waypoint {
            pose: Pose::new([0.45, 0.3, 0.25], id),
            landmark: 0,
        }],
        landmark_scales: vec![0.0],
    };
    let mut rng = proguide::rng::stream(0, "replan-test", 0);
    let mut it = m.intent(&plan, &mut rng).unwrap();
    let t = it.delay + 0.5 * it.submovements[0].duration;
    let before = it.pose_at(t).position;
    let new = [
        Pose::new([0.60, 0.0, 0.25], id),
        Pose::new([0.50, 0.2, 0.25], id),
    ];
    it.replan(t, &new, &m.timing, &mut rng).unwrap();
    let after = it.pose_at(t + 1e-6).position;
    assert!((after - before).norm() < 1e-5, "{before} {after}");
    // Where the stopped movement comes to rest: on the old line, a little
    // beyond the replan point (the decaying velocity).
    let stop = new[0].position - it.submovements[1].dp;
    assert!(stop.y > before.y && stop.y < before.y + 0.1 && (stop.x - 0.45).abs() < 1e-9);
    assert_eq!(it.submovements[1].t0, t);
    // The new plan ends at the last new waypoint.
    let end = it.pose_at(t + 20.0).position;
    assert!((end - new[1].position).norm() < 1e-9, "{end}");
    assert_eq!(it.waypoints.last().unwrap().position, new[1].position);
}

#[test]
fn withheld_guides_leave_the_guided_trial_as_the_unguided_one() {
    // A threshold no mean can meet withholds every guide: the paired guided
    // trial then is the unguided one, tick for tick. A threshold of 0
    // withholds none, and the guide pulls.
    let chain = Chain::iiwa14();
    let all = TeleopSettings {
        withhold_below: Some(10.0),
        ..settings()
    };
    let u = simulate_trial(&all, &chain, &reference_guide, 0, 2, false).unwrap();
    let g = simulate_trial(&all, &chain, &reference_guide, 0, 2, true).unwrap();
    assert_eq!(g.guide_effort, 0.0);
    assert!(!g.guides.is_empty(), "guides were inferred, then withheld");
    assert_eq!(
        (u.collided, u.completion_time),
        (g.collided, g.completion_time)
    );
    let path = |t: &TeleopTrial| t.samples.iter().map(|s| s.tool).collect::<Vec<_>>();
    assert_eq!(path(&u), path(&g));
    let none = TeleopSettings {
        withhold_below: Some(0.0),
        ..settings()
    };
    let g0 = simulate_trial(&none, &chain, &reference_guide, 0, 2, true).unwrap();
    assert!(g0.guide_effort > 0.0);
    assert_ne!(path(&g0), path(&u));
}

#[test]
fn the_variants_run_on_the_studys_trials() {
    // With the reference distribution as the study's own source, the
    // `as_inferred` variant replays `reference_guide` and
    // `as_inferred_withhold_0.06` replays `reference_guide_withhold_0.06`:
    // equal summaries show the variants reuse the study's scenes, changes
    // and noise. The `bend` variant is the study's guide with the bend.
    // Without variants the study itself is unchanged.
    let s = TeleopSettings {
        trials: 6,
        time_limit: 6.0,
        ..TeleopSettings::default()
    };
    assert!(s.detour.is_none(), "the study does not bend its guides");
    assert!(
        s.track_modes.is_some(),
        "the study tracks the operator's mode"
    );
    let out = run(&s, &reference_guide, 3).unwrap();
    let v = &out.summary.variants;
    let names: Vec<&str> = v.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "bend",
            "as_inferred",
            "as_inferred_withhold_0.06",
            "reference_guide",
            "reference_guide_withhold_0.06"
        ]
    );
    assert_eq!(v[1].guided, v[3].guided);
    assert_eq!(v[2].guided, v[4].guided);
    let plain = TeleopSettings {
        variants: false,
        ..s.as_inferred()
    };
    let plain = run(&plain, &reference_guide, 3).unwrap();
    assert_eq!(plain.summary.guided, v[1].guided);
    assert_eq!(
        plain.summary.collision_rate_ratio.to_bits(),
        v[1].collision_rate_ratio.to_bits()
    );
    let bent = TeleopSettings {
        variants: false,
        detour: Some(DetourSettings::default()),
        ..s.clone()
    };
    assert_eq!(
        run(&bent, &reference_guide, 3).unwrap().summary.guided,
        v[0].guided
    );
    let off = run(
        &TeleopSettings {
            variants: false,
            ..s
        },
        &reference_guide,
        3,
    )
    .unwrap();
    assert!(off.summary.variants.is_empty());
    assert_eq!(off.summary.guided, out.summary.guided);
    assert_eq!(off.summary.unguided, out.summary.unguided);
}

#[test]
fn the_reference_guide_passes_the_cylinder_at_its_clearance() {
    // Cylinder on the straight line from the start to the target: the
    // reference mean detours to about REFERENCE_CLEARANCE from its axis
    // (the fit smooths the corner, so a little less), starts at the start
    // and ends at the target.
    let g = [0.60, 0.25];
    let p = [
        START[0] + 0.5 * (g[0] - START[0]),
        START[1] + 0.5 * (g[1] - START[1]),
    ];
    let promp = reference_guide(&[p[0], p[1], g[0], g[1]]).unwrap();
    let m = promp.mean_trajectory();
    let pts: Vec<[f64; 2]> = m.chunks(2).map(|c| [c[0], c[1]]).collect();
    let d = min_axis_distance(&pts, p);
    assert!((0.09..=0.135).contains(&d), "closest approach {d}");
    let (a, b) = (pts[0], pts[pts.len() - 1]);
    assert!(
        (a[0] - START[0]).hypot(a[1] - START[1]) < 0.01,
        "start {a:?}"
    );
    assert!((b[0] - g[0]).hypot(b[1] - g[1]) < 0.01, "end {b:?}");
    assert!(reference_guide(&[0.5, 0.0]).is_err());
}

#[test]
fn a_guide_swapped_in_after_a_change_still_ends_at_the_target() {
    // Conditioning the new guide on the tool near the end of its mean used
    // to drag the end of the mean towards the tool, and the guide then held
    // the operator short of the target (trials 10, 17 and 57 of seed 0
    // stalled 5-9 cm from it for the whole 12 s). Every swapped-in guide
    // must pass the tool where it took over and end at the target, with
    // the bend (the study's guide) and without it.
    let chain = Chain::iiwa14();
    let bent = TeleopSettings::default();
    let plain = bent.as_inferred();
    for (s, i) in [10, 17, 57]
        .into_iter()
        .flat_map(|i| [(&plain, i), (&bent, i)])
    {
        let t = simulate_trial(s, &chain, &reference_guide, 0, i, true).unwrap();
        assert!(t.guides.len() >= 2, "trial {i}: no change took effect");
        for gr in &t.guides[1..] {
            let end = gr.mean[gr.mean.len() - 1];
            let g = gr.scene.target;
            let miss = (end[0] - g[0]).hypot(end[1] - g[1]);
            assert!(
                miss < 1e-3,
                "trial {i}, guide from {} s: ends {miss} m from the target",
                gr.from
            );
            let at = t.samples.iter().find(|smp| smp.t >= gr.from).unwrap().tool;
            let pass = min_axis_distance(&gr.mean, [at[0], at[1]]);
            assert!(
                pass < 0.02,
                "trial {i}: the guide passes {pass} m from the tool"
            );
        }
        // Trial 10's new mean loops back round the tool's position; it
        // stalled there until the guide re-acquired the mean ahead.
        assert!(t.completed, "trial {i} did not reach the target");
    }
}

fn mean_points(p: &proguide::ProMp) -> Vec<[f64; 2]> {
    p.mean_trajectory()
        .chunks(2)
        .map(|r| [r[0], r[1]])
        .collect()
}

/// The unit direction from the start to `g`, and the distance.
fn from_start(g: [f64; 2]) -> ([f64; 2], f64) {
    let d = [g[0] - START[0], g[1] - START[1]];
    let l = d[0].hypot(d[1]);
    ([d[0] / l, d[1] / l], l)
}

/// A straight distribution from the start to `g` (the reference guide with
/// the cylinder far off the line).
fn straight(g: [f64; 2]) -> proguide::ProMp {
    let p = reference_guide(&[0.68, -0.30, g[0], g[1]]).unwrap();
    let m = mean_points(&p);
    let far = min_axis_distance(&m, [0.68, -0.30]);
    assert!(
        far > 0.15,
        "the straight guide passes {far} m from its cylinder"
    );
    p
}

#[test]
fn the_detour_bends_a_mean_round_the_cylinder_on_the_shorter_side() {
    let g = [0.60, 0.25];
    let p = straight(g);
    let m0 = mean_points(&p);
    let (u, l) = from_start(g);
    let left = [-u[1], u[0]];
    let s = DetourSettings::default();
    for side in [1.0, -1.0] {
        // The cylinder 2 cm to one side of the line, half way: the mean
        // must pass on the other side, at least the trigger distance away.
        let mid = [START[0] + 0.5 * l * u[0], START[1] + 0.5 * l * u[1]];
        let cyl = [
            mid[0] + side * 0.02 * left[0],
            mid[1] + side * 0.02 * left[1],
        ];
        let before = min_axis_distance(&m0, cyl);
        assert!(before < 0.03, "{before}");
        let (q, added) = detour(&p, 0.0, START, cyl, g, &s).unwrap();
        assert!((1..s.max_points).contains(&added), "{added} via points");
        let m = mean_points(&q);
        let n = m.len();
        let ahead = &m[1..=((s.max_phase * (n - 1) as f64) as usize)];
        let after = min_axis_distance(ahead, cyl);
        assert!(
            after >= s.trigger,
            "the bent mean passes {after} m from the axis"
        );
        // On the side away from the cylinder.
        let k = (0..n)
            .min_by(|&a, &b| {
                let da = (m[a][0] - cyl[0]).hypot(m[a][1] - cyl[1]);
                let db = (m[b][0] - cyl[0]).hypot(m[b][1] - cyl[1]);
                da.total_cmp(&db)
            })
            .unwrap();
        let rel = [m[k][0] - cyl[0], m[k][1] - cyl[1]];
        let cross = rel[0] * left[0] + rel[1] * left[1];
        assert!(
            cross * side < 0.0,
            "side {side}: passes at {cross} along the left normal"
        );
        // Start and end stay put.
        for (a, b) in [(m[0], m0[0]), (m[n - 1], m0[n - 1])] {
            assert!(
                (a[0] - b[0]).hypot(a[1] - b[1]) < 0.005,
                "{a:?} moved from {b:?}"
            );
        }
    }
}

#[test]
fn the_detour_leaves_a_clear_mean_and_the_part_behind_the_tool_alone() {
    let g = [0.60, 0.25];
    let p = straight(g);
    let s = DetourSettings::default();
    // 0.2 m off the line, and the end on the target: nothing to do.
    let g = end_of(&p);
    let (q, added) = detour(&p, 0.0, START, [0.70, -0.10], g, &s).unwrap();
    assert_eq!(added, 0);
    assert_eq!(q.weights().mean, p.weights().mean);
    // A cylinder on the mean at phase 0.3, with the tool at phase 0.5: it
    // is behind the operator.
    let m = mean_points(&p);
    let cyl = m[30];
    let (_, added) = detour(&p, 0.5, m[50], cyl, g, &s).unwrap();
    assert_eq!(added, 0);
    let (_, added) = detour(&p, 0.0, START, cyl, g, &s).unwrap();
    assert!(added > 0);
    // Not a 2-D distribution: an error.
    let six = proguide::ProMp::new(
        p.basis().clone(),
        p.steps(),
        vec!["x".into()],
        proguide::gaussian::Gaussian::new(
            p.weights().mean[..p.basis().n()].to_vec(),
            proguide::gaussian::Covariance::Diag(vec![1e-4; p.basis().n()]),
        )
        .unwrap(),
    )
    .unwrap();
    assert!(detour(&six, 0.0, START, cyl, g, &s).is_err());
    // Settings out of range: an error naming the field.
    for (bad, field) in [
        (DetourSettings { sd: 0.0, ..s }, "sd"),
        (
            DetourSettings {
                clearance: f64::NAN,
                ..s
            },
            "clearance",
        ),
        (DetourSettings { trigger: -0.1, ..s }, "trigger"),
        (
            DetourSettings {
                backtrack: Some(-1.0),
                ..s
            },
            "backtrack",
        ),
        (
            DetourSettings {
                region: [0.7, 0.4, -0.35, 0.35],
                ..s
            },
            "region",
        ),
        (
            DetourSettings {
                max_phase: 1.5,
                ..s
            },
            "max_phase",
        ),
        (
            DetourSettings {
                approach_radius: Some(0.0),
                ..s
            },
            "approach_radius",
        ),
        (
            DetourSettings {
                approach_ratio: 1.0,
                ..s
            },
            "approach_ratio",
        ),
    ] {
        let e = detour(&p, 0.0, START, cyl, g, &bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
}

#[test]
fn the_detour_pulls_a_mean_back_into_its_region() {
    // The straight mean reaches x = 0.60 at its end; a region ending at
    // x = 0.55 is left from about phase 0.7 on. The bend must bring the
    // part up to max_phase at least half way back.
    let g = [0.60, 0.25];
    let p = straight(g);
    let s = DetourSettings {
        region: [0.30, 0.55, -0.40, 0.40],
        ..DetourSettings::default()
    };
    let out = |m: &[[f64; 2]]| {
        let n = m.len();
        m[..=((s.max_phase * (n - 1) as f64) as usize)]
            .iter()
            .map(|q| q[0] - s.region[1])
            .fold(0.0f64, f64::max)
    };
    let before = out(&mean_points(&p));
    assert!(before > 0.03, "{before}");
    let (q, added) = detour(&p, 0.0, START, [0.70, -0.10], g, &s).unwrap();
    assert!(added > 0);
    let after = out(&mean_points(&q));
    assert!(
        after < 0.5 * before,
        "outside by {after} m after, {before} m before"
    );
}

#[test]
fn the_detour_keeps_the_reference_guide_off_the_cylinder_after_changes() {
    // After a change the reference distribution (its side chosen from the
    // start) may lead a tool already on the other side across the
    // cylinder; bent from the tool's position, it must not. Same trials,
    // with and without the detour.
    let s = TeleopSettings {
        trials: 24,
        ..settings()
    };
    let chain = Chain::iiwa14();
    let plain = run_trials(&s, &chain, &reference_guide, 0, s.trials, true).unwrap();
    let bent_settings = TeleopSettings {
        detour: Some(DetourSettings::default()),
        ..s.clone()
    };
    let bent = run_trials(&bent_settings, &chain, &reference_guide, 0, s.trials, true).unwrap();
    let closest = |t: &[TeleopTrial]| -> f64 {
        t.iter().map(|t| t.min_clearance).sum::<f64>() / t.len() as f64
    };
    let (a, b) = (closest(&plain), closest(&bent));
    assert!(
        b > a,
        "mean smallest clearance {b} with the detour, {a} without"
    );
    let hits = |t: &[TeleopTrial]| t.iter().filter(|t| t.collided).count();
    assert!(
        hits(&bent) < hits(&plain),
        "collisions: {} with the detour, {} without",
        hits(&bent),
        hits(&plain)
    );
}

#[test]
fn the_detour_straightens_a_mean_that_turns_back_from_the_target() {
    // A mean pulled towards a point 0.15 m beyond the target at phase 0.8,
    // so that it overshoots and comes back (the hooks the arm mapping infers near the table's far corner,
    // where the guide held the operator short of the target).
    let g = [0.60, 0.25];
    let p = straight(g);
    let (u, _) = from_start(g);
    let over = [g[0] + 0.15 * u[0], g[1] + 0.15 * u[1]];
    // Observed with 5 mm standard deviation: the distribution still
    // allows other paths there, as an inferred one does.
    let hooked = p
        .condition(0.8, &over, Some(&[2.5e-5, 0.0, 0.0, 2.5e-5]))
        .unwrap();
    let s = DetourSettings::default();
    let tol = s.backtrack.unwrap();
    let turn_back = |q: &proguide::ProMp| {
        let m = mean_points(q);
        let n = m.len();
        let mut best = f64::INFINITY;
        let mut worst: f64 = 0.0;
        for q in &m[1..=((s.max_phase * (n - 1) as f64) as usize)] {
            let dt = (q[0] - g[0]).hypot(q[1] - g[1]);
            worst = worst.max(dt - best);
            best = best.min(dt);
        }
        worst
    };
    let before = turn_back(&hooked);
    assert!(before > 0.04, "the hook turns back {before} m");
    let (q, added) = detour(&hooked, 0.0, START, [0.70, -0.10], g, &s).unwrap();
    assert!(added > 0);
    let after = turn_back(&q);
    assert!(
        after <= tol + 1e-3,
        "turns back {after} m after, {before} m before"
    );
    assert_ends_at(&q, g);
    // Off: the hook stays.
    let off = DetourSettings {
        backtrack: None,
        approach_radius: None,
        ..s
    };
    assert_eq!(
        detour(&hooked, 0.0, START, [0.70, -0.10], end_of(&hooked), &off)
            .unwrap()
            .1,
        0
    );
}

/// The last point of the mean of `p`.
fn end_of(p: &proguide::ProMp) -> [f64; 2] {
    *mean_points(p).last().unwrap()
}

/// The mean of `p` ends within [`END_TOLERANCE`] of `g`.
fn assert_ends_at(p: &proguide::ProMp, g: [f64; 2]) {
    let end = end_of(p);
    assert!(
        (end[0] - g[0]).hypot(end[1] - g[1]) < END_TOLERANCE,
        "ends at {end:?}, the target is at {g:?}"
    );
}

/// Path length of `m` from step `k` to its end.
fn path_from(m: &[[f64; 2]], k: usize) -> f64 {
    m[k..]
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

#[test]
fn the_detour_straightens_an_approach_that_circles_the_target() {
    // A mean that reaches the target's neighbourhood on the start's side,
    // goes half round the target 6 cm from it and comes in from beyond
    // (the approaches from the far side the arm mapping infers, where the
    // guide held the tool on the first pass, 2-7 cm from the target). Its
    // distance to the target hardly grows, so the turn-back rule does not
    // see it.
    let g = [0.55, 0.20];
    let p = straight(g);
    let (u, _) = from_start(g);
    let left = [-u[1], u[0]];
    let at = |a: [f64; 2], r: f64| [g[0] + r * a[0], g[1] + r * a[1]];
    let sd5: &[f64] = &[2.5e-5, 0.0, 0.0, 2.5e-5];
    let circling = p
        .condition(0.70, &at([-u[0], -u[1]], 0.06), Some(sd5))
        .and_then(|q| q.condition(0.80, &at(left, 0.06), Some(sd5)))
        .and_then(|q| q.condition(0.90, &at(u, 0.06), Some(sd5)))
        .unwrap();
    let s = DetourSettings::default();
    let radius = s.approach_radius.unwrap();
    let cyl = [0.70, -0.10];
    // The worst path-to-straight ratio from a point within the radius.
    let detour_ratio = |q: &proguide::ProMp| {
        let m = mean_points(q);
        let last = (s.max_phase * (m.len() - 1) as f64) as usize;
        (1..=last)
            .filter_map(|k| {
                let dt = (m[k][0] - g[0]).hypot(m[k][1] - g[1]);
                (dt < radius).then(|| path_from(&m, k) / dt)
            })
            .fold(0.0f64, f64::max)
    };
    let before = detour_ratio(&circling);
    assert!(before > 2.0, "the approach is only {before} times the line");
    let (q, added) = detour(&circling, 0.0, START, cyl, g, &s).unwrap();
    assert!(added > 0);
    let after = detour_ratio(&q);
    assert!(
        after <= s.approach_ratio + 0.05,
        "the approach is {after} times the line after, {before} before"
    );
    assert_ends_at(&q, g);
    // Only this rule mends it: off, the mean stays.
    let off = DetourSettings {
        approach_radius: None,
        backtrack: None,
        ..s
    };
    let end = end_of(&circling);
    assert_eq!(detour(&circling, 0.0, START, cyl, end, &off).unwrap().1, 0);
}

#[test]
fn the_detour_puts_the_end_of_the_mean_on_the_target() {
    // The mapping's mean ends near the target, not on it; the guide knows
    // the target and pins the end there (one mend).
    let g = [0.55, 0.20];
    let p = straight(g);
    let moved = [g[0] + 0.02, g[1] - 0.01];
    let s = DetourSettings::default();
    let (q, added) = detour(&p, 0.0, START, [0.70, -0.10], moved, &s).unwrap();
    assert_eq!(added, 1);
    assert_ends_at(&q, moved);
    // Already on it (within END_TOLERANCE): nothing to do.
    let near = [end_of(&p)[0] + 0.5 * END_TOLERANCE, end_of(&p)[1]];
    assert_eq!(
        detour(&p, 0.0, START, [0.70, -0.10], near, &s).unwrap().1,
        0
    );
}

#[test]
fn with_a_trained_mapping_the_bent_guide_beats_the_guide_as_inferred() {
    // The study's pipeline end to end on a mapping trained here (the one
    // `reproduce arm --quick` trains: the arm task's initial dataset refined
    // by 400 inferences, one GP per side of the cylinder): the served guide
    // (the operator's mode, no bend) halves the collisions of no guide, and
    // bent at run time the guide leads the operator into the cylinder less
    // often than no guide and than the best-scored mode as inferred, at a
    // completion rate at least as high. Measured (seed 0, 60 trials):
    // collision / completion unguided 0.283 / 1.00, served 0.100 / 0.983,
    // bent 0.083 / 1.00, as inferred 0.133 / 1.00 (with the mapping of 150
    // iterations of the sequential loop this test used before: served 0.283
    // / 0.967, bent 0.167 / 1.00, as inferred 0.217 / 1.00).
    let (model, _, _, _) =
        train_mapping(0, true, &mut proguide::selfimprove::NoLoopObserver).unwrap();
    let source = MappingSource::new(&model).unwrap();
    let n = 60;
    let s = TeleopSettings {
        trials: n,
        variants: false,
        ..TeleopSettings::default()
    };
    let chain = Chain::iiwa14();
    let run = |s: &TeleopSettings, guided: bool| {
        summarize(&run_trials(s, &chain, &source, 0, n, guided).unwrap())
    };
    let u = run(&s, false);
    let served = run(&s, true);
    let bent = run(
        &TeleopSettings {
            detour: Some(DetourSettings::default()),
            ..s.clone()
        },
        true,
    );
    let plain = run(&s.as_inferred(), true);
    println!(
        "collision / completion: unguided {} / {}, served {} / {}, bent {} / {}, as inferred {} / {}",
        u.collision_rate,
        u.completion_rate,
        served.collision_rate,
        served.completion_rate,
        bent.collision_rate,
        bent.completion_rate,
        plain.collision_rate,
        plain.completion_rate
    );
    assert!(bent.collision_rate < u.collision_rate);
    assert!(bent.collision_rate < plain.collision_rate);
    assert!(bent.completion_rate >= u.completion_rate);
    assert!(plain.collision_rate < u.collision_rate);
    assert!(served.collision_rate <= 0.5 * u.collision_rate);
    assert!(served.completion_rate >= 0.95);
}
