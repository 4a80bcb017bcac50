//! The host side of the REC damper HIL system: the `recd` command.
//!
//! It owns every clock, file, terminal and (later) socket and thread; the physics is in
//! `models` and is called as pure functions of state, inputs and time. What it must never do:
//! panic or print a backtrace on bad input (every error is a [`error::HostError`] with an exit
//! status), or allocate/block inside the per-tick loop.

pub mod bus;
pub mod calibrate_cmd;
pub mod canbus;
pub mod cli;
pub mod closed_loop;
pub mod error;
pub mod firmware_cmd;
pub mod inject;
pub mod params;
pub mod progress;
pub mod sim_cmd;
pub mod stage;
pub mod summary;

use cli::{Cli, Command};
use error::HostError;

/// Runs a parsed command line; returns what to print on stdout.
pub fn run(cli: Cli) -> Result<String, HostError> {
    match cli.command {
        Command::Sim(args) => {
            let summary = sim_cmd::run(&args)?;
            Ok(if args.json {
                json(&summary)
            } else {
                summary.to_text()
            })
        }
        Command::Calibrate(args) => {
            let report = calibrate_cmd::run(&args)?;
            Ok(if args.json {
                json(&report)
            } else {
                calibrate_cmd::to_text(&report)
            })
        }
        Command::Firmware(args) => {
            let summary = firmware_cmd::run(&args)?;
            Ok(if args.json {
                json(&summary)
            } else {
                firmware_cmd::to_text(&summary)
            })
        }
        Command::Params => Ok(format!(
            "# recd default parameters (REC values: calibration of the shipped FE table)\n{}\n",
            params::RunParams::default().to_toml()
        )),
    }
}

fn json<T: serde::Serialize>(value: &T) -> String {
    // Serialising plain structs of numbers and strings cannot fail; non-finite floats become null.
    serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}
