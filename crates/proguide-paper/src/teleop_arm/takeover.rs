//! A new guide taking over after a change: conditioned on the tool and the target ([`take_over`], [`swap_in`]) and kept on a side of the cylinder ([`take_mode`]).

use super::*;

/// Largest phase at which a re-inferred guide is conditioned on the tool
/// ([`TeleopSettings::condition_on_tool`]). Conditioning closer to the end
/// than about one basis width (10 basis functions) would drag the end of
/// the mean from the target to the tool (both conditions then pull the end
/// half way) and hold the operator short of the target: in the study,
/// without the limit and without conditioning on the target, 5 of 100
/// trials under the reference guide stalled 5–9 cm from it.
pub const CONDITION_MAX_PHASE: f64 = 0.9;

/// Observation covariance of both conditions of a re-inferred guide (row
/// major `2 x 2`, m^2): the mean passes within a fraction of a millimetre.
pub const CONDITION_COV: [f64; 4] = [1e-8, 0.0, 0.0, 1e-8];

/// A re-inferred guide taking over from the tool at `tool` with the target
/// at `target` ([`TeleopSettings::condition_on_tool`]): `p` conditioned on
/// the tool at the phase of `guide` (built from `p`) closest to it, at most
/// [`CONDITION_MAX_PHASE`], and on the target at its end (both with
/// [`CONDITION_COV`]). Returns the conditioned distribution and the phase at
/// which it passes the tool.
pub fn take_over(
    p: &ProMp,
    guide: &Guide,
    tool: [f64; 2],
    target: [f64; 2],
) -> Result<(ProMp, f64)> {
    let z = guide
        .closest_phase(&[tool[0], tool[1], 0.0], None)
        .min(CONDITION_MAX_PHASE);
    let p = p.condition(z, &tool, Some(&CONDITION_COV))?.condition(
        1.0,
        &target,
        Some(&CONDITION_COV),
    )?;
    Ok((p, z))
}

/// The guide that takes over after a change: `p`, inferred for `scene`, and
/// its guide `g`, with the tool at `tool`, conditioned on the tool and the
/// target ([`take_over`], with [`TeleopSettings::condition_on_tool`]) and
/// bent round the cylinder ([`detour`], from the tool, or from the start
/// without the take-over, with [`TeleopSettings::detour`]); the guide is
/// rebuilt when either changed the distribution.
pub fn swap_in(
    settings: &TeleopSettings,
    mut p: ProMp,
    mut g: Guide,
    tool: [f64; 2],
    scene: &ArmScene,
) -> Result<(ProMp, Guide)> {
    let (mut from, mut from_phase) = (START, 0.0);
    let mut rebuild = false;
    if settings.condition_on_tool {
        (p, from_phase) = take_over(&p, &g, tool, scene.target)?;
        from = tool;
        rebuild = true;
    }
    if let Some(d) = &settings.detour {
        let (q, added) = detour(&p, from_phase, from, scene.cylinder, scene.target, d)?;
        p = q;
        rebuild |= added > 0;
    }
    if rebuild {
        g = Guide::new(&p, None, &settings.guide)?;
    }
    Ok((p, g))
}

/// Smallest distance from the cylinder's axis, ahead of the tool, of a
/// mode's conditioned mean for that mode to take over (the arm task's
/// success clearance, m).
pub const MODE_CLEARANCE: f64 = proguide::tasks::arm::MIN_SEPARATION;

/// The join settings of the study's guide in `scene`
/// ([`proguide::guide::ModeTracker::join`]): the end on the target, the
/// cylinder a keep-out at [`MODE_CLEARANCE`] from its axis, conditioned
/// with [`CONDITION_COV`] at most at [`CONDITION_MAX_PHASE`].
pub fn join_settings(scene: &ArmScene) -> proguide::guide::JoinSettings {
    proguide::guide::JoinSettings {
        max_phase: CONDITION_MAX_PHASE,
        var: CONDITION_COV[0],
        end: proguide::guide::JoinEnd::At(scene.target.to_vec()),
        keepouts: vec![proguide::guide::Keepout {
            dofs: [0, 1],
            point: scene.cylinder,
            clearance: MODE_CLEARANCE,
        }],
        ..Default::default()
    }
}

/// The guide of the mode that takes over from the tool at `tool` in
/// `scene` ([`TeleopSettings::track_modes`]): the library's clear-ahead
/// rule ([`proguide::guide::ModeTracker::join`] with [`join_settings`],
/// preferring `prefer`, e.g. the mode the tracker moved to), then, in the
/// bent variant ([`TeleopSettings::detour`]), the [`detour`] from the tool.
/// Returns the mode's index, the distribution, its guide and the join's
/// margin ([`proguide::guide::Joined::margin`]).
pub fn take_mode(
    settings: &TeleopSettings,
    tracker: &mut proguide::guide::ModeTracker,
    tool: [f64; 2],
    scene: &ArmScene,
    prefer: Option<usize>,
) -> Result<(usize, ProMp, Guide, f64)> {
    let j = tracker.join(
        &[tool[0], tool[1], 0.0],
        prefer,
        &join_settings(scene),
        None,
        &settings.guide,
    )?;
    let margin = j.margin;
    let (mut p, mut g) = (j.promp, j.guide);
    if let Some(d) = &settings.detour {
        let (q, added) = detour(&p, j.phase, tool, scene.cylinder, scene.target, d)?;
        if added > 0 {
            g = Guide::new(&q, None, &settings.guide)?;
        }
        p = q;
    }
    Ok((j.mode, p, g, margin))
}
