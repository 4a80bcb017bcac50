//! `recd replay --bus`: the logged inbound frames played to a `recd firmware` on a CAN
//! interface, what comes back collected and compared like `--verify`.

use super::{direction, Compare, Ticks, Verdict};
use crate::bus::{BusEvent, CanBus};
use crate::closed_loop::sim_clock_frame;
use crate::error::HostError;
use crate::log::Dir;
use crate::realtime::pacing::wait_until;
use crate::spec::replay::BusPacing;
use firmware::protocol::{AliveCounter, Kind};
use firmware::{Corner, Frame};
use std::path::Path;
use std::time::{Duration, Instant};

/// A log played onto a bus, as its plan says.
pub(super) struct Playback<'a> {
    /// The interface.
    pub iface: &'a str,
    pub pacing: BusPacing,
    /// The log played (for its errors).
    pub log: &'a Path,
    /// Mismatches kept in the report.
    pub show: usize,
    /// No progress line from the real-time thread.
    pub quiet: bool,
}

impl Playback<'_> {
    /// Plays `ticks` onto the interface and compares what the firmware there sends with the
    /// log: lockstep (this replay is the firmware's host and announces the log's times), or in
    /// real time at the log's original timing.
    pub(super) fn rerun(
        &self,
        ticks: &Ticks,
        corner: Corner,
        summary: &mut super::ReplaySummary,
        verdict: &mut Verdict,
        compare: &mut Compare<'_>,
    ) -> Result<(), HostError> {
        if self.pacing == BusPacing::Realtime {
            realtime_schedule(ticks).map_err(|why| super::bad_log(self.log, why))?;
        }
        summary.params_source = format!("the firmware on {}", self.iface);
        let mut bus = CanBus::open(self.iface)?;
        match self.pacing {
            BusPacing::Realtime => {
                realtime(self, &mut bus, ticks, corner, summary, verdict, compare)
            }
            BusPacing::Lockstep { wait } => {
                lockstep(&mut bus, wait, ticks, corner, verdict, compare)
            }
        }
    }
}

/// Longest wait between two ticks a real-time replay plays, µs: a log whose clock jumps further
/// (a broken or hostile timestamp: a jump of years would hold the replay for years) is refused
/// before anything is sent.
pub(super) const MAX_REALTIME_GAP_US: u64 = 60_000_000;

/// Whether `ticks` (in time order) can be played at their logged timing: no gap between two
/// ticks longer than [`MAX_REALTIME_GAP_US`] (the first tick is played at once, whatever its
/// time).
pub(super) fn realtime_schedule(ticks: &Ticks) -> Result<(), String> {
    let times = || ticks.iter().map(|(t, _, _)| t);
    match times()
        .zip(times().skip(1))
        .find(|(a, b)| b.saturating_sub(*a) > MAX_REALTIME_GAP_US)
    {
        Some((a, b)) => Err(format!(
            "the log's clock jumps from {:.6} s to {:.6} s: --realtime waits at most {} s between two ticks",
            a as f64 * 1e-6,
            b as f64 * 1e-6,
            MAX_REALTIME_GAP_US / 1_000_000
        )),
        None => Ok(()),
    }
}

