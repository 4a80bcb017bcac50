//! The closed loop in lockstep: plant + power stage + host node + firmware over the loopback bus.
//!
//! Tick `k` at `t_k = k·1 ms`, in this fixed order (replays depend on it):
//! 1. due injections take effect;
//! 2. the stage samples the plant state at `t_k` → PHASE_VOLTAGE, PHASE_CURRENT (+ STAGE_STATUS);
//!    the host node adds HOST_CONTROL every 10 ms; all go on the bus;
//! 3. the firmware steps at `t_k` on what it received → LOAD_COMMAND (+ FW_STATUS);
//! 4. the stage and the host node receive; a valid LOAD_COMMAND becomes pending in the stage;
//! 5. the stage gives the loads for `[t_k, t_k+1]`: the command of tick `k−1` (one tick of delay),
//!    or short circuit if it has had no valid command for more than 5 ms;
//! 6. the plant integrates the interval; the stage latches the pending command.
//!
//! A fail-safe event is recorded when all three phases are shorted *because of a fault* (the
//! applied command carries the Fault state, or the stage's own short engaged), with its latency
//! from the fault's onset (the injection time for injected faults).

use crate::bus::LoopbackBus;
use crate::inject::{FaultKind, Injection};
use crate::params::RunParams;
use crate::stage::{PowerStage, StageParams};
use crate::summary::FailsafeEvent;
use firmware::protocol::{
    decode, encode, Frame, HostControl, Kind, Message, WireMode, WireState, WORST_CASE_FRAME_BITS,
};
use firmware::{Corner, Faults, Firmware, State};
use models::{PhaseLoads, PlantSample, SimConfig, Simulation};

/// The controller the host asks the firmware for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Controller {
    /// Track the hydraulic reference curve.
    Comfort,
    /// `R_L = R_i`.
    Harvest,
    /// Blend with weight 0–1.
    Blend(f64),
    /// Skyhook.
    Skyhook,
}

impl Controller {
    /// Parses `comfort|harvest|blend:W|skyhook`.
    pub fn parse(text: &str) -> Result<Self, crate::error::HostError> {
        let bad = |why: String| crate::error::HostError::BadValue {
            option: "--controller",
            why,
        };
        match text {
            "comfort" => Ok(Self::Comfort),
            "harvest" => Ok(Self::Harvest),
            "skyhook" => Ok(Self::Skyhook),
            _ => {
                let w = text.strip_prefix("blend:").ok_or_else(|| {
                    bad(format!(
                        "`{text}`: expected comfort, harvest, blend:W (0 ≤ W ≤ 1) or skyhook"
                    ))
                })?;
                let w: f64 = w
                    .parse()
                    .map_err(|_| bad(format!("`{w}` in `{text}` is not a number")))?;
                if !(0.0..=1.0).contains(&w) {
                    return Err(bad(format!("blend weight {w} must be between 0 and 1")));
                }
                Ok(Self::Blend(w))
            }
        }
    }

    /// The name as given on the command line.
    pub fn name(&self) -> String {
        match self {
            Self::Comfort => "comfort".into(),
            Self::Harvest => "harvest".into(),
            Self::Blend(w) => format!("blend:{w}"),
            Self::Skyhook => "skyhook".into(),
        }
    }

