//! Campaigns over the recd engine: many runs, and what is made of them.
//!
//! [`sweep`] runs a design study's cases in process (threads, shards, a table of summaries),
//! [`test_plan`] runs a plan's steps as `recd` child processes and judges their checks (JUnit
//! and JSON verdicts), [`report`] draws runs, plans and sweeps into one self-contained HTML page.
//! Each takes its typed spec and returns its report as a value ([`recd_engine::render::Report`]).
//!
//! What it must never do: depend on a command-line parser (a plan's steps and a sweep's cases
//! deserialize into the engine's specs), choose an exit status, or write outside the output
//! folder a campaign is given. csv and plotters are used only here.

pub mod error;
pub mod report;
pub mod sweep;
pub mod test_plan;
pub mod toml_file;

use recd_engine::render::Report;

/// Reports whose text form is their `Display` (tables and verdict lists written with `write!`).
macro_rules! text_is_display {
    ($($t:ty),* $(,)?) => {
        $(impl Report for $t {
            fn to_text(&self) -> String {
                self.to_string()
            }
        })*
    };
}

text_is_display!(
    sweep::SweepReport,
    sweep::table::MergeReport,
    test_plan::TestReport,
    report::ReportSummary,
);
