//! The bench loop in process, without SocketCAN: `bench_on` against a rig on the other end of a
//! channel bus that answers each RIG_SETPOINT with the force of a linear damper, then goes
//! silent. Checks the true-HIL physics (the quarter car driven by the measured force) against the
//! same quarter car with that damper modelled inside the plant, and the stop on lost feedback
//! within the default 10 ms.

use firmware::protocol::{decode, encode, Message, RigFeedback, WireMode};
use firmware::Corner;
use host::bus::ChannelBus;
use host::canbus::FrameBus;
use host::params::RunParams;
use host::rig_cmd::{bench_on, BenchOptions};
use models::{DamperModel, RoadClass, SimConfig, Simulation, SpeedProfile};
use std::time::{Duration, Instant};

const DAMPING_NS_PER_M: f64 = 1500.0;

/// The two benches run one at a time: each is a paced loop plus a rig thread, and two of them on
/// a two-core machine would make each other's ticks late.
static ONE_BENCH: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_bench() -> std::sync::MutexGuard<'static, ()> {
    ONE_BENCH
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A rig: follows each setpoint and reports `c·v` (v from successive setpoints, one rig tick of
/// 1 ms each) until `answer_for` has passed since the first setpoint.
fn linear_rig(end: ChannelBus, answer_for: Duration) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let corner = Corner::default();
        let mut first: Option<Instant> = None;
        let mut prev_m: Option<f64> = None;
        let mut answered = 0u64;
        let mut counter = 0u8;
        while let Some(f) = end.recv_timeout(Duration::from_millis(500)) {
            let Ok(d) = decode(&f, corner) else { continue };
            let Message::RigSetpoint(sp) = d.message else {
                continue;
            };
            let t0 = *first.get_or_insert_with(Instant::now);
            if t0.elapsed() > answer_for {
                continue;
            }
            let z = f64::from(sp.displacement_m());
            let v = prev_m.map_or(0.0, |p| (z - p) / 1e-3);
            prev_m = Some(z);
            let fb = Message::RigFeedback(RigFeedback::from_si(
                (DAMPING_NS_PER_M * v) as f32,
                z as f32,
            ));
            let _ = end.send_frame(&encode(&fb, corner, counter));
            counter = (counter + 1) & 0x0F;
            answered += 1;
        }
        answered
    })
}

fn options(profile: &str, duration_s: f64) -> BenchOptions {
    BenchOptions {
        bus: "in-process".into(),
        rig_bus: None,
        profile: profile.into(),
        duration_s,
        controller: WireMode::Comfort,
        corner: Corner::default(),
        feedback_timeout_ms: 10.0,
        log: None,
        rt_priority: false,
        params: RunParams::default(),
        seed: 7,
        quiet: true,
        hil_wait: host::rig_cmd::HIL_FEEDBACK_WAIT,
    }
}

