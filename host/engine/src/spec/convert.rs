//! `recd convert`: a CAN log in one format written in another.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A conversion: the input log (candump, ASC, BLF, or a `recd` MCAP log) and the output file
/// (`.log` candump or `.asc`, by its name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ConvertSpec {
    /// The log read.
    pub input: PathBuf,
    /// The file written (replaced atomically).
    pub output: PathBuf,
    /// The interface name of candump lines written (default `can0`).
    pub iface: String,
}
