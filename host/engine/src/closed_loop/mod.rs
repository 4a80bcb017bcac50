//! The closed loop in lockstep: plant + power stage + host node + firmware, over a bus.
//!
//! Transports: the in-process loopback bus with the firmware core called directly, or a
//! SocketCAN interface with the firmware either in this process (on its own socket, behind the
//! same [`firmware::driver::Node`] a `recd firmware` process uses) or in another process.
//!
//! Tick `k` at `t_k = k·1 ms`, in this fixed order (replays depend on it):
//! 1. due injections take effect;
//! 2. the host node sends HOST_CONTROL (every 10 ms), the stage samples the plant at `t_k` and
//!    sends STAGE_STATUS (when due), PHASE_VOLTAGE, PHASE_CURRENT; in lockstep the host then
//!    announces the simulation time `t_k` (SIM_CLOCK, the last frame of its part of the tick);
//! 3. the firmware steps at `t_k` on what it received → FW_STATUS (when due), LOAD_COMMAND;
//! 4. the stage and the host node receive (over SocketCAN: until this tick's LOAD_COMMAND, or a
//!    timeout); a valid LOAD_COMMAND becomes pending in the stage;
//! 5. the stage gives the loads for `[t_k, t_k+1]`: the command of tick `k−1` (one tick of delay),
//!    or short circuit if it has had no valid command for more than 5 ms;
//! 6. the plant integrates the interval; the stage latches the pending command.
//!
//! **Time.** In lockstep every clock in the loop is simulation time: the host's ticks, the stage's
//! command timeout, and, through SIM_CLOCK, the firmware's timeouts wherever it runs (a
//! `recd firmware` process ticks on the clock frame, [`firmware::driver`]). Wall time bounds
//! only the waits: a tick's LOAD_COMMAND is waited for up to `--command-wait-ms` (2 s) before the
//! tick counts as missed, so a stall of either process pauses the run instead of changing it.
//! The run ends with a SIM_CLOCK carrying the end flag, which lets a firmware started for one
//! run exit. A real-time run (`--realtime`) sends no clock frame: the firmware keeps its own
//! clock, as on a bench.
//!
//! Everything the host reports about the firmware comes from the bus (LOAD_COMMAND's state,
//! FW_STATUS), so a run gives the same summary whichever transport carries it. A fail-safe event
//! is recorded when all three phases are shorted *because of a fault* (the applied command
//! carries the Fault state, or the stage's own short engaged), with its latency from the fault's
//! onset: the injection time for injected faults, else the first tick that showed the fault.

mod can;
mod damper_alone;
mod failsafe;

pub use damper_alone::{DamperAlone, StrokeInput};

use failsafe::FailsafeDetector;

use crate::bus::CanBus;
use crate::bus::LoopbackBus;
use crate::devices::inject::{FaultKind, Injection};
use crate::devices::stage::PowerStage;
use crate::error::HostError;
use crate::params::RunParams;
use crate::summary::FailsafeEvent;
use firmware::driver::{ClockMode, Node};
use firmware::protocol::{
    decode, encode, AliveCounter, Frame, FwStatus, Kind, Message, SimClock, WireState,
    WORST_CASE_FRAME_BITS,
};
use firmware::{Corner, Firmware};
use models::{PlantSample, SimConfig, Simulation};
use std::time::{Duration, Instant};

pub use crate::devices::host_node::Controller;
use crate::devices::host_node::HostNode;

/// Where the frames go and where the firmware runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusChoice {
    /// In-process loopback, firmware called directly.
    Loopback,
    /// A SocketCAN interface, firmware in this process on its own socket.
    CanInternal(String),
    /// A SocketCAN interface, firmware in another process (`recd firmware`).
    CanExternal(String),
}

impl BusChoice {
    /// The summary's `bus` value.
    pub fn name(&self) -> &str {
        match self {
            BusChoice::Loopback => "loopback",
            BusChoice::CanInternal(i) | BusChoice::CanExternal(i) => i,
        }
    }
}

