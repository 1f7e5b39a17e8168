//! The paper's Fig. 3 from the library: PRO (with and without the relevance
//! threshold) and RWR on a 2-D parameter space where only `w_1` matters,
//! and the full-covariance variants (paper §6). Prints `summary.json` and,
//! per variant, the per-seed variance along the line.
//!
//! `cargo run --release -p proguide-paper --example fig3_variance`
fn main() -> proguide::Result<()> {
    let (summary, runs) = proguide_paper::fig3::run(20)?;
    println!("{}", serde_json::to_string_pretty(&summary).unwrap());
    for line in ["vertical", "rotated"] {
        for v in proguide_paper::fig3::VARIANTS {
            let along: Vec<String> = runs
                .iter()
                .filter(|r| r.line == line && r.variant == v)
                .map(|r| format!("{:.3}", r.var_along_line()))
                .collect();
            eprintln!("{line:8} {v:15} var along line: {}", along.join(" "));
        }
    }
    Ok(())
}
