//! The bench: `recd bench` drives the rig actuator in real time over CAN (RIG_SETPOINT) and
//! measures the damper (RIG_FEEDBACK), while the firmware controls the damper on its own bus;
//! [`super::rig_sim`] stands in for the rig, so that the whole bench path runs over vcan:
//! `rig-sim` + `firmware` + `bench` as three processes.
//!
//! Safety (bench): the profile's peak displacement, velocity and (sine) acceleration are checked
//! against the rig limits before anything moves; amplitude ramps in and out (0.5 s each); if
//! RIG_FEEDBACK stops for longer than the feedback timeout, the bench commands the rig to hold
//! where it is (zero velocity) and exits with status 1, reporting how quickly it stopped.

use crate::bus::{BusEvent, CanBus, FrameBus};
use crate::closed_loop::sim_clock_frame;
use crate::devices::host_node::{Controller, HostNode};
use crate::error::HostError;
use crate::log::{Backpressure, Dir, LogSink, Record};
use crate::params::RunParams;
use crate::realtime::pacing::Pacing;
use firmware::protocol::{decode, encode, AliveCounter, Kind, Message, RigSetpoint};
use firmware::{Corner, Frame};
use models::{DamperModel, PhaseLoads, RoadClass, SimConfig, Simulation, SpeedProfile};
use std::time::{Duration, Instant};

pub use super::bench_report::{BenchSummary, QuarterCarReport};

/// A rig motion profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// `z = A·sin(2πft)`.
    Sine {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
    },
    /// Triangle wave of amplitude A (constant speed 4·A·f between the turns).
    Triangle {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
    },
    /// True HIL: the host integrates the quarter car (paper Table 1) on an ISO 8608 road with
    /// the damper force measured by the rig, and commands the rig with the resulting piston
    /// displacement. The limits are checked every tick (the motion is not known in advance).
    QuarterCar {
        /// Road class.
        road: RoadClass,
        /// Vehicle speed, km/h.
        speed_kmh: f64,
    },
}

/// Rig limits (a typical small damper dyno; configurable later).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigLimits {
    /// Stroke either side, m.
    pub displacement_m: f64,
    /// Velocity, m/s.
    pub velocity_mps: f64,
    /// Acceleration, m/s².
    pub acceleration_mps2: f64,
}

impl Default for RigLimits {
    fn default() -> Self {
        Self {
            displacement_m: 0.05,
            velocity_mps: 2.5,
            acceleration_mps2: 400.0,
        }
    }
}

/// Ramp in and out, s.
pub const RAMP_S: f64 = 0.5;

