//! The run engine of the REC damper HIL system: everything one run needs, as library calls.
//!
//! A run is asked for as a typed spec ([`spec`]: [`spec::SimSpec`], [`spec::ReplaySpec`],
//! [`spec::BenchSpec`], …), resolved once into a complete plan, and run by [`runs`]: the closed
//! loop ([`closed_loop`]) of the plant and the firmware over a bus ([`bus`]: the in-process
//! loopback or SocketCAN) on the lockstep clock, or paced in real time ([`realtime`]). Its
//! results are values: a summary ([`summary`]), a report ([`render::Report`]) and an MCAP log
//! ([`log`]).
//!
//! A simulation's summary is its return value; its time series (every tick's plant state, every
//! frame) is in its MCAP log, read back with [`log::messages::for_each`]:
//!
//! ```
//! use recd_engine::log::messages::{self, Message};
//! use recd_engine::runs::sim;
//! use recd_engine::spec::SimSpec;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // `recd sim --road C --speed 35 --duration 0.5 --log run.mcap`, as a value.
//! let dir = tempfile::tempdir()?;
//! let log = dir.path().join("run.mcap");
//! let spec = SimSpec {
//!     road: models::RoadClass::C,
//!     speed: Some(35.0),
//!     duration: Some(0.5),
//!     log: Some(log.clone()),
//!     ..SimSpec::default()
//! };
//! let summary = sim::run(spec.plan()?, &Default::default())?;
//! assert!((summary.sim_time_s - 0.5).abs() < 1e-9);
//! assert!(summary.distance_m > 4.8 && summary.distance_m < 4.9); // 35 km/h for 0.5 s
//!
//! // The piston speed and phase a's load resistance R_L, one sample a tick (1 ms).
//! let (mut speed_mps, mut r_l_ohm) = (Vec::new(), Vec::new());
//! messages::for_each(std::fs::File::open(&log)?, |m| {
//!     if let Message::Plant { state, .. } = m {
//!         speed_mps.push(f64::from(state.piston_velocity_mps));
//!         r_l_ohm.push(state.load_ohm[0]);
//!     }
//! })?;
//! assert_eq!(speed_mps.len(), 500);
//! let rms_mps = (speed_mps.iter().map(|v| v * v).sum::<f64>() / 500.0).sqrt();
//! assert!((rms_mps - summary.ride.rms_piston_speed_mps).abs() < 1e-6);
//! // Short circuit (the fail-safe value) while the firmware starts, then its controller's R_L.
//! assert_eq!(r_l_ohm[0], 0.0);
//! assert!(r_l_ohm.iter().any(|r| *r > 0.0));
//! # Ok(())
//! # }
//! ```
//!
//! It owns every clock, file, socket and thread a run uses; the physics is in `models` and is
//! called as pure functions of state, inputs and time. What it must never do: depend on a
//! command-line parser (clap is the `recd` binary's: a spec is the input), choose an exit
//! status (the binary does, from [`error::HostError`]), panic on bad input, or allocate or block
//! inside the per-tick loop.

pub mod bus;
pub mod closed_loop;
pub mod devices;
pub mod error;
pub mod files;
pub mod live;
/// The run-log format (its own crate, `recd-log`: a contract the simulator, firmware process,
/// bench, replay and outside readers share).
pub use recd_log as log;
pub mod params;
pub mod progress;
pub mod realtime;
pub mod render;
pub mod run_log;
pub mod runs;
pub mod spec;
pub mod summary;
