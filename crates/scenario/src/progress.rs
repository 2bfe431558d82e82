//! Progress of a run, reported between chunks of at most a thousand steps (never per step, so
//! a report costs nothing measurable). [`LinesProgress`] writes plain lines to standard error;
//! the `dem` binary draws a bar on a terminal through the same trait; a library caller may
//! implement [`Progress`] to feed its own display or log.

use std::time::{Duration, Instant};

/// Receives a run's progress. Every method has a default that does nothing.
pub trait Progress {
    /// The run starts, or resumes, with `done` of `total` steps behind it; `every_s` is the
    /// scenario's `output.progress_every_s`, the wall time between two progress lines (s).
    fn start(&mut self, _total: u64, _done: u64, _every_s: f64) {}
    /// Stage `name` starts (or resumes) after `done` steps of the run.
    fn stage(&mut self, _name: &str, _done: u64) {}
    /// A line for the user: something they should know (not an error); a quiet display drops it.
    fn note(&mut self, _message: &str) {}
    /// A warning (something went wrong but the run goes on, such as a damaged checkpoint
    /// skipped): printed to standard error by default, also by [`Quiet`].
    fn warning(&mut self, message: &str) {
        eprintln!("{message}");
    }
    /// `done` steps of `total` are behind the run, in stage `stage`.
    fn advance(&mut self, _done: u64, _total: u64, _stage: &str) {}
    /// The run ends (completed, stopped or failed).
    fn finish(&mut self) {}
}

/// No progress output.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Progress for Quiet {}

/// Plain lines on standard error: one when a stage starts, one per note, and the step count,
/// rate and time left at most every `output.progress_every_s` of the scenario (wall time).
#[derive(Clone, Debug)]
pub struct LinesProgress {
    every: Duration,
    last: Instant,
    start: Instant,
    /// Steps behind the run when it (re)started: the rate counts only those taken since.
    first: u64,
}

impl Default for LinesProgress {
    fn default() -> Self {
        Self { every: Duration::from_secs(10), last: Instant::now(), start: Instant::now(), first: 0 }
    }
}

impl Progress for LinesProgress {
    fn start(&mut self, _total: u64, done: u64, every_s: f64) {
        // A non-finite or negative interval means only the stage lines and notes.
        self.every =
            if every_s.is_finite() && every_s >= 0.0 { Duration::from_secs_f64(every_s) } else { Duration::MAX };
        self.first = done;
        self.start = Instant::now();
        self.last = self.start;
    }

    fn stage(&mut self, name: &str, done: u64) {
        eprintln!("stage '{name}' starts at step {done}");
    }

    fn note(&mut self, message: &str) {
        eprintln!("{message}");
    }

    fn advance(&mut self, done: u64, total: u64, stage: &str) {
        if self.last.elapsed() < self.every {
            return;
        }
        self.last = Instant::now();
        let elapsed = self.start.elapsed().as_secs_f64();
        let rate = done.saturating_sub(self.first) as f64 / elapsed.max(1e-9);
        let eta = total.saturating_sub(done) as f64 / rate.max(1e-9);
        eprintln!(
            "[{stage}] step {done}/{total} ({:.1}%)  {:.0} steps/s  ETA {:.0} s",
            100.0 * done as f64 / total.max(1) as f64,
            rate,
            eta
        );
    }
}
