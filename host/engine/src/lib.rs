//! The run engine of the REC damper HIL system: everything one run needs, as library calls.
//!
//! A run is asked for as a typed spec ([`spec`]: [`spec::SimSpec`], [`spec::ReplaySpec`],
//! [`spec::BenchSpec`], …), resolved once into a complete plan, and run by [`runs`]: the closed
//! loop ([`closed_loop`]) of the plant and the firmware over a bus ([`bus`]: the in-process
//! loopback or SocketCAN) on the lockstep clock, or paced in real time ([`realtime`]). Its
//! results are values: a summary ([`summary`]), a report ([`render::Report`]) and an MCAP log
//! ([`log`]).
//!
//! ```
//! use recd_engine::runs::sim;
//! use recd_engine::spec::SimSpec;
//!
//! // `recd sim --road C --speed 35 --duration 0.5`, as a value.
//! let spec = SimSpec {
//!     road: models::RoadClass::C,
//!     speed: Some(35.0),
//!     duration: Some(0.5),
//!     ..SimSpec::default()
//! };
//! let summary = sim::run(spec.plan()?, &Default::default())?;
//! assert!((summary.sim_time_s - 0.5).abs() < 1e-9);
//! println!("{:.1} m driven", summary.distance_m);
//! # Ok::<(), recd_engine::error::HostError>(())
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
pub mod toml_file;