    fn wire(&self) -> (WireMode, u8) {
        match self {
            Self::Comfort => (WireMode::Comfort, 0),
            Self::Harvest => (WireMode::Harvest, 0),
            Self::Blend(w) => (WireMode::Blend, (w * 255.0).round() as u8),
            Self::Skyhook => (WireMode::Skyhook, 0),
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
}

/// Statistics only a closed-loop run has.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopStats {
    /// Frames the host side (stage + host node) sent.
    pub frames_sent: u64,
    /// Frames the host side received.
    pub frames_received: u64,
    /// E2E errors: firmware + stage + host node.
    pub e2e_errors: u64,
    /// Fail-safe events.
    pub failsafe_events: Vec<FailsafeEvent>,
    /// Frames dropped on a full queue.
    pub dropped_frames: u64,
    /// rms of (estimated − true) piston velocity at the sampling instants, m/s.
    pub velocity_estimate_rms_error_mps: f64,
    /// Bus load of all frames at their worst-case length, % of 1 Mbit/s.
    pub bus_load_pct: f64,
}

/// A closed-loop run in progress.
pub struct ClosedLoop {
    sim: Simulation,
    stage: PowerStage,
    fw: Firmware,
    bus: LoopbackBus,
    controller: Controller,
    corner: Corner,
    injections: Vec<Injection>,
    next_injection: usize,
    pending_onsets: Vec<(u64, FaultKind)>,
    firmware_dead: bool,
    host_silent: bool,
    host_counter: u8,
    host_status_e2e: firmware::e2e::E2eChannel,
    host_e2e_errors: u64,
    last_fw_status: Option<firmware::protocol::FwStatus>,
    in_episode: bool,
    stats: LoopStats,
    vel_err_sq: f64,
    vel_n: u64,
    tick: u64,
}

/// HOST_CONTROL period, µs.
const HOST_PERIOD_US: u64 = 10_000;

impl ClosedLoop {
    /// Sets up the run.
    pub fn new(cfg: ClosedLoopConfig) -> Self {
        let mut injections = cfg.injections;
        injections.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let fw = Firmware::new(cfg.params.firmware_config(cfg.corner));
        Self {
            sim: Simulation::new(cfg.sim),
            stage: PowerStage::new(StageParams::default(), cfg.corner),
            fw,
            bus: LoopbackBus::new(),
            controller: cfg.controller,
            corner: cfg.corner,
            injections,
            next_injection: 0,
            pending_onsets: Vec::new(),
            firmware_dead: false,
            host_silent: false,
            host_counter: 0,
            host_status_e2e: firmware::e2e::E2eChannel::new(),
            host_e2e_errors: 0,
            last_fw_status: None,
            in_episode: false,
            stats: LoopStats::default(),
            vel_err_sq: 0.0,
            vel_n: 0,
            tick: 0,
        }
    }

    /// The physics run.
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The firmware core.
    pub fn firmware(&self) -> &Firmware {
        &self.fw
    }

    /// The power stage.
    pub fn stage(&self) -> &PowerStage {
        &self.stage
    }

    fn tick_us(&self) -> u64 {
        (self.sim.tick_s() * 1e6).round() as u64
    }

    fn apply_injections(&mut self, now_us: u64) {
        while let Some(inj) = self.injections.get(self.next_injection).copied() {
            let at_us = (inj.at_s * 1e6).round() as u64;
            if at_us > now_us {
                break;
            }
            self.next_injection += 1;
            self.pending_onsets.push((at_us, inj.kind));
            let s = &mut self.stage.inject;
            match inj.kind {
                FaultKind::FirmwareSilent => self.firmware_dead = true,
                FaultKind::SensorSilent => s.sensor_silent = true,
                FaultKind::HostSilent => self.host_silent = true,
                FaultKind::Crc => s.bad_crc = true,
                FaultKind::Counter => s.stuck_counter = true,
                FaultKind::Overvoltage => s.overvoltage = true,
                FaultKind::Overtemp => s.overtemp = true,
                FaultKind::Saturated => s.saturated = true,
                FaultKind::BusOff => self.fw.on_bus_error(now_us, firmware::BusError::BusOff),
            }
        }
    }

    fn host_node_frames(&mut self, now_us: u64, sample: &PlantSample) -> Option<Frame> {
        if self.host_silent || now_us % HOST_PERIOD_US != 0 {
            return None;
        }
        let (mode, blend_weight) = self.controller.wire();
        let body_mmps = (sample.state.sprung_velocity_mps * 1000.0)
            .round()
            .clamp(-32768.0, 32767.0) as i16;
        let msg = Message::HostControl(HostControl {
            mode,
            blend_weight,
            body_velocity_mmps: body_mmps,
            enable: true,
            fault_reset: false,
        });
        let f = encode(&msg, self.corner, self.host_counter);
        self.host_counter = (self.host_counter + 1) & 0x0F;
        Some(f)
    }

    fn host_node_receive(&mut self, frame: &Frame) {
        if Kind::from_id(frame.id, self.corner) != Some(Kind::FwStatus) {
            return;
        }
        match decode(frame, self.corner) {
            Ok(d) => {
                let v = self.host_status_e2e.received(d.counter);
                if !matches!(v, firmware::e2e::Verdict::Good) {
                    self.host_e2e_errors += 1;
                }
                if let (true, Message::FwStatus(s)) = (v.accept(), d.message) {
                    self.last_fw_status = Some(s);
                }
            }
            Err(_) => {
                self.host_status_e2e.corrupted();
                self.host_e2e_errors += 1;
            }
        }
    }