/// Everything a closed-loop run needs.
#[derive(Debug, Clone)]
pub struct ClosedLoopConfig {
    /// The physics run (its damper must be the REC damper).
    pub sim: SimConfig,
    /// Parameters (firmware limits included).
    pub params: RunParams,
    /// Controller.
    pub controller: Controller,
    /// Corner.
    pub corner: Corner,
    /// Faults to inject.
    pub injections: Vec<Injection>,
    /// Transport.
    pub bus: BusChoice,
    /// Over SocketCAN: how long to wait for a tick's LOAD_COMMAND (lockstep).
    pub command_wait: Duration,
    /// Pace ticks on the wall clock with absolute deadlines.
    pub realtime: bool,
}

impl ClosedLoopConfig {
    /// The default-parameter REC damper under `controller` on the in-process loopback, lockstep,
    /// on a class `road_class` road at a constant `speed_kmh`, corner 0, no injections (what the
    /// tests, the benchmarks and the lateness example run).
    pub fn loopback(
        road_class: models::RoadClass,
        speed_kmh: f64,
        duration_s: f64,
        seed: u64,
        controller: Controller,
    ) -> Self {
        let params = RunParams::default();
        Self {
            sim: SimConfig {
                params: params.models,
                road_class,
                speed: models::SpeedProfile::Constant { speed_kmh },
                duration_s,
                seed,
                damper: models::DamperModel::Rec(params.models.rec),
            },
            params,
            controller,
            corner: Corner::default(),
            injections: Vec::new(),
            bus: BusChoice::Loopback,
            command_wait: Duration::from_millis(50),
            realtime: false,
        }
    }
}

/// Statistics only a closed-loop run has.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopStats {
    /// Frames the host side (stage + host node) sent.
    pub frames_sent: u64,
    /// Frames the host side received (for its corner: LOAD_COMMAND, FW_STATUS).
    pub frames_received: u64,
    /// E2E errors the host side saw (stage on LOAD_COMMAND, host node on FW_STATUS), plus the
    /// in-process firmware's own count where the firmware runs in this process.
    pub e2e_errors: u64,
    /// Fail-safe events.
    pub failsafe_events: Vec<FailsafeEvent>,
    /// Frames dropped on a full queue.
    pub dropped_frames: u64,
    /// rms of (FW_STATUS estimated − true) piston velocity at the sampling instants, m/s.
    pub velocity_estimate_rms_error_mps: f64,
    /// Bus load of the run's frames at their worst-case length, % of 1 Mbit/s (the damper's real
    /// traffic: the simulation clock is not part of it).
    pub bus_load_pct: f64,
    /// SIM_CLOCK frames sent (lockstep only; not in `frames_sent`).
    pub sim_clock_frames: u64,
    /// The SIM_CLOCK frames' share of 1 Mbit/s at their worst-case length, %.
    pub sim_clock_load_pct: f64,
    /// Over SocketCAN: ticks whose LOAD_COMMAND did not arrive within the wait.
    pub missed_commands: u64,
    /// Over SocketCAN: wall time from the first frame sent to the LOAD_COMMAND received, µs
    /// (p50, p99, max), or None.
    pub round_trip_us: Option<(f64, f64, f64)>,
    /// Real-time runs: lateness of each tick's start against its deadline, µs.
    pub loop_lateness_us: Option<(f64, f64, f64)>,
    /// Real-time runs: the lateness histogram's non-empty bins (bin start µs, ticks).
    pub loop_lateness_histogram_us: Vec<(f64, u64)>,
    /// Real-time runs: ticks later than half a period.
    pub deadline_misses: u64,
}

enum Transport {
    Loopback {
        bus: Box<LoopbackBus>,
        fw: Box<Firmware>,
    },
    Can {
        host: CanBus,
        internal: Option<(CanBus, Box<Node>)>,
        wait: Duration,
        misses_in_row: u32,
    },
}