impl Profile {
    /// Parses `sine:AMP_MM:FREQ_HZ` or `triangle:AMP_MM:FREQ_HZ` and checks the rig limits.
    pub fn parse(text: &str, limits: &RigLimits) -> Result<Self, HostError> {
        let bad = |why: String| HostError::BadValue {
            option: "--profile",
            why,
        };
        let parts: Vec<&str> = text.split(':').collect();
        let (kind, amp, freq) = match parts.as_slice() {
            ["quarter-car", rest @ ..] if rest.len() <= 2 => {
                let road = match rest.first() {
                    None => RoadClass::C,
                    Some(c) => RoadClass::parse(c)
                        .ok_or_else(|| bad(format!("road class `{c}` is not A..H")))?,
                };
                let speed_kmh = match rest.get(1) {
                    None => 35.0,
                    Some(v) => v
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite() && *v > 0.0 && *v <= 250.0)
                        .ok_or_else(|| bad(format!("speed `{v}` km/h is not in (0, 250]")))?,
                };
                return Ok(Profile::QuarterCar { road, speed_kmh });
            }
            [k, a, f] => (*k, *a, *f),
            _ => return Err(bad(format!("`{text}`: expected sine:AMP_MM:FREQ_HZ, triangle:AMP_MM:FREQ_HZ or quarter-car[:CLASS[:KMH]]"))),
        };
        let num = |s: &str, what: &str| -> Result<f64, HostError> {
            let v: f64 = s
                .parse()
                .map_err(|_| bad(format!("{what} `{s}` is not a number")))?;
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(bad(format!("{what} {v} must be positive")))
            }
        };
        let amplitude_m = num(amp, "amplitude (mm)")? * 1e-3;
        let frequency_hz = num(freq, "frequency (Hz)")?;
        let w = 2.0 * core::f64::consts::PI * frequency_hz;
        let (profile, v_peak, a_peak) = match kind {
            "sine" => (
                Profile::Sine {
                    amplitude_m,
                    frequency_hz,
                },
                amplitude_m * w,
                amplitude_m * w * w,
            ),
            "triangle" => (
                Profile::Triangle {
                    amplitude_m,
                    frequency_hz,
                },
                4.0 * amplitude_m * frequency_hz,
                0.0,
            ),
            other => return Err(bad(format!("unknown profile `{other}`"))),
        };
        // The peaks of the whole profile, checked before anything moves.
        if let Some(why) = limits.violation(amplitude_m, v_peak, a_peak) {
            return Err(bad(format!("the profile's peak {why}")));
        }
        Ok(profile)
    }

    /// Position and velocity at `t_s` of a run of `duration_s` (ramped in and out); at rest for
    /// [`Profile::QuarterCar`], whose motion comes from the quarter car.
    pub fn motion(&self, t_s: f64, duration_s: f64) -> (f64, f64) {
        let (z, v) = match *self {
            Profile::QuarterCar { .. } => (0.0, 0.0),
            Profile::Sine {
                amplitude_m,
                frequency_hz,
            } => {
                let w = 2.0 * core::f64::consts::PI * frequency_hz;
                (
                    amplitude_m * (w * t_s).sin(),
                    amplitude_m * w * (w * t_s).cos(),
                )
            }
            Profile::Triangle {
                amplitude_m,
                frequency_hz,
            } => {
                let phase = (t_s * frequency_hz + 0.25).rem_euclid(1.0);
                let (z, dir) = if phase < 0.5 {
                    (-1.0 + 4.0 * phase, 1.0)
                } else {
                    (3.0 - 4.0 * phase, -1.0)
                };
                (amplitude_m * z, dir * 4.0 * amplitude_m * frequency_hz)
            }
        };
        // Smooth envelope e(t) (cosine ramps): z·e, and v·e + z·de/dt.
        let (e, de) = envelope(t_s, duration_s);
        (z * e, v * e + z * de)
    }
}

impl RigLimits {
    /// The first limit a commanded motion breaks, if any (`accel` from the last two commands).
    pub fn violation(&self, z_m: f64, v_mps: f64, accel_mps2: f64) -> Option<String> {
        if !(z_m.is_finite() && v_mps.is_finite() && accel_mps2.is_finite()) {
            return Some("non-finite command".into());
        }
        if z_m.abs() > self.displacement_m {
            return Some(format!(
                "displacement {:.1} mm beyond the rig stroke ±{:.0} mm",
                z_m * 1e3,
                self.displacement_m * 1e3
            ));
        }
        if v_mps.abs() > self.velocity_mps {
            return Some(format!(
                "velocity {v_mps:.2} m/s beyond the rig limit {} m/s",
                self.velocity_mps
            ));
        }
        if accel_mps2.abs() > self.acceleration_mps2 {
            return Some(format!(
                "acceleration {accel_mps2:.0} m/s² beyond the rig limit {} m/s²",
                self.acceleration_mps2
            ));
        }
        None
    }
}

