//! The sans-IO firmware core: frames and time in, frames out.
//!
//! Drivers call [`Firmware::on_frame`] for every received frame (with its receive time),
//! [`Firmware::on_bus_error`] for controller errors, and [`Firmware::tick`] once per millisecond;
//! [`Firmware::step`] does both for a batch. Time is always an argument: the core never reads a
//! clock, so the same inputs give the same outputs bit for bit (the basis of `replay --verify`).
//!
//! Tick order: watchdog → fresh sensor pair (checks, velocity estimate) → timeouts → E2E →
//! temperature → bus → state machine → schedule (Active only) → LOAD_COMMAND (+ FW_STATUS).
//! A fault found in a tick makes that tick's LOAD_COMMAND a short circuit.

use crate::config::Config;
#[cfg(feature = "sim-clock")]
use crate::e2e::ClockChannel;
use crate::e2e::{E2eChannel, Verdict};
use crate::estimator::Estimator;
use crate::protocol::{
    decode, encode, DecodeError, Frame, FwStatus, HostControl, Kind, LoadCommand, LoadResistance,
    Message, PhaseCurrent, PhaseVoltage, StageStatus, WireMode,
};
use crate::safety::{Event, Faults, State, StateMachine, Transition};
use crate::scheduler::{schedule, Mode};

/// CAN controller errors a driver reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusError {
    /// The controller went bus-off.
    BusOff,
    /// The controller became error-passive.
    ErrorPassive,
}

/// Frame counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Frames handed to [`Firmware::on_frame`].
    pub frames_received: u32,
    /// Frames whose data were used.
    pub frames_accepted: u32,
    /// E2E errors: bad CRC, wrong length, out-of-range field, repeated or skipped counter, on
    /// the identifiers this firmware receives.
    pub e2e_errors: u32,
    /// Frames not addressed to this firmware (other corners, other devices, its own kinds).
    pub foreign_frames: u32,
    /// Frames of a kind this firmware takes in, but not now: a SIM_CLOCK where no simulation
    /// clock drives the node (real time, or a build without the `sim-clock` feature), a clock
    /// that starts no simulation. Ignored.
    pub unexpected_frames: u32,
    /// Frames produced by [`Firmware::tick`].
    pub frames_sent: u32,
}

/// What one tick sends: FW_STATUS when due (every status period), then LOAD_COMMAND.
pub type Outbox = heapless::Vec<Frame, 2>;

/// The firmware core.
#[derive(Debug, Clone)]
pub struct Firmware {
    cfg: Config,
    sm: StateMachine,
    latched: Faults,
    warnings: Faults,
    last_condition_us: Option<u64>,
    ch_voltage: E2eChannel,
    ch_current: E2eChannel,
    ch_host: E2eChannel,
    ch_stage: E2eChannel,
    #[cfg(feature = "sim-clock")]
    ch_clock: ClockChannel,
    voltage: Option<(u64, PhaseVoltage)>,
    current: Option<(u64, PhaseCurrent)>,
    fresh_voltage: bool,
    fresh_current: bool,
    last_sensor_us: Option<u64>,
    host: Option<(u64, HostControl)>,
    reset_requested: bool,
    stage: Option<StageStatus>,
    pending_bus_error: bool,
    pending_clock_lost: bool,
    e2e_tripped: bool,
    estimator: Estimator,
    loads: [LoadResistance; 3],
    load_power_w: f32,
    last_tick_us: Option<u64>,
    next_status_us: u64,
    tx_counter_load: u8,
    tx_counter_status: u8,
    counters: Counters,
}

impl Firmware {
    /// A firmware in Boot, commanding short circuit.
    pub fn new(cfg: Config) -> Self {
        Self {
            cfg,
            sm: StateMachine::new(),
            latched: Faults::NONE,
            warnings: Faults::NONE,
            last_condition_us: None,
            ch_voltage: E2eChannel::new(),
            ch_current: E2eChannel::new(),
            ch_host: E2eChannel::new(),
            ch_stage: E2eChannel::new(),
            #[cfg(feature = "sim-clock")]
            ch_clock: ClockChannel::new(),
            voltage: None,
            current: None,
            fresh_voltage: false,
            fresh_current: false,
            last_sensor_us: None,
            host: None,
            reset_requested: false,
            stage: None,
            pending_bus_error: false,
            pending_clock_lost: false,
            e2e_tripped: false,
            estimator: Estimator::new(),
            loads: [LoadResistance::SHORT; 3],
            load_power_w: 0.0,
            last_tick_us: None,
            next_status_us: 0,
            tx_counter_load: 0,
            tx_counter_status: 0,
            counters: Counters::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.sm.state()
    }

    /// Latched faults (plus warnings).
    pub fn faults(&self) -> Faults {
        self.latched.union(self.warnings)
    }

    /// The last velocity estimate, m/s.
    pub fn estimated_velocity_mps(&self) -> f32 {
        self.estimator.velocity_mps()
    }

    /// The loads of the last LOAD_COMMAND.
    pub fn loads(&self) -> [LoadResistance; 3] {
        self.loads
    }

    /// Frame counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The recorded state transitions, oldest first.
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.sm.trace()
    }

