//! [`SimSpec`]: a simulation of the quarter car (`recd sim`), and [`SimPlan`], the spec checked
//! and resolved (parameters and drive cycle loaded) into everything the run needs before its
//! first tick.
//!
//! ```
//! use recd_engine::spec::SimSpec;
//!
//! // `recd sim --road B --speed 80 --duration 0.2 --damper hydraulic` as a value…
//! let spec = SimSpec {
//!     road: models::RoadClass::B,
//!     speed: Some(80.0),
//!     duration: Some(0.2),
//!     damper: "hydraulic".parse().unwrap(),
//!     ..SimSpec::default()
//! };
//! // …and as a file's table, under the flags' names.
//! let same: SimSpec = toml::from_str(
//!     "road = \"B\"\nspeed = 80\nduration = 0.2\ndamper = \"hydraulic\"",
//! )
//! .unwrap();
//! assert_eq!(spec, same);
//! let summary = recd_engine::runs::sim::run(spec.plan().unwrap(), &Default::default()).unwrap();
//! assert!((summary.sim_time_s - 0.2).abs() < 1e-9);
//! ```

use super::{check, text, SpecError};
use crate::closed_loop::{BusChoice, LOCKSTEP_COMMAND_WAIT_MS};
use crate::devices::host_node::Controller;
use crate::devices::inject::Injection;
use crate::error::HostError;
use crate::params::RunParams;
use firmware::Corner;
use models::cycle::DriveCycle;
use models::{DamperModel, Params, RoadClass, SimConfig, SpeedProfile};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A `recd sim` run: the options of the command line, each under its flag's name (kebab-case in
/// a file), with the command line's defaults ([`SimSpec::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct SimSpec {
    /// ISO 8608 road class, A..H.
    #[serde(deserialize_with = "road_de", serialize_with = "text::ser")]
    pub road: RoadClass,
    /// Constant vehicle speed, km/h, 0–300 (default 35; not with `cycle`).
    #[serde(deserialize_with = "text::opt_number")]
    pub speed: Option<f64>,
    /// Drive cycle: a built-in one (`nedc`, `wltc`, …), a CSV file with
    /// `time_s,speed_kmh[,road_class]`, or a vehicle log (candump `.log`, `.asc`, `.blf`, `.mf4`) with
    /// `dbc` and `speed-signal`.
    pub cycle: Option<String>,
    /// The vehicle's DBC, for a vehicle log as the cycle.
    pub dbc: Option<PathBuf>,
    /// The vehicle-speed signal of a vehicle log, `MESSAGE.SIGNAL` of the DBC.
    pub speed_signal: Option<String>,
    /// The longest gap between speed samples of a vehicle log, s (default 1).
    #[serde(deserialize_with = "text::opt_number")]
    pub max_gap: Option<f64>,
    /// A road-class signal of the vehicle log (ISO 8608 index, 0 = A … 7 = H), `MESSAGE.SIGNAL`.
    pub road_class_signal: Option<String>,
    /// A measured body-acceleration signal of the vehicle log (m/s² or g), `MESSAGE.SIGNAL`,
    /// compared with the simulated one in the summary (`measured_body_accel`).
    pub body_accel_signal: Option<String>,
    /// Simulated duration, s (default: 60 s, or one pass of the cycle).
    #[serde(deserialize_with = "text::opt_number")]
    pub duration: Option<f64>,
    /// `rec`, `hydraulic` or `passive:C` (C in N·s/m).
    #[serde(deserialize_with = "text::de", serialize_with = "text::ser")]
    pub damper: DamperChoice,
    /// Controller of the REC damper: `comfort`, `harvest`, `blend:W` or `skyhook`.
    #[serde(deserialize_with = "text::de", serialize_with = "text::ser")]
    pub controller: Controller,
    /// Damper corner 0–3 (offsets the CAN identifiers).
    #[serde(deserialize_with = "text::corner", serialize_with = "text::corner_ser")]
    pub corner: Corner,
    /// `loopback` (in-process) or a SocketCAN interface such as `vcan0`.
    #[serde(deserialize_with = "text::de", serialize_with = "text::ser")]
    pub bus: BusArg,
    /// With a SocketCAN bus: the firmware in this process or a `recd firmware` on the bus.
    #[serde(deserialize_with = "text::de", serialize_with = "text::ser")]
    pub firmware: FirmwareSide,
    /// With a SocketCAN bus, lockstep: the wait for each tick's LOAD_COMMAND, ms (positive).
    #[serde(deserialize_with = "text::number")]
    pub command_wait_ms: f64,
    /// Pace the loop at the tick rate on the wall clock.
    pub realtime: bool,
    /// With `realtime`: do not ask for SCHED_FIFO.
    pub no_rt_priority: bool,
    /// Faults to inject, `KIND@SECONDS` each.
    #[serde(deserialize_with = "text::de_vec", serialize_with = "text::ser_vec")]
    pub inject: Vec<Injection>,
    /// Road seed.
    #[serde(deserialize_with = "text::number")]
    pub seed: u64,
    /// Parameter file (TOML; any subset of `recd params`).
    pub params: Option<PathBuf>,
    /// Log the run to this MCAP file.
    pub log: Option<PathBuf>,
    /// Log the CAN frames to this `candump -l` file.
    pub candump: Option<PathBuf>,
    /// Log the frames (CAN bus logging) and the plant's signals to this ASAM MDF 4 file.
    pub mf4: Option<PathBuf>,
    /// Serve the run live over the Foxglove WebSocket protocol on this address
    /// ([`crate::live`]).
    pub live: Option<std::net::SocketAddr>,
}

