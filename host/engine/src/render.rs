//! How a command's report is printed: text, or JSON with `--json` ([`Report`], [`render`]),
//! and a run that failed although it has a report ([`output`], [`Output`]). Below every command, so that a
//! report type (the summary) implements [`Report`] without importing a command.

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

/// A finished command's output: what goes on stdout, and why the run failed, when it failed
/// although it has a report (a replay mismatch, a held rig, a failed check or case). Both are
/// values: the binary prints the report, then the reason on stderr, and chooses the exit status.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// The rendered report.
    pub stdout: String,
    /// Why the run failed, if it did.
    pub failure: Option<String>,
}

impl Output {
    /// Output that is only text (a document, no report type), for a run that succeeded.
    pub fn text(stdout: impl Into<String>) -> Self {
        Self {
            stdout: stdout.into(),
            failure: None,
        }
    }
}

/// The output of a finished command: its report rendered as text or JSON, and `failure`, why
/// the run failed (if it did).
pub fn output(report: &impl Report, json: bool, failure: Option<String>) -> Output {
    Output {
        stdout: render(report, json),
        failure,
    }
}
