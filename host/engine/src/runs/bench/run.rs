//! One bench run as a loop over 1 ms ticks: [`BenchLoop`] holds everything the loop keeps, does
//! the work of a tick for the [`Phase`] it is in and feeds what happened to [`Phase::next`].
//! Nothing here allocates per tick (the accumulators are fixed-size; the log takes fixed-size
//! records).

use super::phase::{Event, Phase};
use super::{BenchOptions, BenchSummary, QuarterCarReport, ARM_MAX_MS, NO_FIRMWARE_MS};
use crate::bus::{BusEvent, FrameBus};
use crate::closed_loop::sim_clock_frame;
use crate::devices::host_node::HostNode;
use crate::devices::rig::{Profile, RigLimits, RAMP_S};
use crate::error::HostError;
use crate::log::{Dir, LogSink, Record};
use crate::realtime::pacing::Pacing;
use crate::realtime::runner::{RtContext, Status};
use firmware::protocol::{decode, encode, AliveCounter, Kind, Message, RigSetpoint, WireState};
use firmware::{Corner, Frame};
use models::{PhaseLoads, Simulation};
use std::time::{Duration, Instant};

/// Force–velocity bins of 0.05 m/s over ±2.5 m/s (the rig's velocity limit).
const BIN_MPS: f64 = 0.05;
const BINS: usize = 101;

/// What the real-time loop accumulates (fixed size: nothing allocates per tick).
pub(super) struct BenchAcc {
    v2_sum: f64,
    work: f64,
    n_v: u64,
    bins: [(f64, u64); BINS],
    power_sum: f64,
    power_n: u64,
    states: heapless::Vec<firmware::protocol::WireState, 8>,
    feedback_frames: u64,
    stopped_feedback: Option<f64>,
    hold_lateness_ms: Option<f64>,
    stopped_limit: Option<String>,
    /// Displacement of the last feedback, m.
    prev_fb: Option<f64>,
    /// The last measured force (the HIL input), N.
    force_n: f64,
    /// When the last feedback arrived.
    last_feedback: Option<Instant>,
    /// The firmware's state in the last FW_STATUS.
    fw_state: Option<firmware::protocol::WireState>,
    /// Before the profile starts (see [`super::ARM_MAX_MS`]): states are not collected.
    arming: bool,
    /// The firmware's state when the profile started.
    state_at_start: Option<firmware::protocol::WireState>,
}

impl BenchAcc {
    fn new() -> Self {
        Self {
            v2_sum: 0.0,
            work: 0.0,
            n_v: 0,
            bins: [(0.0, 0); BINS],
            power_sum: 0.0,
            power_n: 0,
            states: heapless::Vec::new(),
            feedback_frames: 0,
            stopped_feedback: None,
            hold_lateness_ms: None,
            stopped_limit: None,
            prev_fb: None,
            force_n: 0.0,
            last_feedback: None,
            fw_state: None,
            arming: true,
            state_at_start: None,
        }
    }

    /// The mean force of each non-empty velocity bin, (bin centre m/s, N).
    fn force_velocity(&self) -> Vec<(f64, f64)> {
        let centre = |b: usize| (b as f64 - (BINS / 2) as f64) * BIN_MPS;
        self.bins
            .iter()
            .enumerate()
            .filter(|(_, (_, n))| *n > 0)
            .map(|(b, (f, n))| (centre(b), f / *n as f64))
            .collect()
    }

    /// Takes in one RIG_FEEDBACK or FW_STATUS frame.
    fn take(&mut self, frame: &Frame, corner: Corner, in_window: bool) {
        match decode(frame, corner).map(|d| d.message) {
            Ok(Message::RigFeedback(fb)) => {
                self.feedback_frames += 1;
                self.last_feedback = Some(Instant::now());
                self.force_n = f64::from(fb.force());
                let zf = f64::from(fb.displacement_m());
                if let Some(zp) = self.prev_fb {
                    // The rig reports once per rig tick of 1 ms: its own time base, whatever the
                    // delivery jitter of the frames.
                    let vf = (zf - zp) / 1e-3;
                    if in_window {
                        self.v2_sum += vf * vf;
                        self.n_v += 1;
                        self.work += self.force_n * (zf - zp);
                        let b = ((vf / BIN_MPS).round() + (BINS / 2) as f64)
                            .clamp(0.0, (BINS - 1) as f64) as usize;
                        self.bins[b].0 += self.force_n;
                        self.bins[b].1 += 1;
                    }
                }
                self.prev_fb = Some(zf);
            }
            Ok(Message::FwStatus(st)) => {
                self.fw_state = Some(st.state);
                if self.arming {
                    return;
                }
                if !self.states.contains(&st.state) {
                    let _ = self.states.push(st.state);
                }
                if in_window {
                    self.power_sum += f64::from(st.load_power_half_w) * 0.5;
                    self.power_n += 1;
                }
            }
            _ => {}
        }
    }
}