fn envelope(t: f64, d: f64) -> (f64, f64) {
    let r = RAMP_S.min(d / 2.0);
    let pi = core::f64::consts::PI;
    if t <= 0.0 || t >= d {
        (0.0, 0.0)
    } else if t < r {
        (
            0.5 - 0.5 * (pi * t / r).cos(),
            0.5 * pi / r * (pi * t / r).sin(),
        )
    } else if t > d - r {
        let u = d - t;
        (
            0.5 - 0.5 * (pi * u / r).cos(),
            -0.5 * pi / r * (pi * u / r).sin(),
        )
    } else {
        (1.0, 0.0)
    }
}

/// What `recd bench` runs.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The damper's bus.
    pub bus: String,
    /// The rig's bus (None: the damper's).
    pub rig_bus: Option<String>,
    /// The profile as given.
    pub profile: String,
    /// Duration with the ramps, s.
    pub duration_s: f64,
    /// Controller asked of the firmware (HOST_CONTROL from [`HostNode`]: the quarter-car
    /// profile sends its body's velocity, the other profiles 0, as for a body held fixed).
    pub controller: Controller,
    /// Corner.
    pub corner: Corner,
    /// The longest the rig may move without RIG_FEEDBACK, ms: the hold goes out on the last tick
    /// before that.
    pub feedback_timeout_ms: f64,
    /// MCAP log.
    pub log: Option<std::path::PathBuf>,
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

/// How long a quarter-car tick waits by default for the feedback to the last setpoint before it
/// integrates with an older force (counted in [`QuarterCarReport::stale_force_ticks`]):
/// `--hil-wait-ms`. A wait longer than the tick makes ticks late (counted as deadline misses)
/// but keeps the loop at one tick of delay in simulated time.
pub const HIL_FEEDBACK_WAIT: Duration = Duration::from_micros(800);

/// Force–velocity bins of 0.05 m/s over ±2.5 m/s (the rig's velocity limit).
const BIN_MPS: f64 = 0.05;
const BINS: usize = 101;

/// What the real-time loop accumulates (fixed size: nothing allocates per tick).
struct BenchAcc {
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
    /// Before the profile starts (see [`ARM_MAX_MS`]): states are not collected.
    arming: bool,
    /// The firmware's state when the profile started.
    state_at_start: Option<firmware::protocol::WireState>,
}

impl BenchAcc {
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
}

/// The longest the bench waits, before the profile, for the firmware to report Active (it asks
/// for a fault reset while the firmware reports Fault: a fault latched before the run, e.g. a
/// sensor gap while the rig stood still). Without any FW_STATUS for [`NO_FIRMWARE_MS`] it starts
/// anyway (a test of the dead-firmware damping).
pub const ARM_MAX_MS: u64 = 2000;
/// See [`ARM_MAX_MS`].
pub const NO_FIRMWARE_MS: u64 = 300;

