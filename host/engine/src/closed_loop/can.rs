//! The closed loop over SocketCAN: one tick's exchange with a firmware on the bus (an
//! in-process one behind its own socket, or a `recd firmware` process), waiting for its
//! LOAD_COMMAND as lockstep or real time allow.

use super::{ClosedLoop, Transport, FIRST_TICK_RESEND, MISSES_BEFORE_POLLING};
use crate::bus::{BusEvent, CanBus};
use crate::error::HostError;
use firmware::driver::Node;
use firmware::protocol::Kind;
use firmware::{Corner, Frame};
use models::PlantSample;
use std::time::{Duration, Instant};

impl<P: super::LoopPlant> ClosedLoop<P> {
    pub(super) fn exchange_can(
        &mut self,
        now_us: u64,
        out: &[Frame],
        sample: &PlantSample,
    ) -> Result<(), HostError> {
        let t0 = Instant::now();
        let tick_end = self
            .pacing
            .as_ref()
            .map(|p| p.deadline(self.tick + 1, self.tick_us()));
        let firmware_dead = self.firmware_dead;
        let started = self.started;
        // The first tick to a firmware in another process: re-sent until it answers.
        let resend_first = self.tick == 0 && self.sim_clock;
        let Transport::Can {
            host,
            internal,
            wait,
            misses_in_row,
        } = &mut self.transport
        else {
            return Ok(());
        };
        for f in out {
            host.send(f)?;
        }
        let resend_first = resend_first && internal.is_none();
        if let Some((sock, node)) = internal {
            if !firmware_dead && !out.is_empty() {
                // In real time: not past the end of the tick.
                let deadline = match tick_end {
                    Some(end) => end.min(Instant::now() + *wait),
                    None => Instant::now() + *wait,
                };
                serve_internal(sock, node, started, deadline)?;
            } else {
                // A dead firmware's socket still fills up: drain it.
                while sock.recv(Duration::ZERO)?.is_some() {}
            }
        }
        let wait_now = if *misses_in_row >= MISSES_BEFORE_POLLING {
            Duration::ZERO
        } else if let Some(end) = tick_end {
            // Real time: never wait past the end of this tick (less a margin to integrate).
            end.saturating_duration_since(Instant::now() + Duration::from_micros(100))
        } else {
            *wait
        };
        let deadline = Instant::now() + wait_now;
        let corner = self.corner;
        let (got_command, events, dropped) =
            await_command(host, out, corner, resend_first, deadline)?;
        self.stats.dropped_frames += dropped;
        if got_command {
            *misses_in_row = 0;
            if let Some(rtt) = &mut self.rtt {
                rtt.record(t0.elapsed());
            }
        } else {
            *misses_in_row = misses_in_row.saturating_add(1);
            self.stats.missed_commands += 1;
        }
        for (f, rx_ns) in &events {
            self.host_receive(now_us, f, sample, *rx_ns);
        }
        Ok(())
    }
}

/// Frames kept from one tick's wait: (frame, kernel receive time ns).
type TickFrames = heapless::Vec<(Frame, u64), 32>;

/// Waits until `deadline` for this tick's LOAD_COMMAND, keeping this corner's LOAD_COMMAND and
/// FW_STATUS frames (other corners' traffic and other hosts' frames are not kept); re-sends
/// `out` every [`FIRST_TICK_RESEND`] while `resend_first` and nothing came. Returns whether the
/// command came, the frames kept, and how many did not fit.
fn await_command(
    host: &mut CanBus,
    out: &[Frame],
    corner: Corner,
    resend_first: bool,
    deadline: Instant,
) -> Result<(bool, TickFrames, u64), HostError> {
    let mut resend_at = Instant::now() + FIRST_TICK_RESEND;
    let mut events = TickFrames::new();
    let mut dropped = 0;
    loop {
        let now = Instant::now();
        if resend_first && now >= resend_at {
            for f in out {
                host.send(f)?;
            }
            resend_at = now + FIRST_TICK_RESEND;
        }
        let left = deadline.saturating_duration_since(now);
        let timeout = if resend_first {
            left.min(resend_at.saturating_duration_since(now))
        } else {
            left
        };
        match host.recv(timeout)? {
            Some(BusEvent::Frame { frame, received }) => {
                let kind = Kind::from_id(frame.id, corner);
                if !kind.is_some_and(Kind::firmware_output) {
                    continue;
                }
                let rx_ns = received
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64);
                if events.push((frame, rx_ns)).is_err() {
                    dropped += 1;
                }
                if kind == Some(Kind::LoadCommand) {
                    return Ok((true, events, dropped));
                }
            }
            Some(_) => {}
            None if left.is_zero() => return Ok((false, events, dropped)),
            None => {}
        }
    }
}

/// Serves the in-process firmware behind its own socket until it has ticked on this tick's
/// frames, or until `deadline`.
fn serve_internal(
    sock: &mut CanBus,
    node: &mut Node,
    started: Instant,
    deadline: Instant,
) -> Result<(), HostError> {
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(());
        }
        let wall_us = started.elapsed().as_micros() as u64;
        match sock.recv(left)? {
            Some(BusEvent::Frame { frame, .. }) => {
                if let Some(tick) = node.on_frame(wall_us, &frame, 0) {
                    for f in &tick.out {
                        sock.send(f)?;
                    }
                    return Ok(());
                }
            }
            Some(BusEvent::Error(e)) => node.firmware_mut().on_bus_error(wall_us, e),
            Some(BusEvent::Ignored) => {}
            None => return Ok(()),
        }
    }
}
