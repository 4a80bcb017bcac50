//! The 1 kHz path allocates nothing: a whole closed-loop tick (plant step, power stage, frame
//! codec both ways, firmware step, fault detection, every injected fault kind's machinery) runs
//! 20,000 times after warm-up without one call to the allocator, counted by a global allocator.
//!
//! This binary has a single test thread doing the work, so every allocation counted is the
//! loop's (no log writer here: its ring push is a copy into preallocated slots).

use host::closed_loop::{ClosedLoop, ClosedLoopConfig, Controller};
use host::devices::inject::Injection;
use models::RoadClass;
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};
use std::alloc::System;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

fn closed_loop(controller: Controller, injections: Vec<Injection>) -> ClosedLoop {
    ClosedLoop::new(ClosedLoopConfig {
        injections,
        ..ClosedLoopConfig::loopback(RoadClass::C, 35.0, 30.0, 3, controller)
    })
    .expect("loopback opens")
}

#[test]
fn a_closed_loop_tick_allocates_nothing() {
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
