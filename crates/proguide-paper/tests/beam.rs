//! The beam task (paper §5.1): collision checks, the simulated operator,
//! the optimized ProMP and a small assisted-teleoperation study.

use nalgebra::{UnitQuaternion, Vector3};
use proguide::guide::Guide;
use proguide::pose::{Pose, PoseFrame};
use proguide::tasks::beam::{interpolate, BeamTask};
use proguide::teleop::{FreeSpace, Trial};
use proguide::ProMp;
use proguide_paper::beam::{
    fit_trials_promp, optimize_beam, run_trials, samples_collision_free, summarize,
    BeamOptimization, BeamSettings,
};
use rand::{RngExt, SeedableRng};
use std::f64::consts::FRAC_PI_2;
use std::sync::OnceLock;

fn roll(deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg.to_radians())
}

fn pose(x: f64, y: f64, z: f64, q: UnitQuaternion<f64>) -> Pose {
    Pose::new([x, y, z], q)
}

#[test]
fn sat_on_hand_built_poses() {
    let t = BeamTask::paper();
    let up = roll(90.0);
    let flat = UnitQuaternion::identity();
    // Upright through the window's centre: free. Flat there: collides.
    assert!(!t.collides(&pose(0.5, 0.0, 0.4, up)));
    assert!(t.collides(&pose(0.5, 0.0, 0.4, flat)));
    // Pointing through the window (long axis along x) fits as well.
    let along_x = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2);
    assert!(!t.collides(&pose(0.5, 0.0, 0.4, along_x)));
    // Grazing the window's side edge: the upright beam is 0.04 thick across
    // the window (0.12 wide), so its face reaches y = 0.06 at y = 0.04.
    assert!(!t.collides(&pose(0.5, 0.039, 0.4, up)));
    assert!(t.collides(&pose(0.5, 0.041, 0.4, up)));
    assert!(t.collides(&pose(0.5, 0.04, 0.4, up)), "touching counts");
    assert!(!t.collides(&pose(0.5, -0.039, 0.4, up)));
    assert!(t.collides(&pose(0.5, -0.041, 0.4, up)));
    // Top and bottom edges: 0.40 long in a window 0.50 tall (z in [0.15, 0.65]).
    assert!(!t.collides(&pose(0.5, 0.0, 0.449, up)));
    assert!(t.collides(&pose(0.5, 0.0, 0.451, up)));
    assert!(!t.collides(&pose(0.5, 0.0, 0.351, up)));
    assert!(t.collides(&pose(0.5, 0.0, 0.349, up)));
    // Tilted in the wall's plane: 5 degrees fits, 12 degrees does not
    // (half-width 0.2 sin 12 + 0.02 cos 12 = 0.0612 > 0.06).
    assert!(!t.collides(&pose(0.5, 0.0, 0.4, roll(85.0))));
    assert!(t.collides(&pose(0.5, 0.0, 0.4, roll(78.0))));
    // Just in front of the wall's face (x = 0.475) and just touching it.
    assert!(!t.collides(&pose(0.454, 0.0, 0.4, flat)));
    assert!(t.collides(&pose(0.456, 0.0, 0.4, flat)));
    // The start and end poses are free.
    assert!(!t.collides(&t.start) && !t.collides(&t.end));
}

#[test]
fn sat_agrees_with_point_sampling() {
    // Random poses around the window: whenever a sampled point of the beam
    // lies inside a wall box, the separating-axis test must report the
    // overlap (it is exact; sampling can only miss shallow overlaps).
    let t = BeamTask::paper();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let inside = |b: &proguide::geometry::OrientedBox, p: &Vector3<f64>| {
        let l = b.rotation.transpose() * (p - b.center);
        (0..3).all(|k| l[k].abs() <= b.half_extents[k])
    };
    let (mut hits, mut sampled_hits) = (0, 0);
    for _ in 0..400 {
        let p = pose(
            rng.random_range(0.42..0.58),
            rng.random_range(-0.12..0.12),
            rng.random_range(0.2..0.6),
            UnitQuaternion::from_scaled_axis(Vector3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            )),
        );
        let b = t.beam_box(&p);
        let mut found = false;
        for i in 0..=6 {
            for j in 0..=40 {
                for k in 0..=6 {
                    let s = Vector3::new(
                        i as f64 / 3.0 - 1.0,
                        j as f64 / 20.0 - 1.0,
                        k as f64 / 3.0 - 1.0,
                    );
                    let q = b.center + b.rotation * s.component_mul(&b.half_extents);
                    found |= t.wall_boxes().iter().any(|w| inside(w, &q));
                }
            }
        }
        let sat = t.collides(&p);
        assert!(!found || sat, "sampled overlap missed by SAT at {p:?}");
        hits += sat as usize;
        sampled_hits += found as usize;
    }
    // Both kinds of pose occur, and sampling finds most SAT overlaps.
    assert!(hits > 50 && hits < 380, "{hits}");
    assert!(sampled_hits * 10 >= hits * 8, "{sampled_hits} of {hits}");
}

