//! The bench: `recd bench` drives the rig actuator in real time over CAN (RIG_SETPOINT) and
//! measures the damper (RIG_FEEDBACK), while the firmware controls the damper on its own bus;
//! `recd rig-sim` is a simulated rig + REC damper + power stage on those buses, so that the
//! whole bench path runs over vcan: `rig-sim` + `firmware` + `bench` as three processes.
//!
//! Safety (bench): the profile's peak displacement, velocity and (sine) acceleration are checked
//! against the rig limits before anything moves; amplitude ramps in and out (0.5 s each); if
//! RIG_FEEDBACK stops for longer than the feedback timeout, the bench commands the rig to hold
//! where it is (zero velocity) and exits with status 1, reporting how quickly it stopped.

use crate::canbus::{BusEvent, CanBus};
use crate::error::HostError;
use crate::log::{Backpressure, Dir, LogSink, Record};
use crate::pacing::Pacing;
use crate::params::RunParams;
use crate::stage::{PowerStage, StageParams};
use firmware::protocol::{
    decode, encode, HostControl, Kind, Message, RigFeedback, RigSetpoint, WireMode,
};
use firmware::{Corner, Frame};
use models::rig::KinematicRig;
use models::{PhaseLoads, PlantSample};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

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
            [k, a, f] => (*k, *a, *f),
            ["quarter-car"] => return Err(bad("`quarter-car` (true HIL) is not in this build yet: use sine:AMP_MM:FREQ_HZ or triangle:AMP_MM:FREQ_HZ".into())),
            _ => return Err(bad(format!("`{text}`: expected sine:AMP_MM:FREQ_HZ or triangle:AMP_MM:FREQ_HZ"))),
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
        if amplitude_m > limits.displacement_m {
            return Err(bad(format!(
                "amplitude {:.1} mm exceeds the rig stroke ±{:.0} mm",
                amplitude_m * 1e3,
                limits.displacement_m * 1e3
            )));
        }
        if v_peak > limits.velocity_mps {
            return Err(bad(format!(
                "peak velocity {v_peak:.2} m/s exceeds the rig limit {} m/s",
                limits.velocity_mps
            )));
        }
        if a_peak > limits.acceleration_mps2 {
            return Err(bad(format!(
                "peak acceleration {a_peak:.0} m/s² exceeds the rig limit {} m/s²",
                limits.acceleration_mps2
            )));
        }
        Ok(profile)
    }

    /// Position and velocity at `t_s` of a run of `duration_s` (ramped in and out).
    pub fn motion(&self, t_s: f64, duration_s: f64) -> (f64, f64) {
        let (z, v) = match *self {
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

/// The bench summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BenchSummary {
    /// Profile as given.
    pub profile: String,
    /// Duration, s.
    pub duration_s: f64,
    /// rms piston speed from the measured displacement (between the ramps), m/s.
    pub rms_piston_speed_mps: f64,
    /// Equivalent damping `∮F·dz / ∫v²dt` from the measurements (between the ramps), N·s/m.
    pub equivalent_damping_ns_per_m: f64,
    /// Mean load power the firmware reported (FW_STATUS), W.
    pub mean_harvested_power_w: f64,
    /// Measured force against velocity: bins of 0.05 m/s with the mean force in each.
    pub force_velocity: Vec<(f64, f64)>,
    /// RIG_FEEDBACK frames received.
    pub feedback_frames: u64,
    /// Firmware states seen in FW_STATUS (e.g. ["Active"] or ["Fault"]).
    pub firmware_states: Vec<String>,
    /// Tick lateness, µs.
    pub loop_lateness_us: Option<crate::summary::Lateness>,
    /// Ticks more than half a period late.
    pub deadline_misses: u64,
    /// Set when the run stopped on lost feedback: ms from the last feedback to the hold command.
    pub stopped_after_feedback_loss_ms: Option<f64>,
}

fn open_buses(bus: &str, rig_bus: Option<&str>) -> Result<(CanBus, Option<CanBus>), HostError> {
    let damper = CanBus::open(bus)?;
    let rig = match rig_bus {
        Some(r) if r != bus => Some(CanBus::open(r)?),
        _ => None,
    };
    Ok((damper, rig))
}

fn signal_flag() -> Result<Arc<AtomicBool>, HostError> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .map_err(|e| HostError::RunFailed(format!("signal handler: {e}")))?;
    }
    Ok(stop)
}

