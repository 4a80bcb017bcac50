//! `recd firmware`: the firmware core as a Linux process on a CAN interface (a virtual ECU).
//!
//! Its clock is fixed by how it is started ([`firmware::driver::Node`], [`ClockMode`]): with
//! `--lockstep`, a lockstep host's SIM_CLOCK (simulation time; every timeout counts simulation
//! time; each run a power cycle of the virtual ECU); without, the stage's samples with its own
//! clock as the fallback (real time, as on a bench), where a SIM_CLOCK is counted and ignored.
//! Wall time is read for the waits only: `--sample-timeout-ms` (real time: the own-clock tick)
//! and `--host-lost-ms` (lockstep: a host that sends no clock for this long is gone; the core
//! faults, `clock_lost`). With `--once` (lockstep only) the process serves one run and exits
//! when it ends (status 0) or its host is lost (status 1), so that a CI job never hangs on it. It maps controller error frames to the bus fault, and shuts down cleanly
//! on SIGINT/SIGTERM, printing what it saw (frame counters, state, faults, transitions).

use crate::bus::{BusEvent, CanBus};
use crate::error::HostError;
use crate::log::{Backpressure, Dir, LogSink, Record};
use crate::params::RunParams;
use crate::spec::FirmwareSpec as FirmwareArgs;
use firmware::driver::{ClockMode, Ending, Node, Phase, Tick};
use firmware::Firmware;
use serde::Serialize;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// One state transition, as reported at exit.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TransitionReport {
    /// Firmware time, s.
    pub t_s: f64,
    /// Before.
    pub from: String,
    /// After.
    pub to: String,
    /// Why.
    pub reason: String,
}

/// What `recd firmware` prints when it stops.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FirmwareSummary {
    /// Interface.
    pub bus: String,
    /// Corner.
    pub corner: u8,
    /// Wall time run, s.
    pub wall_time_s: f64,
    /// Final state.
    pub state: String,
    /// Latched faults (and warnings).
    pub faults: String,
    /// Frames received.
    pub frames_received: u32,
    /// Frames whose data were used.
    pub frames_accepted: u32,
    /// E2E errors counted.
    pub e2e_errors: u32,
    /// Frames for other corners or devices.
    pub foreign_frames: u32,
    /// Inputs ignored as not expected now: SIM_CLOCK in real time, a clock that starts no run.
    pub unexpected_frames: u32,
    /// Frames sent.
    pub frames_sent: u32,
    /// Bus error reports received (bus-off, error-passive).
    pub bus_errors: u32,
    /// Where the ticks come from, fixed at start: `simulation` (`--lockstep`: a lockstep host's
    /// SIM_CLOCK) or `samples` (real time).
    pub clock: String,
    /// Where the node was at the end: `idle` (no tick yet), `running`, `ended`.
    pub phase: String,
    /// Lockstep simulations served (each but the first on a fresh core; the counters and the
    /// state above are the last one's).
    pub simulations: u32,
    /// How the last simulation ended: `end_of_simulation`, `clock_lost` (its host stopped
    /// sending SIM_CLOCK for `--host-lost-ms` of wall time), or null.
    pub ending: Option<String>,
    /// Firmware time of the last tick, s.
    pub last_tick_s: Option<f64>,
    /// The recorded transitions (the last 32), oldest first.
    pub transitions: Vec<TransitionReport>,
}

