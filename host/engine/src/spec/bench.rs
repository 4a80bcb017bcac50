//! [`BenchSpec`]: a bench run (`recd bench`): the test rig driven through a profile over CAN
//! (RIG_SETPOINT out, RIG_FEEDBACK in) while the firmware controls the damper on its own bus.
//!
//! ```
//! use recd_engine::spec::BenchSpec;
//!
//! let spec: BenchSpec =
//!     toml::from_str("bus = \"vcan0\"\nprofile = \"sine:4.5:15\"\nduration = \"3\"").unwrap();
//! assert_eq!(spec.duration, 3.0);
//! assert_eq!(spec.feedback_timeout_ms, BenchSpec::DEFAULT_FEEDBACK_TIMEOUT_MS);
//! assert!(spec.check().is_ok());
//! // The duration must hold both ramps, and a lockstep rig needs a bus of its own.
//! let short = BenchSpec { duration: 1.0, ..spec.clone() };
//! assert_eq!(short.check().unwrap_err().field, "duration");
//! let shared = BenchSpec { lockstep: true, ..spec };
//! assert_eq!(shared.check().unwrap_err().field, "lockstep");
//! ```

use super::{check, text, SpecError};
use crate::closed_loop::LOCKSTEP_PEER_LOST_MS;
use crate::devices::host_node::Controller;
use crate::devices::rig::{ProfileSpec, RAMP_S};
use firmware::Corner;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;

/// How long a quarter-car tick waits by default for the feedback to the last setpoint before it
/// integrates with an older force (counted in the bench report's `stale_force_ticks`):
/// `hil-wait-ms`. A wait longer than the tick makes ticks late (counted as deadline misses) but
/// keeps the loop at one tick of delay in simulated time.
pub const HIL_FEEDBACK_WAIT: Duration = Duration::from_micros(800);

/// A `recd bench` run: the options of the command line under its flags' names, with the command
/// line's defaults ([`BenchSpec::new`]); `bus` and `profile` have none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct BenchSpec {
    /// The damper's CAN interface (HOST_CONTROL out, FW_STATUS in).
    pub bus: String,
    /// The rig's CAN interface (default: the damper's; lockstep needs one of its own).
    #[serde(default)]
    pub rig_bus: Option<String>,
    /// `sine:AMP_MM:FREQ_HZ`, `triangle:AMP_MM:FREQ_HZ` or `quarter-car[:CLASS[:KMH]]`, its
    /// peaks checked against the rig limits as it is parsed.
    #[serde(deserialize_with = "text::de", serialize_with = "text::ser")]
    pub profile: ProfileSpec,
    /// Parameter file for the quarter car and the road (TOML; any subset of `recd params`).
    #[serde(default)]
    pub params: Option<PathBuf>,
    /// Road seed (quarter-car).
    #[serde(default = "seed", deserialize_with = "text::number")]
    pub seed: u64,
    /// Quarter-car: the longest a tick waits for the feedback to its last setpoint before it
    /// integrates with an older force, ms (0–100).
    #[serde(default = "hil_wait_ms", deserialize_with = "text::number")]
    pub hil_wait_ms: f64,
    /// Duration including the ramps in and out, s (longer than the two ramps).
    #[serde(default = "duration", deserialize_with = "text::number")]
    pub duration: f64,
    /// Controller the firmware is asked for: `comfort`, `harvest`, `blend:W` or `skyhook`.
    #[serde(
        default = "controller",
        deserialize_with = "text::de",
        serialize_with = "text::ser"
    )]
    pub controller: Controller,
    /// Damper corner 0–3.
    #[serde(
        default,
        deserialize_with = "text::corner",
        serialize_with = "text::corner_ser"
    )]
    pub corner: Corner,
    /// The longest the rig may move without RIG_FEEDBACK, ms (positive): the bench commands a
    /// hold on the last 1 ms tick before this.
    #[serde(default = "feedback_timeout_ms", deserialize_with = "text::number")]
    pub feedback_timeout_ms: f64,
    /// Do not ask for SCHED_FIFO (when the rig simulator or firmware share the CPUs).
    #[serde(default)]
    pub no_rt_priority: bool,
    /// Run on the simulation clock with `recd rig-sim` on a rig bus of its own (else paced at
    /// 1 kHz on the wall clock, as a real rig needs).
    #[serde(default)]
    pub lockstep: bool,
    /// With `lockstep`: a rig silent for this long (wall time, ms) is lost (positive).
    #[serde(default = "rig_lost_ms", deserialize_with = "text::number")]
    pub rig_lost_ms: f64,
    /// The MCAP log of the bench frames and the summary.
    #[serde(default)]
    pub log: Option<PathBuf>,
    /// Serve the run live over the Foxglove WebSocket protocol on this address
    /// ([`crate::live`]).
    #[serde(default)]
    pub live: Option<std::net::SocketAddr>,
}