impl Default for SimSpec {
    /// The command line's defaults: road C at 35 km/h for 60 s, the REC damper under the
    /// comfort controller on corner 0, the loopback bus, seed 1, no logs.
    fn default() -> Self {
        Self {
            road: RoadClass::C,
            speed: None,
            cycle: None,
            dbc: None,
            speed_signal: None,
            max_gap: None,
            road_class_signal: None,
            body_accel_signal: None,
            duration: None,
            damper: DamperChoice::Rec,
            controller: Controller::Comfort,
            corner: Corner::default(),
            bus: BusArg::Loopback,
            firmware: FirmwareSide::Internal,
            command_wait_ms: LOCKSTEP_COMMAND_WAIT_MS,
            realtime: false,
            no_rt_priority: false,
            inject: Vec::new(),
            seed: 1,
            params: None,
            log: None,
            candump: None,
            mf4: None,
            live: None,
        }
    }
}

fn road_de<'de, D: serde::Deserializer<'de>>(d: D) -> Result<RoadClass, D::Error> {
    let s = String::deserialize(d)?;
    RoadClass::parse(&s)
        .ok_or_else(|| serde::de::Error::custom(format!("`{s}` is not an ISO 8608 class A..H")))
}

/// `damper`: which damper the quarter car carries; [`DamperChoice::model`] gives it the run's
/// parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DamperChoice {
    /// The REC damper under the firmware.
    Rec,
    /// The paper's hydraulic reference damper.
    Hydraulic,
    /// A linear damper.
    Passive {
        /// Damping, N·s/m (positive).
        damping_ns_per_m: f64,
    },
}

impl core::str::FromStr for DamperChoice {
    type Err = String;

    /// Parses `rec`, `hydraulic` or `passive:C` (C in N·s/m, positive).
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "hydraulic" => Ok(Self::Hydraulic),
            "rec" => Ok(Self::Rec),
            _ => {
                let c = text.strip_prefix("passive:").ok_or_else(|| {
                    format!("`{text}`: expected `rec`, `hydraulic` or `passive:C` (C in N·s/m)")
                })?;
                let c: f64 = c
                    .parse()
                    .map_err(|_| format!("`{c}` in `{text}` is not a number (N·s/m)"))?;
                if !(c.is_finite() && c > 0.0) {
                    return Err(format!("damping {c} N·s/m must be positive"));
                }
                Ok(Self::Passive {
                    damping_ns_per_m: c,
                })
            }
        }
    }
}

impl core::fmt::Display for DamperChoice {
    /// The spelling of the command line (and of the summary's `damper`).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Rec => f.write_str("rec"),
            Self::Hydraulic => f.write_str("hydraulic"),
            Self::Passive { damping_ns_per_m } => write!(f, "passive:{damping_ns_per_m}"),
        }
    }
}

impl DamperChoice {
    /// The damper model with the run's parameters.
    pub fn model(self, params: &Params) -> DamperModel {
        match self {
            Self::Rec => DamperModel::Rec(params.rec),
            Self::Hydraulic => DamperModel::Hydraulic(params.hydraulic),
            Self::Passive { damping_ns_per_m } => DamperModel::Linear { damping_ns_per_m },
        }
    }
}

