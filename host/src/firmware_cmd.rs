//! `recd firmware`: the firmware core as a Linux process on a CAN interface (a virtual ECU).
//!
//! It ticks on the samples it receives and on its own clock when they stop
//! ([`firmware::driver::Node`]), maps controller error frames to the bus fault, and shuts down
//! cleanly on SIGINT/SIGTERM, printing what it saw (frame counters, state, faults, transitions).

use crate::canbus::{BusEvent, CanBus};
use crate::cli::FirmwareArgs;
use crate::error::HostError;
use crate::log::{Backpressure, Dir, LogSink, Record};
use crate::params::RunParams;
use firmware::driver::Node;
use firmware::protocol::Kind;
use firmware::{Faults, Firmware};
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
    /// Frames sent.
    pub frames_sent: u32,
    /// Bus error reports received (bus-off, error-passive).
    pub bus_errors: u32,
    /// The recorded transitions (the last 32), oldest first.
    pub transitions: Vec<TransitionReport>,
}

fn names(f: Faults) -> String {
    let v: Vec<&str> = Faults::NAMES
        .iter()
        .filter(|(x, _)| f.contains(*x) && !x.is_empty())
        .map(|(_, n)| *n)
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join("+")
    }
}

fn summary(node: &Node, bus: &str, corner: u8, wall: f64, bus_errors: u32) -> FirmwareSummary {
    let fw: &Firmware = node.firmware();
    let c = fw.counters();
    FirmwareSummary {
        bus: bus.to_string(),
        corner,
        wall_time_s: wall,
        state: format!("{:?}", fw.state()),
        faults: names(fw.faults()),
        frames_received: c.frames_received,
        frames_accepted: c.frames_accepted,
        e2e_errors: c.e2e_errors,
        foreign_frames: c.foreign_frames,
        frames_sent: c.frames_sent,
        bus_errors,
        transitions: fw
            .transitions()
            .map(|t| TransitionReport {
                t_s: t.time_us as f64 * 1e-6,
                from: format!("{:?}", t.from),
                to: format!("{:?}", t.to),
                reason: match t.reason {
                    firmware::safety::Event::Fault(f) => format!("fault: {}", names(f)),
                    other => format!("{other:?}"),
                },
            })
            .collect(),
    }
}

/// Sends the firmware's frames of one tick, and logs them at that tick's time.
fn send_logged(
    bus: &CanBus,
    log: Option<&mut LogSink>,
    t_us: u64,
    frames: &[firmware::Frame],
) -> Result<(), HostError> {
    for f in frames {
        bus.send(f)?;
    }
    if let Some(log) = log {
        log.frames_sent(t_us, Dir::FirmwareToHost, frames);
    }
    Ok(())
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &FirmwareArgs) -> Result<FirmwareSummary, HostError> {
    let params = RunParams::load(args.params.as_deref())?;
    let corner = crate::error::parse_corner(args.corner)?;
    if !(args.sample_timeout_ms.is_finite() && args.sample_timeout_ms > 0.0) {
        return Err(HostError::BadValue {
            option: "--sample-timeout-ms",
            why: format!("{} must be positive", args.sample_timeout_ms),
        });
    }
    let mut bus = CanBus::open(&args.bus)?;
    // A real-time process: the log drops (and counts) rather than block the loop.
    let mut log = LogSink::start(
        args.log.clone(),
        args.candump.clone(),
        &args.bus,
        std::time::SystemTime::now(),
        Backpressure::Drop,
    )?;
    if let Some(log) = &mut log {
        let fields = serde_json::json!({
            "bus": args.bus,
            "corner": args.corner,
            "sample_timeout_ms": args.sample_timeout_ms,
        });
        log.run_params("firmware", &params, fields);
    }
    let mut logged_transitions = 0u32;
    let stop = crate::rt::stop_on_signals()?;
    let fw = Firmware::new(params.firmware_config(corner));
    let mut node = Node::new(fw, 1000, (args.sample_timeout_ms * 1000.0).round() as u64);
    let started = Instant::now();
    let mut bus_errors = 0u32;
    eprintln!(
        "recd firmware: corner {} on {}: ready",
        args.corner, args.bus
    );
    while !stop.load(Ordering::Relaxed) {
        let wall_us = started.elapsed().as_micros() as u64;
        // Wake at least every 50 ms to notice a signal.
        let timeout_us = node
            .deadline_us()
            .map_or(50_000, |d| d.saturating_sub(wall_us))
            .clamp(1, 50_000);
        match bus.recv(Duration::from_micros(timeout_us))? {
            Some(BusEvent::Frame { frame, received }) => {
                let wall_us = started.elapsed().as_micros() as u64;
                let t_us = node.next_now_us();
                let rx_ns = received
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64);
                let out = node.on_frame(wall_us, &frame);
                if let Some(log) = &mut log {
                    // Only what the firmware takes in: its own kinds for its corner.
                    if Kind::from_id(frame.id, corner)
                        .is_some_and(|k| !matches!(k, Kind::LoadCommand | Kind::FwStatus))
                    {
                        log.push(Record::Frame {
                            t_us,
                            dir: Dir::HostToFirmware,
                            frame,
                            rx_ns,
                        });
                    }
                }
                if let Some(out) = out {
                    send_logged(&bus, log.as_mut(), t_us, &out)?;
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
                if let Some(out) = node.poll(wall_us) {
                    let t_us = node.last_tick_us().unwrap_or(0);
                    send_logged(&bus, log.as_mut(), t_us, &out)?;
                }
            }
        }
        if let Some(log) = &mut log {
            let fw = node.firmware();
            let total = fw.total_transitions();
            if total != logged_transitions {
                let new = (total - logged_transitions) as usize;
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
                logged_transitions = total;
            }
        }
    }
    let summary = summary(
        &node,
        &args.bus,
        args.corner,
        started.elapsed().as_secs_f64(),
        bus_errors,
    );
    if let Some(log) = log {
        let stats = log.finish_with_summary(&summary)?;
        if stats.dropped > 0 {
            eprintln!(
                "recd firmware: the log writer fell behind: {} records dropped",
                stats.dropped
            );
        }
    }
    Ok(summary)
}

/// The text form.
pub fn to_text(s: &FirmwareSummary) -> String {
    let mut out = format!(
        "firmware corner {} on {}: {:.1} s, state {}, faults {}\n  frames received {} (accepted {}, foreign {}), sent {}, E2E errors {}, bus errors {}\n",
        s.corner, s.bus, s.wall_time_s, s.state, s.faults, s.frames_received, s.frames_accepted, s.foreign_frames, s.frames_sent, s.e2e_errors, s.bus_errors
    );
    for t in &s.transitions {
        out.push_str(&format!(
            "  {:>10.3} s  {} -> {}  ({})\n",
            t.t_s, t.from, t.to, t.reason
        ));
    }
    out
}
