//! How a command's report is printed: text, or JSON with `--json` ([`Report`], [`render`]),
//! and a run that failed although it has a report ([`output`]). Below every command, so that a
//! report type (the summary) implements [`Report`] without importing a command.

use crate::error::HostError;

/// What a command reports: its JSON form is the `Serialize` of the value (docs/contract.md §5.3 for
/// `sim`), its text form [`Report::to_text`].
pub trait Report: serde::Serialize {
    /// The human-readable form (what stdout gets without `--json`).
    fn to_text(&self) -> String;
}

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