/// `bus`: the in-process loopback bus or a SocketCAN interface.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusArg {
    /// `loopback`.
    Loopback,
    /// An interface name such as `vcan0` or `can0`.
    Can(String),
}

impl core::str::FromStr for BusArg {
    type Err = String;

    /// `loopback`, or an interface name as Linux allows it (1–15 bytes, no `/`, no white space).
    fn from_str(text: &str) -> Result<Self, String> {
        if text == "loopback" {
            return Ok(Self::Loopback);
        }
        if text.is_empty()
            || text.len() > 15
            || text.contains(['/', ':'])
            || text.chars().any(char::is_whitespace)
        {
            return Err(format!(
                "`{text}` is neither `loopback` nor a CAN interface name (1–15 characters, no `/`, `:` or spaces)"
            ));
        }
        Ok(Self::Can(text.to_string()))
    }
}

impl core::fmt::Display for BusArg {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Loopback => f.write_str("loopback"),
            Self::Can(iface) => f.write_str(iface),
        }
    }
}

/// `firmware`: where the firmware of a SocketCAN run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FirmwareSide {
    /// In this process.
    Internal,
    /// A `recd firmware` process on the bus.
    External,
}

impl core::str::FromStr for FirmwareSide {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "internal" => Ok(Self::Internal),
            "external" => Ok(Self::External),
            _ => Err(format!("`{text}`: expected `internal` or `external`")),
        }
    }
}

impl core::fmt::Display for FirmwareSide {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Internal => "internal",
            Self::External => "external",
        })
    }
}

/// A vehicle log as the drive cycle: the DBC and the speed signal to decode it with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleSignal<'a> {
    /// The vehicle's DBC.
    pub dbc: &'a Path,
    /// `MESSAGE.SIGNAL`.
    pub speed_signal: &'a str,
    /// The longest gap between samples, s.
    pub max_gap_s: f64,
    /// A road-class signal, `MESSAGE.SIGNAL`.
    pub road_class_signal: Option<&'a str>,
    /// A measured body-acceleration signal, `MESSAGE.SIGNAL`.
    pub body_accel_signal: Option<&'a str>,
}

/// Reads a drive cycle: a built-in one (`nedc`, `wltc`, … : [`models::cycle::BUILT_IN`]), a
/// vehicle log decoded with `vehicle` (`recd_vehicle::cycle`), or a CSV file (read through
/// [`crate::files::read_text`]).
pub fn load_cycle(text: &str, vehicle: Option<VehicleSignal<'_>>) -> Result<DriveCycle, HostError> {
    load_cycle_measured(text, vehicle).map(|(cycle, _)| cycle)
}

/// [`load_cycle`], and the measured body acceleration of a vehicle log if `vehicle` names it.
pub fn load_cycle_measured(
    text: &str,
    vehicle: Option<VehicleSignal<'_>>,
) -> Result<(DriveCycle, Option<recd_vehicle::cycle::Measured>), HostError> {
    if let Some(c) = DriveCycle::built_in(text) {
        if vehicle.is_some() {
            return Err(SpecError::new(
                "dbc",
                format!("`{text}` is a built-in cycle, not a vehicle log"),
            )
            .into());
        }
        return Ok((c, None));
    }
    let path = PathBuf::from(text);
    if let Some(v) = vehicle {
        let logged = recd_vehicle::cycle::read_cycle(&recd_vehicle::cycle::CycleSource {
            log: &path,
            dbc: v.dbc,
            speed_signal: v.speed_signal,
            max_gap_s: v.max_gap_s,
            road_class_signal: v.road_class_signal,
            body_accel_signal: v.body_accel_signal,
        })?;
        return Ok((logged.cycle, logged.body_accel));
    }
    if is_vehicle_log(&path) {
        return Err(SpecError::new(
            "cycle",
            format!(
                "`{text}` is a vehicle log: name its DBC and speed signal (--dbc FILE --speed-signal MESSAGE.SIGNAL)"
            ),
        )
        .into());
    }
    let body = crate::files::read_text(&path)?;
    let name = path
        .file_name()
        .map_or_else(|| text.to_string(), |n| n.to_string_lossy().into_owned());
    DriveCycle::from_csv(&name, &body)
        .map(|c| (c, None))
        .map_err(|source| HostError::Cycle { path, source })
}

/// Whether `path` is a vehicle log by its name (`.log`, `.asc`, `.blf`) rather than a CSV.
fn is_vehicle_log(path: &Path) -> bool {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    matches!(ext.as_deref(), Some("log" | "asc" | "blf" | "mf4"))
}

