//! Whole-system tests over a real SocketCAN bus: host and firmware as separate processes.
//!
//! Where this kernel has no vcan, the binary re-runs itself inside the qemu guest of
//! `hil-tests/guest-run` (vcan0 and vcan1 up) and reports the guest's result. It says which way it
//! took. A plain harness: each test panics on failure; the last line is "N passed, N failed".

use firmware::protocol::{encode, Kind, Message, PhaseVoltage};
use firmware::Corner;
use hil_tests::*;
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket, StandardId};
use std::time::{Duration, Instant};

const BUS: &str = "vcan0";

fn sim(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["sim", "--json"];
    args.extend_from_slice(extra);
    json_of(&recd(&args))
}

/// The closed loop over vcan, firmware in this process and in another, gives the loopback run's
/// summary number for number.
fn lockstep_over_vcan_matches_loopback() {
    let base = [
        "--duration",
        "4",
        "--seed",
        "11",
        "--road",
        "C",
        "--speed",
        "50",
        "--command-wait-ms",
        "2000",
    ];
    let loopback = sim(&base);
    let internal = sim(&[&base[..], &["--bus", BUS]].concat());
    let fw = start_firmware(BUS, 0);
    let external = sim(&[&base[..], &["--bus", BUS, "--firmware", "external"]].concat());
    let fw_out = terminate(fw);
    let fw_summary = json_of(&fw_out);
    assert_eq!(
        physics_of(&internal),
        physics_of(&loopback),
        "internal firmware over vcan differs from loopback"
    );
    assert_eq!(
        physics_of(&external),
        physics_of(&loopback),
        "external firmware over vcan differs from loopback"
    );
    assert_eq!(external["missed_commands"], 0);
    assert_eq!(external["bus"], BUS);
    assert!(external["round_trip_us"]["p50"].as_f64().expect("rtt") > 0.0);
    assert_eq!(fw_summary["e2e_errors"], 0);
    assert_eq!(fw_summary["state"], "Active");
    eprintln!(
        "  round trip over vcan (external firmware): {}; real-time factor loopback {:.0}, vcan internal {:.1}, vcan external {:.1}",
        external["round_trip_us"], loopback["realtime_factor"].as_f64().unwrap_or(0.0),
        internal["realtime_factor"].as_f64().unwrap_or(0.0), external["realtime_factor"].as_f64().unwrap_or(0.0)
    );
}

/// SIGKILL the firmware mid-run: the stage shorts all phases by itself within 6 ms.
fn killing_the_firmware_shorts_the_stage() {
    let fw = start_firmware(BUS, 0);
    let run = spawn_recd(&[
        "sim",
        "--json",
        "--duration",
        "30",
        "--bus",
        BUS,
        "--firmware",
        "external",
        "--command-wait-ms",
        "20",
    ]);
    std::thread::sleep(Duration::from_millis(1500));
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &fw.id().to_string()])
        .status();
    let _ = fw.wait_with_output();
    let v = json_of(&run.wait_with_output().expect("sim exits"));
    let events = v["failsafe_events"].as_array().expect("list");
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!(events[0]["fault"], "stage_timeout");
    let latency = events[0]["latency_ms"].as_f64().expect("latency");
    assert!(
        latency <= 6.0,
        "stage shorted {latency} ms after the firmware went silent"
    );
    assert!(v["missed_commands"].as_u64().expect("count") > 0);
}

/// The host goes silent: the firmware process faults (host timeout) and the stage is shorted
/// within 110 ms of the silence.
fn host_silence_faults_the_firmware() {
    let fw = start_firmware(BUS, 0);
    let v = sim(&[
        "--duration",
        "1.5",
        "--bus",
        BUS,
        "--firmware",
        "external",
        "--inject",
        "host-silent@1",
    ]);
    let fw_summary = json_of(&terminate(fw));
    let events = v["failsafe_events"].as_array().expect("list");
    assert_eq!(events.len(), 1, "{events:?}");
    assert!(
        events[0]["fault"]
            .as_str()
            .expect("name")
            .contains("host_timeout"),
        "{events:?}"
    );
    assert!(events[0]["latency_ms"].as_f64().expect("latency") <= 110.0);
    assert!(
        fw_summary["faults"]
            .as_str()
            .expect("faults")
            .contains("host_timeout"),
        "{fw_summary}"
    );
    let transitions = fw_summary["transitions"].as_array().expect("transitions");
    assert!(
        transitions
            .iter()
            .any(|t| t["from"] == "Active" && t["to"] == "Fault"),
        "{transitions:?}"
    );
}

