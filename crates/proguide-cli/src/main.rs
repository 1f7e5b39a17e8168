//! `proguide`: the command line of the proguide library (reference: `docs/cli.md`).
//!
//! Every command prints errors as one line on stderr and exits non-zero on bad
//! input; outputs are written atomically.

mod cmd;
mod common;
mod plot;
mod runs;
mod view;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Learn trajectory distributions from demonstrations, optimize them with PRO,
/// and reproduce the experiments of Ewerton et al. 2019.
#[derive(Parser, Debug)]
#[command(name = "proguide", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fit a ProMP to demonstrations (CSV long format, JSON dataset or NPY).
    Fit(cmd::fit::FitArgs),
    /// Draw trajectories from a ProMP (CSV long format).
    Sample(cmd::sample::SampleArgs),
    /// Condition a ProMP on a via point.
    Condition(cmd::condition::ConditionArgs),
    /// Compute PRO's relevance of every weight to every objective (Algorithm 1).
    Relevance(cmd::relevance::RelevanceArgs),
    /// Optimize a ProMP for a task with PRO, RWR or RWPO.
    Optimize(cmd::optimize::OptimizeArgs),
    /// Learn an environment-to-ProMP mapping with the self-improvement loop (GP + PRO).
    Train(cmd::train::TrainArgs),
    /// Infer the ProMP of an environment from a mapping model.
    Query(cmd::query::QueryArgs),
    /// Virtual guide for assisted teleoperation: eval, serve (UDP), bench.
    Guide(cmd::guide::GuideArgs),
    /// Draw any file the command line writes (ProMP, samples, optimize result, relevance, model, modes, plan).
    Plot(cmd::plot::PlotArgs),
    /// Plan a joint trajectory for the arm task from a mapping model (CSV: t, q, qd, qdd).
    Plan(cmd::plan::PlanArgs),
    /// Reproduce the paper's experiments into an output folder.
    Reproduce(cmd::reproduce::ReproduceArgs),
    /// Robot models (URDF chains): info, FK, Jacobian, RNEA, mass matrix, IK; JSON on stdout.
    Robot(cmd::robot::RobotArgs),
    /// The browser workbench: adapt, demonstrate, train and teleoperate on a local web page.
    Serve(cmd::serve::ServeArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version go to stdout as clap formats them; usage errors
            // become one line on stderr like every other error.
            if !e.use_stderr() {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            eprintln!(
                "error: {} (see `proguide --help`)",
                usage_error_line(&e.render().to_string())
            );
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Fit(a) => cmd::fit::fit(a),
        Command::Sample(a) => cmd::sample::sample(a),
        Command::Condition(a) => cmd::condition::condition(a),
        Command::Relevance(a) => cmd::relevance::relevance(a),
        Command::Optimize(a) => cmd::optimize::optimize(a),
        Command::Train(a) => cmd::train::train(a),
        Command::Query(a) => cmd::query::query(a),
        Command::Guide(a) => cmd::guide::run(a),
        Command::Plot(a) => cmd::plot::plot(a),
        Command::Plan(a) => cmd::plan::plan(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Robot(a) => cmd::robot::run(a),
        Command::Serve(a) => cmd::serve::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// One line for an error and its causes: each cause is appended once, and
/// one whose text the line already contains (the library's errors include
/// their I/O cause) is not repeated.
fn error_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string().replace('\n', " ");
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// A clap usage error as one line: the message with what it lists (e.g. the
/// missing flags), without the usage block.
fn usage_error_line(rendered: &str) -> String {
    let mut parts: Vec<String> = Vec::new();
    for l in rendered.lines() {
        let t = l.trim();
        if t.starts_with("Usage:") || t.starts_with("For more information") {
            break;
        }
        if t.is_empty() {
            continue;
        }
        parts.push(t.strip_prefix("error: ").unwrap_or(t).to_string());
    }
    if parts.is_empty() {
        return "invalid arguments".into();
    }
    let mut line = parts[0].clone();
    for p in &parts[1..] {
        if line.ends_with(':') {
            line.push(' ');
        } else {
            line.push_str("; ");
        }
        line.push_str(p);
    }
    line
}

/// Default output folder of `reproduce`.
pub fn default_out_dir() -> PathBuf {
    PathBuf::from("results")
}
