//! The power stage (hardware, part of the plant): samples the phase voltages and currents into
//! PHASE_VOLTAGE / PHASE_CURRENT frames, reports STAGE_STATUS, and applies the R_L of each valid
//! LOAD_COMMAND **one tick later** (a command received during tick k holds over tick k+1).
//!
//! It falls back to short circuit by itself when no valid LOAD_COMMAND (CRC, counter, range)
//! arrived for more than its command timeout (5 ms, docs/contract.md §4.4; `[stage]
//! command_timeout_ms` in the run parameters), and reports that in STAGE_STATUS: a dead firmware
//! fails safe. STAGE_STATUS goes out every 100 ms and, so that a change is seen at once,
//! immediately when the hardware short engages or releases, or the coil temperature crosses 150 °C
//! or 180 °C.
//!
//! Fault injection hooks live here too (the stage is where a bench would inject them).

use firmware::e2e::E2eChannel;
use firmware::protocol::{
    decode, encode, AliveCounter, Frame, Kind, Message, PhaseCurrent, PhaseVoltage, StageStatus,
    WireState,
};
use firmware::Corner;
use models::thermal::{CoilThermal, ThermalParams};
use models::{PhaseLoads, PlantSample};

/// Stage constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageParams {
    /// No valid LOAD_COMMAND for longer than this → hardware short, µs.
    pub command_timeout_us: u64,
    /// Voltage ADC full scale, V (beyond: saturated flag).
    pub voltage_full_scale_v: f64,
    /// Current ADC full scale, A (beyond: saturated flag).
    pub current_full_scale_a: f64,
    /// DC-link voltage reported, V.
    pub dc_link_v: f64,
    /// Coil thermal model.
    pub thermal: ThermalParams,
}

impl Default for StageParams {
    fn default() -> Self {
        Self {
            command_timeout_us: 5_000,
            voltage_full_scale_v: 600.0,
            current_full_scale_a: 32.0,
            dc_link_v: 48.0,
            thermal: ThermalParams::default(),
        }
    }
}

/// Faults a stage can be made to show (from `--inject`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageInjections {
    /// Send no PHASE_VOLTAGE / PHASE_CURRENT.
    pub sensor_silent: bool,
    /// Corrupt the CRC of every sensor frame.
    pub bad_crc: bool,
    /// Repeat the alive counter of every sensor frame.
    pub stuck_counter: bool,
    /// Add 450 V to the phase-a voltage reading.
    pub overvoltage: bool,
    /// Report a coil temperature of 200 °C.
    pub overtemp: bool,
    /// Set the ADC saturated flags.
    pub saturated: bool,
}

/// Up to three frames per tick (voltage, current, status).
pub type StageFrames = heapless::Vec<Frame, 3>;

/// The simulated power stage.
#[derive(Debug, Clone)]
pub struct PowerStage {
    params: StageParams,
    corner: Corner,
    applied: PhaseLoads,
    pending: Option<PhaseLoads>,
    pending_state: WireState,
    applied_state: WireState,
    last_valid_command_us: Option<u64>,
    hardware_short: bool,
    command_e2e: E2eChannel,
    e2e_errors: u64,
    tx_voltage: AliveCounter,
    tx_current: AliveCounter,
    tx_status: AliveCounter,
    next_status_us: u64,
    last_reported_band: u8,
    last_reported_short: bool,
    thermal: CoilThermal,
    /// Active injections.
    pub inject: StageInjections,
}

impl PowerStage {
    /// A stage at power-up: short circuit until the first valid command.
    pub fn new(params: StageParams, corner: Corner) -> Self {
        Self {
            params,
            corner,
            applied: PhaseLoads::SHORT,
            pending: None,
            pending_state: WireState::Boot,
            applied_state: WireState::Boot,
            last_valid_command_us: None,
            hardware_short: true,
            command_e2e: E2eChannel::new(),
            e2e_errors: 0,
            tx_voltage: AliveCounter::default(),
            tx_current: AliveCounter::default(),
            tx_status: AliveCounter::default(),
            next_status_us: 0,
            last_reported_band: 0,
            last_reported_short: true,
            thermal: CoilThermal::new(params.thermal),
            inject: StageInjections::default(),
        }
    }

    /// E2E errors seen on LOAD_COMMAND.
    pub fn e2e_errors(&self) -> u64 {
        self.e2e_errors
    }

    /// Whether the stage's own short circuit is engaged.
    pub fn hardware_short(&self) -> bool {
        self.hardware_short
    }

    /// Whether a valid LOAD_COMMAND was ever received (before that, the power-up short is no fault).
    pub fn ever_commanded(&self) -> bool {
        self.last_valid_command_us.is_some()
    }

    /// When the last valid LOAD_COMMAND arrived, µs.
    pub fn last_valid_command_us(&self) -> Option<u64> {
        self.last_valid_command_us
    }

    /// The firmware state carried by the last valid command received (pending or applied).
    pub fn pending_state(&self) -> WireState {
        self.pending_state
    }

    /// The firmware state carried by the command being applied.
    pub fn applied_state(&self) -> WireState {
        self.applied_state
    }