impl Transport {
    /// The transport `cfg.bus` names, with its firmware: in process behind the loopback bus, in
    /// process behind its own SocketCAN socket, or another process on the bus (which refuses the
    /// injections that act on the firmware itself).
    fn open(
        cfg: &ClosedLoopConfig,
        injections: &[Injection],
        fw_cfg: firmware::Config,
        tick_us: u64,
    ) -> Result<Self, HostError> {
        Ok(match &cfg.bus {
            BusChoice::Loopback => Transport::Loopback {
                bus: Box::new(LoopbackBus::new()),
                fw: Box::new(Firmware::new(fw_cfg)),
            },
            BusChoice::CanInternal(iface) | BusChoice::CanExternal(iface) => {
                let external = matches!(cfg.bus, BusChoice::CanExternal(_));
                if external {
                    if let Some(i) = injections
                        .iter()
                        .find(|i| matches!(i.kind, FaultKind::FirmwareSilent | FaultKind::BusOff))
                    {
                        return Err(HostError::BadValue {
                        option: "--inject",
                        why: format!(
                            "`{}` acts on the firmware, which runs in another process with --firmware external (stop that process instead)",
                            i.kind.name()
                        ),
                    });
                    }
                }
                let mut host = CanBus::open(iface)?;
                if !cfg.realtime {
                    host.set_spin(crate::bus::LOCKSTEP_SPIN);
                }
                let internal = if external {
                    None
                } else {
                    // The in-process firmware never falls back to its own clock (lockstep: the
                    // clock frame is its clock; real time: the samples are), and never loses
                    // its host, which is this process.
                    let hour_us = 3_600_000_000;
                    let mode = if cfg.realtime {
                        ClockMode::Samples
                    } else {
                        ClockMode::Simulation
                    };
                    let node = Node::new(Firmware::new(fw_cfg), mode, tick_us, hour_us, hour_us);
                    Some((CanBus::open(iface)?, Box::new(node)))
                };
                Transport::Can {
                    host,
                    internal,
                    wait: cfg.command_wait,
                    misses_in_row: 0,
                }
            }
        })
    }
}

/// Lockstep: how long, by default, a host waits (wall time) for a tick's LOAD_COMMAND before the
/// tick counts as missed, ms (`--command-wait-ms`; also `replay --wait-ms` and `rig-sim`'s
/// stage). Longer than any stall of a loaded CI machine or an emulated guest (hundreds of ms
/// seen), short enough that a dead firmware costs seconds, not minutes.
pub const LOCKSTEP_COMMAND_WAIT_MS: f64 = 2000.0;

/// Lockstep: how long, by default, a process waits (wall time) for its peer's next tick before it
/// counts the peer as gone for good, ms (`recd firmware --host-lost-ms`; the bench's rig). Longer
/// than [`LOCKSTEP_COMMAND_WAIT_MS`], so that a peer that is itself waiting for a dead firmware
/// is not taken for dead.
pub const LOCKSTEP_PEER_LOST_MS: f64 = 5000.0;

/// A SIM_CLOCK frame at `time_us` (the end of the simulation with `end`), on `corner`'s identifier,
/// with the sender's next alive counter: what every lockstep sender (the closed loop, the replay
/// onto a bus, the bench and the simulated rig) puts last in its part of a tick.
pub fn sim_clock_frame(
    corner: Corner,
    counter: &mut AliveCounter,
    time_us: u64,
    end: bool,
) -> Frame {
    encode(
        &Message::SimClock(SimClock { time_us, end }),
        corner,
        counter.advance(),
    )
}

/// A lockstep host with a firmware in another process re-sends its first tick this often while
/// no LOAD_COMMAND has come (within the command wait): the firmware may have opened its socket
/// just after the first copy went out. The firmware steps a repeated tick once
/// ([`firmware::driver`]).
const FIRST_TICK_RESEND: Duration = Duration::from_millis(100);

/// What the closed loop steps: the damper's plant, sampled at the start of each tick and
/// integrated over it with the stage's loads. [`Simulation`] (the quarter car on its road, what
/// `recd sim` runs) and [`DamperAlone`] (the damper on its own, its piston moved by an
/// importer's inputs, what the FMU runs) are the two.
pub trait LoopPlant {
    /// Whether the run is complete (no tick is left).
    fn finished(&self) -> bool;
    /// The sample at the end of the last tick (the state at rest before the first).
    fn last_sample(&self) -> &PlantSample;
    /// Integrates one tick with `loads` and returns the sample at its end.
    fn tick(&mut self, loads: &models::PhaseLoads) -> &PlantSample;
    /// The tick length, s.
    fn tick_s(&self) -> f64;
    /// Simulated time at the end of the last tick, s.
    fn time_s(&self) -> f64;
}

