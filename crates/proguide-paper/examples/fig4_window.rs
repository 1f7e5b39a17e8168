//! Reproduce the numbers of the paper's Fig. 4 from the library: fit a ProMP to
//! five simulated demonstrations that miss a window, optimize it with PRO, RWR
//! and RWPO, and print the optimized means' distances to start, window and end.
//!
//! `cargo run --release -p proguide-paper --example fig4_window`
fn main() -> proguide::Result<()> {
    let out = proguide_paper::fig4::run(0, 100)?;
    println!("{}", serde_json::to_string_pretty(&out.summary).unwrap());
    Ok(())
}