    /// Transitions ever made.
    pub fn total_transitions(&self) -> u32 {
        self.sm.total_transitions()
    }

    fn channel(&mut self, kind: Kind) -> Option<&mut E2eChannel> {
        match kind {
            Kind::PhaseVoltage => Some(&mut self.ch_voltage),
            Kind::PhaseCurrent => Some(&mut self.ch_current),
            Kind::HostControl => Some(&mut self.ch_host),
            Kind::StageStatus => Some(&mut self.ch_stage),
            _ => None,
        }
    }

    /// After a frame on a supervised channel: counts its E2E error (any verdict but good), and
    /// notes whether the channel's count is at the fault threshold (the fault is raised at the
    /// next tick even if good frames bring the count down before).
    fn supervised(&mut self, verdict: Verdict, faulted: bool) {
        self.e2e_tripped |= faulted;
        if verdict != Verdict::Good {
            self.counters.e2e_errors = self.counters.e2e_errors.wrapping_add(1);
        }
    }

    /// A frame of a kind the firmware takes in, that it ignores now (see
    /// [`Counters::unexpected_frames`]); the driver's call.
    pub fn on_unexpected_frame(&mut self) {
        self.counters.frames_received = self.counters.frames_received.wrapping_add(1);
        self.counters.unexpected_frames = self.counters.unexpected_frames.wrapping_add(1);
    }

    /// Takes one received frame (receive time `now_us`).
    pub fn on_frame(&mut self, now_us: u64, frame: &Frame) {
        let corner = self.cfg.corner;
        let Some(kind) = Kind::from_id(frame.id, corner) else {
            self.counters.frames_received = self.counters.frames_received.wrapping_add(1);
            self.counters.foreign_frames = self.counters.foreign_frames.wrapping_add(1);
            return;
        };
        if kind == Kind::SimClock {
            self.on_clock_frame(frame);
            return;
        }
        self.counters.frames_received = self.counters.frames_received.wrapping_add(1);
        let threshold = self.cfg.limits.e2e_fault_threshold;
        let Some(channel) = self.channel(kind) else {
            // Our own outbound kinds, or rig frames: not for the firmware.
            self.counters.foreign_frames = self.counters.foreign_frames.wrapping_add(1);
            return;
        };
        let decoded = match decode(frame, corner) {
            Ok(d) => d,
            Err(DecodeError::UnknownId) => return,
            Err(_) => {
                let verdict = channel.corrupted();
                let faulted = channel.faulted(threshold);
                self.supervised(verdict, faulted);
                return;
            }
        };
        let verdict = channel.received(decoded.counter);
        let faulted = channel.faulted(threshold);
        self.supervised(verdict, faulted);
        if !verdict.accept() {
            return;
        }
        self.counters.frames_accepted = self.counters.frames_accepted.wrapping_add(1);
        match decoded.message {
            Message::PhaseVoltage(m) => {
                self.voltage = Some((now_us, m));
                self.fresh_voltage = true;
            }
            Message::PhaseCurrent(m) => {
                self.current = Some((now_us, m));
                self.fresh_current = true;
            }
            Message::HostControl(m) => {
                self.host = Some((now_us, m));
                self.reset_requested |= m.fault_reset;
            }
            Message::StageStatus(m) => self.stage = Some(m),
            _ => {}
        }
    }

