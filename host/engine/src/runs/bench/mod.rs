//! The bench: `recd bench` drives the rig actuator in real time over CAN (RIG_SETPOINT) and
//! measures the damper (RIG_FEEDBACK), while the firmware controls the damper on its own bus;
//! [`super::rig_sim`] stands in for the rig, so that the whole bench path runs over vcan:
//! `rig-sim` + `firmware` + `bench` as three processes.
//!
//! Safety (bench): the profile's peak displacement, velocity and (sine) acceleration are checked
//! against the rig limits before anything moves; amplitude ramps in and out (0.5 s each); if
//! RIG_FEEDBACK stops for longer than the feedback timeout, the bench commands the rig to hold
//! where it is (zero velocity) and exits with status 1, reporting how quickly it stopped.
//!
//! The module: [`phase`] (arm, ramp in, profile, ramp out, hold: the phases and their one
//! transition function), `run` (the loop of one run, a tick per phase), [`report`] (what a run
//! measured); the motions and the rig limits are [`crate::devices::rig`]'s. It runs a
//! [`BenchSpec`] and reads nothing else of what it was asked.

use crate::bus::{CanBus, FrameBus};
use crate::devices::host_node::Controller;
use crate::error::HostError;
use crate::log::Backpressure;
use crate::params::RunParams;
use crate::spec::bench::{check_lockstep_rig_bus, check_ramps};
use crate::spec::{check, BenchSpec};
use firmware::Corner;
use models::{DamperModel, SimConfig, Simulation, SpeedProfile};
use std::time::Duration;

pub mod phase;
pub mod report;
mod run;

pub use crate::devices::rig::{Profile, ProfileSpec, RigLimits, RAMP_S};
pub use crate::spec::bench::HIL_FEEDBACK_WAIT;
pub use report::{BenchSummary, QuarterCarReport};

/// What `recd bench` runs.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The damper's bus.
    pub bus: String,
    /// The rig's bus (None: the damper's).
    pub rig_bus: Option<String>,
    /// The profile (checked against the rig limits).
    pub profile: ProfileSpec,
    /// Duration with the ramps, s.
    pub duration_s: f64,
    /// Controller asked of the firmware (HOST_CONTROL from
    /// [`crate::devices::host_node::HostNode`]: the quarter-car profile sends its body's
    /// velocity, the other profiles 0, as for a body held fixed).
    pub controller: Controller,
    /// Corner.
    pub corner: Corner,
    /// The longest the rig may move without RIG_FEEDBACK, ms: the hold goes out on the last tick
    /// before that.
    pub feedback_timeout_ms: f64,
    /// MCAP log.
    pub log: Option<std::path::PathBuf>,
    /// `--live`'s address.
    pub live: Option<std::net::SocketAddr>,
    /// Ask for SCHED_FIFO.
    pub rt_priority: bool,
    /// Quarter car and road (profile `quarter-car`).
    pub params: RunParams,
    /// Road seed (profile `quarter-car`).
    pub seed: u64,
    /// No progress bar.
    pub quiet: bool,
    /// Quarter-car: the longest a tick waits for the feedback to the last setpoint.
    pub hil_wait: Duration,
    /// Lockstep on the simulation clock (with `recd rig-sim`): each tick ends with SIM_CLOCK on
    /// the rig bus and waits for the rig's feedback, up to this wall time before the rig counts as
    /// lost. None: real time (a real rig).
    pub lockstep: Option<Duration>,
}

/// The longest the bench waits, before the profile, for the firmware to report Active (it asks
/// for a fault reset while the firmware reports Fault: a fault latched before the run, e.g. a
/// sensor gap while the rig stood still). Without any FW_STATUS for [`NO_FIRMWARE_MS`] it starts
/// anyway (a test of the dead-firmware damping).
pub const ARM_MAX_MS: u64 = 2000;
/// See [`ARM_MAX_MS`].
pub const NO_FIRMWARE_MS: u64 = 300;

pub(crate) fn open_buses(
    bus: &str,
    rig_bus: Option<&str>,
) -> Result<(CanBus, Option<CanBus>), HostError> {
    let damper = CanBus::open(bus)?;
    let rig = match rig_bus {
        Some(r) if r != bus => Some(CanBus::open(r)?),
        _ => None,
    };
    Ok((damper, rig))
}

/// `recd bench`: checks the spec, runs, reports (exit 1 when the rig had to be held).
pub fn command(spec: &BenchSpec, json: bool) -> Result<crate::render::Output, HostError> {
    let summary = bench(&BenchOptions::from_spec(spec, json)?)?;
    Ok(super::output(&summary, json, summary.failure()))
}

