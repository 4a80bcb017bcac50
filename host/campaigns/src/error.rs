//! The campaigns' typed error: an engine error (a run, or an input it reads), or what only a
//! campaign does (draw a chart, format a table, find the binary its steps run).

use recd_engine::error::HostError;
use std::path::PathBuf;
use thiserror::Error;

/// Everything that can stop a sweep, a test plan or a report.
#[derive(Debug, Error)]
pub enum CampaignError {
    /// A run of the engine, or an input that it reads (a sweep or plan file, a log, a
    /// parameter file), failed or was refused.
    #[error(transparent)]
    Engine(#[from] HostError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A sweep file is malformed, or one of its cases is not a valid `recd sim` run.
    #[error("{path}: line {line}{}: {why}", if key.is_empty() { String::new() } else { format!(", `{key}`") })]
    Sweep {
        /// The sweep file.
        path: PathBuf,
        /// Its line (1-based; 0 when unknown).
        line: usize,
        /// The key at fault (empty when none).
        key: String,
        /// What is wrong.
        why: String,
    },
    /// A test plan is malformed.
    #[error("{path}: line {line}{}: {why}", if key.is_empty() { String::new() } else { format!(", `{key}`") })]
    Plan {
        /// The plan file.
        path: PathBuf,
        /// Its line (1-based).
        line: usize,
        /// The key at fault (empty when none).
        key: String,
        /// What is wrong.
        why: String,
    },
    /// `recd sweep merge` refuses the shards.
    #[error("sweep merge {dir}: {why}")]
    Merge {
        /// The folder of shards.
        dir: PathBuf,
        /// What is missing or foreign.
        why: String,
    },
    /// A run that a figure is made of failed (its case's reason).
    #[error("run failed: {0}")]
    FigureRun(String),
    /// A chart could not be drawn (plotters' reason).
    #[error("run failed: cannot draw a chart: {0}")]
    Chart(String),
    /// A sweep's parameter overrides could not be read or written as TOML.
    #[error("run failed: parameters: {0}")]
    Parameters(String),
    /// A sweep was stopped (SIGINT/SIGTERM) before its cases were done.
    #[error("run failed: sweep interrupted: no table written (a table holds whole cases only)")]
    SweepInterrupted,
    /// A sweep's table could not be formatted as CSV.
    #[error("run failed: cannot format the table: {0}")]
    Table(String),
}

impl CampaignError {
    /// Whether the input was refused (as [`HostError::is_bad_input`]), as against a campaign
    /// that failed.
    pub fn is_bad_input(&self) -> bool {
        match self {
            CampaignError::Engine(e) => e.is_bad_input(),
            CampaignError::Io { .. }
            | CampaignError::Sweep { .. }
            | CampaignError::Plan { .. }
            | CampaignError::Merge { .. } => true,
            CampaignError::FigureRun(_)
            | CampaignError::Chart(_)
            | CampaignError::Parameters(_)
            | CampaignError::SweepInterrupted
            | CampaignError::Table(_) => false,
        }
    }
}
