//! Wall-clock pacing for real-time loops: absolute deadlines (no drift), a sleep then a short
//! spin, and the lateness of every tick measured. A late tick is run late, never skipped or
//! stretched: the hardware sees a late sample, and plant time still advances by one tick.

use crate::summary::{LatencyHistogram, Lateness};
use std::time::{Duration, Instant};

/// The last stretch before a deadline is spun, not slept: sleeps wake late on a loaded VM.
const SPIN: Duration = Duration::from_micros(200);

/// A real-time tick clock.
pub struct Pacing {
    start: Instant,
    lateness: LatencyHistogram,
    misses: u64,
}

impl Default for Pacing {
    fn default() -> Self {
        Self::new()
    }
}

impl Pacing {
    /// Tick 0 is 5 ms from now.
    pub fn new() -> Self {
        Self {
            start: Instant::now() + Duration::from_millis(5),
            lateness: LatencyHistogram::new(),
            misses: 0,
        }
    }

    /// The deadline of tick `tick`.
    pub fn deadline(&self, tick: u64, dt_us: u64) -> Instant {
        self.start + Duration::from_micros(tick * dt_us)
    }

    /// Waits for tick `tick`'s deadline and records how late it is; true if more than half a
    /// period late (a deadline miss).
    pub fn wait(&mut self, tick: u64, dt_us: u64) -> bool {
        let deadline = self.deadline(tick, dt_us);
        wait_until(deadline);
        let late = Instant::now().saturating_duration_since(deadline);
        self.lateness.record(late);
        let missed = late.as_micros() as u64 * 2 > dt_us;
        if missed {
            self.misses += 1;
        }
        missed
    }

    /// Lateness statistics, µs.
    pub fn lateness(&self) -> Option<Lateness> {
        self.lateness.summary()
    }

    /// Ticks more than half a period late.
    pub fn misses(&self) -> u64 {
        self.misses
    }

    /// The full lateness histogram.
    pub fn histogram(&self) -> &LatencyHistogram {
        &self.lateness
    }
}

/// Sleeps, then spins the last 200 µs, until `deadline`.
pub fn wait_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Asks for what a real-time loop wants from Linux: all memory locked (no page faults on the
/// loop) and SCHED_FIFO for the calling thread. Returns what it got, one line each; where the
/// system refuses (no CAP_SYS_NICE / CAP_IPC_LOCK, a container), it says so and the loop runs
/// anyway, on the normal scheduler.
pub fn enter_realtime(fifo: bool) -> Vec<String> {
    use nix::sys::mman::{mlockall, MlockAllFlags};
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
        ThreadPriority, ThreadSchedulePolicy,
    };
    let mut notes = Vec::new();
    match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        Ok(()) => granted(&mut notes, "mlockall: memory locked".into()),
        Err(e) => refused(
            &mut notes,
            format!("mlockall refused ({e}): pages may fault during the loop"),
        ),
    }
    if !fifo {
        granted(
            &mut notes,
            "SCHED_FIFO: not requested (--no-rt-priority)".into(),
        );
        return notes;
    }
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    let priority = match 80u8.try_into() {
        Ok(v) => ThreadPriority::Crossplatform(v),
        Err(_) => ThreadPriority::Max,
    };
    match set_thread_priority_and_policy(thread_native_id(), priority, policy) {
        Ok(()) => granted(&mut notes, "SCHED_FIFO: priority 80".into()),
        Err(e) => refused(
            &mut notes,
            format!("SCHED_FIFO refused ({e:?}): the loop runs on the normal scheduler"),
        ),
    }
    notes
}

/// A real-time setting the run got: an info event, and a note for the summary.
fn granted(notes: &mut Vec<String>, text: String) {
    tracing::info!("{text}");
    notes.push(text);
}

/// A real-time setting refused: a warning event, and a note for the summary that says so.
fn refused(notes: &mut Vec<String>, text: String) {
    tracing::warn!("{text}");
    notes.push(format!("warning: {text}"));
}
