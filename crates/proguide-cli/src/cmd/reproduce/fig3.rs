//! `reproduce fig3`: preserving irrelevant variance (paper Fig. 3).

use crate::common::output::{self, f, g};
use anyhow::Result;
use proguide_paper::fig3::{self as exp, Fig3Summary, Moments};
use std::path::Path;

const SEEDS: u64 = 20;
const SCATTER_SAMPLES: usize = 300;

pub fn run(dir: &Path) -> Result<()> {
    output::write_dir(dir, run_into)
}

fn run_into(dir: &Path) -> Result<()> {
    crate::common::output::note(format!(
        "fig3: 2 lines x {} variants x {SEEDS} seeds, 50 iterations each ...",
        exp::VARIANTS.len()
    ));
    let t0 = std::time::Instant::now();
    let (summary, runs) = exp::run(SEEDS)?;
    let seconds = t0.elapsed().as_secs_f64();
    output::write_json(&dir.join("summary.json"), &summary)?;
    output::write_csv(
        &dir.join("runs.csv"),
        &[
            "line",
            "variant",
            "seed",
            "mean_w1",
            "mean_w2",
            "var_w1",
            "var_w2",
            "cov_w1w2",
            "var_along_line",
            "line_distance",
        ],
        runs.iter().map(|r| {
            vec![
                r.line.to_string(),
                r.variant.to_string(),
                r.seed.to_string(),
                f(r.mean[0]),
                f(r.mean[1]),
                f(r.var[0]),
                f(r.var[1]),
                f(r.cov_w1w2),
                f(r.var_along_line()),
                f(r.line_distance()),
            ]
        }),
    )?;
    // Samples before and after (seed 0) for the scatter plots.
    let mut rows = Vec::new();
    let mut scatter = Vec::new();
    for (li, line) in ["vertical", "rotated"].iter().enumerate() {
        let init =
            proguide::Gaussian::new(vec![0.0, 0.0], proguide::Covariance::Diag(vec![1.0, 1.0]))?;
        let mut rng = proguide::rng::stream(0, "fig3-scatter", li as u64);
        let before = init.sample(SCATTER_SAMPLES, &mut rng)?;
        for variant in exp::VARIANTS {
            let g_after = exp::run_one(li == 1, variant, 0)?;
            let after = g_after.sample(SCATTER_SAMPLES, &mut rng)?;
            for (when, s) in [("before", &before), ("after", &after)] {
                for p in s.chunks(2) {
                    rows.push(vec![
                        line.to_string(),
                        variant.to_string(),
                        when.to_string(),
                        f(p[0]),
                        f(p[1]),
                    ]);
                }
            }
            scatter.push((*line, variant, before.clone(), after));
        }
    }
    output::write_csv(
        &dir.join("samples.csv"),
        &["line", "variant", "when", "w1", "w2"],
        rows,
    )?;
    crate::plot::fig3::fig3_scatter(&dir.join("fig3_samples.png"), &scatter)?;
    write_report(dir, &summary, seconds)?;
    crate::common::output::note(format!(
        "fig3: vertical line, median var(w2): pro_threshold {} pro_paper {} rwr {}; rotated line, \
         median variance along the line: pro_full {} pro_threshold {} ({:.2} s)",
        g(summary.vertical.pro_threshold.var[1]),
        g(summary.vertical.pro_paper.var[1]),
        g(summary.vertical.rwr.var[1]),
        g(summary.rotated.pro_full.var_along_line),
        g(summary.rotated.pro_threshold.var_along_line),
        seconds
    ));
    Ok(())
}

fn row(name: &str, m: &Moments) -> String {
    format!(
        "| {name} | {} | {} | {} | {} | {} | {} | {} |\n",
        g(m.mean[0]),
        g(m.mean[1]),
        g(m.var[0]),
        g(m.var[1]),
        g(m.cov_w1w2),
        g(m.var_along_line),
        g(m.line_distance)
    )
}

