//! One trial of the study ([`simulate_trial`], module docs "One trial") and its records.

use super::*;

/// A scene change as it happened in a trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChangeRecord {
    /// When the object was moved, s.
    pub time: f64,
    /// Which object.
    pub moved: Moved,
    /// The scene after the change.
    pub scene: ArmScene,
    /// When the operator noticed it and replanned, s (`None`: the trial ended first).
    pub noticed: Option<f64>,
    /// When the new guide took over, s (guided trials).
    pub guide_swapped: Option<f64>,
    /// Whether no candidate position was free and the change was skipped.
    pub skipped: bool,
}

/// A guide the trial used, for the figures: its mean and standard deviation
/// per step (`T x 2`), and when it took over.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GuideRecord {
    /// When it took over, s.
    pub from: f64,
    /// The scene it was inferred for.
    pub scene: ArmScene,
    /// Mean `(x, y)` per step.
    pub mean: Vec<[f64; 2]>,
    /// Standard deviation `(x, y)` per step.
    pub sd: Vec<[f64; 2]>,
}

/// One recorded sample of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Device position `(x, y)`.
    pub device: [f64; 2],
    /// Tool-tip position of the robot `(x, y, z)`.
    pub tool: [f64; 3],
    /// The operator's intended position `(x, y)` (its plan, without corrections).
    pub intended: [f64; 2],
    /// Signed distance of the arm to the cylinder, m.
    pub clearance: f64,
    /// Guide force `(x, y)`, N (0 unguided).
    pub guide_force: [f64; 2],
}

/// The result of one teleoperated trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeleopTrial {
    /// Trial index.
    pub index: usize,
    /// Whether the guide was on.
    pub guided: bool,
    /// The scene at the start.
    pub initial: ArmScene,
    /// The scene changes.
    pub changes: Vec<ChangeRecord>,
    /// The guides used (guided trials), in order.
    pub guides: Vec<GuideRecord>,
    /// Samples every [`TeleopSettings::record_every`] ticks.
    pub samples: Vec<Sample>,
    /// Whether the arm touched the cylinder.
    pub collided: bool,
    /// When it first did, s.
    pub first_collision: Option<f64>,
    /// Whether that first contact came after a change of the scene.
    pub collision_after_change: bool,
    /// Smallest signed distance of the arm to the cylinder, m.
    pub min_clearance: f64,
    /// Whether the target was reached.
    pub completed: bool,
    /// Completed without a collision.
    pub success: bool,
    /// When the target was reached, s.
    pub completion_time: Option<f64>,
    /// Length of the trial, s.
    pub duration: f64,
    /// Operator effort `integral |F_op| dt`, N s.
    pub effort: f64,
    /// Guide effort `integral |F_guide| dt`, N s.
    pub guide_effort: f64,
    /// Largest distance between the commanded and the robot's tool tip, m.
    pub max_tracking_error: f64,
    /// RMS of that distance, m.
    pub rms_tracking_error: f64,
    /// Largest IK position error of a tick, m.
    pub max_ik_error: f64,
    /// Measured wall-clock latency of each re-inference (GP inference plus
    /// guide rebuild) after a change, ms (guided trials; never used in the
    /// simulation).
    pub reinfer_ms: Vec<f64>,
    /// The operator's misperception of the first scene's cylinder (depth, m).
    pub cylinder_depth_error: f64,
    /// Times the guide moved to another mode within a scene (the operator
    /// went the other way round, [`TeleopSettings::track_modes`]).
    pub mode_switches: usize,
}

pub(crate) fn pose_at(p: [f64; 2]) -> Pose {
    Pose::new([p[0], p[1], TOOL_HEIGHT], UnitQuaternion::identity())
}

pub(crate) fn shifted(p: [f64; 2], e: &LandmarkError) -> [f64; 2] {
    [p[0] + e.shift[0], p[1] + e.shift[1]]
}

/// Whether a guide with the recorded mean `rec` may be used with the
/// cylinder at `cyl` ([`TeleopSettings::withhold_below`]).
pub(crate) fn usable(settings: &TeleopSettings, rec: &GuideRecord, cyl: [f64; 2]) -> bool {
    settings
        .withhold_below
        .is_none_or(|d| rec.mean.iter().all(|&q| dist2(q, cyl) >= d))
}

/// The guide record of a ProMP.
pub(crate) fn guide_record(from: f64, scene: ArmScene, promp: &ProMp) -> GuideRecord {
    let m = promp.mean_trajectory();
    let s = promp.std_trajectory();
    GuideRecord {
        from,
        scene,
        mean: m.chunks(2).map(|r| [r[0], r[1]]).collect(),
        sd: s.chunks(2).map(|r| [r[0], r[1]]).collect(),
    }
}

