//! [`FirmwareSpec`]: the firmware core as a Linux process on a CAN interface, a virtual ECU
//! (`recd firmware`).
//!
//! ```
//! use recd_engine::spec::FirmwareSpec;
//!
//! let spec: FirmwareSpec = toml::from_str("bus = \"vcan0\"\nlockstep = true\nonce = true").unwrap();
//! assert!(spec.check().is_ok());
//! let alone = FirmwareSpec { once: true, ..FirmwareSpec::new("vcan0") };
//! assert_eq!(alone.check().unwrap_err().field, "once");
//! ```

use super::{check, text, SpecError};
use crate::closed_loop::LOCKSTEP_PEER_LOST_MS;
use firmware::Corner;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A `recd firmware` process: the options of the command line under its flags' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct FirmwareSpec {
    /// CAN interface (e.g. vcan0, can0).
    pub bus: String,
    /// Damper corner 0–3.
    #[serde(
        default,
        deserialize_with = "text::corner",
        serialize_with = "text::corner_ser"
    )]
    pub corner: Corner,
    /// Parameter file (the `[rec]`, `[hydraulic]` and `[firmware]` sections are used).
    #[serde(default)]
    pub params: Option<PathBuf>,
    /// Tick on a lockstep host's SIM_CLOCK, for good (else on the stage's samples).
    #[serde(default)]
    pub lockstep: bool,
    /// Real time: tick on the own clock when no sample came for this long, ms.
    #[serde(default = "sample_timeout_ms", deserialize_with = "text::number")]
    pub sample_timeout_ms: f64,
    /// Lockstep: a host silent for this long (wall time, ms) is gone for good.
    #[serde(default = "host_lost_ms", deserialize_with = "text::number")]
    pub host_lost_ms: f64,
    /// Serve one lockstep run, then exit (needs `lockstep`).
    #[serde(default)]
    pub once: bool,
    /// The MCAP log to write.
    #[serde(default)]
    pub log: Option<PathBuf>,
    /// The `candump -l` log to write.
    #[serde(default)]
    pub candump: Option<PathBuf>,
}

fn sample_timeout_ms() -> f64 {
    FirmwareSpec::DEFAULT_SAMPLE_TIMEOUT_MS
}

fn host_lost_ms() -> f64 {
    LOCKSTEP_PEER_LOST_MS
}

impl FirmwareSpec {
    /// Real time: the firmware's own tick after 2 ms without a sample.
    pub const DEFAULT_SAMPLE_TIMEOUT_MS: f64 = 2.0;

    /// A firmware on `bus` with the command line's defaults.
    pub fn new(bus: impl Into<String>) -> Self {
        Self {
            bus: bus.into(),
            corner: Corner::default(),
            params: None,
            lockstep: false,
            sample_timeout_ms: Self::DEFAULT_SAMPLE_TIMEOUT_MS,
            host_lost_ms: LOCKSTEP_PEER_LOST_MS,
            once: false,
            log: None,
            candump: None,
        }
    }

    /// Checks each value as the command line's parsers do, and that `once` comes with
    /// `lockstep`.
    pub fn check(&self) -> Result<(), SpecError> {
        check::positive_fields(&[
            ("sample-timeout-ms", self.sample_timeout_ms),
            ("host-lost-ms", self.host_lost_ms),
        ])?;
        if self.once && !self.lockstep {
            return Err(SpecError::new(
                "once",
                "serves one lockstep run: it needs `lockstep`",
            ));
        }
        Ok(())
    }
}
