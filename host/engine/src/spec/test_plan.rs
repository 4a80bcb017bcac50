//! [`TestSpec`]: a run of a test plan (`recd test`): its steps, each a `recd` run of its own, and
//! their checks, with the results in one folder.
//!
//! ```
//! use recd_engine::spec::TestSpec;
//!
//! let spec: TestSpec = toml::from_str("plan = \"plans/paper.toml\"\nout = \"results\"").unwrap();
//! assert_eq!(spec.out.as_deref(), Some(std::path::Path::new("results")));
//! assert_eq!(toml::from_str::<TestSpec>("plan = \"p.toml\"").unwrap(), TestSpec::new("p.toml"));
//! assert!(toml::from_str::<TestSpec>("plan = \"p.toml\"\njunit = \"j.xml\"").is_err());
//! ```
//!
//! The plan file itself (its steps, services and checks) is read by `recd_campaigns::test_plan`, which
//! runs the spec.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A `recd test` run: the options of the command line under its flags' names (the plan file is
/// `plan`), with the command line's defaults ([`TestSpec::new`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct TestSpec {
    /// The plan (TOML: `[[step]]` tables with `run`, options named as the flags, and `checks`).
    pub plan: PathBuf,
    /// The folder for junit.xml, results.json and the steps' logs (default:
    /// `test-results/<the plan's name>`).
    #[serde(default)]
    pub out: Option<PathBuf>,
}

impl TestSpec {
    /// A run of the plan `plan`, its results in the default folder.
    pub fn new(plan: impl Into<PathBuf>) -> Self {
        Self {
            plan: plan.into(),
            out: None,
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
        let spec: TestSpec = toml::from_str("plan = \"p.toml\"\nout = \"o\"").expect("parses");
        assert_eq!(
            spec,
            TestSpec {
                out: Some("o".into()),
                ..TestSpec::new("p.toml")
            }
        );
        let again: TestSpec =
            toml::from_str(&toml::to_string(&spec).expect("serializes")).expect("reads back");
        assert_eq!(again, spec);
        for (text, field) in [
            ("plan = \"p.toml\"\njson = true", "json"),
            ("out = \"o\"", "plan"),
            ("plan = \"p.toml\"\nout = 3", "out"),
        ] {
            let e = toml::from_str::<TestSpec>(text).expect_err(text);
            assert!(e.to_string().contains(field), "{text}: {e}");
        }
    }
}