/// Simulate trial `index` without (`guided = false`) or with the guide
/// (module docs). `chain` is the robot (the built-in iiwa14 in the study).
pub fn simulate_trial(
    settings: &TeleopSettings,
    chain: &Chain,
    source: &dyn GuideSource,
    seed: u64,
    index: usize,
    guided: bool,
) -> Result<TeleopTrial> {
    let i = index as u64;
    let script = script(&settings.script, seed, i)?;
    let mut perc_rng = proguide::rng::stream(seed, "teleop-perception", i);
    let mut replan_rng = proguide::rng::stream(seed, "teleop-replan", i);
    let mut op_rng = proguide::rng::stream(seed, "teleop-operator", i);
    let pc = &settings.operator.perception;
    // Misperceptions: the first cylinder and target, then one per change,
    // and the notice delays, all drawn up front (the same in both conditions).
    let mut cyl_err = pc.landmark_error(settings.cylinder_scale, &mut perc_rng);
    let mut tgt_err = pc.landmark_error(settings.target_scale, &mut perc_rng);
    let cylinder_depth_error = cyl_err.depth;
    let change_errs: Vec<(LandmarkError, f64)> = script
        .changes
        .iter()
        .map(|c| {
            let s = match c.moved {
                Moved::Cylinder => settings.cylinder_scale,
                Moved::Target => settings.target_scale,
            };
            let e = pc.landmark_error(s, &mut perc_rng);
            let mut z = [0.0];
            proguide::rng::fill_normal(&mut perc_rng, &mut z);
            let d = (settings.notice_delay + settings.notice_delay_sd * z[0]).max(0.15);
            (e, d)
        })
        .collect();
    let mut scene = script.initial;
    let clearance = settings.intended_clearance;

    // The guide for the first scene.
    let mut live = LiveGuide {
        guide: None,
        prev: None,
        out: GuideOutput::default(),
        active: false,
    };
    let mut guides = Vec::new();
    let mut tracker: Option<proguide::guide::ModeTracker> = None;
    let mut mode_switches = 0usize;
    // Whether the acting guide's join was clear of the cylinder.
    let mut acting_clear = true;
    let mut acting_margin = f64::INFINITY;
    let keep = |m: f64| settings.withhold_margin.is_none_or(|w| m >= w);
    if guided {
        let alts = source.infer_modes(&scene.env())?;
        let p = match &settings.track_modes {
            Some(sel) => {
                let mut tr =
                    proguide::guide::ModeTracker::new(alts, None, &settings.guide, *sel, [])?;
                // At the start the tool is where every mode begins: the
                // mapping's best-scored mode, unless its mean, joined to
                // the tool and ended on the target, leads into the cylinder
                // and another's does not (the bend, when on, included).
                let (_, p, _, margin) = take_mode(settings, &mut tr, START, &scene, None)?;
                acting_clear = margin >= 0.0;
                acting_margin = margin;
                tracker = Some(tr);
                p
            }
            None => {
                let mut p = alts.into_iter().next().expect("at least one mode").promp;
                if settings.condition_on_tool {
                    // The target is known from the start: the first guide ends on
                    // it, as every guide that takes over later does ([`take_over`]).
                    p = p.condition(1.0, &scene.target, Some(&CONDITION_COV))?;
                }
                if let Some(d) = &settings.detour {
                    p = detour(&p, 0.0, START, scene.cylinder, scene.target, d)?.0;
                }
                p
            }
        };
        let rec = guide_record(0.0, scene, &p);
        live.guide = (usable(settings, &rec, scene.cylinder) && keep(acting_margin))
            .then(|| Guide::new(&p, None, &settings.guide))
            .transpose()?;
        guides.push(rec);
    }
    let side = |live: &LiveGuide, from: [f64; 2], cyl: [f64; 2], tgt: [f64; 2]| -> Option<f64> {
        live.guide
            .as_ref()
            .filter(|_| guided)
            .map(|g| guide_side(g, from, cyl, tgt))
    };
    let pc_cyl = shifted(scene.cylinder, &cyl_err);
    let pc_tgt = shifted(scene.target, &tgt_err);
    let wps = operator_waypoints(
        START,
        pc_cyl,
        pc_tgt,
        clearance,
        side(&live, START, scene.cylinder, scene.target),
    );
    let plan = Plan {
        start: pose_at(START),
        waypoints: wps
            .iter()
            .map(|&p| Waypoint {
                pose: pose_at(p),
                landmark: 0,
            })
            .collect(),
        landmark_scales: vec![0.0],
    };
    let mut session =
        settings
            .operator
            .session(&plan, &settings.device, settings.dt, &mut op_rng)?;
    let mut slave = Slave::new(settings, chain)?;

    let dt = settings.dt;
    let steps = (settings.time_limit / dt).ceil() as usize;
    let mut next_change = 0usize;
    // Pending: (time, change index) of guide swaps and operator notices.
    type Alts = Vec<proguide::guide::ModeCandidate>;
    let mut pending_swap: Vec<(f64, usize, Alts, f64)> = Vec::new();
    let mut pending_notice: Vec<(f64, usize)> = Vec::new();
    let mut changes: Vec<ChangeRecord> = Vec::new();
    let mut reinfer_ms = Vec::new();
    let mut samples = Vec::new();
    let mut collided = false;
    let mut first_collision = None;
    let mut collision_after_change = false;
    let mut min_clearance = f64::INFINITY;
    let mut completion_time = None;
    let mut duration = settings.time_limit;
    let (mut max_track, mut sum_track, mut max_ik) = (0.0f64, 0.0f64, 0.0f64);
    let mut tool_prev = slave.tool();
    let mut cyl_solid = scene.cylinder_solid();
    for k in 0..steps {
        let t = k as f64 * dt;
        // The second person.
        while next_change < script.changes.len() && script.changes[next_change].time <= t {
            let c = &script.changes[next_change];
            let tool = slave.tool();
            let q = slave.ex.q().to_vec();
            let pick = c.candidates.iter().copied().find(|&p| match c.moved {
                Moved::Cylinder => {
                    let cy = ArmScene {
                        cylinder: p,
                        ..scene
                    }
                    .cylinder_solid();
                    dist2(p, scene.target) >= MIN_SEPARATION
                        && dist2(p, [tool.x, tool.y]) >= settings.script.place_clearance
                        && arm_cylinder_distance(chain, &q, ARM_TOOL_LENGTH, &cy)
                            >= settings.script.place_clearance
                }
                Moved::Target => dist2(p, scene.cylinder) >= MIN_SEPARATION,
            });
            let skipped = pick.is_none();
            if let Some(p) = pick {
                match c.moved {
                    Moved::Cylinder => scene.cylinder = p,
                    Moved::Target => scene.target = p,
                }
                cyl_solid = scene.cylinder_solid();
                pending_notice.push((t + change_errs[next_change].1, next_change));
                if guided {
                    let t0 = Instant::now();
                    let alts = source.infer_modes(&scene.env())?;
                    let el = t0.elapsed().as_secs_f64() * 1e3;
                    pending_swap.push((t + settings.reinfer_latency, next_change, alts, el));
                }
            }
            changes.push(ChangeRecord {
                time: t,
                moved: c.moved,
                scene,
                noticed: None,
                guide_swapped: None,
                skipped,
            });
            next_change += 1;
        }
        // The new guide takes over.
        while let Some(pos) = pending_swap.iter().position(|s| s.0 <= t) {
            let (_, ci, alts, el) = pending_swap.remove(pos);
            let sc = changes[ci].scene;
            let t0 = Instant::now();
            let tool = slave.tool();
            let (p, g) = match &settings.track_modes {
                Some(sel) => {
                    let history: Vec<[f64; 3]> = tracker
                        .as_ref()
                        .map(|t| t.history().collect())
                        .unwrap_or_default();
                    let mut tr = proguide::guide::ModeTracker::new(
                        alts,
                        None,
                        &settings.guide,
                        *sel,
                        history,
                    )?;
                    let (_, p, g, margin) =
                        take_mode(settings, &mut tr, [tool.x, tool.y], &sc, None)?;
                    acting_clear = margin >= 0.0;
                    acting_margin = margin;
                    tracker = Some(tr);
                    (p, g)
                }
                None => {
                    let p = alts.into_iter().next().expect("at least one mode").promp;
                    let g = Guide::new(&p, None, &settings.guide)?;
                    swap_in(settings, p, g, [tool.x, tool.y], &sc)?
                }
            };
            reinfer_ms.push(el + t0.elapsed().as_secs_f64() * 1e3);
            let rec = guide_record(t, sc, &p);
            live.guide = (usable(settings, &rec, sc.cylinder) && keep(acting_margin)).then_some(g);
            live.prev = None;
            changes[ci].guide_swapped = Some(t);
            guides.push(rec);
        }
        // The operator notices a change and replans.
        while let Some(pos) = pending_notice.iter().position(|s| s.0 <= t) {
            let (_, ci) = pending_notice.remove(pos);
            let e = change_errs[ci].0;
            match changes[ci].moved {
                Moved::Cylinder => cyl_err = e,
                Moved::Target => tgt_err = e,
            }
            changes[ci].noticed = Some(t);
            let tool = slave.tool();
            let from = [tool.x, tool.y];
            let pc_cyl = shifted(scene.cylinder, &cyl_err);
            let pc_tgt = shifted(scene.target, &tgt_err);
            let wps = operator_waypoints(
                from,
                pc_cyl,
                pc_tgt,
                clearance,
                side(&live, from, scene.cylinder, scene.target),
            );
            let poses: Vec<Pose> = wps.iter().map(|&p| pose_at(p)).collect();
            session.replan(&poses, &mut replan_rng)?;
        }
        // Operator and device, watching the robot's tool.
        let tool = slave.tool();
        let seen = Pose::new([tool.x, tool.y, tool.z], UnitQuaternion::identity());
        let assist: Option<&mut dyn Assist> = if guided { Some(&mut live) } else { None };
        session.step(Some(seen), assist, &mut op_rng)?;
        // The robot follows the device.
        let dev = session.pose().position;
        let (cmd, ik_err) = slave.tick(&dev)?;
        max_ik = max_ik.max(ik_err);
        let tool = slave.tool();
        if let Some(tr) = tracker.as_mut().filter(|_| guided) {
            if let Some(next) = tr.observe(&[tool.x, tool.y, 0.0]) {
                let before = tr.current();
                let (chosen, p, g, margin) =
                    take_mode(settings, tr, [tool.x, tool.y], &scene, Some(next))?;
                let clear = margin >= 0.0;
                // A new mode, or a clear join where the acting guide was
                // not: the new guide acts. Otherwise the acting one stays.
                if chosen != before || (clear && !acting_clear) {
                    let rec = guide_record(t, scene, &p);
                    live.guide =
                        (usable(settings, &rec, scene.cylinder) && keep(margin)).then_some(g);
                    acting_margin = margin;
                    live.prev = None;
                    guides.push(rec);
                    if chosen != before {
                        mode_switches += 1;
                    }
                }
                acting_clear = clear || acting_clear && chosen == before;
                tr.set_acting_clear(acting_clear);
            }
        }
        let track = (tool - cmd).norm();
        max_track = max_track.max(track);
        sum_track += track * track;
        let t_new = (k + 1) as f64 * dt;
        let clear = arm_cylinder_distance(chain, slave.ex.q(), ARM_TOOL_LENGTH, &cyl_solid);
        min_clearance = min_clearance.min(clear);
        if clear < 0.0 && !collided {
            collided = true;
            first_collision = Some(t_new);
            collision_after_change = changes.iter().any(|c| !c.skipped);
        }
        let speed = (tool - tool_prev).norm() / dt;
        tool_prev = tool;
        let reached = (tool.x - scene.target[0]).hypot(tool.y - scene.target[1])
            <= settings.goal_tolerance
            && speed <= settings.goal_speed;
        let last = k + 1 == steps || reached;
        if (k + 1) % settings.record_every == 0 || last || k == 0 {
            let intended = session.intent().pose_at(t_new).position;
            let f = if guided && live.active {
                [live.out.force[0], live.out.force[1]]
            } else {
                [0.0, 0.0]
            };
            samples.push(Sample {
                t: t_new,
                device: [dev.x, dev.y],
                tool: [tool.x, tool.y, tool.z],
                intended: [intended.x, intended.y],
                clearance: clear,
                guide_force: f,
            });
        }
        if reached {
            completion_time = Some(t_new);
            duration = t_new;
            break;
        }
    }
    let ticks = (duration / dt).round().max(1.0);
    let e = session.efforts();
    Ok(TeleopTrial {
        index,
        guided,
        initial: script.initial,
        changes,
        guides,
        samples,
        collided,
        first_collision,
        collision_after_change,
        min_clearance,
        completed: completion_time.is_some(),
        success: completion_time.is_some() && !collided,
        completion_time,
        duration,
        effort: e.effort,
        guide_effort: e.assist_effort,
        max_tracking_error: max_track,
        rms_tracking_error: (sum_track / ticks).sqrt(),
        max_ik_error: max_ik,
        reinfer_ms,
        cylinder_depth_error,
        mode_switches,
    })
}

/// Trials `0..n` of one condition, in parallel (the result does not depend
/// on the number of threads).
pub fn run_trials(
    settings: &TeleopSettings,
    chain: &Chain,
    source: &dyn GuideSource,
    seed: u64,
    n: usize,
    guided: bool,
) -> Result<Vec<TeleopTrial>> {
    (0..n)
        .into_par_iter()
        .map(|i| simulate_trial(settings, chain, source, seed, i, guided))
        .collect()
}