/// Runs `recd bench`.
#[allow(clippy::too_many_arguments)]
pub fn bench(
    bus: &str,
    rig_bus: Option<&str>,
    profile_text: &str,
    duration_s: f64,
    controller: WireMode,
    corner: Corner,
    feedback_timeout_ms: f64,
    log_path: Option<std::path::PathBuf>,
    rt_priority: bool,
) -> Result<BenchSummary, HostError> {
    let profile = Profile::parse(profile_text, &RigLimits::default())?;
    if !(duration_s.is_finite() && duration_s > 2.0 * RAMP_S) {
        return Err(HostError::BadValue {
            option: "--duration",
            why: format!("{duration_s} s must exceed the two {RAMP_S} s ramps"),
        });
    }
    let (mut damper, mut rig) = open_buses(bus, rig_bus)?;
    let stop = signal_flag()?;
    // A real-time loop: the log drops (and counts) rather than block.
    let mut log = LogSink::start(
        log_path,
        None,
        bus,
        std::time::SystemTime::now(),
        Backpressure::Drop,
    )?;
    if let Some(log) = &mut log {
        let doc = serde_json::json!({
            "recd_version": env!("CARGO_PKG_VERSION"),
            "command": "bench",
            "bus": bus,
            "rig_bus": rig_bus,
            "profile": profile_text,
            "duration_s": duration_s,
            "corner": corner.raw(),
        });
        log.json("/run/params", doc.to_string());
    }
    for n in crate::pacing::enter_realtime(rt_priority)
        .iter()
        .filter(|n| n.starts_with("warning"))
    {
        eprintln!("recd bench: {n}");
    }
    let mut pacing = Pacing::new();
    let ticks = (duration_s * 1000.0).round() as u64;
    let (mut ctr_sp, mut ctr_hc) = (0u8, 0u8);
    let mut last_feedback: Option<(u64, Instant)> = None;
    let mut prev_fb: Option<(f64, f64)> = None; // (t, displacement)
    let (mut v2_sum, mut work, mut n_v) = (0.0, 0.0, 0u64);
    let mut bins: std::collections::BTreeMap<i64, (f64, u64)> = std::collections::BTreeMap::new();
    let (mut power_sum, mut power_n) = (0.0, 0u64);
    let mut states: Vec<String> = Vec::new();
    let mut feedback_frames = 0u64;
    let mut stopped = None;
    let mut last_sent = (0.0f64, 0.0f64);
    for k in 0..ticks {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        pacing.wait(k, 1000);
        let t = k as f64 * 1e-3;
        let t_us = k * 1000;
        // Feedback watchdog (after a start-up grace of 100 ms).
        let lost = match last_feedback {
            Some((_, at)) => at.elapsed().as_secs_f64() * 1e3 > feedback_timeout_ms,
            None => k > 100,
        };
        if lost {
            let hold = Message::RigSetpoint(RigSetpoint {
                displacement_um: (last_sent.0 * 1e6).round() as i32,
                velocity_mmps: 0,
            });
            let f = encode(&hold, corner, ctr_sp);
            rig.as_ref().unwrap_or(&damper).send(&f)?;
            stopped = Some(
                last_feedback.map_or(f64::INFINITY, |(_, at)| at.elapsed().as_secs_f64() * 1e3),
            );
            break;
        }
        let (z, v) = profile.motion(t, duration_s);
        last_sent = (z, v);
        let sp = Message::RigSetpoint(RigSetpoint {
            displacement_um: (z * 1e6).round() as i32,
            velocity_mmps: (v * 1e3).round().clamp(-32768.0, 32767.0) as i16,
        });
        let sp_frame = encode(&sp, corner, ctr_sp);
        rig.as_ref().unwrap_or(&damper).send(&sp_frame)?;
        ctr_sp = (ctr_sp + 1) & 0x0F;
        if let Some(log) = &mut log {
            log.push(Record::Frame {
                t_us,
                dir: Dir::HostToFirmware,
                frame: sp_frame,
                rx_ns: 0,
            });
        }
        if k % 10 == 0 {
            let hc = Message::HostControl(HostControl {
                mode: controller,
                blend_weight: 0,
                body_velocity_mmps: 0,
                enable: true,
                fault_reset: false,
            });
            let hc_frame = encode(&hc, corner, ctr_hc);
            damper.send(&hc_frame)?;
            ctr_hc = (ctr_hc + 1) & 0x0F;
            if let Some(log) = &mut log {
                log.push(Record::Frame {
                    t_us,
                    dir: Dir::HostToFirmware,
                    frame: hc_frame,
                    rx_ns: 0,
                });
            }
        }
        // Take in what arrived (never waiting).
        let mut inbox: Vec<Frame> = Vec::new();
        for b in [Some(&mut damper), rig.as_mut()].into_iter().flatten() {
            while let Some(ev) = b.recv(Duration::ZERO)? {
                if let BusEvent::Frame { frame, received } = ev {
                    if let (Some(log), Some(Kind::RigFeedback | Kind::FwStatus)) =
                        (&mut log, Kind::from_id(frame.id, corner))
                    {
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
                    inbox.push(frame);
                }
            }
        }
        for f in inbox {
            match decode(&f, corner).map(|d| d.message) {
                Ok(Message::RigFeedback(RigFeedback {
                    force_n,
                    displacement_um,
                })) => {
                    feedback_frames += 1;
                    last_feedback = Some((k, Instant::now()));
                    let zf = f64::from(displacement_um) * 1e-6;
                    if let Some((_, zp)) = prev_fb {
                        // The rig reports once per rig tick of 1 ms: its own time base, whatever
                        // the delivery jitter of the frames.
                        let vf = (zf - zp) / 1e-3;
                        if t > RAMP_S && t < duration_s - RAMP_S {
                            v2_sum += vf * vf;
                            n_v += 1;
                            work += f64::from(force_n) * (zf - zp);
                            let e = bins.entry((vf / 0.05).round() as i64).or_default();
                            e.0 += f64::from(force_n);
                            e.1 += 1;
                        }
                    }
                    prev_fb = Some((t, zf));
                }
                Ok(Message::FwStatus(s)) => {
                    let name = format!("{:?}", s.state);
                    if !states.contains(&name) {
                        states.push(name);
                    }
                    if t > RAMP_S && t < duration_s - RAMP_S {
                        power_sum += f64::from(s.load_power_half_w) * 0.5;
                        power_n += 1;
                    }
                }
                _ => {}
            }
        }
    }
    let rms = if n_v > 0 {
        (v2_sum / n_v as f64).sqrt()
    } else {
        0.0
    };
    let summary = BenchSummary {
        profile: profile_text.to_string(),
        duration_s,
        rms_piston_speed_mps: rms,
        equivalent_damping_ns_per_m: if v2_sum > 0.0 {
            work / (v2_sum * 1e-3)
        } else {
            0.0
        },
        mean_harvested_power_w: if power_n > 0 {
            power_sum / power_n as f64
        } else {
            0.0
        },
        force_velocity: bins
            .into_iter()
            .map(|(b, (f, n))| (b as f64 * 0.05, f / n as f64))
            .collect(),
        feedback_frames,
        firmware_states: states,
        loop_lateness_us: pacing.lateness(),
        deadline_misses: pacing.misses(),
        stopped_after_feedback_loss_ms: stopped,
    };
    if let Some(mut log) = log {
        log.json(
            "/run/summary",
            serde_json::to_string(&summary).unwrap_or_default(),
        );
        log.finish()?;
    }
    Ok(summary)
}

/// Own-clock tick of the simulated rig without setpoints: below the firmware's 5 ms sensor
/// timeout, above the jitter of a loaded machine.
pub const OWN_TICK: Duration = Duration::from_millis(3);

/// Runs `recd rig-sim` until SIGINT/SIGTERM: the rig follows RIG_SETPOINT, the REC damper on it
/// is loaded by the simulated power stage, which talks to the firmware on the damper bus.
///
/// The simulated rig is setpoint-synchronous, as the firmware is sample-synchronous: each
/// RIG_SETPOINT is one 1 ms rig tick (the actuator moves from the previous setpoint to this one),
/// so the simulated physics does not depend on the delivery jitter of the frames. Without
/// setpoints for [`OWN_TICK`] it ticks on its own clock, holding its position, so the stage
/// keeps sampling within the firmware's sensor timeout (and shorts by itself if the firmware
/// goes quiet).
pub fn rig_sim(
    bus: &str,
    rig_bus: Option<&str>,
    corner: Corner,
    params: &RunParams,
) -> Result<String, HostError> {
    let (mut damper, mut rig) = open_buses(bus, rig_bus)?;
    let stop = signal_flag()?;
    let mut stage = PowerStage::new(StageParams::default(), corner);
    let mut kin = KinematicRig::new(params.models.rec, 4);
    let mut z_prev = 0.0f64;
    let mut ctr_fb = 0u8;
    let mut k = 0u64;
    let mut last_tick = Instant::now();
    eprintln!(
        "recd rig-sim: damper bus {bus}, rig bus {}: ready",
        rig_bus.unwrap_or(bus)
    );
    while !stop.load(Ordering::Relaxed) {
        // Wait for the next setpoint (or the own-clock tick).
        let mut setpoint = None;
        let until = last_tick + OWN_TICK;
        while setpoint.is_none() {
            let left = until.saturating_duration_since(Instant::now());
            let wait = left.min(Duration::from_millis(1));
            let mut inbox: heapless::Vec<Frame, 64> = heapless::Vec::new();
            let source = rig.as_mut().unwrap_or(&mut damper);
            if let Some(BusEvent::Frame { frame, .. }) = source.recv(wait)? {
                let _ = inbox.push(frame);
            }
            if rig.is_some() {
                while let Some(ev) = damper.recv(Duration::ZERO)? {
                    if let BusEvent::Frame { frame, .. } = ev {
                        if inbox.push(frame).is_err() {
                            break;
                        }
                    }
                }
            }
            for f in &inbox {
                match Kind::from_id(f.id, corner) {
                    Some(Kind::LoadCommand) => stage.on_frame(k * 1000, f),
                    Some(Kind::RigSetpoint) => {
                        if let Ok(Message::RigSetpoint(s)) = decode(f, corner).map(|d| d.message) {
                            setpoint = Some(f64::from(s.displacement_um) * 1e-6);
                        }
                    }
                    _ => {}
                }
            }
            if left.is_zero() || stop.load(Ordering::Relaxed) {
                break;
            }
        }
        last_tick = Instant::now();
        let now_us = k * 1000;
        let loads: PhaseLoads = stage.loads_for_interval(now_us);
        // The actuator moves from the previous setpoint to this one over the tick.
        let (z0, z1) = (z_prev, setpoint.unwrap_or(z_prev));
        let v = (z1 - z0) / 1e-3;
        let t0 = now_us as f64 * 1e-6;
        let s = kin.step(
            t0,
            1e-3,
            |t| (z0 + (z1 - z0) * ((t - t0) / 1e-3).clamp(0.0, 1.0), v),
            &loads,
        );
        z_prev = z1;
        let sample = PlantSample {
            piston_position_m: s.piston_position_m,
            piston_velocity_mps: s.piston_velocity_mps,
            damper_force_n: s.force_n,
            emf_v: s.emf_v,
            terminal_voltage_v: s.terminal_voltage_v,
            current_a: s.current_a,
            load_power_w: s.load_power_w,
            coil_loss_w: s.coil_loss_w,
            iron_loss_w: s.iron_loss_w,
            damper_power_w: s.force_n * s.piston_velocity_mps,
            ..PlantSample::default()
        };
        for f in stage.sense(now_us, &sample) {
            damper.send(&f)?;
        }
        stage.end_tick(1e-3, &sample);
        let fb = Message::RigFeedback(RigFeedback {
            force_n: s.force_n.round().clamp(-32768.0, 32767.0) as i16,
            displacement_um: (s.piston_position_m * 1e6).round() as i32,
        });
        rig.as_ref()
            .unwrap_or(&damper)
            .send(&encode(&fb, corner, ctr_fb))?;
        ctr_fb = (ctr_fb + 1) & 0x0F;
        k += 1;
    }
    Ok(format!("recd rig-sim: {k} rig ticks\n"))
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
            "quarter-car",
        ] {
            assert!(Profile::parse(bad, &l).is_err(), "{bad}");
        }
    }
}
