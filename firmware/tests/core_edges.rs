//! The core's edges, each against numbers worked out by hand from docs/contract.md §4 and the
//! scheduler's definition: limits exactly at and one step past their value, the wire scaling of
//! HOST_CONTROL, the load power in FW_STATUS, the FW_STATUS schedule under late ticks, and what the
//! core's accessors report.

mod common;
use common::*;
use firmware::protocol::*;
use firmware::scheduler::{schedule, Mode};
use firmware::{Faults, Firmware, State};

fn host_frame(b: &mut Bench, mode: WireMode, blend_weight: u8, body_mmps: i16) -> Frame {
    // Through the bench's counter: one ordinary frame, then ours with the next counter value.
    let plain = b.host(mode, true, false);
    let counter = decode(&plain, Default::default()).expect("decodes").counter;
    encode(
        &Message::HostControl(HostControl {
            mode,
            blend_weight,
            body_velocity_mmps: body_mmps,
            enable: true,
            fault_reset: false,
        }),
        Default::default(),
        counter,
    )
}

/// Active in comfort with sensors at 0.5 m/s, then one tick with `host` and the sensors.
fn loads_with(mode: WireMode, weight: u8, body_mmps: i16) -> ([LoadResistance; 3], Bench) {
    let mut b = Bench::new();
    for _ in 0..20 {
        b.nominal(0.5);
    }
    let h = host_frame(&mut b, mode, weight, body_mmps);
    let theta = (b.now_us as f32) * 1e-6 * core::f32::consts::PI * 0.5 / 0.018;
    let [v, i] = b.sensors(0.5, theta);
    let cmd = b.step(&[v, i, h]);
    (cmd.load, b)
}

/// The EMFs of the last tick of [`loads_with`] (open circuit: the phase voltages as sent).
fn last_emf(b: &Bench) -> [f32; 3] {
    let theta = ((b.now_us - 1000) as f32) * 1e-6 * core::f32::consts::PI * 0.5 / 0.018;
    let e = [0, 1, 2]
        .map(|p| 180.67 * 0.5 * (theta + 2.0 * core::f32::consts::PI * p as f32 / 3.0).sin());
    PhaseVoltage::from_volts(e).volts()
}

#[test]
fn blend_weight_and_body_velocity_are_scaled_from_the_wire() {
    let (harvest, _) = loads_with(WireMode::Harvest, 0, 0);
    let (comfort, _) = loads_with(WireMode::Comfort, 0, 0);
    // Weight 255 is w = 1 (harvest), weight 0 is w = 0 (comfort).
    assert_eq!(loads_with(WireMode::Blend, 255, 0).0, harvest);
    assert_eq!(loads_with(WireMode::Blend, 0, 0).0, comfort);
    assert!(
        harvest.iter().all(|r| (r.ohm() - 16.667).abs() < 0.01),
        "{harvest:?}"
    );
    // Skyhook: 500 mm/s on the wire is 0.5 m/s for the scheduler.
    let (sky, b) = loads_with(WireMode::Skyhook, 0, 500);
    let emf = last_emf(&b);
    let want = schedule(
        &config(),
        Mode::Skyhook {
            body_velocity_mps: 0.5,
        },
        b.fw.estimated_velocity_mps(),
        &emf,
    );
    assert_eq!(sky, want);
    let slow = schedule(
        &config(),
        Mode::Skyhook {
            body_velocity_mps: 0.0005,
        },
        b.fw.estimated_velocity_mps(),
        &emf,
    );
    assert_ne!(sky, slow, "the body velocity must matter");
}

#[test]
fn accessors_report_what_the_frames_carry() {
    let mut b = Bench::new();
    let mut last = None;
    for _ in 0..20 {
        last = Some(b.nominal(0.5));
    }
    let cmd = last.expect("ticks");
    assert_eq!(b.fw.loads(), cmd.load);
    assert!(cmd.load.iter().all(|r| r.ohm() > 1.0));
    assert!((b.fw.estimated_velocity_mps() - 0.5).abs() < 0.01);
    // Boot → Standby → Active.
    assert_eq!(b.fw.total_transitions(), 2);
    assert_eq!(b.fw.transitions().count(), 2);
}

/// A firmware whose limits are exactly the values the frames will carry.
fn bench_with_limits(volts: f32, amps: f32, temp_c: f32) -> Bench {
    let mut cfg = config();
    cfg.limits.overvoltage_v = PhaseVoltage::from_volts([volts, 0.0, 0.0]).volts()[0];
    cfg.limits.max_current_a = PhaseCurrent::from_amps([amps, 0.0, 0.0]).amps()[0];
    cfg.limits.overtemp_c = f32::from((temp_c * 10.0) as i16) * 0.1;
    cfg.limits.overtemp_warning_c = cfg.limits.overtemp_c;
    let mut b = Bench::new();
    b.fw = Firmware::new(cfg);
    b
}

