//! The self-improvement loop's progress bar.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use proguide::selfimprove::{EnvRecord, LoopObserver};
use std::io::IsTerminal;

/// Progress bar with ETA over the self-improvement loop; hidden with `--quiet`
/// or when stderr is not a terminal.
pub struct LoopProgress {
    bar: ProgressBar,
    solved: usize,
}

impl LoopProgress {
    /// A bar over `total` environments (0 when not known yet: the loop's
    /// own count replaces it from the first environment on), hidden when
    /// `quiet`.
    pub fn new(total: usize, quiet: bool) -> Self {
        let bar = if quiet || !std::io::stderr().is_terminal() {
            ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::hidden())
        } else {
            ProgressBar::new(total as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} envs, {msg} ({elapsed} elapsed, ETA {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix("self-improvement");
        LoopProgress { bar, solved: 0 }
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl LoopObserver for LoopProgress {
    fn on_env(&mut self, rec: &EnvRecord, done: usize, total: usize) {
        self.solved += rec.solved as usize;
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        if done.is_multiple_of(10) || rec.solved {
            self.bar.set_message(format!(
                "{} solved, dataset {}",
                self.solved, rec.dataset_size
            ));
        }
    }
}
