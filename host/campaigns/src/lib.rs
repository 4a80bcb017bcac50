//! Campaigns over the recd engine: many runs, and what is made of them.
//!
//! [`sweep`] runs a design study's cases in process (threads, shards, a table of summaries),
//! [`test_plan`] runs a plan's steps as `recd` child processes and judges their checks (JUnit
//! and JSON verdicts), [`report`] draws runs, plans and sweeps into one self-contained HTML page.
//! Each takes its typed spec and returns its report as a value ([`recd_engine::render::Report`]).
//!
//! A sweep in process: [`sweep::file::parse`] makes a sweep file's cases (each a checked
//! `recd sim` plan, or a `recd fe` run on a geometry for `case = "fe"`), [`sweep::run_cases`]
//! runs them on threads and returns each case's outcome (its
//! [`recd_engine::summary::SimSummary`] or its FE report, or why it failed), and [`sweep::table::row`] makes
//! a case's row of the table, the cells `recd sweep` writes to `results.csv` under
//! [`sweep::table::header`] ([`sweep::run`] does all of it from a [`recd_engine::spec::SweepSpec`]
//! and writes the file):
//!
//! ```
//! use recd_campaigns::sweep::{self, file, table};
//! use std::path::Path;
//! use std::sync::atomic::AtomicBool;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let text = r#"
//! [fixed]
//! duration = 0.2
//! [axes]
//! damper = ["hydraulic", "passive:1500"]
//! "#;
//! // The path names the file in messages and anchors relative `params` and `cycle` files.
//! let study = file::parse(Path::new("study.toml"), text, sweep::DEFAULT_MAX_CASES)?;
//! let cases: Vec<&file::Case> = study.cases.iter().collect();
//! let stop = AtomicBool::new(false); // set it to stop the cases in flight
//! let outcomes = sweep::run_cases(&cases, 2, &stop, true);
//!
//! let header = table::header(&study);
//! let column = |name: &str| header.iter().position(|h| h == name).expect("a column");
//! for (case, outcome) in cases.iter().zip(&outcomes) {
//!     let result = outcome.as_ref().map_err(String::clone)?;
//!     let summary = result.sim().expect("a sim case's summary");
//!     assert!((summary.sim_time_s - 0.2).abs() < 1e-9);
//!     let row = table::row(&study, case, outcome);
//!     assert_eq!(row.len(), header.len());
//!     assert_eq!(row[column("error")], "");
//!     assert_eq!(row[column("damper")], case.axis_cells[0]);
//!     let rms_mps: f64 = row[column("rms_piston_speed_mps")].parse()?;
//!     assert_eq!(rms_mps, summary.ride.rms_piston_speed_mps);
//! }
//! # Ok(())
//! # }
//! ```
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
