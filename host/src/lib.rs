//! The host side of the REC damper HIL system: the `recd` command.
//!
//! It owns every clock, file, terminal, socket and thread; the physics is in
//! `models` and is called as pure functions of state, inputs and time. What it must never do:
//! panic or print a backtrace on bad input (every error is a [`error::HostError`] with an exit
//! status), or allocate/block inside the per-tick loop.

pub mod bus;
pub mod cli;
pub mod closed_loop;
pub mod commands;
pub mod devices;
pub mod error;
pub mod files;
/// The run-log format (its own crate, `recd-log`: a contract the simulator, firmware process,
/// bench, replay and outside readers share).
pub use recd_log as log;
pub mod params;
pub mod progress;
pub mod realtime;
pub mod render;
pub mod spec;
pub mod summary;
pub mod toml_file;

use cli::{Cli, Command, SweepAction};
use error::HostError;

/// Runs a parsed command line; returns what to print on stdout.
pub fn run(cli: Cli) -> Result<String, HostError> {
    let name = cli.command.name();
    let _span = tracing::info_span!("recd", command = name).entered();
    tracing::debug!(args = ?cli.command, "start");
    let result = run_command(cli);
    match &result {
        Ok(_) => tracing::info!("done"),
        Err(e) => tracing::info!(error = %e, exit = e.exit_code(), "failed"),
    }
    result
}

fn run_command(cli: Cli) -> Result<String, HostError> {
    match cli.command {
        Command::Sim(args) => commands::sim::command(&args.spec(), args.json),
        Command::Calibrate(args) => commands::calibrate::command(&args.spec(), args.json),
        Command::Replay(args) => commands::replay::command(&args.spec(), args.json),
        Command::Firmware(args) => commands::firmware_process::command(&args.spec(), args.json),
        Command::Bench(args) => commands::bench::command(&args.spec(), args.json),
        Command::RigSim(args) => commands::rig_sim::command(&args.spec()),
        Command::Sweep(args) => match &args.action {
            Some(SweepAction::Merge(m)) => commands::sweep::merge_command(&m.spec(), m.json),
            None => commands::sweep::command(&args.spec(), args.json),
        },
        Command::Test(args) => commands::test_plan::command(&args),
        Command::Report(args) => commands::report::command(&args),
        Command::Params => Ok(params::RunParams::default_document()),
    }
}
