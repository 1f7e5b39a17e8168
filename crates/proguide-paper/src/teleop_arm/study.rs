//! The whole study: both conditions, the variants and the mapping the guide comes from ([`run`], [`train_mapping`]).

use super::*;

/// The variants of the guided condition, each on the study's trials, all
/// with the guides as they come from their source (no [`detour`]):
/// - `as_inferred`: every guide from `source` as the mapping infers it
///   (the paper's way, [`TeleopSettings::as_inferred`]);
/// - `as_inferred_withhold_0.06`: those guides withheld when their mean
///   passes the cylinder's axis closer than [`WITHHOLD_VARIANT`]
///   ([`TeleopSettings::withhold_below`]);
/// - `reference_guide`: the guide from [`reference_guide`] instead of
///   `source` (what the guide does when the distribution is right for the
///   environment);
/// - `reference_guide_withhold_0.06`: both.
///
/// `unguided` is the study's unguided condition.
pub fn run_variants(
    settings: &TeleopSettings,
    chain: &Chain,
    source: &dyn GuideSource,
    seed: u64,
    unguided: &ConditionSummary,
) -> Result<Vec<TeleopVariant>> {
    let plain = settings.as_inferred();
    let withheld = TeleopSettings {
        withhold_below: Some(WITHHOLD_VARIANT),
        ..plain.clone()
    };
    let inferred = "every guide the mapping's best-scored mode as it infers it, without tracking the operator's mode or the bend (with a single-GP mapping, the paper's way)";
    let withhold = format!(
        "guides whose mean passes the cylinder's axis closer than {WITHHOLD_VARIANT} m are withheld until the next change"
    );
    let reference = format!(
        "the guide from a hand-built distribution instead of the mapping, without the bend: a smooth detour {REFERENCE_CLEARANCE} m from the cylinder's axis on the shorter side of the line from the start, standard deviation {REFERENCE_SD} m per weight"
    );
    let bent = TeleopSettings {
        detour: Some(DetourSettings::default()),
        ..settings.clone()
    };
    let runs: [(&str, String, &TeleopSettings, &dyn GuideSource); 5] = [
        (
            "bend",
            "the study's guide (the operator's mode, conditioned on the tool), bent at run time where its mean ahead of the tool passes within 0.10 m of the cylinder, leaves the table or winds round the target".to_string(),
            &bent,
            source,
        ),
        ("as_inferred", inferred.to_string(), &plain, source),
        (
            "as_inferred_withhold_0.06",
            format!("{inferred}; {withhold}"),
            &withheld,
            source,
        ),
        (
            "reference_guide",
            reference.clone(),
            &plain,
            &reference_guide,
        ),
        (
            "reference_guide_withhold_0.06",
            format!("{reference}; {withhold}"),
            &withheld,
            &reference_guide,
        ),
    ];
    runs.into_iter()
        .map(|(name, description, s, src)| {
            let g = summarize(&run_trials(s, chain, src, seed, s.trials, true)?);
            Ok(TeleopVariant {
                name: name.into(),
                description,
                collision_rate_ratio: ratio(g.collision_rate, unguided.collision_rate),
                guided: g,
            })
        })
        .collect()
}

/// The study: both conditions' trials and the summary.
#[derive(Debug, Clone)]
pub struct TeleopOutput {
    /// Trials without the guide.
    pub unguided: Vec<TeleopTrial>,
    /// Trials with the guide.
    pub guided: Vec<TeleopTrial>,
    /// The summary.
    pub summary: TeleopSummary,
}

/// Run the study: [`TeleopSettings::trials`] trials without and with the
/// guide from `source`, on the built-in iiwa14.
pub fn run(settings: &TeleopSettings, source: &dyn GuideSource, seed: u64) -> Result<TeleopOutput> {
    let t0 = Instant::now();
    let chain = Chain::iiwa14();
    let unguided = run_trials(settings, &chain, source, seed, settings.trials, false)?;
    let guided = run_trials(settings, &chain, source, seed, settings.trials, true)?;
    let u = summarize(&unguided);
    let g = summarize(&guided);
    let lat: Vec<f64> = guided.iter().flat_map(|t| t.reinfer_ms.clone()).collect();
    let changes: usize = guided.iter().map(|t| t.changes.len()).sum();
    let cylinder_moves = guided
        .iter()
        .flat_map(|t| &t.changes)
        .filter(|c| c.moved == Moved::Cylinder)
        .count();
    let skipped_changes = guided
        .iter()
        .flat_map(|t| &t.changes)
        .filter(|c| c.skipped)
        .count();
    let variants = if settings.variants {
        run_variants(settings, &chain, source, seed, &u)?
    } else {
        Vec::new()
    };
    let summary = TeleopSummary {
        trials: settings.trials,
        seed,
        collision_rate_ratio: ratio(g.collision_rate, u.collision_rate),
        unguided: u,
        guided: g,
        reinfer_ms: Latency::of(&lat),
        changes,
        cylinder_moves,
        skipped_changes,
        variants,
        seconds: t0.elapsed().as_secs_f64(),
        settings: settings.clone(),
    };
    Ok(TeleopOutput {
        unguided,
        guided,
        summary,
    })
}

/// A mapping for the guide when no trained arm model is at hand: the one
/// `reproduce arm [--quick]` trains for `seed` (the arm task's initial
/// dataset, 20 demonstrated environments and the prior grid, improved by the
/// refinement loop: one inference per stored environment, or
/// [`proguide::trainer::arm::QUICK_INFERENCES`] with `quick`;
/// [`proguide::trainer::arm::train_mapping`]). Returns the model, the
/// loop's held-out success rate (200 environments), the seconds taken and
/// the loop's inferences; `observer` sees the loop's progress.
pub fn train_mapping(
    seed: u64,
    quick: bool,
    observer: &mut dyn proguide::selfimprove::LoopObserver,
) -> Result<(MappingModel, f64, f64, usize)> {
    use proguide::trainer::arm::{train_mapping, ArmConfig};
    let (model, r) = train_mapping(&ArmConfig::new(seed, quick), observer)?;
    Ok((model, r.gpr_pro.success_rate, r.seconds, r.records.len()))
}
