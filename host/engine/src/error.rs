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
    /// A vehicle log, its DBC or the signal asked of them cannot be used.
    #[error(transparent)]
    VehicleLog(#[from] recd_vehicle::LogError),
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
    /// A CAN interface failed during the run (it went down, its queue stayed full, a read or
    /// write failed).
    #[error("run failed: CAN interface `{iface}`{failure}")]
    Bus {
        /// The interface.
        iface: String,
        /// What failed.
        failure: BusFailure,
    },
    /// A frame has no CAN form (an identifier or length the bus cannot carry).
    #[error("run failed: frame {id:03X} cannot be sent")]
    Unsendable {
        /// Its identifier.
        id: u16,
    },
    /// What a run needs from the operating system could not be had (a signal handler, the async
    /// runtime, a thread), or a thread of the run panicked.
    #[error("run failed: {what}{}", source.as_ref().map_or_else(String::new, |e| format!(": {e}")))]
    Runtime {
        /// What could not be had, or which thread panicked.
        what: &'static str,
        /// The system's reason, when it gave one.
        source: Option<std::io::Error>,
    },
    /// The simulation's state went non-finite.
    #[error("run failed: the simulation diverged (non-finite state); check the parameters")]
    Diverged,
    /// The run's log could not be written.
    #[error("run failed: {0}")]
    LogWrite(recd_log::LogError),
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
            e @ (LogError::McapWrite { .. } | LogError::Writer(_)) => HostError::LogWrite(e),
        }
    }
}

impl HostError {
    /// Whether the input was refused (a bad value, file, plan or log: nothing ran, or what ran
    /// stopped on the input), as against a run that failed (the run itself, a failed check, a
    /// held rig, a replay mismatch are reported as [`crate::render::Output::failure`]). The binary makes its exit status of it (docs/contract.md).
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            HostError::Bus { .. }
                | HostError::Unsendable { .. }
                | HostError::Runtime { .. }
                | HostError::Diverged
                | HostError::LogWrite(_)
                | HostError::Emulator(_)
        )
    }
}

/// What failed on a CAN interface ([`HostError::Bus`]); its `Display` follows the interface's
/// name.
#[derive(Debug, Error)]
pub enum BusFailure {
    /// A read, write or setting failed.
    #[error(": {0}")]
    Io(std::io::Error),
    /// Waiting for a frame failed.
    #[error(": poll: {0}")]
    Poll(std::io::Error),
    /// The transmit queue stayed full past the retries.
    #[error(": transmit queue full")]
    QueueFull,
    /// The interface went down.
    #[error(" went down")]
    Down,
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
