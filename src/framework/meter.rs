//! [`Meter`]: a framework cell's live progress line, the stage it is in (warm-up, generation
//! g of G) and its env steps so far and per second, updated after every iteration of every task.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Counts a framework cell's env steps (training and evaluation) as its tasks take them, and
/// returns the progress line for the caller to send through
/// [`EmoHooks::progress`](super::emo::EmoHooks::progress). Its clock is the run's (the
/// generation records' `wall_s`); its count only feeds the line: the records count their steps
/// on their own, so the meter changes no result.
pub(crate) struct Meter {
    start: Instant,
    steps: AtomicU64,
    stage: Mutex<String>,
}

impl Meter {
    /// A meter at zero steps, its clock started now.
    pub(crate) fn new() -> Meter {
        Meter {
            start: Instant::now(),
            steps: AtomicU64::new(0),
            stage: Mutex::new(String::new()),
        }
    }

    /// Enters the stage `stage` (e.g. "generation 2/6: EP 7 policies, ...") and returns the
    /// line.
    #[must_use = "the progress line, to show"]
    pub(crate) fn stage(&self, stage: String) -> String {
        if let Ok(mut s) = self.stage.lock() {
            *s = stage;
        }
        self.line_at(self.steps.load(Ordering::Relaxed))
    }

    /// Seconds since the meter started (the cell's run).
    pub(crate) fn elapsed_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Adds `steps` env steps and returns the line.
    #[must_use = "the progress line, to show"]
    pub(crate) fn add(&self, steps: u64) -> String {
        let total = self.steps.fetch_add(steps, Ordering::Relaxed) + steps;
        self.line_at(total)
    }

    /// The line at the current stage after `steps` env steps.
    fn line_at(&self, steps: u64) -> String {
        let stage = self.stage.lock().map(|s| s.clone()).unwrap_or_default();
        line(&stage, steps, self.elapsed_s())
    }
}

/// The progress line of a cell at `stage` after `steps` env steps in `seconds`.
fn line(stage: &str, steps: u64, seconds: f64) -> String {
    let rate = steps as f64 / seconds.max(1e-9);
    format!("{stage}; {steps} env steps, {rate:.0} env steps/s")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_gives_the_steps_and_their_rate() {
        assert_eq!(
            line("generation 2/6", 236_740, 4.0),
            "generation 2/6; 236740 env steps, 59185 env steps/s"
        );
    }
}
