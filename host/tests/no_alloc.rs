//! The 1 kHz path allocates nothing: a whole closed-loop tick (plant step, power stage, frame
//! codec both ways, firmware step, fault detection, every injected fault kind's machinery) runs
//! 20,000 times after warm-up without one call to the allocator, counted by a global allocator;
//! so does recording tick lateness and round trips into `LatencyHistogram` (the real-time loop's
//! per-tick record, which this loopback loop does not take).
//!
//! This binary has a single test doing the work (a second one would run on another thread, and
//! the counter counts every thread), so every allocation counted is the loop's (no log writer
//! here: its ring push is a copy into preallocated slots).

use models::RoadClass;
use recd_engine::closed_loop::{ClosedLoop, ClosedLoopConfig, Controller};
use recd_engine::devices::inject::Injection;
use recd_engine::summary::LatencyHistogram;
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};
use std::alloc::System;
use std::time::Duration;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

fn closed_loop(controller: Controller, injections: Vec<Injection>) -> ClosedLoop {
    ClosedLoop::new(ClosedLoopConfig {
        injections,
        ..ClosedLoopConfig::loopback(RoadClass::C, 35.0, 30.0, 3, controller)
    })
    .expect("loopback opens")
}

/// Every kind of sample: within the 1 µs bins, the wider ones, beyond 10 s, and the f64 path.
fn latency_histogram_records_allocate_nothing() {
    let mut h = LatencyHistogram::new();
    let samples: Vec<Duration> = (0..20_000u64)
        .map(|k| Duration::from_nanos(k * k * 40_000 % 30_000_000_000))
        .collect();
    let region = Region::new(GLOBAL);
    for &d in &samples {
        h.record(d);
        h.record_us(d.as_secs_f64() * 1e6 - 1.0);
    }
    let stats = region.change();
    assert_eq!(
        (stats.allocations, stats.reallocations),
        (0, 0),
        "LatencyHistogram::record: {stats:?}"
    );
    assert_eq!(h.count(), 40_000);
    assert!(h.summary().is_some_and(|s| s.max > 10e6), "beyond 10 s too");
}

#[test]
fn a_closed_loop_tick_allocates_nothing() {
    latency_histogram_records_allocate_nothing();
    // The nominal loop, each controller; then a run through a fault (detection, fail-safe and
    // the fault's bookkeeping are allocated for at start-up, not when the fault comes).
    let cases = [
        (Controller::Comfort, vec![]),
        (Controller::Harvest, vec![]),
        (Controller::Blend(0.5), vec![]),
        (Controller::Skyhook, vec![]),
        (
            Controller::Comfort,
            vec![Injection::parse("crc@5").expect("injection")],
        ),
        (
            Controller::Comfort,
            vec![Injection::parse("overvoltage@5").expect("injection")],
        ),
    ];
    for (controller, injections) in cases {
        let name = format!("{controller:?} {injections:?}");
        let faulty = !injections.is_empty();
        let mut lp = closed_loop(controller, injections);
        for _ in 0..1000 {
            lp.tick().expect("tick");
        }
        let region = Region::new(GLOBAL);
        for _ in 0..20_000 {
            lp.tick().expect("tick");
        }
        let stats = region.change();
        assert_eq!(
            (stats.allocations, stats.reallocations),
            (0, 0),
            "{name}: {stats:?}"
        );
        // The fault cases did go through a fail-safe event inside the counted window.
        let events = lp.stats().failsafe_events;
        assert_eq!(!events.is_empty(), faulty, "{name}: {events:?}");
        if faulty {
            assert!(
                events[0].t_s > 1.0 && events[0].fault != "unknown",
                "{events:?}"
            );
        }
    }
}