impl BenchAcc {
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

/// RIG_SETPOINT for a displacement and velocity.
fn setpoint(z_m: f64, v_mps: f64) -> Message {
    Message::RigSetpoint(RigSetpoint::from_si(z_m as f32, v_mps as f32))
}

/// Takes in one bus event: RIG_FEEDBACK and FW_STATUS go into the log (with their kernel
/// receive time, when there is a log) and into the accumulators; anything else is ignored.
fn take_event(
    acc: &mut BenchAcc,
    log: Option<&mut LogSink>,
    ev: BusEvent,
    t_us: u64,
    corner: Corner,
    in_window: bool,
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
    if let Some(log) = log {
        let rx_ns = received
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        log.push(Record::Frame {
            t_us,
            dir: Dir::FirmwareToHost,
            frame,
            rx_ns,
        });
    }
    acc.take(&frame, corner, in_window);
}

/// Sends a frame the bench makes (a setpoint, HOST_CONTROL, the hold) and logs it.
fn send_logged(
    bus: &dyn FrameBus,
    log: &mut Option<LogSink>,
    t_us: u64,
    frame: Frame,
) -> Result<(), HostError> {
    bus.send_frame(&frame)?;
    if let Some(log) = log {
        log.frames_sent(t_us, Dir::HostToFirmware, &[frame]);
    }
    Ok(())
}

/// One lockstep tick's exchange with the rig (see [`lockstep_exchange`]).
struct LockstepStep {
    /// Simulation time of the tick, ms.
    t_ms: u64,
    /// How long (wall time) the rig may take before it counts as lost.
    lost: Duration,
    /// The bench's log time of the tick, µs.
    log_t_us: u64,
    /// Whether the tick is in the measuring window.
    in_window: bool,
}

/// Lockstep: ends the bench's part of a tick with SIM_CLOCK on the rig bus (after the setpoint)
/// and waits for the rig's RIG_FEEDBACK to it, taking in what arrives; then what the firmware sent
/// on the damper bus (its FW_STATUS of the tick came before the LOAD_COMMAND the rig waited for,
/// which came before the feedback). False when no feedback came within `step.lost`.
fn lockstep_exchange<'o>(
    damper: &mut (dyn FrameBus + 'o),
    rig: Option<&mut (dyn FrameBus + 'o)>,
    corner: Corner,
    counter: &mut AliveCounter,
    acc: &mut BenchAcc,
    log: &mut Option<LogSink>,
    step: LockstepStep,
) -> Result<bool, HostError> {
    let rig: &mut (dyn FrameBus + 'o) = match rig {
        Some(r) => r,
        None => &mut *damper,
    };
    rig.send_frame(&sim_clock_frame(corner, counter, step.t_ms * 1000, false))?;
    let before = acc.feedback_frames;
    let until = Instant::now() + step.lost;
    while acc.feedback_frames == before {
        let left = until.saturating_duration_since(Instant::now());
        let Some(ev) = (if left.is_zero() {
            None
        } else {
            rig.recv_wait(left)?
        }) else {
            return Ok(false);
        };
        take_event(acc, log.as_mut(), ev, step.log_t_us, corner, step.in_window);
    }
    while let Some(ev) = damper.try_recv()? {
        take_event(acc, log.as_mut(), ev, step.log_t_us, corner, step.in_window);
    }
    Ok(true)
}

/// Runs `recd bench`: the loop runs on the real-time thread ([`crate::realtime::runner`]).
pub fn bench(o: &BenchOptions) -> Result<BenchSummary, HostError> {
    // Bad input is reported before any bus is opened.
    Profile::parse(&o.profile, &RigLimits::default())?;
    if !(o.duration_s.is_finite() && o.duration_s > 2.0 * RAMP_S) {
        return Err(HostError::BadValue {
            option: "--duration",
            why: format!("{} s must exceed the two {RAMP_S} s ramps", o.duration_s),
        });
    }
    if o.lockstep.is_some() && o.rig_bus.as_ref().is_none_or(|r| *r == o.bus) {
        return Err(HostError::BadValue {
            option: "--lockstep",
            why: "the rig needs a bus of its own (--rig-bus): the firmware must see only the rig's relayed clock".into(),
        });
    }
    let (mut damper, mut rig) = open_buses(&o.bus, o.rig_bus.as_deref())?;
    if o.lockstep.is_some() {
        damper.set_spin(crate::bus::LOCKSTEP_SPIN);
        if let Some(r) = &mut rig {
            r.set_spin(crate::bus::LOCKSTEP_SPIN);
        }
    }
    bench_on(o, &mut damper, rig.as_mut().map(|r| r as &mut dyn FrameBus))
}

/// [`bench`] on given buses (the rig's `None`: the damper's carries it too).
pub fn bench_on<'a>(
    o: &BenchOptions,
    damper: &'a mut dyn FrameBus,
    mut rig: Option<&'a mut dyn FrameBus>,
) -> Result<BenchSummary, HostError> {
    let limits = RigLimits::default();
    let profile = Profile::parse(&o.profile, &limits)?;
    let duration_s = o.duration_s;
    if !(duration_s.is_finite() && duration_s > 2.0 * RAMP_S) {
        return Err(HostError::BadValue {
            option: "--duration",
            why: format!("{duration_s} s must exceed the two {RAMP_S} s ramps"),
        });
    }
    let corner = o.corner;
    let stop = crate::realtime::runner::stop_on_signals()?;
    // A real-time loop: the log drops (and counts) rather than block.
    let mut log = LogSink::start(
        o.log.clone(),
        None,
        &o.bus,
        std::time::SystemTime::now(),
        Backpressure::Drop,
    )?;
    if let Some(log) = &mut log {
        let fields = serde_json::json!({
            "bus": o.bus,
            "rig_bus": o.rig_bus,
            "profile": o.profile,
            "duration_s": duration_s,
            "corner": corner.raw(),
            "seed": o.seed,
        });
        log.run_params("bench", &o.params.to_toml(), fields);
    }
    // The quarter car of a HIL run: in the loop until the last ramp, which brings the rig back
    // to centre on its own.
    let hil_end_s = duration_s - RAMP_S;
    let mut car = match profile {
        Profile::QuarterCar { road, speed_kmh } => Some(Simulation::new(SimConfig {
            params: o.params.models,
            road_class: road,
            speed: SpeedProfile::Constant { speed_kmh },
            duration_s: hil_end_s,
            seed: o.seed,
            // Not used: the force comes from the rig.
            damper: DamperModel::Linear {
                damping_ns_per_m: 0.0,
            },
        })),
        _ => None,
    };
    let ticks = (duration_s * 1000.0).round() as u64;
    let mut acc = BenchAcc {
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
    };
    let options = crate::realtime::runner::RtOptions {
        fifo: o.rt_priority && o.lockstep.is_none(),
        total_ticks: ticks,
        quiet: o.quiet,
    };
    let mut stale_force_ticks = 0u64;
    // Lockstep: the clock's alive counter; whether the last tick's feedback failed to come; the
    // tick (counted from the start of arming, in ms of simulation time) of the last feedback.
    let mut ctr_clock = AliveCounter::default();
    let mut fb_lost = false;
    let mut last_fb_tick: Option<u64> = None;
    let (result, _notes) =
        crate::realtime::runner::run(options, &stop, |ctx| -> Result<(Pacing, u64), HostError> {
            let mut pacing = Pacing::new();
            let mut ctr_sp = AliveCounter::default();
            let mut host = HostNode::new(corner, o.controller);
            let mut last_sent = (0.0f64, 0.0f64);
            // (t, z) where the quarter car let go.
            let mut hil_end: Option<(f64, f64)> = None;
            // Arming: the rig held at rest (a setpoint each tick, so the rig and its stage run at
            // the tick rate), HOST_CONTROL enabling the firmware, with a fault reset while it
            // reports Fault, until it reports Active. Not logged.
            let mut arm = 0u64;
            loop {
                if ctx.stop_requested() {
                    return Ok((pacing, arm));
                }
                if o.lockstep.is_none() {
                    pacing.wait(arm, 1000);
                }
                for b in [Some(&mut *damper), rig.as_deref_mut()]
                    .into_iter()
                    .flatten()
                {
                    while let Some(ev) = b.try_recv()? {
                        take_event(&mut acc, None, ev, 0, corner, false);
                    }
                }
                let ready = match acc.fw_state {
                    Some(firmware::protocol::WireState::Active) => acc.last_feedback.is_some(),
                    None => arm >= NO_FIRMWARE_MS,
                    _ => false,
                };
                if ready || arm >= ARM_MAX_MS {
                    break;
                }
                rig.as_deref().unwrap_or(&*damper).send_frame(&encode(
                    &setpoint(0.0, 0.0),
                    corner,
                    ctr_sp.advance(),
                ))?;
                if arm % 10 == 0 {
                    let reset = acc.fw_state == Some(firmware::protocol::WireState::Fault);
                    damper.send_frame(&host.frame(0.0, reset))?;
                }
                if let Some(lost) = o.lockstep {
                    let step = LockstepStep {
                        t_ms: arm,
                        lost,
                        log_t_us: 0,
                        in_window: false,
                    };
                    let (d, r) = (&mut *damper, rig.as_deref_mut());
                    if lockstep_exchange(d, r, corner, &mut ctr_clock, &mut acc, &mut None, step)? {
                        last_fb_tick = Some(arm);
                    } else {
                        fb_lost = true;
                        break;
                    }
                }
                arm += 1;
            }
            acc.arming = false;
            acc.state_at_start = acc.fw_state;
            tracing::info!(arming_ms = arm, firmware = ?acc.fw_state, "armed: profile starts");
            let mut fb_at_send = acc.feedback_frames;
            acc.prev_fb = None;
            for k in 0..ticks {
                if ctx.stop_requested() {
                    break;
                }
                if o.lockstep.is_none() {
                    pacing.wait(arm + k, 1000);
                }
                let t = k as f64 * 1e-3;
                let t_us = k * 1000;
                if k % 100 == 0 {
                    ctx.report(crate::realtime::runner::Status {
                        ticks: k,
                        deadline_misses: pacing.misses(),
                    });
                }
                // Take in what arrived since the last tick (never waiting), frame by frame: the
                // feedback to the last setpoint is this tick's HIL force.
                let in_window = t > RAMP_S && t < duration_s - RAMP_S;
                for b in [Some(&mut *damper), rig.as_deref_mut()]
                    .into_iter()
                    .flatten()
                {
                    while let Some(ev) = b.try_recv()? {
                        take_event(&mut acc, log.as_mut(), ev, t_us, corner, in_window);
                    }
                }
                // Feedback watchdog (after a start-up grace of 100 ms): the timeout is the longest the
                // rig may move without feedback, so the hold goes out now if waiting for the next
                // tick's deadline would exceed it (late only by this tick's own lateness).
                // Lockstep: the rig is lost when the last tick's feedback did not come.
                let next_tick = pacing.deadline(arm + k + 1, 1000);
                let lost = match (o.lockstep, acc.last_feedback) {
                    (Some(_), _) => fb_lost,
                    (None, Some(at)) => {
                        next_tick.saturating_duration_since(at).as_secs_f64() * 1e3
                            > o.feedback_timeout_ms
                    }
                    (None, None) => k > 100,
                };
                if lost {
                    // Hold where the rig was last sent, at once (before any HIL work of this tick).
                    let hold = encode(&setpoint(last_sent.0, 0.0), corner, ctr_sp.advance());
                    send_logged(rig.as_deref().unwrap_or(&*damper), &mut log, t_us, hold)?;
                    let now = Instant::now();
                    if o.lockstep.is_some() {
                        // In simulation time: ms from the tick of the last feedback to this one.
                        acc.stopped_feedback =
                            Some(last_fb_tick.map_or(f64::INFINITY, |t| (arm + k - t) as f64));
                    } else {
                        acc.stopped_feedback =
                            Some(acc.last_feedback.map_or(f64::INFINITY, |at| {
                                now.saturating_duration_since(at).as_secs_f64() * 1e3
                            }));
                        acc.hold_lateness_ms = Some(
                            now.saturating_duration_since(pacing.deadline(arm + k, 1000))
                                .as_secs_f64()
                                * 1e3,
                        );
                    }
                    tracing::warn!(t_s = t, "RIG_FEEDBACK lost: rig held");
                    break;
                }
                // The command: the profile, or the quarter car driven by the measured force.
                // The quarter car's body velocity for HOST_CONTROL (0 without a body).
                let mut body_mps = 0.0;
                let (z, v) = match (&mut car, hil_end) {
                    (Some(car), None) if t < hil_end_s => {
                        // The force must answer the last setpoint: a force older than one tick is
                        // a delay in the loop (and enough of it destabilises the wheel hop), so wait
                        // for it a little; a tick that runs late (catching up) waits the same way,
                        // which keeps the loop at one tick of delay in simulated time.
                        if k > 0 && acc.feedback_frames == fb_at_send && o.lockstep.is_none() {
                            // Sleep on the rig's bus (a simulated rig may share the CPU).
                            let until = Instant::now() + o.hil_wait;
                            let rig_bus: &mut dyn FrameBus = match rig.as_deref_mut() {
                                Some(r) => r,
                                None => &mut *damper,
                            };
                            while acc.feedback_frames == fb_at_send {
                                let left = until.saturating_duration_since(Instant::now());
                                if left.is_zero() {
                                    break;
                                }
                                let Some(ev) = rig_bus.recv_wait(left)? else {
                                    break;
                                };
                                take_event(&mut acc, log.as_mut(), ev, t_us, corner, in_window);
                            }
                            if acc.feedback_frames == fb_at_send {
                                stale_force_ticks += 1;
                            }
                        }
                        let sample = car.tick_with_force(acc.force_n);
                        body_mps = sample.state.sprung_velocity_mps;
                        if let Some(log) = &mut log {
                            log.push(Record::Plant {
                                t_us,
                                plant: crate::log::plant_record(sample, &PhaseLoads::SHORT),
                            });
                        }
                        (sample.piston_position_m, sample.piston_velocity_mps)
                    }
                    (Some(_), None) => {
                        hil_end = Some((t, last_sent.0));
                        (last_sent.0, 0.0)
                    }
                    (Some(_), Some((t0, z0))) => {
                        // Back to centre: a cosine ramp over RAMP_S.
                        let pi = core::f64::consts::PI;
                        let u = ((t - t0) / RAMP_S).clamp(0.0, 1.0);
                        (
                            z0 * 0.5 * (1.0 + (pi * u).cos()),
                            -z0 * 0.5 * pi / RAMP_S * (pi * u).sin(),
                        )
                    }
                    (None, _) => profile.motion(t, duration_s),
                };
                let accel = (v - last_sent.1) / 1e-3;
                let violation = if car.is_some() {
                    limits.violation(z, v, accel)
                } else {
                    None
                };
                if violation.is_some() {
                    let hold = encode(&setpoint(last_sent.0, 0.0), corner, ctr_sp.advance());
                    send_logged(rig.as_deref().unwrap_or(&*damper), &mut log, t_us, hold)?;
                    tracing::warn!(t_s = t, ?violation, "rig limit: rig held");
                    acc.stopped_limit = violation;
                    break;
                }
                last_sent = (z, v);
                let sp_frame = encode(&setpoint(z, v), corner, ctr_sp.advance());
                send_logged(rig.as_deref().unwrap_or(&*damper), &mut log, t_us, sp_frame)?;
                fb_at_send = acc.feedback_frames;
                if k % 10 == 0 {
                    let hc_frame = host.frame(body_mps, false);
                    send_logged(&*damper, &mut log, t_us, hc_frame)?;
                }
                if let Some(lost) = o.lockstep {
                    let step = LockstepStep {
                        t_ms: arm + k,
                        lost,
                        log_t_us: t_us,
                        in_window,
                    };
                    let (d, r) = (&mut *damper, rig.as_deref_mut());
                    if lockstep_exchange(d, r, corner, &mut ctr_clock, &mut acc, &mut log, step)? {
                        last_fb_tick = Some(arm + k);
                    } else {
                        fb_lost = true;
                    }
                }
            }
            if o.lockstep.is_some() {
                // The end of the simulation, relayed by the rig to the firmware.
                let end_us = last_fb_tick.map_or(0, |t| (t + 1) * 1000);
                let end = sim_clock_frame(corner, &mut ctr_clock, end_us, true);
                rig.as_deref().unwrap_or(&*damper).send_frame(&end)?;
            }
            Ok((pacing, arm))
        })?;
    let (pacing, arm_ms) = result?;
    let rms = if acc.n_v > 0 {
        (acc.v2_sum / acc.n_v as f64).sqrt()
    } else {
        0.0
    };
    let quarter_car = match (profile, &car) {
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
                stale_force_ticks,
            })
        }
        _ => None,
    };
    let summary = BenchSummary {
        profile: o.profile.clone(),
        duration_s,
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
        loop_lateness_us: pacing.lateness(),
        loop_lateness_histogram_us: pacing.histogram().nonzero_bins_us(),
        deadline_misses: pacing.misses(),
        stopped_after_feedback_loss_ms: acc.stopped_feedback,
        hold_lateness_ms: acc.hold_lateness_ms,
        stopped_on_rig_limit: acc.stopped_limit,
        arming_ms: arm_ms,
        firmware_at_start: acc.state_at_start.map(|s| format!("{s:?}")),
        quarter_car,
    };
    if let Some(log) = log {
        log.finish_with_summary(&summary)?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_parse_check_limits_and_ramp() {
        let l = RigLimits::default();
        let p = Profile::parse("sine:4.5:15", &l).expect("paper's thermal test");
        // Between the ramps the motion is the sine; rms of v over whole periods is Aω/√2.
        let w = 2.0 * core::f64::consts::PI * 15.0;
        let (z, v) = p.motion(1.0 + 0.25 / 15.0, 3.0);
        assert!((z - 0.0045).abs() < 1e-9 && v.abs() < 1e-9);
        let n = 15_000;
        let rms = ((0..n)
            .map(|i| p.motion(1.0 + i as f64 * 1e-4 / 1.5, 3.0).1.powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        assert!(
            (rms / (0.0045 * w / 2f64.sqrt()) - 1.0).abs() < 0.01,
            "{rms}"
        );
        // Ramps: at rest at both ends.
        assert_eq!(p.motion(0.0, 3.0), (0.0, 0.0));
        assert_eq!(p.motion(3.0, 3.0), (0.0, 0.0));
        assert!(p.motion(0.1, 3.0).0.abs() < 0.0045 * 0.5);
        let t = Profile::parse("triangle:10:2", &l).expect("triangle");
        assert!((t.motion(1.0 + 0.1 / 2.0, 3.0).1.abs() - 0.08).abs() < 1e-9);
        for bad in [
            "sine:60:1",
            "sine:20:30",
            "sine:4.5:60",
            "square:1:1",
            "sine:x:1",
            "sine:-1:2",
            "quarter-car:X",
            "quarter-car:C:0",
            "quarter-car:C:fast",
            "quarter-car:C:35:1",
        ] {
            assert!(Profile::parse(bad, &l).is_err(), "{bad}");
        }
        assert_eq!(
            Profile::parse("quarter-car", &l).expect("defaults"),
            Profile::QuarterCar {
                road: RoadClass::C,
                speed_kmh: 35.0
            }
        );
        assert_eq!(
            Profile::parse("quarter-car:B:100", &l).expect("given"),
            Profile::QuarterCar {
                road: RoadClass::B,
                speed_kmh: 100.0
            }
        );
    }

    /// Each rig limit is enforced on its own, at its value.
    #[test]
    fn rig_limits_name_the_limit_broken() {
        let l = RigLimits::default();
        assert_eq!(l.violation(0.049, 2.4, 399.0), None);
        assert!(l
            .violation(0.051, 0.0, 0.0)
            .expect("stroke")
            .contains("stroke"));
        assert!(l
            .violation(0.0, -2.6, 0.0)
            .expect("velocity")
            .contains("velocity"));
        assert!(l
            .violation(0.0, 0.0, 401.0)
            .expect("accel")
            .contains("acceleration"));
        assert!(l.violation(f64::NAN, 0.0, 0.0).is_some());
    }
}
