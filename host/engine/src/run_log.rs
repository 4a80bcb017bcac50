//! A run's log set up: its MCAP and candump files, its `/run/params` document first, what it
//! does when the writer falls behind, its errors as the engine's. The runs that log (sim,
//! replay, firmware, bench) differ only in the values they give [`RunLog`].

use crate::error::HostError;
use crate::log::{Backpressure, LogSink};
use crate::params::RunParams;
use std::path::PathBuf;

/// A run's log as asked for: its files, its `/run/params` document (the command, the parameters
/// it runs with, its own fields) and what it does when the writer falls behind;
/// [`RunLog::start`] sets it up.
#[derive(Debug)]
pub struct RunLog<'a> {
    /// The MCAP file (`--log`).
    pub mcap: Option<PathBuf>,
    /// The `candump -l` file beside it (`--candump`).
    pub candump: Option<PathBuf>,
    /// The ASAM MDF 4 file (`--mf4`).
    pub mf4: Option<PathBuf>,
    /// The interface the candump lines name.
    pub iface: &'a str,
    /// `/run/params`' `command`.
    pub command: &'static str,
    /// The parameters the run runs with (`/run/params`' `params_toml`: what `replay --verify`
    /// re-runs the firmware with).
    pub params: &'a RunParams,
    /// The command's own fields of `/run/params` (an object).
    pub fields: serde_json::Value,
    /// Wait for the writer (lockstep: a complete log) or drop and count (real time: the loop
    /// never blocks).
    pub backpressure: Backpressure,
    /// The `--live` server the log also feeds (a log without files is then kept for it alone).
    pub live: Option<&'a crate::live::Live>,
}

impl RunLog<'_> {
    /// Opens the files (a bad path is refused now, before the run), starts the writer with the
    /// wall clock now as simulated t = 0 and writes `/run/params` first; `None` when no file is
    /// asked for and no live server fed.
    pub fn start(self) -> Result<Option<LogSink>, HostError> {
        let files = crate::log::LogFiles {
            mcap: self.mcap,
            candump: self.candump,
            mf4: self.mf4,
        };
        let tap = self.live.map(crate::live::Live::tap).transpose()?;
        let mut log = LogSink::start_tapped(
            files,
            tap,
            self.iface,
            std::time::SystemTime::now(),
            self.backpressure,
        )?;
        if let Some(log) = &mut log {
            log.run_params(self.command, &self.params.to_toml(), self.fields);
        }
        Ok(log)
    }
}