/// RIG_SETPOINT for a displacement and velocity.
fn setpoint(z_m: f64, v_mps: f64) -> Message {
    Message::RigSetpoint(RigSetpoint::from_si(z_m as f32, v_mps as f32))
}

/// Where a tick's frames go: the log (with the tick's time) or not, and whether they are measured.
#[derive(Debug, Clone, Copy)]
struct Intake {
    /// Log what arrives (not while arming).
    logged: bool,
    /// The tick's log time, µs.
    t_us: u64,
    /// The tick is in the measuring window.
    in_window: bool,
}

impl Intake {
    /// Arming: nothing logged or measured.
    const ARMING: Intake = Intake {
        logged: false,
        t_us: 0,
        in_window: false,
    };
}

/// Takes in one bus event: RIG_FEEDBACK and FW_STATUS go into the log (with their kernel
/// receive time, when there is a log) and into the accumulators; anything else is ignored.
fn take_event(
    acc: &mut BenchAcc,
    log: &mut Option<LogSink>,
    ev: BusEvent,
    corner: Corner,
    intake: Intake,
) {
    let BusEvent::Frame { frame, received } = ev else {
        return;
    };
    if !matches!(
        Kind::from_id(frame.id, corner),
        Some(Kind::RigFeedback | Kind::FwStatus)
    ) {
        return;
    }
    if let Some(log) = log.as_mut().filter(|_| intake.logged) {
        let rx_ns = received
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        log.push(Record::Frame {
            t_us: intake.t_us,
            dir: Dir::FirmwareToHost,
            frame,
            rx_ns,
        });
    }
    acc.take(&frame, corner, intake.in_window);
}

/// One bench run: the buses, the log, the accumulators and the loop's own state.
pub(super) struct BenchLoop<'o, 'b> {
    o: &'o BenchOptions,
    profile: Profile,
    limits: RigLimits,
    damper: &'b mut dyn FrameBus,
    /// The rig's bus; None: the damper's carries it too.
    rig: Option<&'b mut dyn FrameBus>,
    log: Option<LogSink>,
    acc: BenchAcc,
    /// The quarter car of a HIL run (profile `quarter-car`).
    car: Option<Simulation>,
    host: HostNode,
    ctr_sp: AliveCounter,
    ctr_clock: AliveCounter,
    pacing: Pacing,
    phase: Phase,
    /// Ticks of the profile (its duration, ramps included).
    ticks: u64,
    /// The last setpoint sent, (m, m/s).
    last_sent: (f64, f64),
    /// (t, z) where the quarter car let go (set on entering [`Phase::RampOut`]).
    hil_end: Option<(f64, f64)>,
    /// Feedback frames counted when the last setpoint went out.
    fb_at_send: u64,
    /// Lockstep: the last tick's feedback did not come.
    fb_lost: bool,
    /// Lockstep: the tick (ms of simulation time from the start of arming) of the last feedback.
    last_fb_tick: Option<u64>,
    stale_force_ticks: u64,
    /// The tick on which the profile started (ms of arming).
    arm_ms: u64,
}

