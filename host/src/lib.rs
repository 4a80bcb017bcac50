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
pub mod log;
pub mod params;
pub mod progress;
pub mod replay_cmd;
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
        Command::Replay(args) => {
            let summary = replay_cmd::run(&args)?;
            let out = if args.json {
                json(&summary)
            } else {
                replay_cmd::to_text(&summary)
            };
            if summary.mismatches > 0 {
                return Err(HostError::ReplayMismatch {
                    stdout: out,
                    message: format!(
                        "replay --verify: {} of {} frames differ from the log (first at t = {:.3} s, id {})",
                        summary.mismatches,
                        summary.frames_compared,
                        summary.first_mismatches.first().map_or(0.0, |m| m.t_s),
                        summary.first_mismatches.first().map_or("-", |m| m.id.as_str())
                    ),
                });
            }
            Ok(out)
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
