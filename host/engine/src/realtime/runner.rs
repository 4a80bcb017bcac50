//! The real-time runner: the 1 kHz loop on a dedicated thread (`recd-rt`: memory locked,
//! SCHED_FIFO when permitted), and a tokio runtime on the calling thread for everything that is
//! not real time — SIGINT/SIGTERM handling and status reporting (the progress bar).
//!
//! The two sides share nothing but a stop flag (an atomic) and a bounded lock-free SPSC ring of
//! [`Status`] snapshots (`rtrb`): the loop thread never allocates for them, never takes a lock,
//! never makes a syscall to hand one over, and never waits for the other side (a full ring drops
//! the snapshot: the next one supersedes it). The log has its own ring and writer thread
//! ([`crate::log`]). The tokio side polls the ring every 100 ms.
//!
//! Lockstep runs (as fast as possible) do not use this: they have no deadlines to protect.

use crate::error::HostError;
use crate::progress::Progress;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// What the loop reports to the tokio side.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Status {
    /// Ticks done.
    pub ticks: u64,
    /// Deadline misses so far.
    pub deadline_misses: u64,
}

/// The loop thread's end.
pub struct RtContext<'a> {
    stop: &'a AtomicBool,
    status: rtrb::Producer<Status>,
}

impl RtContext<'_> {
    /// True once SIGINT/SIGTERM arrived (or the other side asked to stop).
    #[inline]
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Hands a status snapshot over: wait-free, dropped if the ring is full.
    #[inline]
    pub fn report(&mut self, s: Status) {
        let _ = self.status.push(s);
    }
}

/// How to run the loop.
#[derive(Debug, Clone, Copy)]
pub struct RtOptions {
    /// Ask for SCHED_FIFO on the loop thread.
    pub fifo: bool,
    /// Ticks the run will take (for the progress bar).
    pub total_ticks: u64,
    /// No progress bar (`--json`).
    pub quiet: bool,
}

/// A flag that SIGINT and SIGTERM set: every run loop of `recd` ends on it, and the summary
/// covers what ran.
pub fn stop_on_signals() -> Result<Arc<AtomicBool>, HostError> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).map_err(|e| HostError::Runtime {
            what: "cannot install the signal handler",
            source: Some(e),
        })?;
    }
    Ok(stop)
}

/// Runs `body` on the real-time thread and returns its result with the real-time setup notes
/// (what mlockall and SCHED_FIFO gave, each also a tracing event). `stop` is the run's stop
/// flag ([`stop_on_signals`]: SIGINT and SIGTERM set it, through signal-hook alone), which the
/// body sees as [`RtContext::stop_requested`].
pub fn run<T: Send>(
    opts: RtOptions,
    stop: &AtomicBool,
    body: impl FnOnce(&mut RtContext<'_>) -> T + Send,
) -> Result<(T, Vec<String>), HostError> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| HostError::Runtime {
            what: "cannot start the tokio runtime",
            source: Some(e),
        })?;
    let (producer, mut consumer) = rtrb::RingBuffer::<Status>::new(64);
    std::thread::scope(|scope| {
        let rt = std::thread::Builder::new()
            .name("recd-rt".into())
            .spawn_scoped(scope, move || {
                let notes = crate::realtime::pacing::enter_realtime(opts.fifo);
                let mut ctx = RtContext {
                    stop,
                    status: producer,
                };
                (body(&mut ctx), notes)
            })
            .map_err(|e| HostError::Runtime {
                what: "cannot start the real-time thread",
                source: Some(e),
            })?;
        let mut progress = Progress::new(opts.total_ticks, "ticks", opts.quiet);
        runtime.block_on(async {
            let mut every = tokio::time::interval(Duration::from_millis(100));
            loop {
                every.tick().await;
                let mut last = None;
                while let Ok(s) = consumer.pop() {
                    last = Some(s);
                }
                if let Some(s) = last {
                    progress.update(s.ticks);
                }
                if rt.is_finished() {
                    break;
                }
            }
        });
        progress.finish();
        let (out, notes) = rt.join().map_err(|_| HostError::Runtime {
            what: "the real-time thread panicked",
            source: None,
        })?;
        Ok((out, notes))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The body runs on its own named thread, its result comes back, and status snapshots
    /// cross without blocking it (a full ring drops them).
    #[test]
    fn the_body_runs_on_the_rt_thread_and_returns() {
        let caller = std::thread::current().id();
        let stop = AtomicBool::new(false);
        let ((name, other_thread, reported), notes) = run(
            RtOptions {
                fifo: false,
                total_ticks: 1000,
                quiet: true,
            },
            &stop,
            |ctx| {
                for k in 0..1000 {
                    ctx.report(Status {
                        ticks: k,
                        deadline_misses: 0,
                    });
                }
                (
                    std::thread::current().name().map(str::to_string),
                    std::thread::current().id() != caller,
                    !ctx.stop_requested(),
                )
            },
        )
        .expect("runs");
        assert_eq!(name.as_deref(), Some("recd-rt"));
        assert!(other_thread);
        assert!(reported);
        assert!(notes.iter().any(|n| n.contains("SCHED_FIFO")));
    }
}