impl LoopPlant for Simulation {
    #[inline]
    fn finished(&self) -> bool {
        Simulation::finished(self)
    }
    #[inline]
    fn last_sample(&self) -> &PlantSample {
        Simulation::last_sample(self)
    }
    #[inline]
    fn tick(&mut self, loads: &models::PhaseLoads) -> &PlantSample {
        Simulation::tick(self, loads)
    }
    #[inline]
    fn tick_s(&self) -> f64 {
        Simulation::tick_s(self)
    }
    #[inline]
    fn time_s(&self) -> f64 {
        Simulation::time_s(self)
    }
}

/// A closed-loop run in progress, on the quarter car ([`Simulation`], by default) or another
/// [`LoopPlant`].
pub struct ClosedLoop<P: LoopPlant = Simulation> {
    plant: P,
    stage: PowerStage,
    transport: Transport,
    corner: Corner,
    injections: Vec<Injection>,
    next_injection: usize,
    pending_onsets: Vec<(u64, FaultKind)>,
    firmware_dead: bool,
    host_silent: bool,
    host: HostNode,
    host_status_e2e: firmware::e2e::E2eChannel,
    host_e2e_errors: u64,
    /// The firmware's last FW_STATUS.
    last_fw_status: Option<FwStatus>,
    failsafe: FailsafeDetector,
    stats: LoopStats,
    vel_err_sq: f64,
    vel_n: u64,
    /// Over SocketCAN only: the round trips (a histogram holds 1.4 MB, zeroed when made: a
    /// loopback run, a sweep case say, makes none).
    rtt: Option<Box<crate::summary::LatencyHistogram>>,
    started: Instant,
    tick: u64,
    log: Option<crate::log::LogSink>,
    logged_state: WireState,
    pacing: Option<crate::realtime::pacing::Pacing>,
    /// Lockstep: announce the simulation time (SIM_CLOCK) every tick.
    sim_clock: bool,
    clock_counter: AliveCounter,
    /// The loads the last tick integrated with.
    applied: models::PhaseLoads,
}

/// HOST_CONTROL period, µs.
const HOST_PERIOD_US: u64 = 10_000;
/// Consecutive missed LOAD_COMMANDs after which the host stops waiting (the firmware is gone)
/// until one arrives again.
const MISSES_BEFORE_POLLING: u32 = 3;

impl ClosedLoop<Simulation> {
    /// Sets up the run on the quarter car of `cfg.sim` (opens the CAN sockets for a SocketCAN
    /// transport).
    pub fn new(cfg: ClosedLoopConfig) -> Result<Self, HostError> {
        let sim = Simulation::new(cfg.sim.clone());
        Self::with_plant(cfg, sim)
    }

    /// The physics run.
    pub fn sim(&self) -> &Simulation {
        &self.plant
    }
}

impl<P: LoopPlant> ClosedLoop<P> {
    /// Sets up the run on `plant`: everything of `cfg` but its `sim`, which only
    /// [`ClosedLoop::new`] reads (the tick is the plant's).
    pub fn with_plant(mut cfg: ClosedLoopConfig, plant: P) -> Result<Self, HostError> {
        let mut injections = std::mem::take(&mut cfg.injections);
        injections.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let fw_cfg = cfg.params.firmware_config(cfg.corner);
        let tick_us = (plant.tick_s() * 1e6).round() as u64;
        let transport = Transport::open(&cfg, &injections, fw_cfg, tick_us)?;
        let rtt = matches!(transport, Transport::Can { .. })
            .then(|| Box::new(crate::summary::LatencyHistogram::new()));
        Ok(Self {
            plant,
            stage: PowerStage::new(cfg.params.stage_params(), cfg.corner),
            transport,
            corner: cfg.corner,
            // One onset per planned injection at most, and one per kind injected while
            // running ([`ClosedLoop::inject`], which skips a kind already pending): never
            // grows in the loop.
            pending_onsets: Vec::with_capacity(injections.len() + FaultKind::ALL.len()),
            injections,
            next_injection: 0,
            firmware_dead: false,
            host_silent: false,
            host: HostNode::new(cfg.corner, cfg.controller),
            host_status_e2e: firmware::e2e::E2eChannel::new(),
            host_e2e_errors: 0,
            last_fw_status: None,
            failsafe: FailsafeDetector::new(),
            stats: LoopStats::default(),
            vel_err_sq: 0.0,
            vel_n: 0,
            rtt,
            started: Instant::now(),
            tick: 0,
            log: None,
            logged_state: WireState::Boot,
            pacing: cfg.realtime.then(crate::realtime::pacing::Pacing::new),
            sim_clock: !cfg.realtime,
            clock_counter: AliveCounter::default(),
            applied: models::PhaseLoads::SHORT,
        })
    }