impl BenchOptions {
    /// The run a spec asks for: its parameter file loaded, the spec checked ([`BenchSpec::check`];
    /// in that order, as `recd bench` always did), its waits as durations; `quiet`: no progress
    /// bar.
    pub fn from_spec(spec: &BenchSpec, quiet: bool) -> Result<Self, HostError> {
        let params = RunParams::load(spec.params.as_deref())?;
        spec.check()?;
        Ok(Self {
            bus: spec.bus.clone(),
            rig_bus: spec.rig_bus.clone(),
            profile: spec.profile.clone(),
            duration_s: spec.duration,
            controller: spec.controller,
            corner: spec.corner,
            feedback_timeout_ms: spec.feedback_timeout_ms,
            log: spec.log.clone(),
            live: spec.live,
            rt_priority: !spec.no_rt_priority,
            params,
            seed: spec.seed,
            quiet,
            hil_wait: check::ms(spec.hil_wait_ms),
            lockstep: spec.lockstep.then(|| check::ms(spec.rig_lost_ms)),
        })
    }
}

/// Checks what a caller that builds the options itself may get wrong: the duration against the
/// ramps (as [`BenchSpec::check`] does).
fn check(o: &BenchOptions) -> Result<(), HostError> {
    check_ramps(o.duration_s)?;
    Ok(())
}

/// Runs `recd bench` on SocketCAN: the loop runs on the real-time thread
/// ([`crate::realtime::runner`]).
pub fn bench(o: &BenchOptions) -> Result<BenchSummary, HostError> {
    // Bad input is reported before any bus is opened.
    check(o)?;
    check_lockstep_rig_bus(o.lockstep.is_some(), &o.bus, o.rig_bus.as_deref())?;
    let (mut damper, mut rig) = open_buses(&o.bus, o.rig_bus.as_deref())?;
    if o.lockstep.is_some() {
        damper.set_spin(crate::bus::LOCKSTEP_SPIN);
        if let Some(r) = &mut rig {
            r.set_spin(crate::bus::LOCKSTEP_SPIN);
        }
    }
    bench_on(o, &mut damper, rig.as_mut().map(|r| r as &mut dyn FrameBus))
}

/// [`bench()`] on given buses (the rig's `None`: the damper's carries it too).
pub fn bench_on<'a>(
    o: &BenchOptions,
    damper: &'a mut dyn FrameBus,
    rig: Option<&'a mut dyn FrameBus>,
) -> Result<BenchSummary, HostError> {
    check(o)?;
    let stop = crate::realtime::runner::stop_on_signals()?;
    // Bound before anything moves: a busy port is refused input.
    let live = o.live.map(crate::live::Live::bind).transpose()?;
    // A real-time loop: the log drops (and counts) rather than block.
    let log = crate::run_log::RunLog {
        mcap: o.log.clone(),
        candump: None,
        mf4: None,
        iface: &o.bus,
        command: "bench",
        params: &o.params,
        fields: serde_json::json!({
            "bus": o.bus,
            "rig_bus": o.rig_bus,
            "profile": o.profile.to_string(),
            "duration_s": o.duration_s,
            "corner": o.corner.raw(),
            "seed": o.seed,
        }),
        backpressure: Backpressure::Drop,
        live: live.as_ref(),
    }
    .start()?;
    let mut lp = run::BenchLoop::new(o, damper, rig, log, quarter_car(o));
    let options = crate::realtime::runner::RtOptions {
        fifo: o.rt_priority && o.lockstep.is_none(),
        total_ticks: lp.ticks(),
        quiet: o.quiet,
    };
    let steal = o
        .lockstep
        .is_none()
        .then(crate::realtime::steal::StealMeter::start);
    let (result, _notes) = crate::realtime::runner::run(options, &stop, |ctx| lp.run(ctx))?;
    result?;
    let (mut summary, log) = lp.finish();
    summary.cpu_steal_pct = steal.and_then(|m| m.steal_pct());
    if let Some(log) = log {
        log.finish_with_summary(&summary)?;
    }
    summary.live = live.map(crate::live::Live::finish);
    Ok(summary)
}

/// The quarter car of a HIL run: in the loop until the last ramp, which brings the rig back to
/// centre on its own.
fn quarter_car(o: &BenchOptions) -> Option<Simulation> {
    let Profile::QuarterCar { road, speed_kmh } = o.profile.profile else {
        return None;
    };
    Some(Simulation::new(SimConfig {
        params: o.params.models,
        road_class: road,
        speed: SpeedProfile::Constant { speed_kmh },
        duration_s: o.duration_s - RAMP_S,
        seed: o.seed,
        // Not used: the force comes from the rig.
        damper: DamperModel::Linear {
            damping_ns_per_m: 0.0,
        },
    }))
}
