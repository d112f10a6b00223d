//! A progress bar for long solves: an observer that advances one tick per iteration and shows the cost,
//! the stopping criterion and the gaps (indicatif; drawn on stderr only when it is a terminal).

use gait_optimizer::solvers::IterationInfo;
use gait_optimizer::solvers::observers::Observer;
use indicatif::{ProgressBar, ProgressStyle};

/// Shows the solve's progress against its iteration limit.
pub struct SolveProgress {
    bar: ProgressBar,
}

impl SolveProgress {
    /// A bar of `max_iter` iterations, labelled `label`.
    pub fn new(label: &str, max_iter: usize) -> Self {
        let bar = ProgressBar::new(max_iter as u64);
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} it  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(label.to_string());
        SolveProgress { bar }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for SolveProgress {
    fn on_iteration(&mut self, info: &IterationInfo) -> bool {
        self.bar.set_message(format!(
            "cost {:.6e}  stop {:.2e}  gaps {:.1e}",
            info.cost, info.stop, info.ffeas
        ));
        self.bar.inc(1);
        true
    }
}
