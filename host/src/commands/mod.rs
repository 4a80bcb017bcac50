//! The `recd` subcommands, one module each: parsed arguments in, one [`Report`] out.
//!
//! Each command module has `command(&Args) -> Result<String, HostError>`: it runs, then hands
//! its report to [`output`], which prints it as the command line asked (text, or JSON with
//! `--json`) and turns a run that failed but has a report (a replay mismatch, a bench that held
//! the rig) into [`HostError::FailedWithReport`]: the report on stdout, one line on stderr,
//! exit 1.

pub mod bench;
pub mod calibrate;
pub mod firmware_process;
pub mod replay;
pub mod report;
pub mod rig_sim;
pub mod sim;
pub mod sweep;
pub mod test_plan;

pub use crate::render::{output, render, Report};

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
