//! Firmware behaviour of docs/contract.md §4, frame by frame.

mod common;
use common::*;
use firmware::protocol::*;
use firmware::safety::Event;
use firmware::{Faults, State};

const SHORT: [LoadResistance; 3] = [LoadResistance::SHORT; 3];

fn active_bench() -> Bench {
    let mut b = Bench::new();
    for _ in 0..20 {
        b.nominal(0.5);
    }
    assert_eq!(b.fw.state(), State::Active);
    b
}

#[test]
fn boot_and_standby_command_short_until_enabled() {
    let mut b = Bench::new();
    assert_eq!(b.step(&[]).load, SHORT);
    assert_eq!(b.fw.state(), State::Boot);
    let [v, i] = b.sensors(0.5, 0.3);
    let cmd = b.step(&[v, i]);
    assert_eq!(
        (b.fw.state(), cmd.load, cmd.state),
        (State::Standby, SHORT, WireState::Standby)
    );
    // Enabled with mode standby stays standby.
    let [v, i] = b.sensors(0.5, 0.31);
    let h = b.host(WireMode::Standby, true, false);
    assert_eq!(b.step(&[v, i, h]).load, SHORT);
    assert_eq!(b.fw.state(), State::Standby);
    let [v, i] = b.sensors(0.5, 0.32);
    let h = b.host(WireMode::Comfort, true, false);
    let cmd = b.step(&[v, i, h]);
    assert_eq!(b.fw.state(), State::Active);
    // Rebound at 0.5 m/s: comfort target (820 + 1860·0.3)/0.5 = 2756 N·s/m needs
    // 1.5·180.67²/(2756 − 559.6) − 16.667 = 5.62 Ω.
    assert!(
        cmd.load.iter().all(|r| (r.ohm() - 5.62).abs() < 0.05),
        "{cmd:?}"
    );
}

#[test]
fn sensor_silence_trips_after_the_timeout_and_shorts_at_once() {
    let mut b = active_bench();
    let t_last = b.now_us - 1000;
    for k in 1..=10u64 {
        let cmd = b.step(&[]);
        let elapsed = b.now_us - 1000 - t_last;
        if elapsed > 5000 {
            assert_eq!(b.fw.state(), State::Fault, "after {k} silent ticks");
            assert_eq!(cmd.load, SHORT);
            assert_eq!(cmd.state, WireState::Fault);
            assert!(b.fw.faults().contains(Faults::SENSOR_TIMEOUT));
            return;
        }
        assert_eq!(b.fw.state(), State::Active, "tripped early after {k} ticks");
    }
    panic!("no trip");
}

#[test]
fn host_silence_trips_after_100_ms() {
    let mut b = active_bench();
    let mut tripped_at = None;
    for _ in 0..200 {
        let [v, i] = b.sensors(0.3, 0.1);
        b.step(&[v, i]);
        if b.fw.state() == State::Fault {
            tripped_at = Some(b.now_us - 1000);
            break;
        }
    }
    // Last HOST_CONTROL at 10 ms steps; the trip is the first tick more than 100 ms later.
    let t = tripped_at.expect("trips");
    assert!(b.fw.faults().contains(Faults::HOST_TIMEOUT));
    assert!((100_000..=112_000).contains(&(t - 10_000)), "{t}");
}

#[test]
fn e2e_counts_and_trips_at_five() {
    let mut b = active_bench();
    let before = b.fw.counters().e2e_errors;
    for k in 1..=5 {
        let [mut v, i] = b.sensors(0.3, 0.2);
        v.data[7] ^= 0x01;
        b.step(&[v, i]);
        assert_eq!(b.fw.counters().e2e_errors, before + k);
        assert_eq!(b.fw.state() == State::Fault, k == 5, "after {k} bad frames");
    }
    assert!(b.fw.faults().contains(Faults::E2E));
}

#[test]
fn replayed_frames_are_counted_and_dropped() {
    let mut b = active_bench();
    let [v, i] = b.sensors(0.3, 0.2);
    b.step(&[v, i]);
    let before = b.fw.counters();
    b.step(&[v, i]); // the same two frames again
    let after = b.fw.counters();
    assert_eq!(after.e2e_errors, before.e2e_errors + 2);
    assert_eq!(after.frames_accepted, before.frames_accepted);
}

#[test]
fn foreign_frames_are_ignored() {
    let mut b = active_bench();
    let other = encode(
        &Message::PhaseVoltage(PhaseVoltage::default()),
        Corner::new(1).expect("c"),
        0,
    );
    let junk = Frame::new(CanId::new(0x7AB).expect("id"), &[1, 2, 3]).expect("frame");
    let before = b.fw.counters();
    for _ in 0..100 {
        let [v, i] = b.sensors(0.3, 0.2);
        b.step(&[other, junk, junk, v, i]);
        if b.now_us.is_multiple_of(10_000) {
            let h = b.host(WireMode::Comfort, true, false);
            b.step(&[h]);
        }
    }
    let after = b.fw.counters();
    assert_eq!(after.e2e_errors, before.e2e_errors);
    assert!(after.foreign_frames >= before.foreign_frames + 300);
    assert_eq!(b.fw.state(), State::Active);
}

#[test]
fn bad_values_trip_in_the_same_tick() {
    type Corrupt = fn(&mut PhaseVoltage, &mut PhaseCurrent);
    let cases: [(Faults, Corrupt); 3] = [
        (Faults::OVERVOLTAGE, |v, _| v.raw[1] = 20_500),
        (Faults::SATURATED, |_, i| i.saturated = true),
        (Faults::IMPLAUSIBLE, |_, i| i.raw[2] = 31_000),
    ];
    for (flag, corrupt) in cases {
        let mut b = active_bench();
        let (mut v, mut i) = (
            PhaseVoltage::from_volts([10.0, -5.0, -5.0]),
            PhaseCurrent::default(),
        );
        corrupt(&mut v, &mut i);
        let [fv, fi] = b.sensors_raw(v, i);
        let cmd = b.step(&[fv, fi]);
        assert_eq!(cmd.load, SHORT, "{flag:?}");
        assert!(
            b.fw.faults().contains(flag),
            "{flag:?}: {:?}",
            b.fw.faults()
        );
    }
}