fn summary(node: &Node, bus: &str, corner: u8, wall: f64, bus_errors: u32) -> FirmwareSummary {
    let fw: &Firmware = node.firmware();
    let clock = match node.mode() {
        ClockMode::Samples => "samples",
        ClockMode::Simulation => "simulation",
    };
    let phase = match node.phase() {
        Phase::Idle => "idle",
        Phase::Running => "running",
        Phase::Ended(_) => "ended",
    };
    let ending = node.ending().map(|e| match e {
        Ending::EndOfSimulation => "end_of_simulation".to_string(),
        Ending::ClockLost => "clock_lost".to_string(),
    });
    let c = fw.counters();
    FirmwareSummary {
        bus: bus.to_string(),
        corner,
        wall_time_s: wall,
        state: format!("{:?}", fw.state()),
        faults: fw.faults().to_string(),
        frames_received: c.frames_received,
        frames_accepted: c.frames_accepted,
        e2e_errors: c.e2e_errors,
        foreign_frames: c.foreign_frames,
        unexpected_frames: c.unexpected_frames,
        frames_sent: c.frames_sent,
        bus_errors,
        clock: clock.to_string(),
        phase: phase.to_string(),
        simulations: node.simulations(),
        ending,
        last_tick_s: node.last_tick_us().map(|t| t as f64 * 1e-6),
        transitions: fw
            .transitions()
            .map(|t| TransitionReport {
                t_s: t.time_us as f64 * 1e-6,
                from: format!("{:?}", t.from),
                to: format!("{:?}", t.to),
                reason: match t.reason {
                    firmware::safety::Event::Fault(f) => format!("fault: {f}"),
                    other => format!("{other:?}"),
                },
            })
            .collect(),
    }
}

/// Sends the firmware's frames of one tick, and logs the tick: its inputs (with their kernel
/// receive times) and its outputs, at the tick's firmware time (what `replay --verify` re-runs).
fn send_logged(bus: &CanBus, log: Option<&mut LogSink>, tick: &Tick) -> Result<(), HostError> {
    for f in &tick.out {
        bus.send(f)?;
    }
    if let Some(log) = log {
        for (frame, rx_ns) in &tick.inbound {
            log.push(Record::Frame {
                t_us: tick.now_us,
                dir: Dir::HostToFirmware,
                frame: *frame,
                rx_ns: *rx_ns,
            });
        }
        log.frames_sent(tick.now_us, Dir::FirmwareToHost, &tick.out);
    }
    Ok(())
}

/// The process's log (MCAP and/or candump), with its parameters and options first. A real-time
/// process: the log drops (and counts) rather than block the loop.
fn start_log(args: &FirmwareArgs, params: &RunParams) -> Result<Option<LogSink>, HostError> {
    crate::run_log::RunLog {
        mcap: args.log.clone(),
        candump: args.candump.clone(),
        mf4: None,
        iface: &args.bus,
        command: "firmware",
        params,
        fields: serde_json::json!({
            "bus": args.bus,
            "corner": args.corner.raw(),
            "sample_timeout_ms": args.sample_timeout_ms,
            "host_lost_ms": args.host_lost_ms,
            "lockstep": args.lockstep,
            "once": args.once,
        }),
        backpressure: Backpressure::Drop,
        live: None,
    }
    .start()
}

/// Logs the state transitions the firmware made since `logged` of them were logged (its trace
/// keeps the last few: a burst longer than the trace loses its oldest).
fn log_transitions(log: &mut LogSink, fw: &Firmware, logged: &mut u32) {
    let total = fw.total_transitions();
    if total == *logged {
        return;
    }
    let new = (total - *logged) as usize;
    let trace: Vec<_> = fw.transitions().copied().collect();
    for t in trace.iter().skip(trace.len().saturating_sub(new)) {
        let faults = match t.reason {
            firmware::safety::Event::Fault(f) => f.bits(),
            _ => 0,
        };
        log.push(Record::StateChange {
            t_us: t.time_us,
            from: t.from as u8,
            to: t.to as u8,
            faults,
        });
    }
    *logged = total;
}

