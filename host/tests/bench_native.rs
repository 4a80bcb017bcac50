//! The bench loop in process, without SocketCAN: `bench_on` against a rig on the other end of a
//! channel bus that answers each RIG_SETPOINT with the force of a linear damper, then goes
//! silent. Checks the true-HIL physics (the quarter car driven by the measured force) against the
//! same quarter car with that damper modelled inside the plant, and the stop on lost feedback
//! within the default 10 ms.

use firmware::protocol::{decode, encode, Message, RigFeedback, WireMode};
use firmware::Corner;
use hil_tests::log_read;
use models::{DamperModel, RoadClass, SimConfig, Simulation, SpeedProfile};
use recd_engine::bus::ChannelBus;
use recd_engine::bus::FrameBus;
use recd_engine::devices::host_node::Controller;
use recd_engine::params::RunParams;
use recd_engine::runs::bench::{bench_on, BenchOptions, BenchSummary};
use std::time::Duration;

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
/// 1 ms each) for its first `answer` setpoints (the bench sends one a tick, so: for `answer` ms
/// of the bench's clock, however late a loaded machine runs its ticks), then goes silent.
fn linear_rig(end: ChannelBus, answer: u64) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let corner = Corner::default();
        let mut prev_m: Option<f64> = None;
        let mut answered = 0u64;
        let mut counter = 0u8;
        // Until the bench drops its end (a long wait: a stalled machine must not end the rig).
        while let Some(f) = end.recv_timeout(Duration::from_secs(5)) {
            let Ok(d) = decode(&f, corner) else { continue };
            let Message::RigSetpoint(sp) = d.message else {
                continue;
            };
            if answered >= answer {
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

/// Runs `profile` against a [`linear_rig`] answering `answer` setpoints with `o`; returns the
/// summary and the setpoints answered.
fn bench_against_rig(o: &BenchOptions, answer: u64) -> (BenchSummary, u64) {
    let (mut bench_end, rig_end) = ChannelBus::pair();
    let rig = linear_rig(rig_end, answer);
    let summary = bench_on(o, &mut bench_end, None).expect("bench runs");
    drop(bench_end);
    let answered = rig.join().expect("rig thread");
    (summary, answered)
}

/// [`bench_against_rig`] in real time. A run that a stall of this machine disturbed (a tick more
/// than 20 ms late: the feedback watchdog then rightly holds the rig, since it cannot tell a
/// stalled host from a silent rig) is run again; every attempt's lateness is printed, and the test
/// fails when two attempts were disturbed (`hil_tests::retry`).
fn undisturbed_bench(profile: &str, duration_s: f64, answer: u64) -> (BenchSummary, u64) {
    let what = format!("{profile} disturbed by a stall of this machine");
    hil_tests::retry::real_time_attempts(&what, |attempt| {
        let (summary, answered) = bench_against_rig(&options(profile, duration_s), answer);
        let worst_ms = summary.loop_lateness_us.map_or(0.0, |l| l.max / 1e3);
        eprintln!(
            "{profile}, attempt {attempt}: worst tick {worst_ms:.1} ms late, {} deadline misses",
            summary.deadline_misses
        );
        if worst_ms < 20.0 {
            Ok((summary, answered))
        } else {
            Err(format!("worst tick {worst_ms:.1} ms late"))
        }
    })
}

fn options(profile: &str, duration_s: f64) -> BenchOptions {
    BenchOptions {
        bus: "in-process".into(),
        rig_bus: None,
        profile: profile.parse().expect("profile"),
        duration_s,
        controller: Controller::Comfort,
        corner: Corner::default(),
        feedback_timeout_ms: 10.0,
        log: None,
        live: None,
        rt_priority: false,
        params: RunParams::default(),
        seed: 7,
        quiet: true,
        hil_wait: recd_engine::runs::bench::HIL_FEEDBACK_WAIT,
        lockstep: None,
    }
}

/// The model-in-the-loop reference of a quarter-car bench run: the same quarter car, road and
/// seed, with the rig's linear damper inside the plant, for `duration_s`.
fn model_in_the_loop(duration_s: f64) -> models::metrics::RideSummary {
    let params = RunParams::default().models;
    let mut mil = Simulation::new(SimConfig {
        params,
        road_class: RoadClass::C,
        speed: SpeedProfile::Constant { speed_kmh: 35.0 },
        duration_s,
        seed: 7,
        damper: DamperModel::Linear {
            damping_ns_per_m: DAMPING_NS_PER_M,
        },
    });
    let loads = models::PhaseLoads::SHORT;
    while !mil.finished() {
        mil.tick(&loads);
    }
    mil.summary()
}

/// The bench on the simulation clock (`--lockstep`), in process: each tick waits for the force
/// that answers its setpoint, so the HIL ride is the same on any machine, run after run, and no
/// tick integrates an old force; it equals the model-in-the-loop ride within 1.5%. When the rig
/// goes silent the bench holds it at the next tick (2 ms of simulation time after the last
/// feedback: the silent tick, then the hold).
#[test]
fn lockstep_bench_is_deterministic_and_holds_a_silent_rig() {
    let _one = one_bench();
    let o = BenchOptions {
        lockstep: Some(Duration::from_millis(500)),
        ..options("quarter-car:C:35", 6.0)
    };
    let (first, answered) = bench_against_rig(&o, 4000);
    let (second, _) = bench_against_rig(&o, 4000);
    assert_eq!(first, second, "two lockstep runs differ");
    assert_eq!(answered, 4000);
    assert_eq!(first.stopped_after_feedback_loss_ms, Some(2.0));
    assert_eq!(first.loop_lateness_us, None);
    let q = first.quarter_car.expect("quarter-car report");
    assert_eq!(q.stale_force_ticks, 0);
    // No firmware: arming waits 300 ticks for a FW_STATUS, each answered by the rig.
    assert_eq!(first.arming_ms, recd_engine::runs::bench::NO_FIRMWARE_MS);
    let in_loop = q.hil_time_s + first.arming_ms as f64 * 1e-3;
    assert!((in_loop - 4.0).abs() < 0.0015, "{in_loop}");
    let reference = model_in_the_loop(q.hil_time_s);
    for (what, hil, mil) in [
        (
            "rms piston speed",
            q.rms_piston_speed_mps,
            reference.rms_piston_speed_mps,
        ),
        (
            "rms road holding",
            q.rms_road_holding,
            reference.rms_road_holding,
        ),
    ] {
        eprintln!("lockstep {what}: HIL {hil:.5}, model in the loop {mil:.5}");
        assert!(
            (hil / mil - 1.0).abs() < 0.015,
            "{what}: HIL {hil} vs model in the loop {mil}"
        );
    }
}

/// The bench's HOST_CONTROL comes from the one host node, read back from the bench's own MCAP log:
/// `--controller blend:0.5` goes out as weight 127 or 128 of 255 (docs/contract.md §3.3: W·255),
/// body velocity 0 on a sine profile (no vehicle body); skyhook on the quarter-car profile sends
/// the simulated body's velocity, the one input skyhook control has.
#[test]
fn bench_host_control_carries_the_controller_and_the_body_velocity() {
    let _one = one_bench();
    let dir = std::env::temp_dir().join(format!("recd-bench-hc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let corner = Corner::default();
    let lockstep = Some(Duration::from_millis(500));
    let blend_log = dir.join("blend.mcap");
    let o = BenchOptions {
        lockstep,
        controller: Controller::parse("blend:0.5").expect("controller"),
        log: Some(blend_log.clone()),
        ..options("sine:4.5:15", 1.5)
    };
    bench_against_rig(&o, u64::MAX);
    let controls = log_read::host_controls(&blend_log, corner);
    // One every 10 ms of the 1.5 s profile.
    assert!(
        controls.len() >= 140,
        "{} HOST_CONTROL frames",
        controls.len()
    );
    for (t_us, h) in &controls {
        assert_eq!(h.mode, WireMode::Blend, "at {t_us} µs");
        assert!(
            h.blend_weight == 127 || h.blend_weight == 128,
            "blend weight {} at {t_us} µs",
            h.blend_weight
        );
        assert_eq!(h.body_velocity_mmps, 0, "at {t_us} µs");
    }
    let sky_log = dir.join("skyhook.mcap");
    let o = BenchOptions {
        lockstep,
        controller: Controller::Skyhook,
        log: Some(sky_log.clone()),
        ..options("quarter-car:C:35", 3.0)
    };
    bench_against_rig(&o, u64::MAX);
    let checked = log_read::assert_body_velocity_sent(&sky_log, corner);
    assert!(
        checked >= 150,
        "{checked} HOST_CONTROL frames beside a plant record"
    );
    assert!(log_read::host_controls(&sky_log, corner)
        .iter()
        .all(|(_, h)| h.mode == WireMode::Skyhook));
    // Both bench logs play in Foxglove's indexed reader, every message decoded.
    for log in [&blend_log, &sky_log] {
        log_read::assert_plays_in_foxglove(log);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Quarter car on class C at 35 km/h for 6 s with a rig that answers 4000 setpoints: the ride of the
/// HIL loop while the rig answered equals the model-in-the-loop ride with the same linear damper
/// on the same road within 5% (the measured force is one rig tick old and quantised to 1 N);
/// then the bench holds the rig within the default 10 ms of the last feedback.
#[test]
fn quarter_car_hil_in_process_and_stop_on_lost_feedback() {
    let _one = one_bench();
    let (summary, answered) = undisturbed_bench("quarter-car:C:35", 6.0, 4000);
    assert_eq!(answered, 4000);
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
    // answered 4000 setpoints, one a tick, from the first hold of the arming phase (then the
    // watchdog's 10 ms).
    assert_eq!(summary.arming_ms, recd_engine::runs::bench::NO_FIRMWARE_MS);
    assert_eq!(summary.firmware_at_start, None);
    let in_loop = q.hil_time_s + summary.arming_ms as f64 * 1e-3;
    assert!((in_loop - 4.0).abs() < 0.015, "{in_loop}");

    let reference = model_in_the_loop(q.hil_time_s);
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
    let (s, _) = undisturbed_bench("sine:4.5:15", 2.0, u64::MAX);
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