fn raw_socket() -> CanSocket {
    CanSocket::open(BUS).expect("vcan0 opens")
}

fn send(sock: &CanSocket, id: u16, data: &[u8]) {
    let f = CanFrame::new(StandardId::new(id).expect("id"), data).expect("frame");
    let mut tries = 0;
    while sock.write_frame(&f).is_err() {
        tries += 1;
        assert!(tries < 10_000, "cannot write to {BUS}");
        std::thread::sleep(Duration::from_micros(50));
    }
}

/// Frames corrupted on the bus are counted; isolated ones change nothing; a burst of five on
/// one identifier trips the E2E fault; a flood of unknown identifiers at full rate is ignored.
///
/// "Full rate" is that of the real bus: 1 Mbit/s with worst-case 135-bit frames, one frame
/// every 135 µs (vcan itself has no bit rate, and a writer can outrun any reader on it).
fn corrupted_frames_are_counted_and_fail_safe_where_due() {
    let fw = start_firmware(BUS, 0);
    // A long run, ended by SIGTERM once the frames are in (the summary covers what ran).
    let run = spawn_recd(&[
        "sim",
        "--json",
        "--duration",
        "3600",
        "--bus",
        BUS,
        "--firmware",
        "external",
        "--command-wait-ms",
        "2000",
    ]);
    let sock = raw_socket();
    std::thread::sleep(Duration::from_millis(500));
    // Unknown identifiers (and another corner's) at the bus's full rate for a second.
    let t0 = Instant::now();
    let mut flood = 0u32;
    let ids = [0x7F0u16, 0x555, 0x113];
    while t0.elapsed() < Duration::from_secs(1) {
        let due = t0 + Duration::from_micros(135 * u64::from(flood));
        if Instant::now() >= due {
            send(&sock, ids[flood as usize % ids.len()], &[0xAA; 8]);
            flood += 1;
        } else {
            std::hint::spin_loop();
        }
    }
    // Isolated bad frames, 100 ms apart: a wrong CRC, a wrong DLC, a replayed genuine frame.
    let genuine = {
        sock.set_read_timeout(Duration::from_millis(500))
            .expect("timeout");
        loop {
            if let Ok(CanFrame::Data(d)) = sock.read_frame() {
                if d.raw_id() == 0x110 {
                    break d;
                }
            }
        }
    };
    let mut bad_crc = encode(
        &Message::PhaseVoltage(PhaseVoltage::default()),
        Corner::default(),
        3,
    );
    bad_crc.data[7] ^= 0xFF;
    send(&sock, 0x110, &bad_crc.data);
    std::thread::sleep(Duration::from_millis(100));
    send(&sock, 0x110, &[1, 2, 3, 4]);
    std::thread::sleep(Duration::from_millis(100));
    send(&sock, 0x110, genuine.data());
    std::thread::sleep(Duration::from_millis(300));
    let isolated_end = Instant::now();
    // A burst of five wrong-DLC frames on PHASE_VOLTAGE: E2E fault. "Five in a row" must be
    // five in a row at the firmware: the host is paused meanwhile, so that none of its genuine
    // PHASE_VOLTAGEs lands inside the burst (in the slow guest one did, now and then, and reset
    // the count, as it should). Its lockstep wait (2 s) and the firmware's sample clock do not
    // notice the pause.
    let signal = |sig: &str| {
        let _ = std::process::Command::new("kill")
            .args([sig, &run.id().to_string()])
            .status();
    };
    signal("-STOP");
    std::thread::sleep(Duration::from_millis(50));
    for _ in 0..5 {
        send(
            &sock,
            Kind::PhaseVoltage.id(Corner::default()).raw(),
            &[0; 5],
        );
    }
    std::thread::sleep(Duration::from_millis(50));
    signal("-CONT");
    // Let the lockstep loop (slow in the emulated guest) get past the burst before stopping it.
    std::thread::sleep(Duration::from_millis(1500));
    let v = json_of(&terminate(run));
    let fw_summary = json_of(&terminate(fw));
    assert!(isolated_end.elapsed() > Duration::ZERO);
    let e2e = fw_summary["e2e_errors"].as_u64().expect("count");
    assert!(
        e2e >= 3 + 5,
        "firmware counted {e2e} E2E errors: {fw_summary}"
    );
    assert!(
        fw_summary["foreign_frames"].as_u64().expect("count") >= u64::from(flood),
        "{fw_summary}"
    );
    let events = v["failsafe_events"].as_array().expect("list");
    assert_eq!(events.len(), 1, "exactly the burst trips: {events:?}");
    assert!(
        events[0]["fault"].as_str().expect("name").contains("e2e"),
        "{events:?}"
    );
    assert!(fw_summary["faults"]
        .as_str()
        .expect("faults")
        .contains("e2e"));
}

