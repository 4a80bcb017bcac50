//! The `recd` command line (SPEC §5).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// recd: hardware-in-the-loop controller and simulator for a regenerative eddy-current damper.
#[derive(Debug, Parser)]
#[command(name = "recd", version, about, long_about = None)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate the quarter car on an ISO 8608 road or a drive cycle.
    Sim(SimArgs),
    /// Fit the REC damper model to an FE result table.
    Calibrate(CalibrateArgs),
    /// Print the default parameters as TOML.
    Params,
}

/// `recd sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// ISO 8608 road class, A..H.
    #[arg(long, default_value = "C")]
    pub road: String,
    /// Constant vehicle speed, km/h (conflicts with --cycle).
    #[arg(long, conflicts_with = "cycle")]
    pub speed: Option<f64>,
    /// Drive cycle: `nedc` or a CSV file with `time_s,speed_kmh[,road_class]`.
    #[arg(long)]
    pub cycle: Option<String>,
    /// Simulated duration, s (default: 60 s, or one pass of the cycle).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Damper: `hydraulic` or `passive:C` (C in N·s/m). The REC damper (`rec`) runs with the
    /// firmware controller, which is not part of this build yet.
    #[arg(long, default_value = "hydraulic")]
    pub damper: String,
    /// Road seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Parameter file (TOML; any subset of `recd params`).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Print one JSON object (SPEC §5) instead of the text summary.
    #[arg(long)]
    pub json: bool,
}

/// `recd calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// FE result table (CSV): `load_resistance_ohm,damping_ns_per_m[,load_power_w]` or
    /// `velocity_mps,force_n,load_resistance_ohm`.
    pub file: PathBuf,
    /// Write the calibrated `[rec]` parameters here (readable by `recd sim --params`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Frequency of the FE sinusoidal test, Hz.
    #[arg(long, default_value_t = 10.0)]
    pub frequency_hz: f64,
    /// Displacement amplitude of the FE sinusoidal test, mm.
    #[arg(long, default_value_t = 4.5)]
    pub amplitude_mm: f64,
    /// Pole pitch to write with the parameters, mm.
    #[arg(long, default_value_t = 18.0)]
    pub pole_pitch_mm: f64,
}
