//! The training runs of the built-in tasks and of declared tasks, shared by
//! `train` and `reproduce`: the loop with a progress bar, then every file,
//! figure and report a run writes.

use crate::plot::HeldOutDraw;
use anyhow::Result;
use proguide::selfimprove::LoopResult;
use proguide::task::Task;

pub mod arm;
pub mod declared;
pub mod particle;

/// The first `k` held-out environments' inferences for the held-out figure:
/// per mapping of the loop (GPR+PRO, then GPR only) the best mode's ProMP at
/// each held-out environment (exact inference) and `samples` trajectories
/// drawn from it (seeded by `purpose`, the mapping's index and the
/// environment's).
pub fn held_out_draws(
    task: &dyn Task,
    result: &LoopResult,
    k: usize,
    samples: usize,
    purpose: &str,
) -> Result<Vec<Vec<HeldOutDraw>>> {
    let shape = task.shape();
    [&result.mapping, &result.baseline]
        .iter()
        .enumerate()
        .map(|(m, mapping)| {
            result
                .held_out_envs
                .iter()
                .take(k)
                .enumerate()
                .map(|(i, e)| {
                    let promp = proguide::modes::best_promp(task, mapping, &shape, e)?;
                    let samples = if samples > 0 {
                        let mut rng = proguide::rng::stream(0, purpose, (m * 100 + i) as u64);
                        promp.sample_trajectories(samples, &mut rng)?
                    } else {
                        Vec::new()
                    };
                    Ok(HeldOutDraw { promp, samples })
                })
                .collect()
        })
        .collect()
}