    /// SIM_CLOCK: supervised like any input (counter, and time that only goes forward), its time
    /// the driver's business ([`crate::driver`]): the core takes its time as an argument.
    #[cfg(feature = "sim-clock")]
    fn on_clock_frame(&mut self, frame: &Frame) {
        self.counters.frames_received = self.counters.frames_received.wrapping_add(1);
        let threshold = self.cfg.limits.e2e_fault_threshold;
        let verdict = match decode(frame, self.cfg.corner) {
            Ok(crate::protocol::Decoded {
                message: Message::SimClock(c),
                counter,
            }) => self.ch_clock.received(counter, c.time_us, c.end),
            _ => self.ch_clock.corrupted(),
        };
        let faulted = self.ch_clock.channel().faulted(threshold);
        self.supervised(verdict, faulted);
        if verdict.accept() {
            self.counters.frames_accepted = self.counters.frames_accepted.wrapping_add(1);
        }
    }

    /// SIM_CLOCK in a build without the simulation clock: not an input of this firmware.
    #[cfg(not(feature = "sim-clock"))]
    fn on_clock_frame(&mut self, _frame: &Frame) {
        self.on_unexpected_frame();
    }

    /// The clock's supervision, as the driver needs it to decide whether a clock is a tick.
    #[cfg(feature = "sim-clock")]
    pub fn clock_channel(&self) -> &ClockChannel {
        &self.ch_clock
    }

    /// A CAN controller error (the driver's report).
    pub fn on_bus_error(&mut self, _now_us: u64, _error: BusError) {
        self.pending_bus_error = true;
    }

    /// The driver lost its lockstep host (no SIM_CLOCK within its wall-clock bound): the next
    /// tick raises [`Faults::CLOCK_LOST`].
    pub fn on_clock_lost(&mut self) {
        self.pending_clock_lost = true;
    }

    /// Frames then one tick.
    pub fn step(&mut self, now_us: u64, received: &[Frame]) -> Outbox {
        for f in received {
            self.on_frame(now_us, f);
        }
        self.tick(now_us)
    }

    fn requested_mode(&self) -> Option<Mode> {
        let (_, host) = self.host?;
        if !host.enable {
            return None;
        }
        match host.mode {
            WireMode::Standby => None,
            WireMode::Comfort => Some(Mode::Comfort),
            WireMode::Harvest => Some(Mode::Harvest),
            WireMode::Blend => Some(Mode::Blend {
                weight: f32::from(host.blend_weight) / 255.0,
            }),
            WireMode::Skyhook => Some(Mode::Skyhook {
                body_velocity_mps: f32::from(host.body_velocity_mmps) * 1e-3,
            }),
        }
    }

