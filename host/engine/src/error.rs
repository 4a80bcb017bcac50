//! The host's typed errors and their exit statuses (docs/contract.md §5.5: 1 the run failed, 2 bad
//! input).

use std::path::PathBuf;
use thiserror::Error;

/// Everything that can stop a `recd` command.
#[derive(Debug, Error)]
pub enum HostError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A drive-cycle CSV is malformed.
    #[error("{path}: {source}")]
    Cycle {
        /// The file.
        path: PathBuf,
        /// Why.
        source: models::cycle::CycleError,
    },
    /// An FE table is malformed or cannot be fitted.
    #[error("{path}: {source}")]
    Calibration {
        /// The file.
        path: PathBuf,
        /// Why.
        source: models::calibrate::CalibrationError,
    },
    /// A parameter file is malformed or out of range.
    #[error("{path}: {source}")]
    Params {
        /// The file.
        path: PathBuf,
        /// Why.
        source: models::params::ParamsError,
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
    /// A command-line value is out of range or malformed.
    #[error("invalid value for {option}: {why}")]
    BadValue {
        /// The option, e.g. `--damper`.
        option: &'static str,
        /// What is wrong.
        why: String,
    },
    /// A run spec's field is malformed, out of range or in conflict with another; the command
    /// line says it as `--field`, a sweep file as the key on its line.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The emulated microcontroller could not run the firmware, or it stopped (a panic, a
    /// HardFault, a report of failure).
    #[error("Cortex-M4 emulator: {0}")]
    Emulator(String),
    /// The run itself failed (diverged, bus error).
    #[error("run failed: {0}")]
    RunFailed(String),
}

impl From<recd_log::LogError> for HostError {
    /// A log file that cannot be opened or read, or a malformed candump log, is bad input (exit
    /// 2); a writer that fails during the run fails the run (exit 1).
    fn from(e: recd_log::LogError) -> Self {
        use recd_log::LogError;
        match e {
            LogError::Io { path, source } => HostError::Io { path, source },
            e @ LogError::Candump { .. } => HostError::BadValue {
                option: "LOG",
                why: e.to_string(),
            },
            e @ (LogError::McapWrite { .. } | LogError::Writer(_)) => {
                HostError::RunFailed(e.to_string())
            }
        }
    }
}

impl HostError {
    /// Whether the input was refused (a bad value, file, plan or log: nothing ran, or what ran
    /// stopped on the input), as against a run that failed (the run itself, a failed check, a
    /// held rig, a replay mismatch are reported as [`crate::render::Output::failure`]). The binary makes its exit status of it (docs/contract.md).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, HostError::RunFailed(_) | HostError::Emulator(_))
    }
}

/// A spec whose field is malformed, out of range, or in conflict with another field.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {why}")]
pub struct SpecError {
    /// The field at fault, as the flag is named (`realtime`, `command-wait-ms`; the replay's
    /// `out-log` is the flag `--log`).
    pub field: &'static str,
    /// What is wrong.
    pub why: String,
}

impl SpecError {
    /// A field's error.
    pub fn new(field: &'static str, why: impl Into<String>) -> Self {
        Self {
            field,
            why: why.into(),
        }
    }
}