    /// Logs the run into `sink` (frames both ways, plant state, firmware status and states).
    pub fn attach_log(&mut self, sink: crate::log::LogSink) {
        self.log = Some(sink);
    }

    /// Detaches the log (to write the summary and close it).
    pub fn take_log(&mut self) -> Option<crate::log::LogSink> {
        self.log.take()
    }

    /// The plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The plant, to set its inputs between ticks ([`DamperAlone::set_input`]).
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// The in-process firmware core, if the firmware runs in this process.
    pub fn firmware(&self) -> Option<&Firmware> {
        match &self.transport {
            Transport::Loopback { fw, .. } => Some(fw),
            Transport::Can {
                internal: Some((_, node)),
                ..
            } => Some(node.firmware()),
            Transport::Can { internal: None, .. } => None,
        }
    }

    /// The power stage.
    pub fn stage(&self) -> &PowerStage {
        &self.stage
    }

    /// The per-phase loads the last tick was integrated with (short circuit before the first).
    pub fn applied_loads(&self) -> &models::PhaseLoads {
        &self.applied
    }

    fn tick_us(&self) -> u64 {
        (self.plant.tick_s() * 1e6).round() as u64
    }

    fn apply_injections(&mut self, now_us: u64) {
        while let Some(inj) = self.injections.get(self.next_injection).copied() {
            let at_us = (inj.at_s * 1e6).round() as u64;
            if at_us > now_us {
                break;
            }
            self.next_injection += 1;
            self.inject_at(at_us, now_us, inj.kind);
        }
    }

    /// Injects `kind` now (it acts from the next tick on), beside the run's planned injections:
    /// what an FMU does when its importer's inputs are not numbers (a saturated sensor). The
    /// fail-safe event's latency counts from the next tick. A kind whose onset is still pending
    /// is not injected again, so that calling this every tick does not grow the onset list.
    pub fn inject(&mut self, kind: FaultKind) {
        if self.pending_onsets.iter().any(|(_, k)| *k == kind) {
            return;
        }
        let now_us = self.tick * self.tick_us();
        self.inject_at(now_us, now_us, kind);
    }

    fn inject_at(&mut self, at_us: u64, now_us: u64, kind: FaultKind) {
        self.pending_onsets.push((at_us, kind));
        {
            let s = &mut self.stage.inject;
            match kind {
                FaultKind::FirmwareSilent => self.firmware_dead = true,
                FaultKind::SensorSilent => s.sensor_silent = true,
                FaultKind::HostSilent => self.host_silent = true,
                FaultKind::Crc => s.bad_crc = true,
                FaultKind::Counter => s.stuck_counter = true,
                FaultKind::Overvoltage => s.overvoltage = true,
                FaultKind::Overtemp => s.overtemp = true,
                FaultKind::Saturated => s.saturated = true,
                FaultKind::BusOff => match &mut self.transport {
                    Transport::Loopback { fw, .. } => {
                        fw.on_bus_error(now_us, firmware::BusError::BusOff)
                    }
                    Transport::Can {
                        internal: Some((_, node)),
                        ..
                    } => node
                        .firmware_mut()
                        .on_bus_error(now_us, firmware::BusError::BusOff),
                    Transport::Can { internal: None, .. } => {}
                },
            }
        }
    }

    fn host_node_frame(&mut self, now_us: u64, sample: &PlantSample) -> Option<Frame> {
        if self.host_silent || !now_us.is_multiple_of(HOST_PERIOD_US) {
            return None;
        }
        Some(self.host.frame(sample.state.sprung_velocity_mps, false))
    }

