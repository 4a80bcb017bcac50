//! Progress reporting for long runs: a bar on stderr, only on a terminal, only when not in
//! `--json` mode, and only once the run has taken more than a second (docs/contract.md §5.2).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Ticks between two looks at the clock: 2^16 ticks = 65 s simulated at most per update, a few
/// milliseconds of wall time, and nothing in the per-tick path but a mask test.
pub const CHECK_MASK: u64 = (1 << 16) - 1;

/// A progress bar that appears after one second of wall time.
pub struct Progress {
    enabled: bool,
    started: Instant,
    total: u64,
    unit: &'static str,
    bar: Option<ProgressBar>,
}

impl Progress {
    /// `total` units of work (e.g. ticks); `quiet` disables the bar (`--json`).
    pub fn new(total: u64, unit: &'static str, quiet: bool) -> Self {
        Self {
            enabled: !quiet && std::io::stderr().is_terminal(),
            started: Instant::now(),
            total,
            unit,
            bar: None,
        }
    }

    /// Reports `done` units; cheap enough to call every [`CHECK_MASK`] + 1 ticks.
    pub fn update(&mut self, done: u64) {
        if !self.enabled {
            return;
        }
        if self.bar.is_none() && self.started.elapsed() > Duration::from_secs(1) {
            let bar = ProgressBar::new(self.total);
            let template = format!("{{elapsed_precise}} [{{bar:40}}] {{percent:>3}}% {{pos}}/{{len}} {} ({{eta}} left)", self.unit);
            if let Ok(style) = ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("=> "));
            }
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(done);
        }
    }

    /// Removes the bar.
    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}
