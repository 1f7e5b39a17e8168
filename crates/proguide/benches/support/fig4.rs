//! The Fig. 4 window problem the benchmarks time: the objectives and PRO
//! settings of the paper's Fig. 4 study (the same as
//! `proguide_paper::fig4::{objectives, config}`, which the library's
//! benchmarks cannot depend on).

use proguide::objective::{Kind, Objective};
use proguide::optimizer::OptimConfig;
use proguide::relevance::RelevanceConfig;
use proguide::tasks::fig4::{FIG4_CENTER, FIG4_END, FIG4_START};

/// The Fig. 4 objectives: `start`, `via` (window center), `end`.
pub fn objectives() -> Vec<Objective> {
    vec![
        Objective::new(Kind::Start {
            point: FIG4_START.to_vec(),
        }),
        Objective::new(Kind::Via {
            point: FIG4_CENTER.to_vec(),
            dofs: None,
        }),
        Objective::new(Kind::End {
            point: FIG4_END.to_vec(),
        }),
    ]
}

/// PRO settings of Fig. 4: `beta = 100`, 100 samples, 200 relevance
/// samples, at most 200 iterations.
pub fn config() -> OptimConfig {
    OptimConfig {
        beta: 100.0,
        samples: 100,
        relevance: RelevanceConfig {
            samples: 200,
            sigma2: 1e-5,
            z_rel: 0.0,
        },
        max_iterations: 200,
        ..OptimConfig::default()
    }
}