/// Two firmware processes on different corners share vcan0 with two hosts: each loop gives its
/// loopback result, with no error.
fn two_corners_share_a_bus() {
    // Lockstep hosts wait long for each command: a stall of the emulated guest must not turn
    // into a missed command (which would change the physics).
    let base = [
        "--duration",
        "3",
        "--seed",
        "5",
        "--command-wait-ms",
        "2000",
    ];
    let fw0 = start_firmware(BUS, 0);
    let fw1 = start_firmware(BUS, 1);
    let run0 = spawn_recd(
        &[
            &[
                "sim",
                "--json",
                "--corner",
                "0",
                "--bus",
                BUS,
                "--firmware",
                "external",
            ][..],
            &base[..],
        ]
        .concat(),
    );
    let run1 = spawn_recd(
        &[
            &[
                "sim",
                "--json",
                "--corner",
                "1",
                "--bus",
                BUS,
                "--firmware",
                "external",
                "--controller",
                "harvest",
            ][..],
            &base[..],
        ]
        .concat(),
    );
    let v0 = json_of(&run0.wait_with_output().expect("exits"));
    let v1 = json_of(&run1.wait_with_output().expect("exits"));
    let s0 = json_of(&terminate(fw0));
    let s1 = json_of(&terminate(fw1));
    let l0 = sim(&[&["--corner", "0"][..], &base[..]].concat());
    let l1 = sim(&[&["--corner", "1", "--controller", "harvest"][..], &base[..]].concat());
    assert_eq!(physics_of(&v0), physics_of(&l0), "corner 0");
    assert_eq!(physics_of(&v1), physics_of(&l1), "corner 1");
    for s in [&s0, &s1] {
        assert_eq!(s["e2e_errors"], 0, "{s}");
        assert!(
            s["foreign_frames"].as_u64().expect("count") > 1000,
            "each firmware saw the other corner's traffic: {s}"
        );
    }
}

/// A missing or down interface is bad input (exit 2) naming it, for both processes.
fn missing_interface_is_a_clear_error() {
    for args in [
        ["sim", "--bus", "vcan9"].as_slice(),
        ["firmware", "--bus", "vcan9"].as_slice(),
    ] {
        let out = recd(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("vcan9"));
    }
    let ip = |state: &str| {
        std::process::Command::new("ip")
            .args(["link", "set", state, "vcan1"])
            .status()
    };
    assert!(ip("down").expect("ip runs").success());
    let out = recd(&["sim", "--bus", "vcan1"]);
    let _ = ip("up");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("vcan1") && err.contains("down"), "{err}");
}

