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
use recd_campaigns::error::CampaignError;
use recd_engine::error::HostError;
use recd_engine::render::Output;
use recd_engine::{params, runs};

/// Runs a parsed command line; returns what to print: the report for stdout, and why the run
/// failed when it failed with a report (exit 1, as [`exit_code`] says of a failed run).
pub fn run(cli: Cli) -> Result<Output, Error> {
    let name = cli.command.name();
    let _span = tracing::info_span!("recd", command = name).entered();
    tracing::debug!(args = ?cli.command, "start");
    let result = run_command(cli);
    match &result {
        Ok(Output {
            failure: Some(why), ..
        }) => tracing::info!(failure = %why, exit = 1, "failed"),
        Ok(_) => tracing::info!("done"),
        Err(e) => tracing::info!(error = %e, exit = exit_code(e), "failed"),
    }
    result
}

fn run_command(cli: Cli) -> Result<Output, Error> {
    Ok(match cli.command {
        Command::Sim(args) => runs::sim::command(&args.spec(), args.output.json)?,
        Command::Calibrate(args) => runs::calibrate::command(&args.spec(), args.output.json)?,
        Command::Replay(args) => runs::replay::command(&args.spec(), args.output.json)?,
        Command::Firmware(args) => runs::firmware_process::command(&args.spec(), args.output.json)?,
        Command::Bench(args) => runs::bench::command(&args.spec(), args.output.json)?,
        Command::RigSim(args) => runs::rig_sim::command(&args.spec())?,
        Command::Sweep(args) => match &args.action {
            Some(SweepAction::Merge(m)) => {
                recd_campaigns::sweep::merge_command(&m.spec(), m.output.json)?
            }
            None => recd_campaigns::sweep::command(&args.spec(), args.output.json)?,
        },
        Command::Test(args) => {
            // A plan's steps are processes of this binary.
            let recd = std::env::current_exe().map_err(Error::NoBinary)?;
            recd_campaigns::test_plan::command(&args.spec(), &recd, args.output.json)?
        }
        Command::Report(args) => recd_campaigns::report::command(&args.spec(), args.output.json)?,
        Command::Params => Output::text(params::RunParams::default_document()),
        Command::Fmu(args) => fmu(&args)?,
        Command::Convert(args) => runs::convert::command(&args.spec(), args.output_format.json)?,
        Command::Fe(args) => {
            let report = recd_fe::run::run(&args.spec())?;
            recd_engine::render::output(&report, args.output.json, None)
        }
    })
}

/// `recd fmu`: the FMU around the shared library named, or the one beside this binary.
fn fmu(args: &cli::FmuArgs) -> Result<Output, Error> {
    let library = match &args.library {
        Some(path) => path.clone(),
        None => {
            // Cargo leaves the library beside the binary when it is built on its own
            // (`-p recd-fmu`), and in `deps/` when it is built as the binary's dependency.
            let exe = std::env::current_exe().map_err(Error::NoBinary)?;
            let beside = exe.with_file_name("librecd_fmu.so");
            let in_deps = exe.with_file_name("deps").join("librecd_fmu.so");
            if !beside.exists() && in_deps.exists() {
                in_deps
            } else {
                beside
            }
        }
    };
    let bytes = recd_fmu::package::write_fmu(&args.out, &library, args.fmi)?;
    Ok(Output::text(format!(
        "wrote {} ({bytes} bytes): FMI {} co-simulation, {} for x86_64 Linux\n",
        args.out.display(),
        args.fmi.text(),
        recd_fmu::package::library_entry(args.fmi)
    )))
}

/// What can stop `recd`: an engine error (a run, or an input it reads) or a campaign's.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A run or its input (`sim`, `replay`, `bench`, `firmware`, `rig-sim`, `calibrate`).
    #[error(transparent)]
    Run(#[from] HostError),
    /// A campaign or its input (`sweep`, `test`, `report`).
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    /// `recd fmu`: the FMU could not be written (its library missing, or the output).
    #[error(transparent)]
    Fmu(#[from] recd_fmu::package::PackageError),
    /// `recd fe`: the FE run or its input.
    #[error(transparent)]
    Fe(#[from] recd_fe::FeError),
    /// `recd test`: this binary, which a plan's steps run, could not be found.
    #[error("run failed: cannot find the recd binary: {0}")]
    NoBinary(std::io::Error),
}

impl Error {
    /// Whether the input was refused (exit 2) rather than the run failing (exit 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Run(e) => e.is_bad_input(),
            Error::Campaign(e) => e.is_bad_input(),
            Error::NoBinary(_) => false,
            // A library that is missing or not one, or an output that cannot be written.
            Error::Fmu(_) => true,
            Error::Fe(e) => e.is_bad_input(),
        }
    }

    /// The engine error underneath, if there is one (a campaign's run or input).
    pub fn engine(&self) -> Option<&HostError> {
        match self {
            Error::Run(e) | Error::Campaign(CampaignError::Engine(e)) => Some(e),
            Error::Fe(recd_fe::FeError::Engine(e)) => Some(e),
            Error::Campaign(_) | Error::NoBinary(_) | Error::Fmu(_) | Error::Fe(_) => None,
        }
    }
}

/// The exit status of an error (docs/contract.md): 2 for input refused, 1 for a run that
/// failed (as for an [`Output`] with a failure); 0 is a run that succeeded.
pub fn exit_code(e: &Error) -> i32 {
    if e.is_bad_input() {
        2
    } else {
        1
    }
}
