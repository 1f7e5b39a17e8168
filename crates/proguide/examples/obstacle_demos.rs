//! The demonstration datasets of the obstacle example tasks
//! (`examples/tasks/one_obstacle.json`, `examples/tasks/two_obstacles.json`).
//!
//! Draws `ENVS` environments from a task file's own ranges and makes `DEMOS`
//! simulated human demonstrations in each, from the start past every
//! obstacle (a `clearance` objective, docs/tasks.md "Modes") to the goal,
//! through a waypoint beside each obstacle `clearance + 0.7` from its point,
//! on a side drawn at random per environment
//! ([`DeclaredTask::demonstrations_past_obstacles`]). The demonstrator is
//! [`Demonstrator::particle`] with 40 to 80 samples per demonstration (to
//! keep the files small). Values are written with 3 decimals, one
//! demonstration per line.
//!
//! ```text
//! cargo run -p proguide --example obstacle_demos -- \
//!     examples/tasks/one_obstacle.toml examples/tasks/one_obstacle.json [ENVS DEMOS SEED]
//! ```
//!
//! Defaults: 15 environments, 3 demonstrations, seed 0; the same arguments
//! always write the same file (a test in `crates/proguide/tests/obstacles.rs`
//! regenerates the committed files and compares). It prints how many
//! environments each mode has and how many demonstrations come closer to an
//! obstacle than its clearance.

use proguide::demonstrator::Demonstrator;
use proguide::task::Task;
use proguide::tasks::declared::DeclaredTask;
use std::fmt::Write as _;
use std::path::Path;

/// The demonstrator of the example datasets.
fn demonstrator() -> Demonstrator {
    Demonstrator {
        min_samples: 40,
        max_samples: 80,
        ..Demonstrator::particle()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: obstacle_demos TASK.toml OUT.json [ENVS DEMOS SEED]");
        std::process::exit(2);
    }
    let arg = |i: usize, d: u64| -> u64 {
        args.get(i).map_or(d, |s| {
            s.parse().unwrap_or_else(|_| {
                eprintln!("argument {}: not a number: {s}", i + 1);
                std::process::exit(2)
            })
        })
    };
    let (envs, demos, seed) = (arg(2, 15), arg(3, 3), arg(4, 0));
    let fail = |e: proguide::Error| -> ! {
        eprintln!("error: {e}");
        std::process::exit(1)
    };
    let task = DeclaredTask::read(Path::new(&args[0])).unwrap_or_else(|e| fail(e));
    let set = task
        .demonstrations_past_obstacles(&demonstrator(), envs as usize, demos as usize, 0.7, seed)
        .unwrap_or_else(|e| fail(e));

    let num = |v: f64| format!("{v:.3}");
    let mut out = String::new();
    let names: Vec<String> = task.dof_names.iter().map(|n| format!("{n:?}")).collect();
    writeln!(
        out,
        "{{\"dof_names\": [{}],\n \"environments\": [",
        names.join(", ")
    )
    .unwrap();
    let obstacles = task.obstacles();
    let mut per_mode = vec![0usize; 1 << obstacles.len()];
    let (mut through, mut total) = (0, 0);
    for (i, (env, ds)) in set.iter().enumerate() {
        let e: Vec<String> = env.iter().map(|v| num(*v)).collect();
        writeln!(out, "  {{\"env\": [{}], \"demos\": [", e.join(", ")).unwrap();
        for (j, d) in ds.iter().enumerate() {
            let pts: Vec<String> = d
                .points
                .chunks_exact(2)
                .map(|p| format!("[{},{}]", num(p[0]), num(p[1])))
                .collect();
            let sep = if j + 1 < ds.len() { "," } else { "" };
            writeln!(out, "    [{}]{sep}", pts.join(",")).unwrap();
            total += 1;
            through += usize::from(task.through_obstacle(env, &d.points));
        }
        per_mode[task.mode(env, &ds[0].points).0 as usize] += 1;
        let sep = if i + 1 < set.len() { "," } else { "" };
        writeln!(out, "  ]}}{sep}").unwrap();
    }
    out.push_str("]}\n");
    proguide::io::write_atomic(Path::new(&args[1]), out.as_bytes()).unwrap_or_else(|e| fail(e));
    println!(
        "{}: {envs} environments x {demos} demonstrations (seed {seed})",
        args[1]
    );
    for (m, c) in per_mode.iter().enumerate() {
        let name = proguide::mapping::Mode(m as u32).name(&obstacles);
        println!("  {name:<32} {c} environments (by their first demonstration)");
    }
    println!("  demonstrations closer to an obstacle than its clearance: {through} of {total}");
}
