//! The `recd` binary's crate: the command line over the [`recd_engine`] and [`recd_campaigns`]
//! libraries.
//!
//! [`cli`] parses the command line with clap into each run's spec (the only place a command
//! line is parsed: `try_parse_from` is nowhere else), [`run`] dispatches to the library call and
//! returns what to print, and [`exit_code`] chooses the exit status of an error. What it must
//! never do: hold a run's logic (a flag becomes a spec field, and the library does the rest), or
//! panic or print a backtrace on bad input.

pub mod cli;

use cli::{Cli, Command, SweepAction};
use recd_engine::error::HostError;
use recd_engine::{params, runs};

/// Runs a parsed command line; returns what to print on stdout.
pub fn run(cli: Cli) -> Result<String, HostError> {
    let name = cli.command.name();
    let _span = tracing::info_span!("recd", command = name).entered();
    tracing::debug!(args = ?cli.command, "start");
    let result = run_command(cli);
    match &result {
        Ok(_) => tracing::info!("done"),
        Err(e) => tracing::info!(error = %e, exit = exit_code(e), "failed"),
    }
    result
}

fn run_command(cli: Cli) -> Result<String, HostError> {
    match cli.command {
        Command::Sim(args) => runs::sim::command(&args.spec(), args.output.json),
        Command::Calibrate(args) => runs::calibrate::command(&args.spec(), args.output.json),
        Command::Replay(args) => runs::replay::command(&args.spec(), args.output.json),
        Command::Firmware(args) => runs::firmware_process::command(&args.spec(), args.output.json),
        Command::Bench(args) => runs::bench::command(&args.spec(), args.output.json),
        Command::RigSim(args) => runs::rig_sim::command(&args.spec()),
        Command::Sweep(args) => match &args.action {
            Some(SweepAction::Merge(m)) => {
                recd_campaigns::sweep::merge_command(&m.spec(), m.output.json)
            }
            None => recd_campaigns::sweep::command(&args.spec(), args.output.json),
        },
        Command::Test(args) => recd_campaigns::test_plan::command(&args.spec(), args.output.json),
        Command::Report(args) => recd_campaigns::report::command(&args.spec(), args.output.json),
        Command::Params => Ok(params::RunParams::default_document()),
    }
}

/// The exit status of an error (docs/contract.md): 2 for input refused, 1 for a run that
/// failed; 0 is a run that succeeded.
pub fn exit_code(e: &HostError) -> i32 {
    if e.is_bad_input() {
        2
    } else {
        1
    }
}
