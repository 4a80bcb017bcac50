//! `recd convert`'s arguments.

use super::JsonArg;
use clap::Args;
use std::path::PathBuf;

/// `recd convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The log read: candump `-l` text, Vector ASC (`.asc`) or BLF, MF4 bus logging, or a recd
    /// MCAP log (`.mcap`).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// The file written: `.log` (candump `-l`), `.asc` (Vector ASC), `.mf4` (ASAM MDF 4.10) or
    /// `.mcap` (a vehicle log's frames on `/can/bus`); replaced atomically.
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
    /// The interface name on candump lines written.
    #[arg(long, default_value = "can0")]
    pub iface: String,
    /// `--json`.
    #[command(flatten)]
    pub output_format: JsonArg,
}

impl ConvertArgs {
    /// The conversion these arguments ask for.
    pub fn spec(&self) -> recd_engine::spec::ConvertSpec {
        recd_engine::spec::ConvertSpec {
            input: self.input.clone(),
            output: self.output.clone(),
            iface: self.iface.clone(),
        }
    }
}
