//! The second person's script of scene changes ([`Script`], module docs item 2).

use super::*;

/// The second person's script (module docs, items 1 and 2).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(default)]
pub struct ScriptSettings {
    /// Fewest changes per trial.
    pub min_changes: usize,
    /// Most changes per trial.
    pub max_changes: usize,
    /// Times of the changes are uniform in this window, s.
    pub window: [f64; 2],
    /// Smallest time between two changes, s.
    pub min_gap: f64,
    /// Probability that a change moves the cylinder (else the target).
    pub cylinder_prob: f64,
    /// Smallest distance of the target from the start, m.
    pub min_reach: f64,
    /// Range of the fraction of the way from the start to the target at
    /// which the cylinder is put.
    pub in_way: [f64; 2],
    /// Standard deviation of the cylinder's offset across that line, m.
    pub lateral_sd: f64,
    /// Candidate positions drawn per change.
    pub candidates: usize,
    /// The cylinder is put at least this far from the tool tip and from
    /// every link capsule (beyond the contact distance), m.
    pub place_clearance: f64,
}

impl Default for ScriptSettings {
    fn default() -> Self {
        ScriptSettings {
            min_changes: 1,
            max_changes: 3,
            window: [0.4, 1.6],
            min_gap: 0.4,
            cylinder_prob: 0.5,
            min_reach: 0.35,
            in_way: [0.3, 0.75],
            lateral_sd: 0.03,
            candidates: 12,
            place_clearance: 0.20,
        }
    }
}

/// What a change moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Moved {
    /// The cylinder.
    Cylinder,
    /// The target.
    Target,
}

/// One scripted change, drawn before the trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    /// When the object is moved, s.
    pub time: f64,
    /// Which object.
    pub moved: Moved,
    /// Where it may go, in order of preference (module docs, item 2).
    pub candidates: Vec<[f64; 2]>,
}

/// A trial's scene and changes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Script {
    /// The scene at the start.
    pub initial: ArmScene,
    /// The changes, in time order.
    pub changes: Vec<Change>,
}

pub(crate) fn on_table(p: [f64; 2]) -> bool {
    (TABLE_X[0]..=TABLE_X[1]).contains(&p[0]) && (TABLE_Y[0]..=TABLE_Y[1]).contains(&p[1])
}

pub(crate) fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

pub(crate) fn uniform_table(rng: &mut Rng) -> [f64; 2] {
    [
        rng.random_range(TABLE_X[0]..TABLE_X[1]),
        rng.random_range(TABLE_Y[0]..TABLE_Y[1]),
    ]
}

/// A cylinder position in the way from the start to `target` (module docs,
/// item 1), or `None` after 200 rejected draws.
pub(crate) fn cylinder_in_way(
    s: &ScriptSettings,
    target: [f64; 2],
    rng: &mut Rng,
) -> Option<[f64; 2]> {
    let d = [target[0] - START[0], target[1] - START[1]];
    let l = d[0].hypot(d[1]);
    let n = [-d[1] / l, d[0] / l];
    for _ in 0..200 {
        let u = rng.random_range(s.in_way[0]..s.in_way[1]);
        let mut z = [0.0];
        proguide::rng::fill_normal(rng, &mut z);
        let off = s.lateral_sd * z[0];
        let p = [
            START[0] + u * d[0] + off * n[0],
            START[1] + u * d[1] + off * n[1],
        ];
        if on_table(p) && dist2(p, START) >= MIN_SEPARATION && dist2(p, target) >= MIN_SEPARATION {
            return Some(p);
        }
    }
    None
}

pub(crate) fn target_far_from_start(s: &ScriptSettings, rng: &mut Rng) -> [f64; 2] {
    loop {
        let g = uniform_table(rng);
        if dist2(g, START) >= s.min_reach {
            return g;
        }
    }
}

/// Draw trial `index`'s script from the stream `(seed, "teleop-script", index)`.
pub fn script(s: &ScriptSettings, seed: u64, index: u64) -> Result<Script> {
    if s.min_changes > s.max_changes
        || !(s.window[0] >= 0.0 && s.window[1] > s.window[0])
        || !(0.0..=1.0).contains(&s.cylinder_prob)
        || s.candidates == 0
        || !(0.0 < s.in_way[0] && s.in_way[0] < s.in_way[1] && s.in_way[1] < 1.0)
    {
        return Err(Error::invalid(
            "script",
            "need min_changes <= max_changes, 0 <= window[0] < window[1], cylinder_prob in [0, 1], \
             candidates >= 1 and 0 < in_way[0] < in_way[1] < 1",
        ));
    }
    let mut rng = proguide::rng::stream(seed, "teleop-script", index);
    let (target, cylinder) = loop {
        let g = target_far_from_start(s, &mut rng);
        if let Some(p) = cylinder_in_way(s, g, &mut rng) {
            break (g, p);
        }
    };
    let initial = ArmScene { cylinder, target };
    let n = rng.random_range(s.min_changes..=s.max_changes);
    let mut times: Vec<f64> = (0..n)
        .map(|_| rng.random_range(s.window[0]..s.window[1]))
        .collect();
    times.sort_by(f64::total_cmp);
    for k in 1..times.len() {
        times[k] = times[k].max(times[k - 1] + s.min_gap);
    }
    // The targets as the script goes (cylinder candidates are in the way of
    // the target of their time, target candidates anywhere far from the start).
    let mut cur_target = target;
    let mut changes = Vec::with_capacity(n);
    for time in times {
        let moved = if rng.random_range(0.0..1.0) < s.cylinder_prob {
            Moved::Cylinder
        } else {
            Moved::Target
        };
        let mut candidates = Vec::with_capacity(s.candidates);
        for _ in 0..s.candidates {
            match moved {
                Moved::Cylinder => {
                    if let Some(p) = cylinder_in_way(s, cur_target, &mut rng) {
                        candidates.push(p);
                    }
                }
                Moved::Target => candidates.push(target_far_from_start(s, &mut rng)),
            }
        }
        if moved == Moved::Target {
            cur_target = candidates[0];
        }
        changes.push(Change {
            time,
            moved,
            candidates,
        });
    }
    Ok(Script { initial, changes })
}