    /// A frame arriving at the host side; returns true for this corner's LOAD_COMMAND.
    fn host_receive(
        &mut self,
        now_us: u64,
        frame: &Frame,
        sample: &PlantSample,
        rx_ns: u64,
    ) -> bool {
        let kind = Kind::from_id(frame.id, self.corner);
        if let (Some(log), true) = (&mut self.log, kind.is_some_and(Kind::firmware_output)) {
            log.push(crate::log::Record::Frame {
                t_us: now_us,
                dir: crate::log::Dir::FirmwareToHost,
                frame: *frame,
                rx_ns,
            });
        }
        match kind {
            Some(Kind::LoadCommand) => {
                self.stats.frames_received += 1;
                self.stage.on_frame(now_us, frame);
                true
            }
            Some(Kind::FwStatus) => {
                self.stats.frames_received += 1;
                match decode(frame, self.corner) {
                    Ok(d) => {
                        let v = self.host_status_e2e.received(d.counter);
                        if !matches!(v, firmware::e2e::Verdict::Good) {
                            self.host_e2e_errors += 1;
                        }
                        if let (true, Message::FwStatus(s)) = (v.accept(), d.message) {
                            self.on_fw_status(&s, sample);
                        }
                    }
                    Err(_) => {
                        self.host_status_e2e.corrupted();
                        self.host_e2e_errors += 1;
                    }
                }
                false
            }
            _ => false,
        }
    }

    fn on_fw_status(&mut self, s: &FwStatus, sample: &PlantSample) {
        self.last_fw_status = Some(*s);
        let t_us = self.tick * self.tick_us();
        if let Some(log) = &mut self.log {
            log.push(crate::log::Record::Status { t_us, status: *s });
        }
        // The status of tick k carries the estimate from the sample of tick k.
        if s.state != WireState::Boot {
            let err = f64::from(s.velocity_mmps) * 1e-3 - sample.piston_velocity_mps;
            self.vel_err_sq += err * err;
            self.vel_n += 1;
        }
        self.failsafe.on_status(s);
    }

    /// One tick; returns `Ok(false)` when the run is complete.
    pub fn tick(&mut self) -> Result<bool, HostError> {
        if self.plant.finished() {
            return Ok(false);
        }
        let dt_us = self.tick_us();
        let now_us = self.tick * dt_us;
        if let Some(p) = &mut self.pacing {
            p.wait(self.tick, dt_us);
        }
        self.apply_injections(now_us);
        let sample = *self.plant.last_sample();

        let mut out: heapless::Vec<Frame, 5> = heapless::Vec::new();
        if let Some(f) = self.host_node_frame(now_us, &sample) {
            let _ = out.push(f);
        }
        self.stage.sense_into(now_us, &sample, &mut out);
        self.stats.frames_sent += out.len() as u64;
        if self.sim_clock {
            let _ = out.push(self.clock_frame(now_us, false));
            self.stats.sim_clock_frames += 1;
        }
        if let Some(log) = &mut self.log {
            for f in &out {
                log.push(crate::log::Record::Frame {
                    t_us: now_us,
                    dir: crate::log::Dir::HostToFirmware,
                    frame: *f,
                    rx_ns: 0,
                });
            }
        }
        self.exchange(now_us, &out, &sample)?;

        let loads = self.stage.loads_for_interval(now_us);
        let tick_us = self.tick_us();
        self.failsafe.observe(
            now_us,
            tick_us,
            &self.stage,
            &loads,
            self.last_fw_status.as_ref(),
            &mut self.pending_onsets,
        );
        self.applied = loads;
        let new_sample = *self.plant.tick(&loads);
        self.stage.end_tick(self.plant.tick_s(), &new_sample);
        if let Some(log) = &mut self.log {
            let state = self.stage.pending_state();
            if state != self.logged_state {
                log.push(crate::log::Record::StateChange {
                    t_us: now_us,
                    from: self.logged_state as u8,
                    to: state as u8,
                    faults: self.last_fw_status.map_or(0, |s| s.faults),
                });
                self.logged_state = state;
            }
            log.push(crate::log::Record::Plant {
                t_us: now_us + dt_us,
                plant: crate::log::plant_record(&new_sample, &loads),
            });
        }
        self.tick += 1;
        Ok(true)
    }