#[test]
fn between_steps_check_catches_a_pass_through() {
    let t = BeamTask::paper();
    let flat = UnitQuaternion::identity();
    // A flat beam jumping through the wall in one step: both ends are free.
    let a = pose(0.3, 0.0, 0.4, flat);
    let b = pose(0.7, 0.0, 0.4, flat);
    assert!(!t.collides(&a) && !t.collides(&b));
    assert!(t.collides_between(&a, &b));
    assert_eq!(t.first_collision(&[a, b]), Some(1));
    // The same jump upright through the window is free.
    let up = roll(90.0);
    assert!(!t.collides_between(&pose(0.3, 0.0, 0.4, up), &pose(0.7, 0.0, 0.4, up)));
    // A turn inside the window from +80 to -80 degrees: both ends fit, the
    // shortest turn passes through flat.
    let c = pose(0.5, 0.0, 0.4, roll(80.0));
    let d = pose(0.5, 0.0, 0.4, roll(-80.0));
    assert!(!t.collides(&c) && !t.collides(&d));
    assert!(t.collides_between(&c, &d));
    // A fast diagonal pass that only clips the window's corner.
    let e = pose(0.3, 0.07, 0.4, up);
    let f = pose(0.7, 0.0, 0.4, up);
    assert!(!t.collides(&e) && !t.collides(&f));
    assert!(t.collides_between(&e, &f));
}

#[test]
fn between_steps_check_never_misses_a_dense_hit() {
    let t = BeamTask::paper();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut caught = 0;
    for _ in 0..300 {
        let mut r = || {
            pose(
                rng.random_range(0.3..0.7),
                rng.random_range(-0.1..0.1),
                rng.random_range(0.25..0.55),
                UnitQuaternion::from_scaled_axis(Vector3::new(
                    rng.random_range(0.8..2.4),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                )),
            )
        };
        let (a, b) = (r(), r());
        let dense = (0..=2000).any(|i| t.collides(&interpolate(&a, &b, i as f64 / 2000.0)));
        if dense {
            assert!(t.collides_between(&a, &b), "missed {a:?} -> {b:?}");
            if !t.collides(&a) && !t.collides(&b) {
                caught += 1;
            }
        }
    }
    // Some hits happen strictly between the two poses.
    assert!(caught > 5, "{caught}");
}

fn trial(seed: u64) -> Trial {
    let task = BeamTask::paper();
    let s = BeamSettings::default();
    let mut rng = proguide::rng::stream(seed, "beam-test", 0);
    s.operator
        .simulate(
            &task.operator_plan(),
            &s.device,
            &task,
            None,
            &s.trial_config(&task),
            &mut rng,
        )
        .unwrap()
}

#[test]
fn operator_is_deterministic_for_a_seed() {
    let a = trial(7);
    let b = trial(7);
    let c = trial(8);
    assert_eq!(a, b);
    assert_ne!(a.poses, c.poses);
    assert_ne!(a.intent.landmarks, c.intent.landmarks);
    // A trial moves the beam from the start towards the end.
    let last = a.poses.last().unwrap();
    assert!((last.position - BeamTask::paper().end.position).norm() < 0.05);
    assert!(a.effort > 0.0 && a.duration > 1.0);
}