impl<'o, 'b> BenchLoop<'o, 'b> {
    /// A run of `o` on the given buses, logging to `log`.
    pub(super) fn new(
        o: &'o BenchOptions,
        damper: &'b mut dyn FrameBus,
        rig: Option<&'b mut dyn FrameBus>,
        log: Option<LogSink>,
        car: Option<Simulation>,
    ) -> Self {
        Self {
            o,
            profile: o.profile.profile,
            limits: RigLimits::default(),
            damper,
            rig,
            log,
            acc: BenchAcc::new(),
            car,
            host: HostNode::new(o.corner, o.controller),
            ctr_sp: AliveCounter::default(),
            ctr_clock: AliveCounter::default(),
            pacing: Pacing::new(),
            phase: Phase::Arm,
            ticks: (o.duration_s * 1000.0).round() as u64,
            last_sent: (0.0, 0.0),
            hil_end: None,
            fb_at_send: 0,
            fb_lost: false,
            last_fb_tick: None,
            stale_force_ticks: 0,
            arm_ms: 0,
        }
    }

    /// Ticks of the profile.
    pub(super) fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Runs the phases to Hold or Done: one pass per tick `n` (ms from the start of arming: the
    /// pacing deadline and, in lockstep, the simulation clock). The tick that ends arming is also
    /// the profile's first.
    pub(super) fn run(&mut self, ctx: &mut RtContext<'_>) -> Result<(), HostError> {
        let mut n = 0u64;
        let mut waited = None;
        let mut span = tracing::info_span!("bench phase", phase = ?self.phase).entered();
        loop {
            let before = self.phase;
            if ctx.stop_requested() {
                self.change(Event::Stop, n);
            } else {
                if self.o.lockstep.is_none() && waited != Some(n) {
                    self.pacing.wait(n, 1000);
                    waited = Some(n);
                }
                match self.phase {
                    Phase::Arm => match self.arm_tick(n)? {
                        Some(e) => self.change(e, n),
                        None => n += 1,
                    },
                    Phase::RampIn | Phase::Profile | Phase::RampOut => {
                        let t_s = (n - self.arm_ms) as f64 * 1e-3;
                        let duration_s = self.o.duration_s;
                        self.change(Event::Tick { t_s, duration_s }, n);
                        if let Some(e) = self.profile_tick(n, ctx)? {
                            self.change(e, n);
                        }
                        n += 1;
                        if n - self.arm_ms >= self.ticks {
                            self.change(Event::End, n);
                        }
                    }
                    Phase::Hold | Phase::Done => {}
                }
            }
            if self.phase != before {
                drop(span);
                span = tracing::info_span!("bench phase", phase = ?self.phase).entered();
            }
            if matches!(self.phase, Phase::Hold | Phase::Done) {
                break;
            }
        }
        if self.o.lockstep.is_some() {
            // The end of the simulation, relayed by the rig to the firmware.
            let end_us = self.last_fb_tick.map_or(0, |t| (t + 1) * 1000);
            let end = sim_clock_frame(self.o.corner, &mut self.ctr_clock, end_us, true);
            self.rig_bus().send_frame(&end)?;
        }
        Ok(())
    }

    /// Feeds `event` to the phase machine at tick `n`, tracing a change with its reason, and does
    /// what entering the new phase takes.
    fn change(&mut self, event: Event, n: u64) {
        let (next, why) = self.phase.next(event);
        let Some(why) = why else { return };
        tracing::info!(tick_ms = n, from = ?self.phase, to = ?next, why, "bench phase");
        if self.phase == Phase::Arm {
            self.arm_ms = n;
            self.acc.arming = false;
            self.acc.state_at_start = self.acc.fw_state;
            self.acc.prev_fb = None;
            tracing::info!(arming_ms = n, firmware = ?self.acc.fw_state, "armed: profile starts");
        }
        if next == Phase::RampOut && self.car.is_some() {
            let t_s = (n - self.arm_ms) as f64 * 1e-3;
            self.hil_end = Some((t_s, self.last_sent.0));
        }
        self.phase = next;
    }

    /// The bus the rig is on.
    fn rig_bus(&self) -> &dyn FrameBus {
        self.rig.as_deref().unwrap_or(&*self.damper)
    }

    /// Sends a frame the bench makes for the rig (a setpoint, the hold) and logs it.
    fn send_to_rig(&mut self, t_us: u64, frame: Frame) -> Result<(), HostError> {
        self.rig_bus().send_frame(&frame)?;
        if let Some(log) = &mut self.log {
            log.frames_sent(t_us, Dir::HostToFirmware, &[frame]);
        }
        Ok(())
    }

    /// Takes in what arrived on both buses, never waiting.
    fn drain(&mut self, intake: Intake) -> Result<(), HostError> {
        let corner = self.o.corner;
        for b in [Some(&mut *self.damper), self.rig.as_deref_mut()]
            .into_iter()
            .flatten()
        {
            while let Some(ev) = b.try_recv()? {
                take_event(&mut self.acc, &mut self.log, ev, corner, intake);
            }
        }
        Ok(())
    }

    /// One tick of [`Phase::Arm`]: the rig held at rest, HOST_CONTROL every 10 ms with a fault
    /// reset while the firmware reports Fault, until it is ready.
    fn arm_tick(&mut self, n: u64) -> Result<Option<Event>, HostError> {
        self.drain(Intake::ARMING)?;
        let ready = match self.acc.fw_state {
            Some(WireState::Active) => self.acc.last_feedback.is_some(),
            None => n >= NO_FIRMWARE_MS,
            _ => false,
        };
        if ready || n >= ARM_MAX_MS {
            return Ok(Some(Event::Armed));
        }
        let rest = encode(&setpoint(0.0, 0.0), self.o.corner, self.ctr_sp.advance());
        self.rig_bus().send_frame(&rest)?;
        if n.is_multiple_of(10) {
            let reset = self.acc.fw_state == Some(WireState::Fault);
            self.damper.send_frame(&self.host.frame(0.0, reset))?;
        }
        if let Some(lost) = self.o.lockstep {
            if self.lockstep_exchange(n, lost, Intake::ARMING)? {
                self.last_fb_tick = Some(n);
            } else {
                self.fb_lost = true;
                self.hold_on_lost_feedback(n, 0)?;
                return Ok(Some(Event::FeedbackLost));
            }
        }
        Ok(None)
    }

    /// One tick of the profile (ramp in, profile, ramp out): take in the feedback, check it is
    /// still coming, command the next position, send HOST_CONTROL every 10 ms.
    fn profile_tick(
        &mut self,
        n: u64,
        ctx: &mut RtContext<'_>,
    ) -> Result<Option<Event>, HostError> {
        let k = n - self.arm_ms;
        let t = k as f64 * 1e-3;
        let t_us = k * 1000;
        if k.is_multiple_of(100) {
            ctx.report(Status {
                ticks: k,
                deadline_misses: self.pacing.misses(),
            });
        }
        let intake = Intake {
            logged: true,
            t_us,
            in_window: self.phase.measures(),
        };
        // What arrived since the last tick (never waiting), frame by frame: the feedback to the
        // last setpoint is this tick's HIL force.
        self.drain(intake)?;
        if self.feedback_lost(n, k) {
            // Hold where the rig was last sent, at once (before any HIL work of this tick).
            self.hold_on_lost_feedback(n, t_us)?;
            return Ok(Some(Event::FeedbackLost));
        }
        let (z, v, body_mps) = self.command(t, k, intake)?;
        if self.car.is_some() {
            let accel = (v - self.last_sent.1) / 1e-3;
            if let Some(why) = self.limits.violation(z, v, accel) {
                let hold = encode(
                    &setpoint(self.last_sent.0, 0.0),
                    self.o.corner,
                    self.ctr_sp.advance(),
                );
                self.send_to_rig(t_us, hold)?;
                tracing::warn!(t_s = t, violation = %why, "rig limit: rig held");
                self.acc.stopped_limit = Some(why);
                return Ok(Some(Event::LimitBroken));
            }
        }
        self.last_sent = (z, v);
        let sp_frame = encode(&setpoint(z, v), self.o.corner, self.ctr_sp.advance());
        self.send_to_rig(t_us, sp_frame)?;
        self.fb_at_send = self.acc.feedback_frames;
        if k.is_multiple_of(10) {
            let hc_frame = self.host.frame(body_mps, false);
            self.damper.send_frame(&hc_frame)?;
            if let Some(log) = &mut self.log {
                log.frames_sent(t_us, Dir::HostToFirmware, &[hc_frame]);
            }
        }
        if let Some(lost) = self.o.lockstep {
            if self.lockstep_exchange(n, lost, intake)? {
                self.last_fb_tick = Some(n);
            } else {
                self.fb_lost = true;
            }
        }
        Ok(None)
    }

    /// The feedback watchdog (after a start-up grace of 100 ms): the timeout is the longest the
    /// rig may move without feedback, so the hold goes out now if waiting for the next tick's
    /// deadline would exceed it (late only by this tick's own lateness). Lockstep: the rig is lost
    /// when the last tick's feedback did not come.
    fn feedback_lost(&self, n: u64, k: u64) -> bool {
        let next_tick = self.pacing.deadline(n + 1, 1000);
        match (self.o.lockstep, self.acc.last_feedback) {
            (Some(_), _) => self.fb_lost,
            (None, Some(at)) => {
                next_tick.saturating_duration_since(at).as_secs_f64() * 1e3
                    > self.o.feedback_timeout_ms
            }
            (None, None) => k > 100,
        }
    }

    /// Sends the hold on lost feedback and records how long after the last feedback it went out:
    /// in lockstep ms of simulation time (ticks), in real time wall time, with the tick's
    /// lateness.
    fn hold_on_lost_feedback(&mut self, n: u64, t_us: u64) -> Result<(), HostError> {
        let hold = encode(
            &setpoint(self.last_sent.0, 0.0),
            self.o.corner,
            self.ctr_sp.advance(),
        );
        self.send_to_rig(t_us, hold)?;
        let now = Instant::now();
        if self.o.lockstep.is_some() {
            self.acc.stopped_feedback =
                Some(self.last_fb_tick.map_or(f64::INFINITY, |t| (n - t) as f64));
        } else {
            self.acc.stopped_feedback = Some(self.acc.last_feedback.map_or(f64::INFINITY, |at| {
                now.saturating_duration_since(at).as_secs_f64() * 1e3
            }));
            self.acc.hold_lateness_ms = Some(
                now.saturating_duration_since(self.pacing.deadline(n, 1000))
                    .as_secs_f64()
                    * 1e3,
            );
        }
        tracing::warn!(t_s = t_us as f64 * 1e-6, "RIG_FEEDBACK lost: rig held");
        Ok(())
    }

    /// The tick's command (m, m/s) and the quarter car's body velocity for HOST_CONTROL (0
    /// without a body): the profile, or the quarter car driven by the measured force, or (ramp
    /// out) the quarter car's last position brought back to centre.
    fn command(&mut self, t: f64, k: u64, intake: Intake) -> Result<(f64, f64, f64), HostError> {
        match (self.car.is_some(), self.hil_end) {
            (true, None) => self.hil_step(k, intake),
            (true, Some((t0, z0))) => {
                // Back to centre: a cosine ramp over RAMP_S.
                let pi = core::f64::consts::PI;
                let u = ((t - t0) / RAMP_S).clamp(0.0, 1.0);
                Ok((
                    z0 * 0.5 * (1.0 + (pi * u).cos()),
                    -z0 * 0.5 * pi / RAMP_S * (pi * u).sin(),
                    0.0,
                ))
            }
            (false, _) => {
                let (z, v) = self.profile.motion(t, self.o.duration_s);
                Ok((z, v, 0.0))
            }
        }
    }

    /// One quarter-car tick with the measured force. The force must answer the last setpoint: a
    /// force older than one tick is a delay in the loop (and enough of it destabilises the wheel
    /// hop), so wait for it a little; a tick that runs late (catching up) waits the same way,
    /// which keeps the loop at one tick of delay in simulated time.
    fn hil_step(&mut self, k: u64, intake: Intake) -> Result<(f64, f64, f64), HostError> {
        if k > 0 && self.acc.feedback_frames == self.fb_at_send && self.o.lockstep.is_none() {
            // Sleep on the rig's bus (a simulated rig may share the CPU).
            let until = Instant::now() + self.o.hil_wait;
            let corner = self.o.corner;
            let rig_bus: &mut dyn FrameBus = match self.rig.as_deref_mut() {
                Some(r) => r,
                None => &mut *self.damper,
            };
            while self.acc.feedback_frames == self.fb_at_send {
                let left = until.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                let Some(ev) = rig_bus.recv_wait(left)? else {
                    break;
                };
                take_event(&mut self.acc, &mut self.log, ev, corner, intake);
            }
            if self.acc.feedback_frames == self.fb_at_send {
                self.stale_force_ticks += 1;
            }
        }
        let Some(car) = self.car.as_mut() else {
            return Ok((0.0, 0.0, 0.0));
        };
        let sample = car.tick_with_force(self.acc.force_n);
        if let Some(log) = &mut self.log {
            log.push(Record::Plant {
                t_us: intake.t_us,
                plant: crate::log::plant_record(sample, &PhaseLoads::SHORT),
            });
        }
        Ok((
            sample.piston_position_m,
            sample.piston_velocity_mps,
            sample.state.sprung_velocity_mps,
        ))
    }

    /// Lockstep: ends the bench's part of tick `n` with SIM_CLOCK on the rig bus (after the
    /// setpoint) and waits for the rig's RIG_FEEDBACK to it, taking in what arrives; then what the
    /// firmware sent on the damper bus (its FW_STATUS of the tick came before the LOAD_COMMAND the
    /// rig waited for, which came before the feedback). False when no feedback came within
    /// `lost` (wall time).
    fn lockstep_exchange(
        &mut self,
        n: u64,
        lost: Duration,
        intake: Intake,
    ) -> Result<bool, HostError> {
        let corner = self.o.corner;
        let clock = sim_clock_frame(corner, &mut self.ctr_clock, n * 1000, false);
        let rig: &mut dyn FrameBus = match self.rig.as_deref_mut() {
            Some(r) => r,
            None => &mut *self.damper,
        };
        rig.send_frame(&clock)?;
        let before = self.acc.feedback_frames;
        let until = Instant::now() + lost;
        while self.acc.feedback_frames == before {
            let left = until.saturating_duration_since(Instant::now());
            let Some(ev) = (if left.is_zero() {
                None
            } else {
                rig.recv_wait(left)?
            }) else {
                return Ok(false);
            };
            take_event(&mut self.acc, &mut self.log, ev, corner, intake);
        }
        while let Some(ev) = self.damper.try_recv()? {
            take_event(&mut self.acc, &mut self.log, ev, corner, intake);
        }
        Ok(true)
    }

    /// The run's report, and its log to finish with it.
    pub(super) fn finish(self) -> (BenchSummary, Option<LogSink>) {
        let acc = &self.acc;
        let o = self.o;
        let rms = if acc.n_v > 0 {
            (acc.v2_sum / acc.n_v as f64).sqrt()
        } else {
            0.0
        };
        let quarter_car = match (self.profile, &self.car) {
            (Profile::QuarterCar { road, speed_kmh }, Some(car)) => {
                let ride = car.summary();
                Some(QuarterCarReport {
                    road_class: road.letter().to_string(),
                    speed_kmh,
                    seed: o.seed,
                    hil_time_s: car.time_s(),
                    rms_piston_speed_mps: ride.rms_piston_speed_mps,
                    rms_weighted_body_accel_mps2: ride.rms_weighted_body_accel_mps2,
                    rms_road_holding: ride.rms_road_holding,
                    max_road_holding: ride.max_road_holding,
                    stale_force_ticks: self.stale_force_ticks,
                })
            }
            _ => None,
        };
        let summary = BenchSummary {
            profile: o.profile.to_string(),
            duration_s: o.duration_s,
            rms_piston_speed_mps: rms,
            equivalent_damping_ns_per_m: if acc.v2_sum > 0.0 {
                acc.work / (acc.v2_sum * 1e-3)
            } else {
                0.0
            },
            mean_harvested_power_w: if acc.power_n > 0 {
                acc.power_sum / acc.power_n as f64
            } else {
                0.0
            },
            force_velocity: acc.force_velocity(),
            feedback_frames: acc.feedback_frames,
            firmware_states: acc.states.iter().map(|s| format!("{s:?}")).collect(),
            loop_lateness_us: self.pacing.lateness(),
            loop_lateness_histogram_us: self.pacing.histogram().nonzero_bins_us(),
            deadline_misses: self.pacing.misses(),
            // Set by the caller, who measured the run.
            cpu_steal_pct: None,
            stopped_after_feedback_loss_ms: acc.stopped_feedback,
            hold_lateness_ms: acc.hold_lateness_ms,
            stopped_on_rig_limit: acc.stopped_limit.clone(),
            arming_ms: self.arm_ms,
            firmware_at_start: acc.state_at_start.map(|s| format!("{s:?}")),
            quarter_car,
            live: None,
        };
        (summary, self.log)
    }
}
