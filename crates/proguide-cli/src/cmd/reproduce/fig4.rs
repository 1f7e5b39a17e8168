//! `reproduce fig4`: a trajectory through a window (paper Fig. 4).

use crate::common::output::{self, f, g, secs};
use anyhow::Result;
use proguide_paper::fig4::{self as exp, Fig4Output, MethodSummary};
use std::path::Path;

/// Samples drawn from each optimized distribution for the plots and CSV.
pub const PLOT_SAMPLES: usize = 20;

pub fn run(dir: &Path, seed: u64) -> Result<()> {
    output::write_dir(dir, |dir| run_into(dir, seed))
}

fn run_into(dir: &Path, seed: u64) -> Result<()> {
    crate::common::output::note(
        "fig4: PRO, RWR, RWPO and full-covariance PRO on five demonstrations that miss the window ...",
    );
    let out = exp::run(seed, 200)?;
    output::write_json(&dir.join("summary.json"), &out.summary)?;
    write_csvs(dir, &out, seed)?;
    crate::plot::fig4::fig4_plots(dir, &out, PLOT_SAMPLES, seed)?;
    write_report(dir, &out)?;
    let s = &out.summary;
    crate::common::output::note(format!(
        "fig4: PRO errors start {} window {} end {} in {} iterations; relevance {} (median of {})",
        g(s.pro.start_error),
        g(s.pro.window_error),
        g(s.pro.end_error),
        s.pro.iterations,
        secs(s.relevance_seconds_median),
        s.relevance_timing_calls
    ));
    Ok(())
}

fn write_csvs(dir: &Path, out: &Fig4Output, seed: u64) -> Result<()> {
    let demos = proguide::io::DemoSet {
        dof_names: vec!["x".into(), "y".into()],
        demos: out
            .demos
            .iter()
            .map(|d| proguide::Demo::from_points2(d))
            .collect(),
    };
    proguide::io::write_demos_csv(&dir.join("demos.csv"), &demos)?;
    let mut rows = Vec::new();
    let mut push_traj = |method: &str, kind: &str, id: usize, tr: &[f64]| {
        for (t, p) in tr.chunks(2).enumerate() {
            rows.push(vec![
                method.to_string(),
                kind.to_string(),
                id.to_string(),
                t.to_string(),
                f(p[0]),
                f(p[1]),
            ]);
        }
    };
    push_traj("initial", "mean", 0, &out.initial.mean_trajectory());
    for (name, p, _) in &out.results {
        push_traj(name, "mean", 0, &p.mean_trajectory());
        let mut rng = proguide::rng::stream(seed, "fig4-plot-samples", 0);
        for (i, tr) in p
            .sample_trajectories(PLOT_SAMPLES, &mut rng)?
            .iter()
            .enumerate()
        {
            push_traj(name, "sample", i, tr);
        }
    }
    output::write_csv(
        &dir.join("trajectories.csv"),
        &["method", "kind", "id", "t", "x", "y"],
        rows,
    )?;
    let names = ["start", "via", "end"];
    let mut rel_rows = Vec::new();
    for (method, rel) in [("pro", &out.pro_relevance), ("rwpo", &out.rwpo_relevance)] {
        for (k, r) in rel.iter().enumerate() {
            for (i, v) in r.iter().enumerate() {
                rel_rows.push(vec![
                    method.to_string(),
                    names[k].to_string(),
                    ["x", "y"][i / 10].to_string(),
                    (i % 10 + 1).to_string(),
                    f(*v),
                ]);
            }
        }
    }
    output::write_csv(
        &dir.join("relevance.csv"),
        &["method", "objective", "dof", "weight", "relevance"],
        rel_rows,
    )?;
    let mut trace_rows = Vec::new();
    for (name, _, r) in &out.results {
        for row in &r.trace {
            let mut v = vec![name.to_string(), row.iteration.to_string()];
            v.extend(row.objectives.iter().map(|(_, x)| f(*x)));
            v.extend(row.mean_trajectory_objectives.iter().map(|(_, x)| f(*x)));
            trace_rows.push(v);
        }
    }
    output::write_csv(
        &dir.join("trace.csv"),
        &[
            "method",
            "iteration",
            "sampled_start",
            "sampled_via",
            "sampled_end",
            "mean_start",
            "mean_via",
            "mean_end",
        ],
        trace_rows,
    )
}

fn row(name: &str, m: &MethodSummary) -> String {
    format!(
        "| {name} | {} | {} | {} | {} ({}) | {} |\n",
        g(m.start_error),
        g(m.window_error),
        g(m.end_error),
        m.iterations,
        m.stopped.replace('_', " "),
        secs(m.seconds)
    )
}