#[test]
fn overtemp_trips_and_warns() {
    let mut b = active_bench();
    let s = b.stage(160.0);
    let [v, i] = b.sensors(0.3, 0.2);
    b.step(&[v, i, s]);
    assert_eq!(b.fw.state(), State::Active);
    assert!(b.fw.faults().contains(Faults::OVERTEMP_WARNING));
    let s = b.stage(181.0);
    let [v, i] = b.sensors(0.3, 0.2);
    assert_eq!(b.step(&[v, i, s]).load, SHORT);
    assert!(b.fw.faults().contains(Faults::OVERTEMP));
}

#[test]
fn watchdog_trips_on_a_late_loop() {
    let mut b = active_bench();
    b.now_us += 5_500; // the loop stalled
    let [v, i] = b.sensors(0.3, 0.2);
    assert_eq!(b.step(&[v, i]).load, SHORT);
    assert!(b.fw.faults().contains(Faults::WATCHDOG));
}

#[test]
fn bus_error_trips() {
    let mut b = active_bench();
    b.fw.on_bus_error(b.now_us, firmware::BusError::ErrorPassive);
    assert_eq!(b.nominal(0.3).load, SHORT);
    assert!(b.fw.faults().contains(Faults::BUS));
}

/// Fault reset needs HOST_CONTROL's reset bit and 500 ms without any fault condition.
#[test]
fn reset_needs_500_ms_of_quiet() {
    let mut b = active_bench();
    let s = b.stage(190.0);
    b.step(&[s]);
    assert_eq!(b.fw.state(), State::Fault);
    let cool = b.stage(40.0);
    let t_cool = b.now_us;
    let [v, i] = b.sensors(0.3, 0.2);
    b.step(&[v, i, cool]);
    // Reset requests every 10 ms; the state stays Fault until 500 ms after the last condition.
    let mut reset_at = None;
    for _ in 0..700 {
        let [v, i] = b.sensors(0.3, 0.2);
        let mut frames = vec![v, i];
        if b.now_us.is_multiple_of(10_000) {
            frames.push(b.host(WireMode::Comfort, true, true));
        }
        b.step(&frames);
        if b.fw.state() != State::Fault && reset_at.is_none() {
            reset_at = Some(b.now_us - 1000);
        }
    }
    let t = reset_at.expect("reset");
    let last_condition = t_cool - 1000; // the 190 °C report was seen one tick before it cleared
    assert!(
        t - last_condition >= 500_000,
        "reset after {} µs",
        t - last_condition
    );
    assert!(
        t - last_condition <= 511_000,
        "reset after {} µs",
        t - last_condition
    );
    assert_eq!(b.fw.state(), State::Active);
    assert!(b.fw.faults().faults_only().is_empty());
    // The trace tells the story with times and reasons.
    let trace: Vec<_> =
        b.fw.transitions()
            .map(|t| (t.from, t.to, t.reason))
            .collect();
    assert!(trace.contains(&(State::Active, State::Fault, Event::Fault(Faults::OVERTEMP))));
    assert!(trace.contains(&(State::Fault, State::Standby, Event::Reset)));
}

#[test]
fn status_every_10_ms_carries_state_faults_and_velocity() {
    let mut b = Bench::new();
    let mut statuses = 0;
    for _ in 0..100 {
        // Moving at −0.25 m/s the electrical angle falls at π·0.25/0.018 rad/s.
        let theta = -(b.now_us as f32) * 1e-6 * core::f32::consts::PI * 0.25 / 0.018;
        let [v, i] = b.sensors(-0.25, theta);
        let out = b.fw.step(b.now_us, &[v, i]);
        b.now_us += 1000;
        for f in &out {
            if let Ok(d) = decode(f, Corner::default()) {
                if let Message::FwStatus(s) = d.message {
                    statuses += 1;
                    if b.now_us > 5000 {
                        assert!((s.velocity_mmps + 250).abs() <= 3, "{s:?}");
                        assert_eq!(s.state, WireState::Standby);
                    }
                }
            }
        }
    }
    assert_eq!(statuses, 10);
}

/// The E2E count reaching the threshold between two ticks trips, even if a good frame brings it
/// back down before the tick.
#[test]
fn e2e_trips_when_the_count_reaches_five_between_ticks() {
    let mut b = active_bench();
    let mut frames = Vec::new();
    for _ in 0..5 {
        let bad = Frame::new(Kind::PhaseVoltage.id(Corner::default()), &[0; 5]).expect("frame");
        frames.push(bad);
    }
    let [v, i] = b.sensors(0.3, 0.2);
    frames.push(v);
    frames.push(i);
    let cmd = b.step(&frames);
    assert_eq!(cmd.load, SHORT);
    assert!(b.fw.faults().contains(Faults::E2E));
    // Four bad frames and a good one never reach five: no fault.
    let mut b = active_bench();
    let mut frames: Vec<Frame> = (0..4)
        .map(|_| Frame::new(Kind::PhaseVoltage.id(Corner::default()), &[0; 5]).expect("frame"))
        .collect();
    let [v, i] = b.sensors(0.3, 0.2);
    frames.extend([v, i]);
    b.step(&frames);
    assert_eq!(b.fw.state(), State::Active);
}