#[test]
fn limits_trip_above_their_value_not_at_it() {
    // At the limits: no fault, no warning.
    let mut b = bench_with_limits(120.0, 5.0, 150.0);
    let [v, i] = b.sensors_raw(
        PhaseVoltage::from_volts([120.0, -60.0, -60.0]),
        PhaseCurrent::from_amps([5.0, -2.5, -2.5]),
    );
    let s = b.stage(150.0);
    b.step(&[v, i, s]);
    assert_eq!(b.fw.faults(), Faults::NONE);
    assert_eq!(b.fw.state(), State::Standby);
    // One step past each.
    for (volts, amps, temp_c, fault) in [
        (120.1, 5.0, 150.0, Faults::OVERVOLTAGE),
        (120.0, 5.01, 150.0, Faults::IMPLAUSIBLE),
        (120.0, 5.0, 150.1, Faults::OVERTEMP),
    ] {
        let mut b = bench_with_limits(120.0, 5.0, 150.0);
        let [v, i] = b.sensors_raw(
            PhaseVoltage::from_volts([volts, -60.0, -60.0]),
            PhaseCurrent::from_amps([amps, -2.5, -2.5]),
        );
        let s = b.stage(temp_c);
        b.step(&[v, i, s]);
        assert_eq!(
            b.fw.faults().faults_only(),
            fault,
            "{volts} V {amps} A {temp_c} °C"
        );
    }
}

#[test]
fn timeouts_trip_after_their_time_not_at_it() {
    // Watchdog 5 ms: a tick exactly 5 ms after the last is on time.
    let mut b = Bench::new();
    b.nominal(0.3);
    b.now_us += 4_000;
    b.nominal(0.3);
    assert!(!b.fw.faults().contains(Faults::WATCHDOG));
    b.now_us += 4_001;
    b.nominal(0.3);
    assert!(b.fw.faults().contains(Faults::WATCHDOG));
    // Sensor timeout 5 ms: sensors at t, then ticks without them up to t + 5 ms are fine.
    let mut b = Bench::new();
    b.nominal(0.3);
    for _ in 0..5 {
        b.step(&[]);
    }
    assert!(!b.fw.faults().contains(Faults::SENSOR_TIMEOUT));
    b.step(&[]);
    assert!(b.fw.faults().contains(Faults::SENSOR_TIMEOUT));
}

#[test]
fn a_voltage_without_its_current_is_no_sample() {
    let mut b = Bench::new();
    b.nominal(0.3);
    // Only PHASE_VOLTAGE from here on: the pair is never complete, so the sensors time out.
    for _ in 0..7 {
        let [v, _] = b.sensors(0.3, 0.1);
        b.step(&[v]);
    }
    assert!(
        b.fw.faults().contains(Faults::SENSOR_TIMEOUT),
        "{:?}",
        b.fw.faults()
    );
}

fn status(out: &[Frame]) -> Option<FwStatus> {
    out.iter()
        .find_map(|f| match decode(f, Default::default()) {
            Ok(Decoded {
                message: Message::FwStatus(s),
                ..
            }) => Some(s),
            _ => None,
        })
}

#[test]
fn fw_status_reports_the_load_power() {
    // Σ v·i = 20·1 + (−10)(−0.5) + (−10)(−0.5) = 30 W: 60 half-watts.
    let mut b = Bench::new();
    let [v, i] = b.sensors_raw(
        PhaseVoltage::from_volts([20.0, -10.0, -10.0]),
        PhaseCurrent::from_amps([1.0, -0.5, -0.5]),
    );
    let out = b.fw.step(0, &[v, i]);
    assert_eq!(status(&out).expect("status at t = 0").load_power_half_w, 60);
    // Power flowing into the damper (Σ v·i < 0) reports 0.
    let [v, i] = b.sensors_raw(
        PhaseVoltage::from_volts([20.0, -10.0, -10.0]),
        PhaseCurrent::from_amps([-1.0, 0.5, 0.5]),
    );
    let out = b.fw.step(10_000, &[v, i]);
    assert_eq!(status(&out).expect("status at 10 ms").load_power_half_w, 0);
}

#[test]
fn fw_status_keeps_its_period_and_re_phases_after_a_stall() {
    let mut fw = Firmware::new(config());
    let mut sent = Vec::new();
    // 1 ms ticks from 1 ms (the first tick sends at once), a stall from 31 to 56 ms, then on.
    let times = (1..=31).chain(56..=80).map(|ms| ms * 1000u64);
    for t in times {
        if status(&fw.tick(t)).is_some() {
            sent.push(t / 1000);
        }
    }
    // Every 10 ms from the first tick; after the stall (15 ms past due) from the late tick.
    assert_eq!(sent, vec![1, 11, 21, 31, 56, 66, 76]);
    // A slightly late tick keeps the grid (due at 10 ms, sent at 12, next due at 20).
    let mut fw = Firmware::new(config());
    let mut sent = Vec::new();
    for t in [0u64, 1, 2, 12, 13, 20, 21, 30] {
        if status(&fw.tick(t * 1000)).is_some() {
            sent.push(t);
        }
    }
    assert_eq!(sent, vec![0, 12, 20, 30]);
}