fn write_report(dir: &Path, out: &Fig4Output) -> Result<()> {
    let s = &out.summary;
    let ok =
        |m: &MethodSummary| m.start_error < 0.01 && m.window_error < 0.01 && m.end_error < 0.01;
    let mut r = String::new();
    r.push_str("# Fig. 4: a trajectory through a window (PRO vs RWR vs RWPO)\n\n");
    r.push_str(
        "Unit square; start `(0.1, 0.1)`, window center `(0.5, 0.5)` in a wall at `x = 0.5` (hole \
`y in [0.45, 0.55]`), end `(0.9, 0.9)`. Five simulated user demonstrations cross the wall 0.08-0.2 away \
from the window center (the simulated demonstrator of `docs/choices.md`). ProMP with `T = 100`, `N = 10` basis functions per DoF; objectives \
`start`, `via(c)`, `end`; `beta = 100`, `S = 100` samples, at most 200 iterations, convergence when \
the sampled values of the last 5 iterations span at most `1e-3`; PRO uses 200 relevance samples.\n\n",
    );
    r.push_str(&format!(
        "Seed {}. Errors are the optimized **mean** trajectory's distances.\n\n",
        s.seed
    ));
    r.push_str("| method | start error | window error | end error | iterations | time |\n|---|---|---|---|---|---|\n");
    r.push_str(&row("PRO", &s.pro));
    r.push_str(&row("RWR (diagonal)", &s.rwr));
    r.push_str(&row("RWPO", &s.rwpo));
    r.push_str(&row(
        "PRO, full covariance (beyond the paper; `pro_full`)",
        &s.pro_full,
    ));
    r.push('\n');
    r.push_str(&format!(
        "All three errors below 0.01: PRO {}, RWR {}, RWPO {}, full-covariance PRO {}.\n\n",
        output::yes_no(ok(&s.pro)),
        output::yes_no(ok(&s.rwr)),
        output::yes_no(ok(&s.rwpo)),
        output::yes_no(ok(&s.pro_full)),
    ));
    r.push_str(
        "Full-covariance PRO (`docs/math.md`, \"Full-covariance PRO\") starts from the same variances as PRO \
and updates, per objective and iteration, only the direction the objective's relevance points at; the \
variance of every other direction is kept. It reaches the three targets more closely, but its sampled \
values rarely settle within `1e-3` over five iterations (only the relevant directions shrink), so it \
usually runs to the iteration limit.\n\n",
    );
    r.push_str(&format!(
        "## Relevance timing\n\n\
| | this run (Rust, release) | paper (Python) |\n|---|---|---|\n\
| PRO, one relevance computation (`via`, 200 samples; median of {} calls) | {} | 0.02 s |\n\
| PRO, relevance of all three objectives (median) | {} | |\n\
| RWPO, learning the relevance (inner RWR, 50 iterations x 200 theta x 50 trajectories, all objectives) | {} | 84.47 s |\n\n\
The paper's two figures come from its Python implementation on its own machine; ours from this run. \
The point of the paper stands in both: PRO's one-shot relevance is orders of magnitude cheaper than \
RWPO's iterative relevance learning (here by a factor of {:.0}).\n\n",
        s.relevance_timing_calls,
        secs(s.relevance_seconds_median),
        secs(s.relevance_seconds_all_median),
        secs(s.rwpo.relevance_seconds.unwrap_or(f64::NAN)),
        s.rwpo.relevance_seconds.unwrap_or(f64::NAN) / s.relevance_seconds_all_median,
    ));
    r.push_str(
        "## Plots\n\n\
![demonstrations and optimized distributions](fig4_trajectories.png)\n\n\
Panel A: the five demonstrations; B-E: 20 samples and the mean of each optimized distribution over the wall.\n\n\
![relevance per weight](fig4_relevance.png)\n\n\
Relevance of each of the 10 weights of x and of y to each objective, for PRO (Pearson correlations at \
the initial mean, as in Fig. 4D) and RWPO (learned sigmoid relevance, Fig. 4C). PRO finds the start \
relevant to the first weights, the end to the last ones and the window to the middle ones without \
any relevance basis functions.\n\n\
![convergence](fig4_convergence.png)\n\n\
Each objective evaluated on the mean trajectory after every iteration.\n\n\
Files: `summary.json`, `demos.csv` (demonstrations, CSV long format), `trajectories.csv` (means and \
samples), `relevance.csv`, `trace.csv`.\n",
    );
    output::write(&dir.join("report.md"), r.as_bytes())
}
