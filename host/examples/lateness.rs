//! Tick lateness of a 1 kHz loop doing one closed-loop tick of work: recd's absolute-deadline
//! pacing with and without SCHED_FIFO/mlockall, side by side with a tokio `interval` loop doing
//! the same work. `cargo run --release -p host --example lateness -- 60` (seconds per loop).

use models::RoadClass;
use recd_engine::closed_loop::{ClosedLoop, ClosedLoopConfig, Controller};
use recd_engine::realtime::pacing::Pacing;
use recd_engine::summary::LatencyHistogram;
use std::time::Duration;

fn closed_loop(seconds: f64) -> ClosedLoop {
    ClosedLoop::new(ClosedLoopConfig::loopback(
        RoadClass::C,
        35.0,
        seconds,
        1,
        Controller::Comfort,
    ))
    .expect("loopback")
}

fn print(name: &str, h: &LatencyHistogram, misses: u64) {
    if let Some(l) = h.summary() {
        println!(
            "{name:<34} p50 {:>8.1} us  p99 {:>8.1} us  max {:>9.1} us  misses {:>5} of {}",
            l.p50,
            l.p99,
            l.max,
            misses,
            h.count()
        );
    }
}

fn paced(seconds: f64) -> (LatencyHistogram, u64) {
    let mut lp = closed_loop(seconds);
    let mut pacing = Pacing::new();
    let mut k = 0;
    loop {
        pacing.wait(k, 1000);
        if !lp.tick().expect("tick") {
            break;
        }
        k += 1;
    }
    (pacing.histogram().clone(), pacing.misses())
}

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10.0);
    // 1. Absolute deadlines on the normal scheduler.
    let (h, m) = paced(seconds);
    print("recd pacing, normal scheduler", &h, m);
    // 2. tokio interval (current-thread runtime), the same work per tick.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .expect("runtime");
    let (h, m) = rt.block_on(async {
        let mut lp = closed_loop(seconds);
        let mut interval = tokio::time::interval(Duration::from_millis(1));
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
        let start = tokio::time::Instant::now();
        let mut h = LatencyHistogram::new();
        let mut misses = 0;
        let mut k: u32 = 0;
        loop {
            interval.tick().await;
            let deadline = start + Duration::from_millis(u64::from(k));
            let late = tokio::time::Instant::now().saturating_duration_since(deadline);
            h.record(late);
            if late > Duration::from_micros(500) {
                misses += 1;
            }
            if !lp.tick().expect("tick") {
                break;
            }
            k += 1;
        }
        (h, misses)
    });
    print("tokio interval", &h, m);
    // 3. Absolute deadlines with mlockall + SCHED_FIFO (where permitted).
    for note in recd_engine::realtime::pacing::enter_realtime(true) {
        println!("  {note}");
    }
    let (h, m) = paced(seconds);
    print("recd pacing, SCHED_FIFO + mlockall", &h, m);
}