/// Real time over vcan with the firmware in another process: the host never waits past its
/// tick, the loop holds its deadlines, and the physics is that of the lockstep run within noise.
fn realtime_over_vcan_holds_the_loop() {
    // The firmware on its sample clock only (a long own-clock fallback): a stall of the emulated
    // guest then delays samples instead of tripping the sensor timeout, which is what a real
    // 1 kHz stage would not do. The host paces at 1 kHz on the wall clock.
    // The simulated stage is on the wall clock: a stall of the emulated firmware process longer
    // than the stage's 5 ms command timeout (CI once saw one 49 ms into a run) would short the
    // phases, a fail-safe that a real 1 kHz firmware would not cause. The stage here waits 50 ms;
    // natively the default holds (host/tests/cli.rs checks that the setting takes effect).
    let params = std::env::temp_dir().join(format!("recd-rt-stage-{}.toml", std::process::id()));
    std::fs::write(&params, "[stage]\ncommand_timeout_ms = 50\n").expect("params");
    // The claim: while the loop holds its deadlines, real time gives the lockstep physics. A
    // guest starved of CPU (the emulation shares the machine's cores) runs ticks late, catches
    // up in bursts the firmware cannot answer within, and the control then differs from
    // lockstep by more than noise (12% with a busy loop beside the guest: 1725 of 3000 ticks
    // late; and with 269 late). A normal run here has 2–5% of its ticks late. A run with more
    // than 5% of its ticks late, or 2% of its commands missed, is run again, three runs at most
    // (the last one is judged either way).
    let mut attempt = 0;
    let v = loop {
        attempt += 1;
        let fw = start_firmware(BUS, 0);
        let v = sim(&[
            "--duration",
            "3",
            "--bus",
            BUS,
            "--firmware",
            "external",
            "--realtime",
            // The firmware shares the guest's two emulated CPUs: a SCHED_FIFO host would starve
            // it.
            "--no-rt-priority",
            "--params",
            params.to_str().expect("utf8"),
        ]);
        let fw_report = String::from_utf8_lossy(&terminate(fw).stdout).into_owned();
        eprintln!(
            "  real time over vcan: lateness {} us, {} deadline misses, {} missed commands, round trip {}, rms piston speed {}",
            v["loop_lateness_us"], v["deadline_misses"], v["missed_commands"], v["round_trip_us"], v["rms_piston_speed_mps"]
        );
        let fw: serde_json::Value = serde_json::from_str(&fw_report).unwrap_or_default();
        eprintln!(
            "  firmware: state {}, faults {}, {} transitions",
            fw["state"],
            fw["faults"],
            fw["transitions"].as_array().map_or(0, Vec::len)
        );
        let late = v["deadline_misses"].as_u64().expect("misses");
        let missed = v["missed_commands"].as_u64().expect("missed");
        if (late <= 150 && missed <= 60) || attempt == 3 {
            break v;
        }
        eprintln!("  (the guest was starved: again)");
    };
    let _ = std::fs::remove_file(&params);
    let lockstep = sim(&["--duration", "3"]);
    assert!(v["loop_lateness_us"]["p50"].as_f64().expect("lateness") >= 0.0);
    let rt = v["realtime_factor"].as_f64().expect("rtf");
    assert!((0.9..1.1).contains(&rt), "real-time factor {rt}");
    assert!(
        v["failsafe_events"].as_array().expect("list").is_empty(),
        "{}",
        v["failsafe_events"]
    );
    let (a, b) = (
        v["rms_piston_speed_mps"].as_f64().expect("n"),
        lockstep["rms_piston_speed_mps"].as_f64().expect("n"),
    );
    // Late ticks and missed commands in the emulated guest change the control a little: 10%.
    assert!(
        (a / b - 1.0).abs() < 0.10,
        "rms piston speed {a} (real time) vs {b} (lockstep)"
    );
}