    /// One control tick at `now_us`.
    pub fn tick(&mut self, now_us: u64) -> Outbox {
        let lim = self.cfg.limits;
        let mut conditions = Faults::NONE;

        // Watchdog: the loop itself was late.
        if let Some(last) = self.last_tick_us {
            if now_us.saturating_sub(last) > u64::from(lim.watchdog_ms) * 1000 {
                conditions.insert(Faults::WATCHDOG);
            }
        }
        self.last_tick_us = Some(now_us);

        // A fresh synchronous sensor pair: plausibility, then the estimate.
        let mut new_sample = false;
        if self.fresh_voltage && self.fresh_current {
            if let (Some((tv, v)), Some((ti, i))) = (self.voltage, self.current) {
                new_sample = true;
                let t = tv.max(ti);
                self.last_sensor_us = Some(t);
                if v.saturated || i.saturated {
                    conditions.insert(Faults::SATURATED);
                }
                let volts = v.volts();
                let amps = i.amps();
                if volts.iter().any(|x| libm::fabsf(*x) > lim.overvoltage_v) {
                    conditions.insert(Faults::OVERVOLTAGE);
                }
                if amps.iter().any(|x| libm::fabsf(*x) > lim.max_current_a) {
                    conditions.insert(Faults::IMPLAUSIBLE);
                }
                let vel = self.estimator.update(t, volts, amps, &self.cfg.damper);
                if libm::fabsf(vel) > lim.max_velocity_mps {
                    conditions.insert(Faults::IMPLAUSIBLE);
                }
                let p: f32 = volts.iter().zip(amps.iter()).map(|(v, i)| v * i).sum();
                self.load_power_w = if p > 0.0 { p } else { 0.0 };
            }
            self.fresh_voltage = false;
            self.fresh_current = false;
        }

        // Timeouts, armed by the first valid frame of their kind.
        if let Some(t) = self.last_sensor_us {
            if now_us.saturating_sub(t) > u64::from(lim.sensor_timeout_ms) * 1000 {
                conditions.insert(Faults::SENSOR_TIMEOUT);
            }
        }
        if let Some((t, _)) = self.host {
            if now_us.saturating_sub(t) > u64::from(lim.host_timeout_ms) * 1000 {
                conditions.insert(Faults::HOST_TIMEOUT);
            }
        }
        let thr = lim.e2e_fault_threshold;
        let channels = [
            self.ch_voltage,
            self.ch_current,
            self.ch_host,
            self.ch_stage,
            #[cfg(feature = "sim-clock")]
            *self.ch_clock.channel(),
        ];
        if self.e2e_tripped || channels.iter().any(|c| c.faulted(thr)) {
            conditions.insert(Faults::E2E);
        }
        self.e2e_tripped = false;
        self.warnings = Faults::NONE;
        if let Some(stage) = self.stage {
            let temp_c = f32::from(stage.coil_temp_decidegc) * 0.1;
            if temp_c > lim.overtemp_c {
                conditions.insert(Faults::OVERTEMP);
            } else if temp_c > lim.overtemp_warning_c {
                self.warnings = Faults::OVERTEMP_WARNING;
            }
        }
        if self.pending_bus_error {
            conditions.insert(Faults::BUS);
            self.pending_bus_error = false;
        }
        if self.pending_clock_lost {
            conditions.insert(Faults::CLOCK_LOST);
            self.pending_clock_lost = false;
        }

        // State machine.
        if !conditions.is_empty() {
            self.latched.insert(conditions);
            self.last_condition_us = Some(now_us);
            self.sm.handle(now_us, Event::Fault(conditions));
        } else {
            if new_sample {
                self.sm.handle(now_us, Event::SensorsValid);
            }
            let quiet = self
                .last_condition_us
                .is_none_or(|t| now_us.saturating_sub(t) >= u64::from(lim.reset_quiet_ms) * 1000);
            if self.reset_requested && quiet && self.sm.handle(now_us, Event::Reset).is_some() {
                self.latched = Faults::NONE;
            }
            let event = if self.requested_mode().is_some() {
                Event::Enable
            } else {
                Event::Disable
            };
            self.sm.handle(now_us, event);
        }
        self.reset_requested = false;

        // Outputs: anything but short circuit only in Active.
        self.loads = match (self.sm.state(), self.requested_mode()) {
            (State::Active, Some(mode)) => {
                if new_sample {
                    schedule(
                        &self.cfg,
                        mode,
                        self.estimator.velocity_mps(),
                        &self.estimator.emf_v(),
                    )
                } else {
                    self.loads
                }
            }
            _ => [LoadResistance::SHORT; 3],
        };
        self.encode_outputs(now_us)
    }

    fn encode_outputs(&mut self, now_us: u64) -> Outbox {
        let corner = self.cfg.corner;
        let state = self.sm.state();
        let mut out = Outbox::new();
        // FW_STATUS (when due) goes first and LOAD_COMMAND last, so that a receiver that waits
        // for the LOAD_COMMAND of a tick has the whole tick's output when it arrives.
        if now_us >= self.next_status_us {
            let period = u64::from(self.cfg.limits.status_period_ms.max(1)) * 1000;
            self.next_status_us =
                if self.next_status_us == 0 || now_us - self.next_status_us >= period {
                    now_us + period
                } else {
                    self.next_status_us + period
                };
            let mmps = self.estimator.velocity_mps() * 1000.0;
            let status = Message::FwStatus(FwStatus {
                state: state.wire(),
                faults: self.faults().bits(),
                velocity_mmps: mmps.clamp(-32768.0, 32767.0) as i16,
                load_power_half_w: (self.load_power_w * 2.0).clamp(0.0, 255.0) as u8,
            });
            // Capacity 2 holds both frames: the pushes cannot fail.
            let _ = out.push(encode(&status, corner, self.tx_counter_status));
            self.tx_counter_status = (self.tx_counter_status + 1) & 0x0F;
        }
        let cmd = Message::LoadCommand(LoadCommand {
            load: self.loads,
            state: state.wire(),
        });
        let _ = out.push(encode(&cmd, corner, self.tx_counter_load));
        self.tx_counter_load = (self.tx_counter_load + 1) & 0x0F;
        self.counters.frames_sent = self.counters.frames_sent.wrapping_add(out.len() as u32);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The firmware's memory budget: the whole firmware state, buffers included, within 4 KiB.
    #[test]
    fn state_fits_in_4_kib() {
        let size = core::mem::size_of::<Firmware>();
        extern crate std;
        std::eprintln!("size_of::<Firmware>() = {size} bytes");
        assert!(size <= 4096, "Firmware is {size} bytes");
    }
}