#[test]
fn a_fault_is_not_reset_without_a_request() {
    let mut b = Bench::new();
    for _ in 0..20 {
        b.nominal(0.3);
    }
    let s = b.stage(190.0);
    b.step(&[s]);
    assert_eq!(b.fw.state(), State::Fault);
    let cool = b.stage(40.0);
    let [v, i] = b.sensors(0.3, 0.2);
    b.step(&[v, i, cool]);
    // A second of quiet with HOST_CONTROL (no reset bit) every 10 ms: still Fault.
    for _ in 0..1000 {
        b.nominal(0.3);
    }
    assert_eq!(b.fw.state(), State::Fault);
}

#[test]
fn outbound_alive_counters_count_0_to_15_and_wrap() {
    let mut fw = Firmware::new(config());
    let (mut loads, mut statuses) = (Vec::new(), Vec::new());
    for k in 0..400u64 {
        for f in fw.tick(k * 1000) {
            let d = decode(&f, Default::default()).expect("own frame decodes");
            match d.message {
                Message::LoadCommand(_) => loads.push(d.counter),
                Message::FwStatus(_) => statuses.push(d.counter),
                _ => {}
            }
        }
    }
    // 400 ticks: 400 LOAD_COMMANDs and 40 FW_STATUS, each counting on its own.
    let expected = |n: usize| (0..n).map(|k| (k % 16) as u8).collect::<Vec<_>>();
    assert_eq!(loads, expected(400));
    assert_eq!(statuses, expected(40));
}

#[test]
fn fw_status_carries_the_estimate_in_mm_per_s() {
    let mut b = Bench::new();
    let mut last_status = None;
    for _ in 0..31 {
        let theta = (b.now_us as f32) * 1e-6 * core::f32::consts::PI * -0.42 / 0.018;
        let [v, i] = b.sensors(-0.42, theta);
        let out = b.fw.step(b.now_us, &[v, i]);
        b.now_us += 1000;
        if let Some(s) = status(&out) {
            last_status = Some((s, b.fw.estimated_velocity_mps()));
        }
    }
    let (s, v) = last_status.expect("a status");
    assert!((v + 0.42).abs() < 0.01, "{v}");
    assert_eq!(s.velocity_mmps, (v * 1000.0) as i16);
}

#[test]
fn an_implausible_speed_trips_above_the_limit() {
    // The speed the estimator makes of one sample, as the limit: no fault at it.
    let volts = PhaseVoltage::from_volts([500.0, -250.0, -250.0]).volts();
    let speed = firmware::estimator::Estimator::new()
        .update(0, volts, [0.0; 3], &config().damper)
        .abs();
    assert!(speed > 1.0, "{speed}");
    for (limit, tripped) in [(speed, false), (speed * 0.999, true)] {
        let mut cfg = config();
        cfg.limits.max_velocity_mps = limit;
        cfg.limits.overvoltage_v = 1000.0;
        let mut b = Bench::new();
        b.fw = Firmware::new(cfg);
        let [v, i] = b.sensors_raw(
            PhaseVoltage::from_volts([500.0, -250.0, -250.0]),
            PhaseCurrent::from_amps([0.0; 3]),
        );
        b.step(&[v, i]);
        assert_eq!(
            b.fw.faults().contains(Faults::IMPLAUSIBLE),
            tripped,
            "limit {limit} m/s, speed {speed} m/s"
        );
    }
}

#[test]
fn host_silence_trips_after_100_ms_not_at_it() {
    let mut b = Bench::new();
    let h = b.host(WireMode::Comfort, true, false);
    let [v, i] = b.sensors(0.3, 0.2);
    b.step(&[v, i, h]);
    // Sensors every tick, HOST_CONTROL never again: at 100 ms still fine, at 101 ms a fault.
    for _ in 1..=100 {
        let [v, i] = b.sensors(0.3, 0.2);
        b.step(&[v, i]);
    }
    assert_eq!(b.fw.faults(), Faults::NONE, "at {} µs", b.now_us - 1000);
    let [v, i] = b.sensors(0.3, 0.2);
    b.step(&[v, i]);
    assert_eq!(b.fw.faults().faults_only(), Faults::HOST_TIMEOUT);
}

#[test]
fn a_blend_weight_between_0_and_255_blends() {
    let (half, b) = loads_with(WireMode::Blend, 128, 0);
    let emf = last_emf(&b);
    let want = schedule(
        &config(),
        Mode::Blend {
            weight: 128.0 / 255.0,
        },
        b.fw.estimated_velocity_mps(),
        &emf,
    );
    assert_eq!(half, want);
    assert_ne!(half, loads_with(WireMode::Harvest, 0, 0).0);
    assert_ne!(half, loads_with(WireMode::Comfort, 0, 0).0);
}