    fn fault_name(&self) -> String {
        let faults = self.fw.faults().faults_only();
        if !faults.is_empty() && self.fw.state() == State::Fault {
            let names: Vec<&str> = Faults::NAMES
                .iter()
                .filter(|(f, _)| faults.contains(*f) && !f.is_empty())
                .map(|(_, n)| *n)
                .collect();
            return names.join("+");
        }
        if self.stage.hardware_short() {
            return "stage_timeout".into();
        }
        "unknown".into()
    }

    fn detect_failsafe(&mut self, now_us: u64, loads: &PhaseLoads) {
        let faulted = self.stage.hardware_short() && self.stage.applied_state() != WireState::Boot
            || self.stage.applied_state() == WireState::Fault;
        let all_short = loads.resistance_ohm.iter().all(|r| *r == 0.0);
        match (self.in_episode, faulted && all_short) {
            (false, true) => {
                let (onset_us, kind) = if self.pending_onsets.is_empty() {
                    let t = self
                        .fw
                        .transitions()
                        .filter(|t| t.to == State::Fault)
                        .last()
                        .map_or(now_us, |t| t.time_us);
                    (t, None)
                } else {
                    let (t, k) = self.pending_onsets.remove(0);
                    (t, Some(k))
                };
                let mut fault = self.fault_name();
                if fault == "unknown" {
                    fault = kind.map_or("unknown", FaultKind::name).to_string();
                }
                self.stats.failsafe_events.push(FailsafeEvent {
                    t_s: now_us as f64 * 1e-6,
                    fault,
                    latency_ms: now_us.saturating_sub(onset_us) as f64 * 1e-3,
                });
                self.in_episode = true;
            }
            (true, false) if !faulted => self.in_episode = false,
            _ => {}
        }
    }

    /// One tick; returns false when the run is complete.
    pub fn tick(&mut self) -> bool {
        if self.sim.finished() {
            return false;
        }
        let dt_us = self.tick_us();
        let now_us = self.tick * dt_us;
        self.apply_injections(now_us);
        let sample = *self.sim.last_sample();

        for f in self.stage.sense(now_us, &sample) {
            self.bus.send_to_firmware(f);
            self.stats.frames_sent += 1;
        }
        if let Some(f) = self.host_node_frames(now_us, &sample) {
            self.bus.send_to_firmware(f);
            self.stats.frames_sent += 1;
        }
        let mut rx: heapless::Vec<Frame, { crate::bus::LOOPBACK_DEPTH }> = heapless::Vec::new();
        while let Some(f) = self.bus.recv_at_firmware() {
            let _ = rx.push(f);
        }
        if !self.firmware_dead {
            for f in self.fw.step(now_us, &rx) {
                self.bus.send_to_host(f);
            }
            if self.tick > 0 {
                let err = f64::from(self.fw.estimated_velocity_mps()) - sample.piston_velocity_mps;
                self.vel_err_sq += err * err;
                self.vel_n += 1;
            }
        }
        while let Some(f) = self.bus.recv_at_host() {
            self.stats.frames_received += 1;
            self.stage.on_frame(now_us, &f);
            self.host_node_receive(&f);
        }
        let loads = self.stage.loads_for_interval(now_us);
        self.detect_failsafe(now_us, &loads);
        let new_sample = *self.sim.tick(&loads);
        self.stage.end_tick(self.sim.tick_s(), &new_sample);
        self.tick += 1;
        true
    }

    /// The statistics so far.
    pub fn stats(&self) -> LoopStats {
        let mut s = self.stats.clone();
        s.e2e_errors = u64::from(self.fw.counters().e2e_errors)
            + self.stage.e2e_errors()
            + self.host_e2e_errors;
        s.dropped_frames = self.bus.dropped();
        s.velocity_estimate_rms_error_mps = if self.vel_n > 0 {
            (self.vel_err_sq / self.vel_n as f64).sqrt()
        } else {
            0.0
        };
        let t = self.sim.time_s();
        s.bus_load_pct = if t > 0.0 {
            (s.frames_sent + s.frames_received) as f64 * f64::from(WORST_CASE_FRAME_BITS)
                / (t * 1e6)
                * 100.0
        } else {
            0.0
        };
        s
    }
}