/// The core on its clock, fixed here for the process's life: the lockstep clock with
/// `--lockstep`, else the samples.
fn node(args: &FirmwareArgs, params: &RunParams) -> Node {
    let fw = Firmware::new(params.firmware_config(args.corner));
    let us = |ms: f64| crate::spec::check::ms(ms).as_micros() as u64;
    let mode = if args.lockstep {
        ClockMode::Simulation
    } else {
        ClockMode::Samples
    };
    Node::new(
        fw,
        mode,
        1000,
        us(args.sample_timeout_ms),
        us(args.host_lost_ms),
    )
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &FirmwareArgs) -> Result<FirmwareSummary, HostError> {
    args.check()?;
    let params = RunParams::load(args.params.as_deref())?;
    let mut bus = CanBus::open(&args.bus)?;
    let mut log = start_log(args, &params)?;
    let mut logged_transitions = 0u32;
    let stop = crate::realtime::runner::stop_on_signals()?;
    let mut node = node(args, &params);
    let mode = node.mode();
    let started = Instant::now();
    let mut bus_errors = 0u32;
    eprintln!(
        "recd firmware: corner {} on {} ({}): ready",
        args.corner.raw(),
        args.bus,
        if args.lockstep {
            "lockstep"
        } else {
            "real time"
        }
    );
    while !stop.load(Ordering::Relaxed) {
        // A lockstep host's next tick is polled for before sleeping; in real time, slept for.
        bus.set_spin(if mode == ClockMode::Simulation {
            crate::bus::LOCKSTEP_SPIN
        } else {
            Duration::ZERO
        });
        let wall_us = started.elapsed().as_micros() as u64;
        // Wake at least every 50 ms to notice a signal.
        let timeout_us = node
            .deadline_us()
            .map_or(50_000, |d| d.saturating_sub(wall_us))
            .clamp(1, 50_000);
        match bus.recv(Duration::from_micros(timeout_us))? {
            Some(BusEvent::Frame { frame, received }) => {
                let wall_us = started.elapsed().as_micros() as u64;
                let rx_ns = received
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64);
                if let Some(tick) = node.on_frame(wall_us, &frame, rx_ns) {
                    send_logged(&bus, log.as_mut(), &tick)?;
                }
            }
            Some(BusEvent::Error(e)) => {
                bus_errors += 1;
                let wall_us = started.elapsed().as_micros() as u64;
                node.firmware_mut().on_bus_error(wall_us, e);
            }
            Some(BusEvent::Ignored) => {}
            None => {
                let wall_us = started.elapsed().as_micros() as u64;
                if let Some(tick) = node.poll(wall_us) {
                    send_logged(&bus, log.as_mut(), &tick)?;
                }
            }
        }
        if let Some(log) = &mut log {
            log_transitions(log, node.firmware(), &mut logged_transitions);
        }
        if args.once && node.ending().is_some() {
            break;
        }
    }
    let summary = summary(
        &node,
        &args.bus,
        args.corner.raw(),
        started.elapsed().as_secs_f64(),
        bus_errors,
    );
    if let Some(log) = log {
        log.finish_with_summary(&summary)?;
    }
    Ok(summary)
}

/// `recd firmware`: serves until stopped (or one run with `--once`: exit 1 when its lockstep host
/// was lost).
pub fn command(args: &FirmwareArgs, json: bool) -> Result<crate::render::Output, HostError> {
    let summary = run(args)?;
    let failure = (args.once && summary.ending.as_deref() == Some("clock_lost")).then(|| {
        format!(
            "recd firmware --once: the lockstep host was lost (no SIM_CLOCK for {} ms of wall time); the firmware faulted (clock_lost, short circuit) at t = {:.3} s",
            args.host_lost_ms,
            summary.last_tick_s.unwrap_or(0.0)
        )
    });
    Ok(super::output(&summary, json, failure))
}

impl super::Report for FirmwareSummary {
    fn to_text(&self) -> String {
        text(self)
    }
}

/// The text form.
fn text(s: &FirmwareSummary) -> String {
    let mut out = format!(
        "firmware corner {} on {}: {:.1} s, state {}, faults {}\n  frames received {} (accepted {}, foreign {}, unexpected {}), sent {}, E2E errors {}, bus errors {}\n  clock {} ({}), {} simulations, last ended: {}\n",
        s.corner, s.bus, s.wall_time_s, s.state, s.faults, s.frames_received, s.frames_accepted, s.foreign_frames, s.unexpected_frames, s.frames_sent, s.e2e_errors, s.bus_errors,
        s.clock, s.phase, s.simulations, s.ending.as_deref().unwrap_or("-")
    );
    for t in &s.transitions {
        out.push_str(&format!(
            "  {:>10.3} s  {} -> {}  ({})\n",
            t.t_s, t.from, t.to, t.reason
        ));
    }
    out
}