/// Logs replayed onto the bus: a loopback run's log played to a `recd firmware` on vcan0 gives
/// back the logged frames bit for bit (lockstep), and keeps its timing with --realtime; a log the
/// firmware process wrote itself verifies offline.
fn logs_replay_onto_the_bus() {
    let dir = std::env::temp_dir().join(format!("recd-vcan-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("run.mcap");
    let log_s = log.to_str().expect("utf8");
    sim(&["--duration", "2", "--log", log_s]);
    let fw_log = dir.join("fw.mcap");
    let fw = spawn_recd(&[
        "firmware",
        "--bus",
        BUS,
        "--sample-timeout-ms",
        "1000",
        "--json",
        "--log",
        fw_log.to_str().expect("utf8"),
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let r = json_of(&recd(&[
        "replay",
        log_s,
        "--bus",
        BUS,
        "--wait-ms",
        "2000",
        "--json",
    ]));
    let _ = terminate(fw);
    assert_eq!(r["mismatches"], 0, "{r}");
    assert_eq!(r["ticks"], 2000);
    // The firmware process's own log re-runs offline with zero mismatches.
    let r = json_of(&recd(&[
        "replay",
        fw_log.to_str().expect("utf8"),
        "--verify",
        "--json",
    ]));
    assert_eq!(r["mismatches"], 0, "{r}");
    assert!(r["frames_compared"].as_u64().expect("n") >= 2000);
    // Real time: the original timing (2 s of log take about 2 s).
    let fw = spawn_recd(&[
        "firmware",
        "--bus",
        BUS,
        "--sample-timeout-ms",
        "1000",
        "--json",
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let t = Instant::now();
    let out = recd(&["replay", log_s, "--bus", BUS, "--realtime", "--json"]);
    let wall = t.elapsed().as_secs_f64();
    let _ = terminate(fw);
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert!(wall >= 1.95, "real-time replay of 2 s took {wall:.2} s");
    let (bad, all) = (
        r["mismatches"].as_u64().expect("n"),
        r["frames_compared"].as_u64().expect("n"),
    );
    eprintln!("  real-time replay over vcan: {bad} of {all} frames differ ({wall:.2} s wall)");
    // Emulated (TCG) timing makes some replies miss their 1 ms window; natively this is 0.
    assert!(bad * 10 <= all, "{bad} of {all} frames differ");
}

/// `recd bench --json` on vcan0 (damper) and vcan1 (rig) with `profile`, as the guest needs it:
/// no SCHED_FIFO (the other processes share its two CPUs), and 200 ms of rig silence before the
/// rig counts as lost (a guest process stalls for tens, at times hundreds, of ms; the 10 ms
/// default is checked in process, host/tests/bench_native.rs).
fn guest_bench(profile: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "bench",
        "--bus",
        BUS,
        "--rig-bus",
        "vcan1",
        "--profile",
        profile,
        "--json",
        "--no-rt-priority",
        "--feedback-timeout-ms",
        "200",
    ];
    args.extend_from_slice(extra);
    recd(&args)
}

/// The bench path as three processes: `rig-sim` (rig + REC damper + stage, damper on vcan0, rig
/// on vcan1), `firmware`, `bench`. The paper's thermal test (4.5 mm at 15 Hz) gives an rms piston
/// speed of 4.5 mm·2π·15/√2 = 0.300 m/s; with the firmware dead the stage shorts the phases and
/// the measured damping is the short-circuit damping C1' = 0.853·C1 = 3497 N·s/m (paper); losing
/// RIG_FEEDBACK stops the rig.
fn bench_over_vcan() {
    let fw = start_firmware(BUS, 0);
    let rig = spawn_recd(&["rig-sim", "--bus", BUS, "--rig-bus", "vcan1"]);
    std::thread::sleep(Duration::from_millis(300));
    let bench = |extra: &[&str]| guest_bench("sine:4.5:15", extra);
    let expected_rms = 0.0045 * 2.0 * std::f64::consts::PI * 15.0 / 2f64.sqrt();
    let log = std::env::temp_dir().join(format!("recd-bench-{}.mcap", std::process::id()));
    let log_s = log.to_str().expect("utf8").to_string();
    let v = json_of(&bench(&["--duration", "3", "--log", &log_s]));
    // The bench log holds the setpoints and the feedback (about one of each per tick).
    let r = json_of(&recd(&["replay", &log_s, "--json"]));
    assert!(
        r["messages_recovered"].as_u64().expect("n") > 2 * 2900,
        "{r}"
    );
    let rms = v["rms_piston_speed_mps"].as_f64().expect("rms");
    assert!(
        (rms / expected_rms - 1.0).abs() < 0.03,
        "rms piston speed {rms} vs {expected_rms}"
    );
    assert!(
        v["firmware_states"]
            .as_array()
            .expect("states")
            .iter()
            .any(|s| s == "Active"),
        "{v}"
    );
    // The firmware dies: the stage shorts; the loop is the short-circuit damping.
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &fw.id().to_string()])
        .status();
    let _ = fw.wait_with_output();
    std::thread::sleep(Duration::from_millis(100));
    let v = json_of(&bench(&["--duration", "3"]));
    let rms = v["rms_piston_speed_mps"].as_f64().expect("rms");
    assert!(
        (rms / expected_rms - 1.0).abs() < 0.03,
        "rms piston speed {rms} vs {expected_rms}"
    );
    let c = v["equivalent_damping_ns_per_m"].as_f64().expect("damping");
    assert!(
        (c / (0.853 * 4100.0) - 1.0).abs() < 0.02,
        "short-circuit damping measured {c} N·s/m"
    );
    // RIG_FEEDBACK stops (the rig simulator dies): the bench holds the rig and exits 1.
    let killer = {
        let pid = rig.id();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(1500));
            let _ = std::process::Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
        })
    };
    let out = bench(&["--duration", "5"]);
    let _ = killer.join();
    let _ = rig.wait_with_output();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("RIG_FEEDBACK lost"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("report");
    let ms = v["stopped_after_feedback_loss_ms"]
        .as_f64()
        .expect("stop time");
    let late = v["hold_lateness_ms"].as_f64().expect("hold lateness");
    assert!(
        ms - late <= 200.0 + 0.01 && ms - late > 199.0 - 0.01,
        "held {ms} ms after the last feedback, the hold tick {late} ms late (timeout 200 ms)"
    );
}

/// True HIL over vcan: `bench --profile quarter-car` integrates the quarter car with the force
/// that `rig-sim` measures on its REC damper (under `firmware`), and commands the rig with the
/// piston displacement. On the same road (class C, 35 km/h, seed 1) the ride equals the
/// model-in-the-loop run of `recd sim` (the same REC damper and firmware, integrated inside the
/// plant) within 5% (three runs here: +0.4 to +1.0% rms piston speed). The difference is the
/// force arriving one rig tick late (the bench waits, here up to 5 ms, for the feedback to its
/// last setpoint; with 0.8 ms, 2–4% of the ticks went on with an older force and the ride was
/// up to 15% off); in process the same loop is within 1.5% (`host/tests/bench_native.rs`).
fn quarter_car_hil_over_vcan() {
    // The emulated CPU stalls for tens of milliseconds at times: a 5 ms sensor timeout would
    // latch a fault mid-run (and the ride would be the short-circuit damper's). The firmware
    // here gets 50 ms; natively the defaults hold. A stall of the bench process alone (CI saw
    // one of 470 ms) leaves the firmware without HOST_CONTROL while rig-sim's stage keeps its
    // clock going: the host timeout gets 1 s here (the fail-safe tests above keep the default).
    let params = std::env::temp_dir().join(format!("recd-qc-fw-{}.toml", std::process::id()));
    std::fs::write(
        &params,
        "[firmware]\nsensor_timeout_ms = 50\nwatchdog_ms = 50\nhost_timeout_ms = 1000\n\
         [stage]\ncommand_timeout_ms = 50\n",
    )
    .expect("params");
    let fw = spawn_recd(&[
        "firmware",
        "--bus",
        BUS,
        "--params",
        params.to_str().expect("utf8"),
        "--json",
    ]);
    std::thread::sleep(Duration::from_millis(300));
    // rig-sim's stage gets the same 50 ms (a late LOAD_COMMAND would short it).
    let rig = spawn_recd(&[
        "rig-sim",
        "--bus",
        BUS,
        "--rig-bus",
        "vcan1",
        "--params",
        params.to_str().expect("utf8"),
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let out = guest_bench(
        "quarter-car:C:35",
        &[
            "--duration",
            "15.5",
            // The emulated CPU answers late at times: wait for the rig rather than integrate
            // with an old force (ticks run late instead; natively the 0.8 ms default is
            // enough).
            "--hil-wait-ms",
            "5",
        ],
    );
    for p in [&fw, &rig] {
        let _ = std::process::Command::new("kill")
            .args(["-TERM", &p.id().to_string()])
            .status();
    }
    // The firmware's own account (its transitions and their reasons), for the messages below.
    let fw_report = fw
        .wait_with_output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let _ = rig.wait_with_output();
    let v = json_of(&out);
    let q = &v["quarter_car"];
    assert!(q.is_object(), "{v}");
    assert!(
        (q["hil_time_s"].as_f64().expect("t") - 15.0).abs() < 0.01,
        "{q}"
    );
    let mil = sim(&[
        "--road",
        "C",
        "--speed",
        "35",
        "--duration",
        "15",
        "--seed",
        "1",
    ]);
    eprintln!(
        "  quarter car over vcan: {q}; stale force ticks {}, lateness {}",
        q["stale_force_ticks"], v["loop_lateness_us"]
    );
    assert_eq!(v["firmware_at_start"], "Active", "{v}");
    let stale = q["stale_force_ticks"].as_u64().expect("stale");
    assert!(
        stale < 1500,
        "{stale} of 15000 ticks integrated an old force"
    );
    assert_eq!(
        v["firmware_states"],
        serde_json::json!(["Active"]),
        "{v}\nfirmware: {fw_report}"
    );
    for (hil, reference) in [
        (&q["rms_piston_speed_mps"], &mil["rms_piston_speed_mps"]),
        (
            &q["rms_weighted_body_accel_mps2"],
            &mil["rms_weighted_body_accel_mps2"],
        ),
        (&q["rms_road_holding"], &mil["rms_road_holding"]),
    ] {
        let (hil, reference) = (hil.as_f64().expect("hil"), reference.as_f64().expect("mil"));
        assert!(
            (hil / reference - 1.0).abs() < 0.05,
            "HIL {hil} vs model in the loop {reference}: {v} {mil}"
        );
    }
    // The rig followed: its measured piston speed is the quarter car's (the last 0.5 s ramp back
    // to centre is outside the measuring window).
    let measured = v["rms_piston_speed_mps"].as_f64().expect("rms");
    let modelled = q["rms_piston_speed_mps"].as_f64().expect("rms");
    assert!(
        (measured / modelled - 1.0).abs() < 0.10,
        "rig {measured} vs quarter car {modelled}"
    );
    let _ = std::fs::remove_file(&params);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if !have_iface(BUS) {
        if std::env::var_os("RECD_IN_GUEST").is_some() {
            eprintln!("vcan tests: inside the guest but {BUS} is missing");
            std::process::exit(1);
        }
        let runner = concat!(env!("CARGO_MANIFEST_DIR"), "/guest-run");
        eprintln!("vcan tests: this kernel has no {BUS}: running them in a qemu guest ({runner})");
        let status = std::process::Command::new(runner)
            .args(&args)
            .env("RECD_IN_GUEST", "1")
            .status()
            .expect("guest-run starts");
        std::process::exit(status.code().unwrap_or(1));
    }
    eprintln!(
        "vcan tests: {BUS} is available: running natively{}",
        if std::env::var_os("RECD_IN_GUEST").is_some() {
            " (in the guest)"
        } else {
            ""
        }
    );
    let filter = args.iter().skip(1).find(|a| !a.starts_with('-')).cloned();
    let tests: [(&str, fn()); 10] = [
        (
            "lockstep_over_vcan_matches_loopback",
            lockstep_over_vcan_matches_loopback,
        ),
        (
            "killing_the_firmware_shorts_the_stage",
            killing_the_firmware_shorts_the_stage,
        ),
        (
            "host_silence_faults_the_firmware",
            host_silence_faults_the_firmware,
        ),
        (
            "corrupted_frames_are_counted_and_fail_safe_where_due",
            corrupted_frames_are_counted_and_fail_safe_where_due,
        ),
        ("two_corners_share_a_bus", two_corners_share_a_bus),
        (
            "missing_interface_is_a_clear_error",
            missing_interface_is_a_clear_error,
        ),
        (
            "realtime_over_vcan_holds_the_loop",
            realtime_over_vcan_holds_the_loop,
        ),
        ("logs_replay_onto_the_bus", logs_replay_onto_the_bus),
        ("bench_over_vcan", bench_over_vcan),
        ("quarter_car_hil_over_vcan", quarter_car_hil_over_vcan),
    ];
    let (mut passed, mut failed) = (0, 0);
    for (name, f) in tests {
        if filter.as_deref().is_some_and(|flt| !name.contains(flt)) {
            continue;
        }
        let t = Instant::now();
        let ok = std::panic::catch_unwind(f).is_ok();
        eprintln!(
            "test {name} ... {} ({:.1} s)",
            if ok { "ok" } else { "FAILED" },
            t.elapsed().as_secs_f64()
        );
        if ok {
            passed += 1;
        } else {
            failed += 1;
        }
    }
    println!("vcan: {passed} passed, {failed} failed");
    std::process::exit(i32::from(failed > 0));
}
