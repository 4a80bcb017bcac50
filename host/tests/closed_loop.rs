//! The closed loop (plant + power stage + firmware over the loopback bus) against the paper's
//! numbers and the fail-safe rules of docs/contract.md §4.

use models::metrics::RideSummary;
use models::RoadClass;
use recd_engine::closed_loop::{ClosedLoop, ClosedLoopConfig, Controller, LoopStats};
use recd_engine::devices::inject::{FaultKind, Injection};
use recd_engine::params::RunParams;

fn run(
    class: RoadClass,
    speed_kmh: f64,
    duration_s: f64,
    seed: u64,
    controller: Controller,
    injections: Vec<Injection>,
) -> (RideSummary, LoopStats) {
    let mut lp = ClosedLoop::new(ClosedLoopConfig {
        injections,
        ..ClosedLoopConfig::loopback(class, speed_kmh, duration_s, seed, controller)
    })
    .expect("loopback opens");
    while lp.tick().expect("loopback never fails") {}
    (lp.sim().summary(), lp.stats())
}

/// docs/contract.md §5.2 default run: REC, comfort, ISO C, 35 km/h, 60 s.
#[test]
fn default_run_is_clean() {
    let (ride, stats) = run(RoadClass::C, 35.0, 60.0, 1, Controller::Comfort, vec![]);
    assert!(
        stats.failsafe_events.is_empty(),
        "{:?}",
        stats.failsafe_events
    );
    assert_eq!(stats.e2e_errors, 0);
    assert_eq!(stats.dropped_frames, 0);
    assert!(ride.rms_road_holding < 1.0);
    assert!(ride.mean_load_power_w > 0.0);
    // 3 frames/ms + 2 per 10 ms + 1 per 100 ms (+ event-triggered STAGE_STATUS) at 135 bits:
    // docs/contract.md §3.6 says ≈ 43% of 1 Mbit/s.
    assert!(
        (stats.bus_load_pct - 43.3).abs() < 0.2,
        "{}",
        stats.bus_load_pct
    );
}

/// Comfort mode reproduces the paper's rms piston speeds (Fig. 12, §3.2) within 10%, 15% on C
/// at 100 km/h, where this quarter car with the hydraulic reference damper itself is 8% under
/// the paper (0.284 m/s; docs/fe.md, "Results").
#[test]
fn comfort_reproduces_paper_piston_speeds() {
    for (class, speed, paper, tolerance) in [
        (RoadClass::B, 100.0, 0.135, 0.10),
        (RoadClass::C, 100.0, 0.31, 0.15),
        (RoadClass::C, 35.0, 0.17, 0.10),
    ] {
        let (ride, stats) = run(class, speed, 600.0, 21, Controller::Comfort, vec![]);
        let rel = ride.rms_piston_speed_mps / paper - 1.0;
        eprintln!(
            "class {class} {speed} km/h: rms piston speed {:.4} m/s vs paper {paper} ({:+.1}%)",
            ride.rms_piston_speed_mps,
            100.0 * rel
        );
        assert!(
            rel.abs() < tolerance,
            "class {class} at {speed} km/h: {} vs {paper}",
            ride.rms_piston_speed_mps
        );
        assert!(stats.failsafe_events.is_empty());
    }
}

/// Harvest harvests more than comfort on the same road and seed; blend's end points are the two
/// modes and its midpoint lies between them.
#[test]
fn harvest_beats_comfort_and_blend_spans_them() {
    let go = |c| run(RoadClass::C, 35.0, 300.0, 5, c, vec![]).0;
    let comfort = go(Controller::Comfort);
    let harvest = go(Controller::Harvest);
    let w0 = go(Controller::Blend(0.0));
    let w_half = go(Controller::Blend(0.5));
    let w1 = go(Controller::Blend(1.0));
    assert!(harvest.mean_load_power_w > 2.0 * comfort.mean_load_power_w);
    assert!((w0.mean_load_power_w / comfort.mean_load_power_w - 1.0).abs() < 0.01);
    assert!((w1.mean_load_power_w / harvest.mean_load_power_w - 1.0).abs() < 0.01);
    assert!(
        w_half.mean_load_power_w > w0.mean_load_power_w
            && w_half.mean_load_power_w < w1.mean_load_power_w
    );
}

/// The firmware's velocity estimate tracks the true piston velocity at the sampling instants:
/// rms error below 8% of the rms velocity on ISO C at 35 km/h, sign included. The FE damper's
/// phase time constant in short circuit, L/R = 0.51 ms, is half the 1 ms sampling period: the
/// backward difference behind `L·di/dt` misses part of the current's response to each change of
/// R_L (4.4% and 3.7% with the 7.5 mH of the stand-in; 6.9% and 3.9% with 8.52 mH).
#[test]
fn velocity_estimate_tracks_the_piston() {
    for controller in [Controller::Comfort, Controller::Harvest] {
        let (ride, stats) = run(RoadClass::C, 35.0, 120.0, 9, controller, vec![]);
        let rel = stats.velocity_estimate_rms_error_mps / ride.rms_piston_speed_mps;
        eprintln!("{controller:?}: rms error / rms speed {rel:.4}");
        assert!(rel < 0.08, "{controller:?}: {rel}");
    }
}

/// Every injected fault ends in short circuit on all phases within 10 ms of the moment it
/// becomes detectable; a dead firmware is caught by the stage within 6 ms.
#[test]
fn every_injected_fault_fails_safe_in_time() {
    let limits = RunParams::default().firmware;
    let cases = [
        (FaultKind::FirmwareSilent, 6.0, "stage_timeout"),
        (FaultKind::SensorSilent, 10.0, "sensor_timeout"),
        (
            FaultKind::HostSilent,
            f64::from(limits.host_timeout_ms) + 10.0,
            "host_timeout",
        ),
        (FaultKind::Crc, 10.0, "e2e"),
        (FaultKind::Counter, 10.0, "e2e"),
        (FaultKind::Overvoltage, 10.0, "overvoltage"),
        (FaultKind::Overtemp, 10.0, "overtemp"),
        (FaultKind::Saturated, 10.0, "saturated"),
        (FaultKind::BusOff, 10.0, "bus"),
    ];
    for (kind, max_ms, name) in cases {
        // Onsets off the 10 ms host grid too.
        for at_s in [2.0, 2.0037] {
            let (_, stats) = run(
                RoadClass::C,
                35.0,
                3.0,
                3,
                Controller::Comfort,
                vec![Injection { kind, at_s }],
            );
            assert_eq!(
                stats.failsafe_events.len(),
                1,
                "{kind:?}@{at_s}: {:?}",
                stats.failsafe_events
            );
            let ev = &stats.failsafe_events[0];
            assert!(ev.fault.contains(name), "{kind:?}: {}", ev.fault);
            assert!(
                ev.latency_ms <= max_ms,
                "{kind:?}@{at_s}: {} ms",
                ev.latency_ms
            );
            assert!(ev.t_s >= at_s, "{kind:?}: before the onset");
        }
    }
}

/// No false trip in a 1-hour nominal run with the default timeouts.
#[test]
fn no_false_trip_in_an_hour() {
    let (ride, stats) = run(RoadClass::C, 50.0, 3600.0, 77, Controller::Comfort, vec![]);
    assert!(
        stats.failsafe_events.is_empty(),
        "{:?}",
        stats.failsafe_events
    );
    assert_eq!(stats.e2e_errors, 0);
    assert!(ride.rms_road_holding < 1.0);
}