/// Quarter car on class C at 35 km/h for 6 s with a rig that answers for 4 s: the ride of the
/// HIL loop while the rig answered equals the model-in-the-loop ride with the same linear damper
/// on the same road within 5% (the measured force is one rig tick old and quantised to 1 N);
/// then the bench holds the rig within the default 10 ms of the last feedback.
#[test]
fn quarter_car_hil_in_process_and_stop_on_lost_feedback() {
    let _one = one_bench();
    let (mut bench_end, rig_end) = ChannelBus::pair();
    let rig = linear_rig(rig_end, Duration::from_secs(4));
    let summary =
        bench_on(&options("quarter-car:C:35", 6.0), &mut bench_end, None).expect("bench runs");
    drop(bench_end);
    let answered = rig.join().expect("rig thread");
    assert!(answered > 3900, "{answered}");
    let stopped = summary
        .stopped_after_feedback_loss_ms
        .expect("the bench stopped on lost feedback");
    let late = summary.hold_lateness_ms.expect("hold lateness");
    // The hold goes out on the last tick whose successor would come after 10 ms: 9–10 ms after
    // the feedback by that tick's deadline, plus only the lateness of that tick. The lateness is
    // the scheduler's (this test runs without SCHED_FIFO, on a shared machine: CI once saw a
    // tick 19 ms late), so the watchdog's decision is checked on the deadline clock.
    let by_deadline = stopped - late;
    assert!(
        by_deadline > 8.9 && by_deadline <= 10.0 + 0.01,
        "held {stopped} ms after the last feedback, the hold tick {late} ms late"
    );
    let q = summary.quarter_car.expect("quarter-car report");
    // Every force answered the last setpoint, but for the ticks after the rig went silent (up
    // to 11) and the few where the rig thread was not scheduled within the 0.8 ms wait: none on
    // a quiet machine, 25 of 3700 with two busy loops on this two-core one; allow 1%.
    let hil_ticks = (q.hil_time_s * 1e3) as u64;
    assert!(
        q.stale_force_ticks <= 11 + hil_ticks / 100,
        "{} stale of {hil_ticks}",
        q.stale_force_ticks
    );
    // No firmware on this bus: the bench waits 300 ms for a FW_STATUS, then starts; the rig
    // answered for 4 s from its first setpoint (the hold of the arming phase).
    assert_eq!(summary.arming_ms, host::rig_cmd::NO_FIRMWARE_MS);
    assert_eq!(summary.firmware_at_start, None);
    let in_loop = q.hil_time_s + summary.arming_ms as f64 * 1e-3;
    assert!((in_loop - 4.0).abs() < 0.05, "{in_loop}");

    // The model-in-the-loop reference: the same quarter car, road and seed, the damper inside.
    let params = RunParams::default().models;
    let mut mil = Simulation::new(SimConfig {
        params,
        road_class: RoadClass::C,
        speed: SpeedProfile::Constant { speed_kmh: 35.0 },
        duration_s: q.hil_time_s,
        seed: 7,
        damper: DamperModel::Linear {
            damping_ns_per_m: DAMPING_NS_PER_M,
        },
    });
    let loads = models::PhaseLoads::SHORT;
    while !mil.finished() {
        mil.tick(&loads);
    }
    let reference = mil.summary();
    for (what, hil, mil) in [
        (
            "rms piston speed",
            q.rms_piston_speed_mps,
            reference.rms_piston_speed_mps,
        ),
        (
            "rms weighted body accel",
            q.rms_weighted_body_accel_mps2,
            reference.rms_weighted_body_accel_mps2,
        ),
        (
            "rms road holding",
            q.rms_road_holding,
            reference.rms_road_holding,
        ),
    ] {
        eprintln!("{what}: HIL {hil:.5}, model in the loop {mil:.5}; stop {stopped:.2} ms");
        assert!(
            (hil / mil - 1.0).abs() < 0.05,
            "{what}: HIL {hil} vs model in the loop {mil}"
        );
    }
}

/// A sine profile against the same rig: the measured rms piston speed is Aω/√2 and the measured
/// equivalent damping is the rig's 1500 N·s/m.
#[test]
fn sine_profile_measures_the_rigs_damping() {
    let _one = one_bench();
    let (mut bench_end, rig_end) = ChannelBus::pair();
    let rig = linear_rig(rig_end, Duration::from_secs(60));
    let s = bench_on(&options("sine:4.5:15", 2.0), &mut bench_end, None).expect("bench runs");
    drop(bench_end);
    let _ = rig.join();
    assert_eq!(s.stopped_after_feedback_loss_ms, None);
    let expected = 0.0045 * 2.0 * std::f64::consts::PI * 15.0 / 2f64.sqrt();
    assert!(
        (s.rms_piston_speed_mps / expected - 1.0).abs() < 0.02,
        "{} vs {expected}",
        s.rms_piston_speed_mps
    );
    assert!(
        (s.equivalent_damping_ns_per_m / DAMPING_NS_PER_M - 1.0).abs() < 0.02,
        "{}",
        s.equivalent_damping_ns_per_m
    );
}
