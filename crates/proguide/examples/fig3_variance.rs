//! The paper's Fig. 3 from the library: PRO (with and without the relevance
//! threshold) and RWR on a 2-D parameter space where only `w_1` matters.
//!
//! `cargo run --release -p proguide --example fig3_variance`
fn main() -> proguide::Result<()> {
    let (summary, _) = proguide::experiments::fig3::run(20)?;
    println!("{}", serde_json::to_string_pretty(&summary).unwrap());
    Ok(())
}
