//! `dem run`'s progress: a bar on a terminal (indicatif), plain lines otherwise.

use dem_scenario::progress::{LinesProgress, Progress};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// A bar when standard error is a terminal, [`LinesProgress`] otherwise.
pub enum TerminalProgress {
    /// Standard error is a terminal.
    Bar(ProgressBar),
    /// It is not (a log file, a pipe).
    Lines(LinesProgress),
}

impl TerminalProgress {
    /// The bar or, off a terminal, lines.
    pub fn new() -> Self {
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(0);
            bar.set_style(
                ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} steps  {per_sec}  ETA {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            Self::Bar(bar)
        } else {
            Self::Lines(LinesProgress::default())
        }
    }
}

impl Default for TerminalProgress {
    fn default() -> Self {
        Self::new()
    }
}

impl Progress for TerminalProgress {
    fn start(&mut self, total: u64, done: u64, every_s: f64) {
        match self {
            Self::Bar(bar) => {
                bar.set_length(total);
                bar.set_position(done);
                bar.reset_eta();
            }
            Self::Lines(lines) => lines.start(total, done, every_s),
        }
    }

    fn stage(&mut self, name: &str, done: u64) {
        match self {
            Self::Bar(bar) => bar.set_message(name.to_string()),
            Self::Lines(lines) => lines.stage(name, done),
        }
    }

    fn note(&mut self, message: &str) {
        match self {
            Self::Bar(bar) => bar.println(message),
            Self::Lines(lines) => lines.note(message),
        }
    }

    fn warning(&mut self, message: &str) {
        match self {
            Self::Bar(bar) => bar.println(message),
            Self::Lines(lines) => lines.warning(message),
        }
    }

    fn advance(&mut self, done: u64, total: u64, stage: &str) {
        match self {
            Self::Bar(bar) => bar.set_position(done),
            Self::Lines(lines) => lines.advance(done, total, stage),
        }
    }

    fn finish(&mut self) {
        if let Self::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}