/// A [`SimSpec`] checked and resolved: everything the run needs before its first tick. Nothing
/// reads the spec after it (`recd sweep` builds one per case up front, so a bad case stops the
/// sweep before any runs, and runs the plan it built).
#[derive(Debug, Clone)]
pub struct SimPlan {
    /// The simulation.
    pub config: SimConfig,
    /// The damper's name in the summary.
    pub damper_name: String,
    /// The drive cycle's name in the summary.
    pub cycle_name: Option<String>,
    /// Physics, firmware and stage parameters.
    pub run_params: RunParams,
    /// The damper corner.
    pub corner: Corner,
    /// Whether the damper is the REC damper under the firmware (a closed loop).
    pub is_rec: bool,
    /// The bus of the closed loop.
    pub bus: BusChoice,
    /// Lockstep wait for each LOAD_COMMAND over SocketCAN.
    pub command_wait: std::time::Duration,
    /// The controller the host asks the firmware for.
    pub controller: Controller,
    /// The faults to inject.
    pub injections: Vec<Injection>,
    /// Paced on the wall clock (`Some`, with whether to ask for SCHED_FIFO), or as fast as it
    /// goes.
    pub realtime: Option<Realtime>,
    /// The MCAP log to write.
    pub log: Option<PathBuf>,
    /// The `candump -l` log to write.
    pub candump: Option<PathBuf>,
    /// The MF4 log to write.
    pub mf4: Option<PathBuf>,
    /// The live server's address.
    pub live: Option<std::net::SocketAddr>,
    /// The run's own fields of its log's `/run/params` document.
    pub log_fields: serde_json::Value,
    /// A vehicle log's measured body acceleration, compared in the summary.
    pub measured_body_accel: Option<recd_vehicle::cycle::Measured>,
}

/// How a real-time run is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Realtime {
    /// Ask for SCHED_FIFO.
    pub fifo: bool,
}

impl SimSpec {
    /// Checks each value the command line's parsers check (a program or a file can set any).
    pub fn check(&self) -> Result<(), SpecError> {
        let field = |name, r: Result<f64, String>| r.map(drop).map_err(|w| SpecError::new(name, w));
        if let Some(v) = self.speed {
            field("speed", check::speed_kmh(v))?;
        }
        if let Some(v) = self.duration {
            field("duration", check::duration_s(v))?;
        }
        field("command-wait-ms", check::positive(self.command_wait_ms))?;
        if let Some(v) = self.max_gap {
            field("max-gap", check::positive(v))?;
        }
        let vehicle_fields = [
            ("dbc", self.dbc.is_some()),
            ("speed-signal", self.speed_signal.is_some()),
            ("max-gap", self.max_gap.is_some()),
            ("road-class-signal", self.road_class_signal.is_some()),
            ("body-accel-signal", self.body_accel_signal.is_some()),
        ];
        if let Some((name, _)) = vehicle_fields.iter().find(|(_, set)| *set) {
            if self.cycle.is_none() {
                return Err(SpecError::new(
                    name,
                    "a vehicle log's option: give the log as `cycle`",
                ));
            }
            if self.dbc.is_none() || self.speed_signal.is_none() {
                return Err(SpecError::new(
                    if self.dbc.is_none() {
                        "dbc"
                    } else {
                        "speed-signal"
                    },
                    "a vehicle log as the cycle needs both the DBC and the speed signal",
                ));
            }
        }
        if self.speed.is_some() && self.cycle.is_some() {
            return Err(SpecError::new(
                "speed",
                "a constant speed and a drive cycle (`cycle`) exclude each other",
            ));
        }
        Ok(())
    }

    /// Loads the spec's parameter file and resolves it ([`SimSpec::plan_with`]).
    pub fn plan(&self) -> Result<SimPlan, HostError> {
        self.plan_with(RunParams::load(self.params.as_deref())?)
    }

