//! The beam experiment (paper §5.1) from the library: 10 unguided trials of
//! the simulated operator, PRO on their 6-D ProMP, and the study without and
//! with the guide. Prints the summary as JSON.
//!
//! `cargo run --release -p proguide-paper --example beam_study -- [seed] [study_trials]`
use proguide_paper::beam::{run, BeamSettings};

fn main() -> proguide::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seed = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut settings = BeamSettings {
        variants: false,
        ..BeamSettings::default()
    };
    if let Some(n) = args.get(2).and_then(|s| s.parse().ok()) {
        settings.study_trials = n;
    }
    let out = run(seed, &settings)?;
    println!(
        "{}",
        serde_json::to_string_pretty(&out.summary).expect("the summary serializes")
    );
    Ok(())
}