    fn clock_frame(&mut self, time_us: u64, end: bool) -> Frame {
        sim_clock_frame(self.corner, &mut self.clock_counter, time_us, end)
    }

    /// Ends the run on the bus: in lockstep, a SIM_CLOCK with the end flag at the time reached
    /// (a firmware started for one run then exits; not logged, as it is not a tick). Call once,
    /// after the last tick (also when the run was stopped early).
    pub fn finish(&mut self) -> Result<(), HostError> {
        if !self.sim_clock {
            return Ok(());
        }
        let end = self.clock_frame(self.tick * self.tick_us(), true);
        match &mut self.transport {
            Transport::Loopback { bus, .. } => bus.send_to_firmware(end),
            Transport::Can { host, .. } => host.send(&end)?,
        }
        Ok(())
    }

    /// Steps 2–4 of the tick over the transport.
    fn exchange(
        &mut self,
        now_us: u64,
        out: &[Frame],
        sample: &PlantSample,
    ) -> Result<(), HostError> {
        match &mut self.transport {
            Transport::Loopback { bus, fw } => {
                // A tick's frames reach the other side within the tick and in order, so the
                // queues are empty between ticks and the firmware takes this tick's frames as
                // they are: they go to it straight, and its frames straight back, when the
                // queue holds nothing else (it holds the end-of-run clock frame only after the
                // last tick). The same frames, in the same order, as through the queues.
                let received: firmware::core::Outbox = if bus.is_idle() {
                    if self.firmware_dead {
                        heapless::Vec::new()
                    } else {
                        fw.step(now_us, out)
                    }
                } else {
                    for f in out {
                        bus.send_to_firmware(*f);
                    }
                    let mut rx: heapless::Vec<Frame, { crate::bus::LOOPBACK_DEPTH }> =
                        heapless::Vec::new();
                    while let Some(f) = bus.recv_at_firmware() {
                        let _ = rx.push(f);
                    }
                    if self.firmware_dead {
                        heapless::Vec::new()
                    } else {
                        fw.step(now_us, &rx)
                    }
                };
                for f in &received {
                    self.host_receive(now_us, f, sample, 0);
                }
                Ok(())
            }
            Transport::Can { .. } => self.exchange_can(now_us, out, sample),
        }
    }

    /// Deadline misses so far (cheap: for status reports from the real-time loop).
    pub fn deadline_misses(&self) -> u64 {
        self.pacing
            .as_ref()
            .map_or(0, crate::realtime::pacing::Pacing::misses)
    }

    /// The statistics so far (allocates: not for the per-tick path).
    pub fn stats(&self) -> LoopStats {
        let mut s = self.stats.clone();
        let fw_errors = self
            .firmware()
            .map_or(0, |fw| u64::from(fw.counters().e2e_errors));
        s.e2e_errors = fw_errors + self.stage.e2e_errors() + self.host_e2e_errors;
        if let Transport::Loopback { bus, .. } = &self.transport {
            s.dropped_frames += bus.dropped();
        }
        s.failsafe_events = self.failsafe.events(self.plant.time_s());
        s.velocity_estimate_rms_error_mps = if self.vel_n > 0 {
            (self.vel_err_sq / self.vel_n as f64).sqrt()
        } else {
            0.0
        };
        let t = self.plant.time_s();
        let load_pct = |frames: u64| {
            if t > 0.0 {
                frames as f64 * f64::from(WORST_CASE_FRAME_BITS) / (t * 1e6) * 100.0
            } else {
                0.0
            }
        };
        s.bus_load_pct = load_pct(s.frames_sent + s.frames_received);
        s.sim_clock_load_pct = load_pct(s.sim_clock_frames);
        s.round_trip_us = self
            .rtt
            .as_ref()
            .and_then(|h| h.summary())
            .map(|l| (l.p50, l.p99, l.max));
        if let Some(p) = &self.pacing {
            s.loop_lateness_us = p.lateness().map(|l| (l.p50, l.p99, l.max));
            s.loop_lateness_histogram_us = p.histogram().nonzero_bins_us();
            s.deadline_misses = p.misses();
        }
        s
    }
}
