//! `proguide`: the command line of the proguide library (reference: `docs/cli.md`).
//!
//! Every command prints errors as one line on stderr and exits non-zero on bad
//! input; outputs are written atomically.

mod commands;
mod declared;
mod guide;
mod output;
mod particle;
mod plot;
mod reproduce;
mod robot;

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
    Fit(commands::FitArgs),
    /// Draw trajectories from a ProMP (CSV long format).
    Sample(commands::SampleArgs),
    /// Condition a ProMP on a via point.
    Condition(commands::ConditionArgs),
    /// Compute PRO's relevance of every weight to every objective (Algorithm 1).
    Relevance(commands::RelevanceArgs),
    /// Optimize a ProMP for a task with PRO, RWR or RWPO.
    Optimize(commands::OptimizeArgs),
    /// Learn an environment-to-ProMP mapping with the self-improvement loop (GP + PRO).
    Train(particle::TrainArgs),
    /// Infer the ProMP of an environment from a mapping model.
    Query(particle::QueryArgs),
    /// Virtual guide for assisted teleoperation: eval, serve (UDP), bench.
    Guide(guide::GuideArgs),
    /// Reproduce the paper's experiments into an output folder.
    Reproduce(reproduce::ReproduceArgs),
    /// Robot models (URDF chains): info, FK, Jacobian, RNEA, mass matrix, IK; JSON on stdout.
    Robot(robot::RobotArgs),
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
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("invalid arguments");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            eprintln!("error: {first} (see `proguide --help`)");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Fit(a) => commands::fit(a),
        Command::Sample(a) => commands::sample(a),
        Command::Condition(a) => commands::condition(a),
        Command::Relevance(a) => commands::relevance(a),
        Command::Optimize(a) => commands::optimize(a),
        Command::Train(a) => particle::train(a),
        Command::Query(a) => particle::query(a),
        Command::Guide(a) => guide::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Robot(a) => robot::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::FAILURE
        }
    }
}

/// Default output folder of `reproduce`.
pub fn default_out_dir() -> PathBuf {
    PathBuf::from("results")
}