    /// Coil temperature, °C.
    pub fn coil_temperature_c(&self) -> f64 {
        self.thermal.temperature_c()
    }

    fn temperature_band(t: f64) -> u8 {
        if t > 180.0 {
            2
        } else if t > 150.0 {
            1
        } else {
            0
        }
    }

    /// Samples the plant at `now_us` into the frames to send, in bus order: STAGE_STATUS (when
    /// due), PHASE_VOLTAGE, PHASE_CURRENT. PHASE_CURRENT closes the sample (the firmware ticks on it).
    pub fn sense(&mut self, now_us: u64, sample: &PlantSample) -> StageFrames {
        let mut out = StageFrames::new();
        self.sense_into(now_us, sample, &mut out);
        out
    }

    /// [`PowerStage::sense`] into the caller's frames (the closed loop's tick: no copy of the
    /// frames from one buffer to the next). Frames beyond `out`'s capacity are not sent.
    pub fn sense_into<const N: usize>(
        &mut self,
        now_us: u64,
        sample: &PlantSample,
        out: &mut heapless::Vec<Frame, N>,
    ) {
        let mut volts = sample.terminal_voltage_v;
        if self.inject.overvoltage {
            volts[0] += 450.0;
        }
        let amps = sample.current_a;
        let sat_v = volts
            .iter()
            .any(|v| v.abs() > self.params.voltage_full_scale_v);
        let sat_i = amps
            .iter()
            .any(|a| a.abs() > self.params.current_full_scale_a);
        let mut v = PhaseVoltage::from_volts(volts.map(|x| x as f32));
        let mut i = PhaseCurrent::from_amps(amps.map(|x| x as f32));
        v.saturated |= sat_v || self.inject.saturated;
        i.saturated |= sat_i || self.inject.saturated;
        let temp_c = if self.inject.overtemp {
            200.0
        } else {
            self.thermal.temperature_c()
        };
        let band = Self::temperature_band(temp_c);
        let changed =
            band != self.last_reported_band || self.hardware_short != self.last_reported_short;
        if now_us >= self.next_status_us || changed {
            if now_us >= self.next_status_us {
                self.next_status_us = now_us + 100_000;
            }
            self.last_reported_band = band;
            self.last_reported_short = self.hardware_short;
            let status = Message::StageStatus(StageStatus {
                coil_temp_decidegc: (temp_c * 10.0).round().clamp(-32768.0, 32767.0) as i16,
                dc_link_decivolt: (self.params.dc_link_v * 10.0).round().clamp(0.0, 65535.0) as u16,
                hardware_short: self.hardware_short,
            });
            let _ = out.push(encode(&status, self.corner, self.tx_status.advance()));
        }
        if !self.inject.sensor_silent {
            for msg in [Message::PhaseVoltage(v), Message::PhaseCurrent(i)] {
                let counter = if matches!(msg, Message::PhaseVoltage(_)) {
                    &mut self.tx_voltage
                } else {
                    &mut self.tx_current
                };
                let value = if self.inject.stuck_counter {
                    counter.peek()
                } else {
                    counter.advance()
                };
                let mut frame = encode(&msg, self.corner, value);
                if self.inject.bad_crc {
                    frame.data[7] ^= 0x5A;
                }
                let _ = out.push(frame);
            }
        }
    }

    /// A frame from the bus; LOAD_COMMAND frames that pass E2E become pending.
    pub fn on_frame(&mut self, now_us: u64, frame: &Frame) {
        if Kind::from_id(frame.id, self.corner) != Some(Kind::LoadCommand) {
            return;
        }
        let Ok(d) = decode(frame, self.corner) else {
            self.command_e2e.corrupted();
            self.e2e_errors += 1;
            return;
        };
        let verdict = self.command_e2e.received(d.counter);
        if !matches!(verdict, firmware::e2e::Verdict::Good) {
            self.e2e_errors += 1;
        }
        if !verdict.accept() {
            return;
        }
        if let Message::LoadCommand(cmd) = d.message {
            self.pending = Some(PhaseLoads {
                resistance_ohm: cmd.load.map(|r| f64::from(r.ohm())),
            });
            self.pending_state = cmd.state;
            self.last_valid_command_us = Some(now_us);
        }
    }

    /// The loads for the interval starting at `now_us` (commands received before this tick),
    /// with the command timeout applied.
    pub fn loads_for_interval(&mut self, now_us: u64) -> PhaseLoads {
        let timed_out = self
            .last_valid_command_us
            .is_none_or(|t| now_us.saturating_sub(t) > self.params.command_timeout_us);
        self.hardware_short = timed_out;
        if timed_out {
            PhaseLoads::SHORT
        } else {
            self.applied
        }
    }

    /// End of the tick: the command received during it takes effect for the next interval;
    /// the coil temperature advances with the tick's coil loss.
    pub fn end_tick(&mut self, dt_s: f64, sample: &PlantSample) {
        if let Some(p) = self.pending.take() {
            self.applied = p;
            self.applied_state = self.pending_state;
        }
        self.thermal.step(dt_s, sample.coil_loss_w);
    }
}