    /// Checks the spec and resolves it with the parameters given (`params` is not read:
    /// `recd sweep` builds each case's parameters in memory). The drive cycle is read here.
    pub fn plan_with(&self, run_params: RunParams) -> Result<SimPlan, HostError> {
        self.check()?;
        let (config, measured_body_accel) = self.config(&run_params.models)?;
        let is_rec = matches!(config.damper, DamperModel::Rec(_));
        let rec_only = |field, why: &str| {
            Err(SpecError::new(field, format!("{why}: use `--damper rec`")).into())
        };
        if self.realtime && !is_rec {
            return rec_only(
                "realtime",
                "the real-time loop paces the firmware closed loop",
            );
        }
        if !is_rec && !self.inject.is_empty() {
            return rec_only("inject", "faults are injected into the firmware loop");
        }
        let bus = self.bus_choice()?;
        if !is_rec && bus != BusChoice::Loopback {
            return rec_only("bus", "only the REC damper has a firmware and a bus");
        }
        let cycle_name = match &config.speed {
            SpeedProfile::Cycle(c) => Some(c.name().to_string()),
            SpeedProfile::Constant { .. } => None,
        };
        let log_fields = self.log_fields(&run_params, bus.name());
        Ok(SimPlan {
            damper_name: self.damper.to_string(),
            cycle_name,
            corner: self.corner,
            is_rec,
            command_wait: std::time::Duration::from_secs_f64(self.command_wait_ms * 1e-3),
            controller: self.controller,
            injections: self.inject.clone(),
            realtime: self.realtime.then_some(Realtime {
                fifo: !self.no_rt_priority,
            }),
            log: self.log.clone(),
            candump: self.candump.clone(),
            mf4: self.mf4.clone(),
            live: self.live,
            log_fields,
            measured_body_accel,
            bus,
            config,
            run_params,
        })
    }

    /// The simulation the spec asks for, with the parameters given, and a vehicle log's
    /// measured body acceleration.
    fn config(
        &self,
        params: &Params,
    ) -> Result<(SimConfig, Option<recd_vehicle::cycle::Measured>), HostError> {
        let mut measured = None;
        let (speed, default_duration) = match &self.cycle {
            Some(c) => {
                let vehicle = match (&self.dbc, &self.speed_signal) {
                    (Some(dbc), Some(signal)) => Some(VehicleSignal {
                        dbc,
                        speed_signal: signal,
                        max_gap_s: self
                            .max_gap
                            .unwrap_or(recd_vehicle::cycle::DEFAULT_MAX_GAP_S),
                        road_class_signal: self.road_class_signal.as_deref(),
                        body_accel_signal: self.body_accel_signal.as_deref(),
                    }),
                    _ => None,
                };
                let (cycle, body_accel) = load_cycle_measured(c, vehicle)?;
                measured = body_accel;
                let d = cycle.duration_s();
                (SpeedProfile::Cycle(cycle), d)
            }
            None => {
                let speed_kmh = self.speed.unwrap_or(35.0);
                (SpeedProfile::Constant { speed_kmh }, 60.0)
            }
        };
        let config = SimConfig {
            params: *params,
            road_class: self.road,
            speed,
            duration_s: self.duration.unwrap_or(default_duration),
            seed: self.seed,
            damper: self.damper.model(params),
        };
        Ok((config, measured))
    }

    /// The closed loop's bus.
    fn bus_choice(&self) -> Result<BusChoice, SpecError> {
        Ok(match (&self.bus, self.firmware) {
            (BusArg::Loopback, FirmwareSide::Internal) => BusChoice::Loopback,
            (BusArg::Loopback, FirmwareSide::External) => {
                return Err(SpecError::new(
                    "firmware",
                    "`external`: the loopback bus carries only the in-process firmware (use --bus IFACE for `external`)",
                ))
            }
            (BusArg::Can(iface), FirmwareSide::Internal) => BusChoice::CanInternal(iface.clone()),
            (BusArg::Can(iface), FirmwareSide::External) => BusChoice::CanExternal(iface.clone()),
        })
    }

    /// The run's own fields of its `/run/params` document.
    fn log_fields(&self, params: &RunParams, bus: &str) -> serde_json::Value {
        serde_json::json!({
            "road": self.road.letter().to_string(),
            "speed_kmh": self.speed,
            "cycle": self.cycle,
            "dbc": self.dbc,
            "speed_signal": self.speed_signal,
            "road_class_signal": self.road_class_signal,
            "body_accel_signal": self.body_accel_signal,
            "duration_s": self.duration,
            "damper": self.damper.to_string(),
            "controller": self.controller.name(),
            "corner": self.corner.raw(),
            "seed": self.seed,
            "bus": bus,
            "firmware": self.firmware.to_string(),
            "inject": self.inject.iter().map(ToString::to_string).collect::<Vec<_>>(),
            "tick_s": params.models.sim.tick_s,
        })
    }

