//! [`RigSimSpec`]: a simulated rig, REC damper and power stage on a bench's buses
//! (`recd rig-sim`).
//!
//! ```
//! use recd_engine::spec::RigSimSpec;
//!
//! let spec: RigSimSpec = toml::from_str("bus = \"vcan0\"\nrig-bus = \"vcan1\"").unwrap();
//! assert_eq!(spec.rig_bus.as_deref(), Some("vcan1"));
//! assert_eq!(spec, RigSimSpec { rig_bus: Some("vcan1".into()), ..RigSimSpec::new("vcan0") });
//! ```

use super::{check, text, SpecError};
use crate::closed_loop::{LOCKSTEP_COMMAND_WAIT_MS, LOCKSTEP_PEER_LOST_MS};
use firmware::Corner;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A `recd rig-sim` server: the options of the command line under its flags' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RigSimSpec {
    /// The damper's CAN interface (the simulated power stage talks to the firmware there).
    pub bus: String,
    /// The rig's CAN interface (default: the damper's).
    #[serde(default)]
    pub rig_bus: Option<String>,
    /// Damper corner 0–3.
    #[serde(
        default,
        deserialize_with = "text::corner",
        serialize_with = "text::corner_ser"
    )]
    pub corner: Corner,
    /// Parameter file (the `[rec]` section sets the simulated damper).
    #[serde(default)]
    pub params: Option<PathBuf>,
    /// Lockstep: how long the stage waits (wall time) for each tick's LOAD_COMMAND, ms.
    #[serde(default = "command_wait_ms", deserialize_with = "text::number")]
    pub command_wait_ms: f64,
    /// Lockstep: a bench silent for this long (wall time, ms) is gone.
    #[serde(default = "host_lost_ms", deserialize_with = "text::number")]
    pub host_lost_ms: f64,
}

fn command_wait_ms() -> f64 {
    LOCKSTEP_COMMAND_WAIT_MS
}

fn host_lost_ms() -> f64 {
    LOCKSTEP_PEER_LOST_MS
}

impl RigSimSpec {
    /// A rig simulator on `bus` with the command line's defaults.
    pub fn new(bus: impl Into<String>) -> Self {
        Self {
            bus: bus.into(),
            rig_bus: None,
            corner: Corner::default(),
            params: None,
            command_wait_ms: LOCKSTEP_COMMAND_WAIT_MS,
            host_lost_ms: LOCKSTEP_PEER_LOST_MS,
        }
    }

    /// Checks each value as the command line's parsers do.
    pub fn check(&self) -> Result<(), SpecError> {
        check::positive_fields(&[
            ("command-wait-ms", self.command_wait_ms),
            ("host-lost-ms", self.host_lost_ms),
        ])?;
        Ok(())
    }
}