fn seed() -> u64 {
    BenchSpec::DEFAULT_SEED
}

fn hil_wait_ms() -> f64 {
    BenchSpec::DEFAULT_HIL_WAIT_MS
}

fn duration() -> f64 {
    BenchSpec::DEFAULT_DURATION_S
}

fn controller() -> Controller {
    BenchSpec::DEFAULT_CONTROLLER
}

fn feedback_timeout_ms() -> f64 {
    BenchSpec::DEFAULT_FEEDBACK_TIMEOUT_MS
}

fn rig_lost_ms() -> f64 {
    LOCKSTEP_PEER_LOST_MS
}

impl BenchSpec {
    /// Road seed 1, as `recd sim`'s.
    pub const DEFAULT_SEED: u64 = 1;
    /// [`HIL_FEEDBACK_WAIT`] in ms.
    pub const DEFAULT_HIL_WAIT_MS: f64 = HIL_FEEDBACK_WAIT.as_micros() as f64 / 1000.0;
    /// 5 s: the two 0.5 s ramps and 4 s of the profile.
    pub const DEFAULT_DURATION_S: f64 = 5.0;
    /// The comfort controller (track the hydraulic reference curve).
    pub const DEFAULT_CONTROLLER: Controller = Controller::Comfort;
    /// 10 ms without RIG_FEEDBACK and the rig is held.
    pub const DEFAULT_FEEDBACK_TIMEOUT_MS: f64 = 10.0;

    /// A bench on `bus` through `profile` with the command line's defaults.
    pub fn new(bus: impl Into<String>, profile: ProfileSpec) -> Self {
        Self {
            bus: bus.into(),
            rig_bus: None,
            profile,
            params: None,
            seed: Self::DEFAULT_SEED,
            hil_wait_ms: Self::DEFAULT_HIL_WAIT_MS,
            duration: Self::DEFAULT_DURATION_S,
            controller: Self::DEFAULT_CONTROLLER,
            corner: Corner::default(),
            feedback_timeout_ms: Self::DEFAULT_FEEDBACK_TIMEOUT_MS,
            no_rt_priority: false,
            lockstep: false,
            rig_lost_ms: LOCKSTEP_PEER_LOST_MS,
            log: None,
            live: None,
        }
    }

    /// Checks each value as the command line's parsers do, then what they cannot: the duration
    /// against the ramps ([`check_ramps`]) and a lockstep rig's own bus
    /// ([`check_lockstep_rig_bus`]).
    pub fn check(&self) -> Result<(), SpecError> {
        check::wait_0_100_ms(self.hil_wait_ms).map_err(|why| SpecError::new("hil-wait-ms", why))?;
        check::positive_fields(&[
            ("feedback-timeout-ms", self.feedback_timeout_ms),
            ("rig-lost-ms", self.rig_lost_ms),
        ])?;
        check_ramps(self.duration)?;
        check_lockstep_rig_bus(self.lockstep, &self.bus, self.rig_bus.as_deref())
    }
}

