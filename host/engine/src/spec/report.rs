//! [`ReportSpec`]: one self-contained HTML page of plan verdicts, logged runs and the paper's
//! figures (`recd report`).
//!
//! ```
//! use recd_engine::spec::ReportSpec;
//!
//! let spec: ReportSpec =
//!     toml::from_str("inputs = [\"test-results/paper\", \"run.mcap\"]\nout = \"report.html\"")
//!         .unwrap();
//! assert_eq!(spec.inputs.len(), 2);
//! assert_eq!(toml::from_str::<ReportSpec>("out = \"r.html\"").unwrap(), ReportSpec::new("r.html"));
//! assert!(toml::from_str::<ReportSpec>("out = \"r.html\"\ntitle = \"x\"").is_err());
//! ```

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A `recd report` run: the options of the command line under its flags' names (the positional
/// inputs are `inputs`), with the command line's defaults ([`ReportSpec::new`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ReportSpec {
    /// Plan folders (`recd test --out DIR`: verdicts and logs), MCAP logs, and a sweep folder
    /// (its table gives Figs. 11–12) to show.
    #[serde(default)]
    pub inputs: Vec<PathBuf>,
    /// The page to write; the figures' CSVs and charts go to `<stem>-data/` beside it.
    pub out: PathBuf,
}

impl ReportSpec {
    /// The page `out` with no inputs: the paper's figures alone.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            inputs: Vec::new(),
            out: out.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table names the options as the flags; an unknown, missing or malformed one is refused
    /// by name, and what it gives reads back the same.
    #[test]
    fn a_table_deserializes_under_the_flag_names_and_refuses_others() {
        let spec: ReportSpec =
            toml::from_str("inputs = [\"a\", \"b.mcap\"]\nout = \"r.html\"").expect("parses");
        assert_eq!(
            spec,
            ReportSpec {
                inputs: vec!["a".into(), "b.mcap".into()],
                ..ReportSpec::new("r.html")
            }
        );
        let again: ReportSpec =
            toml::from_str(&toml::to_string(&spec).expect("serializes")).expect("reads back");
        assert_eq!(again, spec);
        for (text, field) in [
            ("out = \"r.html\"\njson = true", "json"),
            ("inputs = [\"a\"]", "out"),
            ("inputs = 3\nout = \"r.html\"", "inputs"),
        ] {
            let e = toml::from_str::<ReportSpec>(text).expect_err(text);
            assert!(e.to_string().contains(field), "{text}: {e}");
        }
    }
}