    /// A relative `cycle` or `params` path read from `dir` (a sweep or plan file's folder).
    pub fn relative_to(mut self, dir: &Path) -> Self {
        if let Some(c) = &self.cycle {
            if !models::cycle::is_built_in(c) && Path::new(c).is_relative() {
                self.cycle = Some(dir.join(c).display().to_string());
            }
        }
        if let Some(p) = &self.params {
            if p.is_relative() {
                self.params = Some(dir.join(p));
            }
        }
        if let Some(p) = &self.dbc {
            if p.is_relative() {
                self.dbc = Some(dir.join(p));
            }
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file names the options as the flags, and a name that is not one is refused by name.
    #[test]
    fn a_table_deserializes_under_the_flag_names_and_refuses_others() {
        let spec: SimSpec = toml::from_str(
            "road = \"b\"\nspeed = 80\ncontroller = \"blend:0.25\"\ncorner = 2\n\
             command-wait-ms = 5\ninject = [\"crc@1.5\"]\nno-rt-priority = true",
        )
        .expect("a spec");
        assert_eq!(spec.road, RoadClass::B);
        assert_eq!(spec.speed, Some(80.0));
        assert_eq!(spec.controller, Controller::Blend(0.25));
        assert_eq!(spec.corner.raw(), 2);
        assert_eq!(spec.command_wait_ms, 5.0);
        assert_eq!(spec.inject[0].to_string(), "crc@1.5");
        assert!(spec.no_rt_priority);
        assert_eq!(
            spec.seed, 1,
            "unset fields keep the command line's defaults"
        );
        for (text, names) in [
            ("sped = 80", "sped"),
            ("command_wait_ms = 5", "command_wait_ms"),
            ("corner = 4", "corner 0–3"),
            ("road = \"Z\"", "ISO 8608"),
            ("controller = \"blend:2\"", "between 0 and 1"),
        ] {
            let e = toml::from_str::<SimSpec>(text).expect_err(text).to_string();
            assert!(e.contains(names), "{text}: {e}");
        }
    }

    /// Values the command line's parsers would refuse are refused by the spec's check, naming
    /// the field; conflicts between fields name the first.
    #[test]
    fn out_of_range_values_and_conflicts_name_their_field() {
        for (spec, field) in [
            (
                SimSpec {
                    speed: Some(301.0),
                    ..SimSpec::default()
                },
                "speed",
            ),
            (
                SimSpec {
                    duration: Some(0.0),
                    ..SimSpec::default()
                },
                "duration",
            ),
            (
                SimSpec {
                    duration: Some(f64::NAN),
                    ..SimSpec::default()
                },
                "duration",
            ),
            (
                SimSpec {
                    command_wait_ms: -1.0,
                    ..SimSpec::default()
                },
                "command-wait-ms",
            ),
            (
                SimSpec {
                    speed: Some(50.0),
                    cycle: Some("nedc".into()),
                    ..SimSpec::default()
                },
                "speed",
            ),
        ] {
            assert_eq!(spec.check().expect_err(field).field, field);
        }
        let hydraulic = SimSpec {
            damper: DamperChoice::Hydraulic,
            ..SimSpec::default()
        };
        for (spec, field) in [
            (
                SimSpec {
                    realtime: true,
                    ..hydraulic.clone()
                },
                "realtime",
            ),
            (
                SimSpec {
                    inject: vec!["crc@1".parse().expect("fault")],
                    ..hydraulic.clone()
                },
                "inject",
            ),
            (
                SimSpec {
                    bus: BusArg::Can("vcan0".into()),
                    ..hydraulic
                },
                "bus",
            ),
            (
                SimSpec {
                    firmware: FirmwareSide::External,
                    ..SimSpec::default()
                },
                "firmware",
            ),
        ] {
            match spec.plan_with(RunParams::default()) {
                Err(HostError::Spec(e)) => assert_eq!(e.field, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    /// A spec written out reads back as itself.
    #[test]
    fn a_spec_round_trips_through_toml() {
        let spec = SimSpec {
            road: RoadClass::E,
            cycle: Some("nedc".into()),
            damper: "passive:1500".parse().expect("damper"),
            controller: Controller::Skyhook,
            corner: Corner::new(3).expect("corner"),
            bus: BusArg::Can("vcan1".into()),
            firmware: FirmwareSide::External,
            inject: vec!["bus-off@2".parse().expect("fault")],
            log: Some("run.mcap".into()),
            ..SimSpec::default()
        };
        let text = toml::to_string(&spec).expect("toml");
        assert_eq!(toml::from_str::<SimSpec>(&text).expect("back"), spec);
    }
}