/// A bench's duration (`duration`, s) holds the ramp in and the ramp out ([`RAMP_S`] each).
pub fn check_ramps(duration_s: f64) -> Result<(), SpecError> {
    if duration_s.is_finite() && duration_s > 2.0 * RAMP_S {
        Ok(())
    } else {
        Err(SpecError::new(
            "duration",
            format!("{duration_s} s must exceed the two {RAMP_S} s ramps"),
        ))
    }
}

/// A lockstep bench's rig is on a bus of its own (`rig_bus`, not the damper's `bus`): the
/// firmware must see only the clock that the rig relays, not the bench's SIM_CLOCK too.
pub fn check_lockstep_rig_bus(
    lockstep: bool,
    bus: &str,
    rig_bus: Option<&str>,
) -> Result<(), SpecError> {
    if lockstep && rig_bus.is_none_or(|r| r == bus) {
        return Err(SpecError::new(
            "lockstep",
            "the rig needs a bus of its own (--rig-bus): the firmware must see only the rig's relayed clock",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine() -> BenchSpec {
        BenchSpec::new("vcan0", "sine:4.5:15".parse().expect("profile"))
    }

    #[test]
    fn values_out_of_range_name_their_field() {
        for (spec, field) in [
            (
                BenchSpec {
                    hil_wait_ms: 101.0,
                    ..sine()
                },
                "hil-wait-ms",
            ),
            (
                BenchSpec {
                    feedback_timeout_ms: 0.0,
                    ..sine()
                },
                "feedback-timeout-ms",
            ),
            (
                BenchSpec {
                    rig_lost_ms: f64::NAN,
                    ..sine()
                },
                "rig-lost-ms",
            ),
            (
                BenchSpec {
                    duration: 2.0 * RAMP_S,
                    ..sine()
                },
                "duration",
            ),
            (
                BenchSpec {
                    duration: f64::INFINITY,
                    ..sine()
                },
                "duration",
            ),
            (
                BenchSpec {
                    lockstep: true,
                    rig_bus: Some("vcan0".into()),
                    ..sine()
                },
                "lockstep",
            ),
        ] {
            assert_eq!(spec.check().expect_err(field).field, field);
        }
        let own_rig_bus = BenchSpec {
            lockstep: true,
            rig_bus: Some("vcan1".into()),
            ..sine()
        };
        assert!(own_rig_bus.check().is_ok());
        assert!(sine().check().is_ok());
    }

    /// A file names the options as the flags; what it leaves out is the command line's default,
    /// and an unknown or malformed field is refused by name.
    #[test]
    fn a_file_gives_the_flags_and_their_defaults() {
        let spec: BenchSpec = toml::from_str(
            "bus = \"vcan0\"\nrig-bus = \"vcan1\"\nprofile = \"quarter-car:B:80\"\n\
             seed = \"7\"\nhil-wait-ms = 2\nlockstep = true\ncorner = 2\ncontroller = \"blend:0.5\"",
        )
        .expect("parses");
        assert_eq!(
            spec,
            BenchSpec {
                rig_bus: Some("vcan1".into()),
                seed: 7,
                hil_wait_ms: 2.0,
                lockstep: true,
                corner: Corner::new(2).expect("corner"),
                controller: "blend:0.5".parse().expect("controller"),
                ..BenchSpec::new("vcan0", "quarter-car:B:80".parse().expect("profile"))
            }
        );
        assert!(spec.check().is_ok());
        for (text, field) in [
            ("bus = \"vcan0\"\nprofile = \"sine:1:1\"\nramp = 1", "ramp"),
            ("bus = \"vcan0\"\nprofile = \"sine:60:1\"", "profile"),
            (
                "bus = \"vcan0\"\nprofile = \"sine:1:1\"\ncorner = 4",
                "corner",
            ),
            ("profile = \"sine:1:1\"", "bus"),
        ] {
            let e = toml::from_str::<BenchSpec>(text).expect_err(text);
            assert!(e.to_string().contains(field), "{text}: {e}");
        }
        // What a file gives is what it reads back as.
        let again: BenchSpec =
            toml::from_str(&toml::to_string(&spec).expect("serializes")).expect("reads back");
        assert_eq!(again, spec);
    }
}