#[test]
fn operator_without_errors_follows_its_plan_in_free_space() {
    let task = BeamTask::paper();
    let mut s = BeamSettings::default();
    let p = &mut s.operator.perception;
    p.depth_sd = 0.0;
    p.lateral_sd = 0.0;
    p.orientation_sd = 0.0;
    p.noise_sd = 0.0;
    p.noise_orientation_sd = 0.0;
    s.operator.motor.signal_dependent = 0.0;
    s.operator.motor.floor = 0.0;
    s.operator.motor.rot_floor = 0.0;
    s.operator.motor.tremor = 0.0;
    s.operator.motor.rot_tremor = 0.0;
    let mut rng = proguide::rng::stream(0, "beam-test", 1);
    let plan = task.operator_plan();
    let t = s
        .operator
        .simulate(
            &plan,
            &s.device,
            &FreeSpace,
            None,
            &s.trial_config(&task),
            &mut rng,
        )
        .unwrap();
    assert!(t.completed && !t.collided);
    // With a perfect internal model the device tracks the intended path closely.
    let worst = t
        .times
        .iter()
        .zip(&t.poses)
        .map(|(&time, p)| (p.position - t.intent.pose_at(time).position).norm())
        .fold(0.0, f64::max);
    assert!(worst < 0.005, "tracking error {worst}");
    // The intended key poses are the plan's.
    for (w, i) in plan.waypoints.iter().zip(&t.intent.waypoints) {
        assert!((w.pose.position - i.position).norm() < 1e-12);
    }
    // Without errors the operator passes the window: the beam task is
    // collision-free for this plan.
    let mut rng = proguide::rng::stream(0, "beam-test", 1);
    let t2 = s
        .operator
        .simulate(
            &plan,
            &s.device,
            &task,
            None,
            &s.trial_config(&task),
            &mut rng,
        )
        .unwrap();
    assert!(!t2.collided && t2.completed);
}

struct Fixture {
    task: BeamTask,
    settings: BeamSettings,
    frame: PoseFrame,
    trials_promp: ProMp,
    opt: BeamOptimization,
}

/// The 10 unguided trials, their ProMP and PRO with the paper's settings
/// (computed once for the tests that need it).
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let task = BeamTask::paper();
        let settings = BeamSettings::default();
        let trials = run_trials(&task, &settings, None, 0, "beam-fit-trials", 10).unwrap();
        assert!(
            trials.iter().filter(|t| t.collided).count() >= 5,
            "at least half of the unguided trials collide"
        );
        let (frame, trials_promp) = fit_trials_promp(&trials, &settings).unwrap();
        let opt = optimize_beam(&task, &frame, &trials_promp, &settings, 0).unwrap();
        Fixture {
            task,
            settings,
            frame,
            trials_promp,
            opt,
        }
    })
}

#[test]
fn optimized_promp_passes_the_window() {
    let f = fixture();
    let mean = f.frame.poses(&f.opt.promp.mean_trajectory()).unwrap();
    assert!(
        !f.task.trajectory_collides(&mean),
        "the optimized mean collides"
    );
    // It passes the via points, upright at the window.
    for (k, v) in f.task.via_poses().iter().enumerate() {
        let d = mean
            .iter()
            .map(|p| (p.position - v.position).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(d < 0.01, "via point {k}: {d}");
        let step = (f.opt.phases[k] * (f.opt.promp.steps() - 1) as f64).round() as usize;
        let a = proguide::pose::angle_between(&mean[step].orientation, &v.orientation);
        assert!(a < 0.05, "orientation at via point {k}: {a} rad");
    }
    let (opt_free, _) =
        samples_collision_free(&f.task, &f.frame, &f.opt.promp, 200, 0, "test").unwrap();
    let (trials_free, _) =
        samples_collision_free(&f.task, &f.frame, &f.trials_promp, 200, 0, "test").unwrap();
    assert!(
        opt_free >= 0.95,
        "optimized samples collision-free: {opt_free}"
    );
    assert!(trials_free < opt_free, "{trials_free} vs {opt_free}");
}

#[test]
fn guided_trials_collide_less_on_a_small_study() {
    let f = fixture();
    let guide = Guide::new(&f.opt.promp, Some(f.frame), &f.settings.guide).unwrap();
    let n = 16;
    let un = run_trials(&f.task, &f.settings, None, 3, "beam-study", n).unwrap();
    let gu = run_trials(&f.task, &f.settings, Some(&guide), 3, "beam-study", n).unwrap();
    let mean = f.frame.poses(&f.opt.promp.mean_trajectory()).unwrap();
    let (su, sg) = (summarize(&un, &mean), summarize(&gu, &mean));
    assert!(su.collision_rate >= 0.25, "unguided {}", su.collision_rate);
    assert!(
        sg.collision_rate < su.collision_rate,
        "guided {} vs unguided {}",
        sg.collision_rate,
        su.collision_rate
    );
    assert!(sg.completion_rate >= su.completion_rate - 1.0 / n as f64);
    assert!(sg.extra.mean_distance_m < su.extra.mean_distance_m);
    // The same seed gives the same study.
    let un2 = run_trials(&f.task, &f.settings, None, 3, "beam-study", n).unwrap();
    assert_eq!(un, un2);
}