fn write_report(dir: &Path, s: &Fig3Summary, seconds: f64) -> Result<()> {
    let mut r = String::new();
    r.push_str("# Fig. 3: preserving the variance of irrelevant parameters\n\n");
    r.push_str(
        "Parameter space `w in R^2`, initial distribution `N(0, I)`, objective the distance to a line, \
         `beta = 10`, `S = 20` samples per iteration, 100 relevance samples (`sigma_rel^2 = 1e-5`), \
         exactly 50 iterations, seeds 0-19. The table shows the **medians over the 20 seeds** of the final \
         mean and variances (`docs/experiments.md`).\n\n",
    );
    for (title, l) in [
        (
            "Vertical line `w_1 = 2` (objective `|w_1 - 2|`)",
            &s.vertical,
        ),
        (
            "Rotated line `w_1 + w_2 = 2` (objective `|w_1 + w_2 - 2| / sqrt 2`)",
            &s.rotated,
        ),
    ] {
        r.push_str(&format!(
            "## {title}\n\n| method | m1 | m2 | var(w1) | var(w2) | cov(w1, w2) | var along the line | distance of the mean to the line |\n|---|---|---|---|---|---|---|---|\n"
        ));
        r.push_str(&row("PRO, `z_rel = 3` (`pro_threshold`)", &l.pro_threshold));
        r.push_str(&row(
            "PRO, paper's Algorithm 1, `z_rel = 0` (`pro_paper`)",
            &l.pro_paper,
        ));
        r.push_str(&row("RWR, diagonal (`rwr`)", &l.rwr));
        r.push_str(&row(
            "PRO, full covariance, `z_rel = 3` (`pro_full`, beyond the paper)",
            &l.pro_full,
        ));
        r.push_str(&row(
            "PRO, full covariance, `z_rel = 0` (`pro_full_paper`)",
            &l.pro_full_paper,
        ));
        r.push_str(&row("RWR, full covariance (`rwr_full`)", &l.rwr_full));
        r.push('\n');
    }
    r.push_str(&format!(
        "## What the rows show\n\n\
- **`pro_threshold`** keeps the variance of `w_2`, which does not influence the objective: median \
`var(w_2)` = {} after 50 iterations (it starts at 1). With `z_rel = 3`, a correlation counts only \
when `|rho| >= 3 / sqrt(100) = 0.3`, so `w_2`'s chance correlations (about `1/sqrt(S_rel) = 0.1`) give \
it relevance exactly 0 and Eq. 5 copies its variance unchanged. This is the behaviour Fig. 3 of the paper shows.\n\
- **`pro_paper`** is the paper's Algorithm 1 as written: `f(n) = |rho| / max |rho|` with no threshold. \
`w_2`'s chance correlation of about 0.1 becomes a relevance of about 0.1 after normalization, and Eq. 5 \
then shrinks its variance by roughly that fraction every iteration: median `var(w_2)` = {} after 50 \
iterations. The variance the paper promises to preserve is lost slowly, through chance correlations. \
This is why proguide offers `--z-rel`; the default stays at the paper's rule because the \
self-improvement loop relies on it (`docs/choices.md`).\n\
- **`rwr`** updates every parameter with relevance 1, so `w_2`'s variance collapses with the rest: \
median `var(w_2)` = {}.\n\
- **Rotated line:** all three collapse (median `var(w_1)`, `var(w_2)` between {} and {}). A diagonal \
Gaussian cannot represent variance *along* a slanted line, and both weights are relevant. This is the \
limitation the paper states in §6.\n\
- **Full covariance (beyond the paper):** `pro_full` learns the relevance of *directions*: per iteration it \
fits the direction in which the objective changes (least squares in whitened coordinates) and updates the \
variance along it only, keeping every orthogonal direction (`docs/math.md`). On the rotated line the median \
variance along the line stays at {} (`pro_full`) and {} (`pro_full_paper`), with `var(w_1)` = {}, `var(w_2)` = {} \
and `cov(w_1, w_2)` = {}: the variance across the line is gone, the variance along it kept; on the vertical line `var(w_2)` \
stays at {} and {}. Full-covariance RWR has no relevance and collapses both lines (median variance along the \
rotated line {}): a full covariance alone is not enough.\n\n",
        g(s.vertical.pro_threshold.var[1]),
        g(s.vertical.pro_paper.var[1]),
        g(s.vertical.rwr.var[1]),
        g([s.rotated.pro_threshold.var, s.rotated.pro_paper.var, s.rotated.rwr.var].iter().flatten().cloned().fold(f64::INFINITY, f64::min)),
        g([s.rotated.pro_threshold.var, s.rotated.pro_paper.var, s.rotated.rwr.var].iter().flatten().cloned().fold(0.0, f64::max)),
        g(s.rotated.pro_full.var_along_line),
        g(s.rotated.pro_full_paper.var_along_line),
        g(s.rotated.pro_full.var[0]),
        g(s.rotated.pro_full.var[1]),
        g(s.rotated.pro_full.cov_w1w2),
        g(s.vertical.pro_full.var[1]),
        g(s.vertical.pro_full_paper.var[1]),
        g(s.rotated.rwr_full.var_along_line),
    ));
    r.push_str("![samples before and after](fig3_samples.png)\n\n");
    r.push_str(&format!(
        "Files: `summary.json` (medians), `runs.csv` (every seed, with the covariance, the variance along the line \
and the mean's distance to the line), `samples.csv` (the scatter data, seed 0). \
Computed in {seconds:.2} s.\n"
    ));
    output::write(&dir.join("report.md"), r.as_bytes())
}
