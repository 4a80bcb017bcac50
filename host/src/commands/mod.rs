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

use crate::error::HostError;

/// What a command reports: its JSON form is the `Serialize` of the value (docs/contract.md §5.3 for
/// `sim`), its text form [`Report::to_text`].
pub trait Report: serde::Serialize {
    /// The human-readable form (what stdout gets without `--json`).
    fn to_text(&self) -> String;
}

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

/// The report as text or pretty JSON.
pub fn render(report: &impl Report, json: bool) -> String {
    if json {
        // Serialising plain structs of numbers and strings cannot fail; non-finite floats become
        // null.
        serde_json::to_string_pretty(report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
            + "\n"
    } else {
        report.to_text()
    }
}

/// What to print for a finished command: the rendered report, or, when `failure` names why the
/// run failed, an error that carries the report for stdout and the reason for stderr.
pub fn output(
    report: &impl Report,
    json: bool,
    failure: Option<String>,
) -> Result<String, HostError> {
    let stdout = render(report, json);
    match failure {
        None => Ok(stdout),
        Some(message) => Err(HostError::FailedWithReport { stdout, message }),
    }
}