/// Original timing: inbound frames at their deadlines (relative to the first tick); what comes back is collected
/// as a stream and compared in order with the logged outbound stream (a reply may cross a
/// tick boundary on the wall clock).
fn realtime(
    playback: &Playback<'_>,
    bus: &mut CanBus,
    ticks: &Ticks,
    corner: Corner,
    summary: &super::ReplaySummary,
    verdict: &mut Verdict,
    compare: &mut Compare<'_>,
) -> Result<(), HostError> {
    // Room for every logged reply and then some: the loop does not allocate.
    let mut got: Vec<Frame> = Vec::with_capacity(ticks.outbound_count() + 4096);
    // The playing loop on the real-time thread (memory locked; no SCHED_FIFO: the
    // firmware under test may share the CPUs).
    let options = crate::realtime::runner::RtOptions {
        fifo: false,
        total_ticks: ticks.spans.len() as u64,
        quiet: playback.quiet,
    };
    let stop = crate::realtime::runner::stop_on_signals()?;
    let (played, _notes) =
        crate::realtime::runner::run(options, &stop, |ctx| -> Result<(), HostError> {
            let t0 = Instant::now() + Duration::from_millis(5);
            let first_us = ticks.spans.first().map_or(0, |t| t.t_us);
            for (k, (t_us, inbound, _)) in ticks.iter().enumerate() {
                if ctx.stop_requested() {
                    break;
                }
                let deadline = t0 + Duration::from_micros(t_us - first_us);
                collect(bus, corner, deadline, &mut got)?;
                wait_until(deadline);
                // Real time: the firmware keeps its own clock, as on a bench; a
                // lockstep log's clock frames are not played.
                for f in inbound
                    .iter()
                    .filter(|f| Kind::from_id(f.id, corner) != Some(Kind::SimClock))
                {
                    bus.send(f)?;
                }
                if k % 100 == 0 {
                    ctx.report(crate::realtime::runner::Status {
                        ticks: k as u64,
                        deadline_misses: 0,
                    });
                }
            }
            let end = t0
                + Duration::from_micros(ticks.spans.last().map_or(0, |t| t.t_us) - first_us)
                + Duration::from_millis(100);
            collect(bus, corner, end, &mut got)
        })?;
    played?;
    let mut k = 0;
    for (t_us, inbound, logged) in ticks.iter() {
        let n = logged.len().min(got.len().saturating_sub(k));
        compare(verdict, t_us, inbound, logged, &got[k..k + n]);
        k += n;
    }
    // Frames beyond the log's are mismatches too.
    for extra in &got[k.min(got.len())..] {
        verdict.compare_one(playback.show, summary.sim_time_s, None, Some(extra));
    }
    Ok(())
}

/// Collects this corner's outbound frames from `bus` until `until`.
fn collect(
    bus: &mut CanBus,
    corner: Corner,
    until: Instant,
    got: &mut Vec<Frame>,
) -> Result<(), HostError> {
    loop {
        let left = until.saturating_duration_since(Instant::now());
        match bus.recv(left)? {
            Some(BusEvent::Frame { frame, .. }) => {
                if direction(&frame, corner) == Some(Dir::FirmwareToHost) {
                    got.push(frame);
                }
            }
            Some(_) => {}
            None => return Ok(()),
        }
        if left.is_zero() {
            return Ok(());
        }
    }
}

/// Lockstep: this replay is the firmware's host and announces the log's times (its own
/// SIM_CLOCK after each tick's frames; a logged clock is not re-sent, and a log made in real
/// time gets one too), then ends the simulation.
fn lockstep(
    bus: &mut CanBus,
    wait: std::time::Duration,
    ticks: &Ticks,
    corner: Corner,
    verdict: &mut Verdict,
    compare: &mut Compare<'_>,
) -> Result<(), HostError> {
    let mut clock = AliveCounter::default();
    let mut last_t_us = 0;
    for (t_us, inbound, logged) in ticks.iter() {
        for f in inbound
            .iter()
            .filter(|f| Kind::from_id(f.id, corner) != Some(Kind::SimClock))
        {
            bus.send(f)?;
        }
        bus.send(&sim_clock_frame(corner, &mut clock, t_us, false))?;
        last_t_us = t_us;
        // Collect this corner's outbound frames until the tick's count is in, or the
        // wait is over.
        let deadline = Instant::now() + wait;
        let mut got: Vec<Frame> = Vec::with_capacity(logged.len());
        while got.len() < logged.len() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            match bus.recv(left)? {
                Some(BusEvent::Frame { frame, .. }) => {
                    if direction(&frame, corner) == Some(Dir::FirmwareToHost) {
                        got.push(frame);
                    }
                }
                Some(_) => {}
                None => break,
            }
        }
        compare(verdict, t_us, inbound, logged, &got);
    }
    bus.send(&sim_clock_frame(corner, &mut clock, last_t_us, true))?;
    Ok(())
}
