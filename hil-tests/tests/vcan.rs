//! Whole-system tests over a real SocketCAN bus: host and firmware as separate processes.
//!
//! Where this kernel has no vcan, the binary re-runs itself inside the qemu guest of
//! `hil-tests/guest-run` (vcan0 and vcan1 up) and reports the guest's result. It says which way it
//! took. A plain harness: each test panics on failure; the last line is "N passed, N failed".
//!
//! Two kinds of test, on two clocks:
//! - **Lockstep** (most of them): every process runs on the simulation clock (SIM_CLOCK on the
//!   bus), with default flags and timeouts. The results are compared with the in-process loopback
//!   run key for key, so they do not depend on how fast the emulated guest runs; a CPU hog beside
//!   the run and a host stopped for 2 s change nothing. No re-runs, no emulation-sized timeouts.
//! - **Real time** (`realtime_over_vcan_holds_the_loop`, the real-time part of
//!   `logs_replay_onto_the_bus`): wall-clock pacing inside an emulated guest, which the machine
//!   can starve. These keep wall-clock timing and give the firmware a long own-clock fallback; a
//!   real-time run the guest disturbed is run again, each attempt's figures printed, and the test
//!   fails when two attempts miss (`hil_tests::retry`). Real-time behaviour proper (pacing,
//!   lateness, the 10 ms feedback watchdog, holds) is tested natively, in process
//!   (`host/tests/bench_native.rs`).

use firmware::protocol::{encode, Kind, Message, PhaseVoltage};
use firmware::Corner;
use hil_tests::*;
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Socket, StandardId};
use std::time::{Duration, Instant};

const BUS: &str = "vcan0";
const RIG_BUS: &str = "vcan1";

fn sim(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["sim", "--json"];
    args.extend_from_slice(extra);
    json_of(&recd(&args))
}

/// `recd sim --json EXTRA… --bus vcan0 --firmware external` against a `recd firmware --once`
/// (defaults), with `during` run while the loop is under way (the sim process's pid given);
/// returns both summaries.
fn external_run(
    extra: &[&str],
    during: impl FnOnce(u32),
) -> (serde_json::Value, serde_json::Value) {
    let fw = start_firmware(BUS, 0);
    let run = spawn_external_sim(extra);
    during(run.id());
    let v = json_of(&run.wait());
    let f = fw.wait_exit(Duration::from_secs(30));
    (v, json_of(&f))
}

/// `recd sim --json --bus vcan0 --firmware external EXTRA…`, started.
fn spawn_external_sim(extra: &[&str]) -> Server {
    let mut args = vec!["sim", "--json", "--bus", BUS, "--firmware", "external"];
    args.extend_from_slice(extra);
    spawn_recd(&args)
}

/// Waits until the firmware on vcan0 has answered (a LOAD_COMMAND on the bus): the loop runs.
fn loop_under_way(sock: &CanSocket) {
    wait_for_frame(
        sock,
        Kind::LoadCommand.id(Corner::default()).raw(),
        Duration::from_secs(60),
        |_| true,
    );
}

fn assert_same_physics(over_vcan: &serde_json::Value, loopback: &serde_json::Value, what: &str) {
    let diff = physics_diff(over_vcan, loopback);
    assert!(diff.is_empty(), "{what} differs from loopback: {diff:#?}");
}

/// Prints a lockstep run's speed: its real-time factor and round trip.
fn report_speed(what: &str, run: &serde_json::Value) {
    eprintln!(
        "  {what}: real-time factor {:.2}, round trip {}",
        run["realtime_factor"].as_f64().unwrap_or(0.0),
        run["round_trip_us"]
    );
}

fn assert_served_cleanly(fw: &serde_json::Value) {
    assert_eq!(fw["ending"], "end_of_simulation", "{fw}");
    assert_eq!(fw["e2e_errors"], 0, "{fw}");
    assert_eq!(fw["simulations"], 1, "{fw}");
}

/// Lockstep over vcan with default flags, the firmware in this process and in another, gives the
/// loopback run's summary key for key on ISO C at 35 km/h for 60 s (the default run); and the
/// simulation clock is reported apart from the damper's bus load.
fn lockstep_over_vcan_matches_loopback() {
    let loopback = sim(&[]);
    let internal = sim(&["--bus", BUS]);
    let (external, fw) = external_run(&[], |_| {});
    assert_same_physics(&internal, &loopback, "internal firmware over vcan");
    assert_same_physics(&external, &loopback, "external firmware over vcan");
    assert_served_cleanly(&fw);
    assert_eq!(fw["state"], "Active");
    assert_eq!(external["missed_commands"], 0);
    assert_eq!(external["bus"], BUS);
    // The clock frame: one a tick, 135 bits a ms, 13.5% of 1 Mbit/s, not in the damper's load.
    assert_eq!(external["sim_clock_frames"], 60_000);
    let clock = external["sim_clock_load_pct"].as_f64().expect("pct");
    assert!((clock - 13.5).abs() < 1e-9, "{clock}");
    let load = external["bus_load_pct"].as_f64().expect("pct");
    assert!((20.0..60.0).contains(&load), "bus load {load}%");
    eprintln!(
        "  C@35 60 s, lockstep over vcan: real-time factor loopback {:.0}, vcan internal {:.2}, vcan external {:.2}; round trip (external) {}",
        loopback["realtime_factor"].as_f64().unwrap_or(0.0),
        internal["realtime_factor"].as_f64().unwrap_or(0.0),
        external["realtime_factor"].as_f64().unwrap_or(0.0),
        external["round_trip_us"]
    );
}

/// The NEDC's first 200 s (an urban cycle: idle, speed steps to 50 km/h, braking) in lockstep with
/// an external firmware: the loopback summary key for key. The whole cycle (1180 s) takes about
/// 7 min in the emulated guest, too long for every CI run; it is the same code path.
fn nedc_over_vcan_matches_loopback() {
    let run = ["--cycle", "nedc", "--duration", "200"];
    let loopback = sim(&run);
    let (external, fw) = external_run(&run, |_| {});
    assert_same_physics(&external, &loopback, "NEDC, external firmware over vcan");
    assert_served_cleanly(&fw);
    report_speed("NEDC lockstep over vcan", &external);
}

/// Busy loops on every CPU of the machine for the whole run (30 s simulated): the loop is
/// slower, the results are the loopback's.
fn lockstep_with_a_cpu_hog_matches_loopback() {
    let run = ["--duration", "30"];
    let loopback = sim(&run);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let cpus = std::thread::available_parallelism().map_or(2, usize::from);
    let hogs: Vec<_> = (0..cpus)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let (external, fw) = external_run(&run, |_| {});
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for h in hogs {
        let _ = h.join();
    }
    assert_same_physics(&external, &loopback, "external firmware beside a CPU hog");
    assert_served_cleanly(&fw);
    report_speed(&format!("with {cpus} busy loops beside it"), &external);
}

/// The lockstep host stopped (SIGSTOP) for 2 s of wall time in the middle of a 20 s run, then
/// continued: the simulation paused, the firmware did not fault, the results are the loopback's.
fn lockstep_with_a_stopped_host_matches_loopback() {
    let run = ["--duration", "20"];
    let loopback = sim(&run);
    let sock = raw_socket(BUS);
    let (external, fw) = external_run(&run, |pid| {
        loop_under_way(&sock);
        std::thread::sleep(Duration::from_secs(2));
        signal(pid, "-STOP");
        std::thread::sleep(Duration::from_secs(2));
        signal(pid, "-CONT");
    });
    assert_same_physics(
        &external,
        &loopback,
        "external firmware, host stopped for 2 s",
    );
    // The run lasted past the stop (2 s after the loop was under way) and the 2 s stopped.
    let wall_s = 20.0 / external["realtime_factor"].as_f64().expect("factor");
    assert!(
        wall_s > 4.0,
        "the run ended after {wall_s:.1} s, before its stop"
    );
    assert_served_cleanly(&fw);
    assert_eq!(fw["faults"], "none", "{fw}");
}

/// The fail-safe events of every `--inject` kind, at two onsets each, over vcan are those of the
/// loopback bus: the same fault, detected at the same simulated instant, with the same latency
/// (the firmware in another process; in this process for the kinds that act on the firmware).
fn failsafe_latencies_match_loopback() {
    let kinds = [
        "firmware-silent",
        "sensor-silent",
        "host-silent",
        "crc",
        "counter",
        "overvoltage",
        "overtemp",
        "saturated",
        "bus-off",
    ];
    let mut table = Vec::new();
    for kind in kinds {
        for onset in ["0.5", "1.2374"] {
            let inject = format!("{kind}@{onset}");
            let base = ["--duration", "1.8", "--inject", inject.as_str()];
            let loopback = sim(&base);
            let over_vcan = if matches!(kind, "firmware-silent" | "bus-off") {
                sim(&[&base[..], &["--bus", BUS]].concat())
            } else {
                let fw = start_firmware(BUS, 0);
                let v = sim(&[&base[..], &["--bus", BUS, "--firmware", "external"]].concat());
                let _ = fw.wait_exit(Duration::from_secs(30));
                v
            };
            let events = &loopback["failsafe_events"];
            assert_eq!(
                events.as_array().map(Vec::len),
                Some(1),
                "{inject}: {events}"
            );
            assert_eq!(&over_vcan["failsafe_events"], events, "{inject}");
            table.push(format!("{inject} {}", events[0]));
        }
    }
    eprintln!(
        "  fail-safe events, identical over vcan and loopback:\n    {}",
        table.join("\n    ")
    );
}

/// A `recd firmware --once` whose lockstep host is SIGKILLed reports the loss (clock_lost, short
/// circuit) and exits with status 1 within its bound (here 2 s of wall time) after the last clock.
fn firmware_exits_when_its_host_is_killed() {
    let fw = start_firmware_with(BUS, 0, &["--lockstep", "--once", "--host-lost-ms", "2000"]);
    let run = spawn_external_sim(&["--duration", "3600"]);
    let sock = raw_socket(BUS);
    loop_under_way(&sock);
    run.signal("-KILL");
    let killed = Instant::now();
    let _ = run.wait();
    let out = fw.wait_exit(Duration::from_secs(30));
    let took = killed.elapsed().as_secs_f64();
    // Exit 1 with its report on stdout (the message, "the lockstep host was lost", went to
    // stderr, passed on above).
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("report");
    assert_eq!(v["ending"], "clock_lost", "{v}");
    assert!(
        v["faults"].as_str().expect("faults").contains("clock_lost"),
        "{v}"
    );
    assert_eq!(v["state"], "Fault", "{v}");
    // The bound from the last clock, plus the guest's own delays (reading the exit).
    assert!(
        (1.9..3.5).contains(&took),
        "exited {took:.2} s after its host died (bound 2 s)"
    );
    eprintln!("  firmware exited {took:.2} s after its host was killed (bound 2 s)");
}

/// SIGKILL the firmware mid-run: the stage shorts all phases by itself within 6 ms of
/// simulation time, and the run goes on without it.
fn killing_the_firmware_shorts_the_stage() {
    let fw = start_firmware(BUS, 0);
    let run = spawn_external_sim(&["--duration", "10"]);
    let sock = raw_socket(BUS);
    loop_under_way(&sock);
    fw.signal("-KILL");
    let _ = fw.wait_exit(Duration::from_secs(30));
    let v = json_of(&run.wait());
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

/// The host goes silent: the firmware process faults (host timeout) and reports it, and the stage
/// is shorted within 110 ms of the silence.
fn host_silence_faults_the_firmware() {
    let (v, fw) = external_run(&["--duration", "1.5", "--inject", "host-silent@1"], |_| {});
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
        fw["faults"]
            .as_str()
            .expect("faults")
            .contains("host_timeout"),
        "{fw}"
    );
    let transitions = fw["transitions"].as_array().expect("transitions");
    let fault = transitions
        .iter()
        .find(|t| t["from"] == "Active" && t["to"] == "Fault")
        .unwrap_or_else(|| panic!("{transitions:?}"));
    // HOST_CONTROL every 10 ms, the last at 0.99 s; the timeout is > 100 ms: 1.091 s, in
    // simulation time.
    assert!(
        (fault["t_s"].as_f64().expect("t") - 1.091).abs() < 1e-9,
        "{fault}"
    );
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
    // A long run, ended by SIGTERM once the fault is in (the summary covers what ran).
    let run = spawn_external_sim(&["--duration", "3600"]);
    let sock = raw_socket(BUS);
    loop_under_way(&sock);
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
    let genuine = wait_for_frame(&sock, 0x110, Duration::from_secs(10), |_| true);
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
    send(&sock, 0x110, &genuine);
    std::thread::sleep(Duration::from_millis(100));
    // A burst of five wrong-DLC frames on PHASE_VOLTAGE: E2E fault. "Five in a row" must be
    // five in a row at the firmware: the host is stopped meanwhile, so that none of its genuine
    // PHASE_VOLTAGEs lands inside the burst. In lockstep the firmware pauses with its host.
    signal(run.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(50));
    for _ in 0..5 {
        send(
            &sock,
            Kind::PhaseVoltage.id(Corner::default()).raw(),
            &[0; 5],
        );
    }
    signal(run.id(), "-CONT");
    // The firmware reports Fault in its LOAD_COMMAND (state 3 in byte 6's high nibble).
    wait_for_frame(
        &sock,
        Kind::LoadCommand.id(Corner::default()).raw(),
        Duration::from_secs(60),
        |d| d[6] >> 4 == 3,
    );
    let v = json_of(&run.terminate());
    let fw_summary = json_of(&fw.wait_exit(Duration::from_secs(30)));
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
    let base = ["--duration", "3", "--seed", "5"];
    let fw0 = start_firmware(BUS, 0);
    let fw1 = start_firmware(BUS, 1);
    let ext = ["--bus", BUS, "--firmware", "external"];
    let run0 = spawn_recd(&[&["sim", "--json", "--corner", "0"][..], &ext, &base].concat());
    let run1 = spawn_recd(
        &[
            &["sim", "--json", "--corner", "1", "--controller", "harvest"][..],
            &ext,
            &base,
        ]
        .concat(),
    );
    let v0 = json_of(&run0.wait());
    let v1 = json_of(&run1.wait());
    let s0 = json_of(&fw0.wait_exit(Duration::from_secs(30)));
    let s1 = json_of(&fw1.wait_exit(Duration::from_secs(30)));
    let l0 = sim(&[&["--corner", "0"][..], &base[..]].concat());
    let l1 = sim(&[&["--corner", "1", "--controller", "harvest"][..], &base[..]].concat());
    assert_same_physics(&v0, &l0, "corner 0");
    assert_same_physics(&v1, &l1, "corner 1");
    for s in [&s0, &s1] {
        assert_served_cleanly(s);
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
        std::process::Command::new(tools::command("ip"))
            .args(["link", "set", state, RIG_BUS])
            .status()
    };
    assert!(ip("down").expect("ip runs").success());
    let out = recd(&["sim", "--bus", RIG_BUS]);
    let _ = ip("up");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(RIG_BUS) && err.contains("down"), "{err}");
}

/// Real time over vcan with the firmware in another process (no clock frame: it ticks on the
/// samples, as on a bench): the loop keeps wall-clock pace and runs to the end without a fault.
/// How well it holds its deadlines is real-time behaviour, tested natively where time is real
/// (`host/tests/cli.rs`, `realtime_loop_holds_its_deadlines`): the emulated guest stalls for
/// 100 ms and more now and then (seen: 8–80% of the ticks late, the median 30–650 µs late, the
/// worst 80–160 ms), so only what does not depend on its timing is judged here.
fn realtime_over_vcan_holds_the_loop() {
    // The firmware's own-clock fallback is long (1 s): a stall of the emulated guest then delays
    // samples instead of tripping the sensor timeout, which a real 1 kHz stage would not do. The
    // simulated stage is on the wall clock: a stall of the emulated firmware process longer than
    // its 5 ms command timeout would short the phases; the stage here waits 50 ms (natively the
    // default holds: host/tests/cli.rs checks that the setting takes effect).
    let params = std::env::temp_dir().join(format!("recd-rt-stage-{}.toml", std::process::id()));
    std::fs::write(&params, "[stage]\ncommand_timeout_ms = 50\n").expect("params");
    // A stall of the guest longer than that timeout (the loop's largest lateness shows it)
    // shorts the phases as it must: an attempt with a fail-safe event and such a stall is
    // disturbed and runs once more; any other attempt is judged whole.
    let (v, fw) = retry::real_time_attempts("real time over vcan", |attempt| {
        let fw = start_firmware_with(BUS, 0, &["--sample-timeout-ms", "1000"]);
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
        let fw: serde_json::Value =
            serde_json::from_slice(&fw.terminate().stdout).unwrap_or_default();
        let figures = format!(
            "lateness {} us, {} deadline misses, {} missed commands, round trip {}, rms piston speed {}; firmware clock {}, state {}, faults {}; fail-safe events {}",
            v["loop_lateness_us"], v["deadline_misses"], v["missed_commands"], v["round_trip_us"],
            v["rms_piston_speed_mps"], fw["clock"], fw["state"], fw["faults"], v["failsafe_events"]
        );
        eprintln!("  real time over vcan, attempt {attempt}: {figures}");
        let stalled = v["loop_lateness_us"]["max"]
            .as_f64()
            .unwrap_or(f64::INFINITY)
            > 50_000.0;
        let shorted = v["failsafe_events"]
            .as_array()
            .is_some_and(|e| !e.is_empty());
        if stalled && shorted {
            Err(figures)
        } else {
            Ok((v, fw))
        }
    });
    let _ = std::fs::remove_file(&params);
    assert_eq!(fw["clock"], "samples", "no clock frame in real time: {fw}");
    assert_eq!(fw["state"], "Active", "{fw}");
    assert_eq!(fw["faults"], "none", "{fw}");
    assert_eq!(v["sim_clock_frames"], 0);
    let rt = v["realtime_factor"].as_f64().expect("rtf");
    assert!((0.9..1.1).contains(&rt), "real-time factor {rt}");
    assert!(
        v["failsafe_events"].as_array().expect("list").is_empty(),
        "{}",
        v["failsafe_events"]
    );
    let missed = v["missed_commands"].as_u64().expect("missed");
    assert!(missed < 3000, "every command missed: {v}");
}

/// Logs replayed onto the bus: a loopback run's log played to a `recd firmware` on vcan0 gives
/// back the logged frames bit for bit (lockstep: the replay announces the log's times), and keeps
/// its timing with --realtime; a log the firmware process wrote itself verifies offline.
fn logs_replay_onto_the_bus() {
    let dir = std::env::temp_dir().join(format!("recd-vcan-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("run.mcap");
    let log_s = log.to_str().expect("utf8");
    sim(&["--duration", "2", "--inject", "crc@1.5", "--log", log_s]);
    let fw_log = dir.join("fw.mcap");
    let fw = start_firmware_with(
        BUS,
        0,
        &[
            "--lockstep",
            "--once",
            "--log",
            fw_log.to_str().expect("utf8"),
        ],
    );
    let r = json_of(&recd(&["replay", log_s, "--bus", BUS, "--json"]));
    let _ = fw.wait_exit(Duration::from_secs(30));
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
    // …and plays in Foxglove's indexed reader, every message decoded.
    let fox = log_read::assert_plays_in_foxglove(&fw_log);
    eprintln!("  the firmware's log in Foxglove's reader: {fox:?}");
    // Real time: the original timing (2 s of log take about 2 s). A real-time test: the
    // firmware's own-clock fallback is long (see realtime_over_vcan_holds_the_loop).
    let (wall, bad, all) = retry::real_time_attempts("real-time replay over vcan", |_| {
        let fw = start_firmware_with(BUS, 0, &["--sample-timeout-ms", "1000"]);
        let t = Instant::now();
        let out = recd(&["replay", log_s, "--bus", BUS, "--realtime", "--json"]);
        let wall = t.elapsed().as_secs_f64();
        let _ = fw.terminate();
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let (bad, all) = (
            r["mismatches"].as_u64().expect("n"),
            r["frames_compared"].as_u64().expect("n"),
        );
        let figures = format!("{bad} of {all} frames differ, {wall:.2} s wall");
        eprintln!("  real-time replay over vcan: {figures}");
        // Emulated (TCG) timing makes some replies miss their 1 ms window; natively this is 0.
        if bad * 10 <= all {
            Ok((wall, bad, all))
        } else {
            Err(figures)
        }
    });
    assert!(wall >= 1.95, "real-time replay of 2 s took {wall:.2} s");
    assert!(bad * 10 <= all);
}

/// `recd bench --lockstep --json` on vcan0 (damper) and vcan1 (rig) with `profile`.
fn lockstep_bench(profile: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "bench",
        "--bus",
        BUS,
        "--rig-bus",
        RIG_BUS,
        "--profile",
        profile,
        "--lockstep",
        "--json",
    ];
    args.extend_from_slice(extra);
    recd(&args)
}

fn start_rig_sim() -> Server {
    spawn_ready(&["rig-sim", "--bus", BUS, "--rig-bus", RIG_BUS])
}

/// The bench path as three processes on the simulation clock: `rig-sim` (rig + REC damper +
/// stage, damper on vcan0, rig on vcan1), `firmware`, `bench --lockstep`. The paper's thermal
/// test (4.5 mm at 15 Hz) gives an rms piston speed of 4.5 mm·2π·15/√2 = 0.300 m/s; with the
/// firmware dead the stage shorts the phases and the measured damping is the short-circuit
/// damping of the default (FE) damper at 15 Hz, `c_iron + 1.5·K_e²·R_i/(R_i² + (ωL)²)`, about
/// 3780 N·s/m (the paper's C1' is 3497); a rig that dies is held and the bench exits 1.
/// The same run twice gives the same report.
fn bench_over_vcan() {
    let rig = start_rig_sim();
    let expected_rms = 0.0045 * 2.0 * std::f64::consts::PI * 15.0 / 2f64.sqrt();
    let log = std::env::temp_dir().join(format!("recd-bench-{}.mcap", std::process::id()));
    let log_s = log.to_str().expect("utf8").to_string();
    let runs: Vec<serde_json::Value> = (0..2)
        .map(|_| {
            let fw = start_firmware(BUS, 0);
            let v = json_of(&lockstep_bench(
                "sine:4.5:15",
                &[
                    "--duration",
                    "3",
                    "--log",
                    &log_s,
                    "--controller",
                    "blend:0.5",
                ],
            ));
            let f = json_of(&fw.wait_exit(Duration::from_secs(30)));
            assert_served_cleanly(&f);
            v
        })
        .collect();
    assert_eq!(runs[0], runs[1], "the same lockstep bench run twice");
    let v = &runs[0];
    // The bench log holds the setpoints and the feedback (one of each per tick).
    let r = json_of(&recd(&["replay", &log_s, "--json"]));
    assert!(
        r["messages_recovered"].as_u64().expect("n") > 2 * 3000,
        "{r}"
    );
    // HOST_CONTROL asks for blend 0.5: 127 or 128 of 255 (docs/contract.md §3.3), body velocity 0
    // (no body).
    let controls = log_read::host_controls(&log, Corner::default());
    assert!(
        controls.len() >= 290,
        "{} HOST_CONTROL frames",
        controls.len()
    );
    for (t_us, h) in &controls {
        assert!(
            h.blend_weight == 127 || h.blend_weight == 128,
            "blend weight {} at {t_us} µs",
            h.blend_weight
        );
        assert_eq!(h.body_velocity_mmps, 0);
    }
    let rms = v["rms_piston_speed_mps"].as_f64().expect("rms");
    assert!(
        (rms / expected_rms - 1.0).abs() < 0.03,
        "rms piston speed {rms} vs {expected_rms}"
    );
    assert_eq!(v["firmware_states"], serde_json::json!(["Active"]), "{v}");
    assert_eq!(v["firmware_at_start"], "Active", "{v}");
    // No firmware: the stage shorts; the loop is the short-circuit damping.
    let v = json_of(&lockstep_bench("sine:4.5:15", &["--duration", "3"]));
    let rms = v["rms_piston_speed_mps"].as_f64().expect("rms");
    assert!(
        (rms / expected_rms - 1.0).abs() < 0.03,
        "rms piston speed {rms} vs {expected_rms}"
    );
    let c = v["equivalent_damping_ns_per_m"].as_f64().expect("damping");
    let p = models::RecParams::default();
    let x = 2.0 * std::f64::consts::PI * 15.0 * p.inductance_h;
    let want =
        p.c_iron_ns_per_m + 1.5 * p.k_e_vs_per_m.powi(2) * p.r_i_ohm / (p.r_i_ohm.powi(2) + x * x);
    assert!(
        (c / want - 1.0).abs() < 0.02,
        "short-circuit damping measured {c} N·s/m, expected {want}"
    );
    // The rig simulator dies mid-run: the bench holds the rig and exits 1.
    let fw = start_firmware(BUS, 0);
    let bench = std::thread::spawn(|| lockstep_bench("sine:4.5:15", &["--duration", "30"]));
    let sock = raw_socket(RIG_BUS);
    wait_for_frame(
        &sock,
        Kind::RigFeedback.id(Corner::default()).raw(),
        Duration::from_secs(60),
        |_| true,
    );
    rig.signal("-KILL");
    let _ = rig.wait_exit(Duration::from_secs(30));
    let out = bench.join().expect("bench thread");
    let _ = fw.terminate();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("RIG_FEEDBACK lost"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("report");
    // In simulation time: the feedback of tick k−1 was the last; tick k got none; the hold went
    // out at the start of tick k+1.
    assert_eq!(v["stopped_after_feedback_loss_ms"], 2.0, "{v}");
}

/// The shipped bench acceptance plan (`plans/bench-acceptance.toml`) as a user runs it:
/// `recd test` starts `rig-sim` and `firmware` itself for each step, kills the firmware for the
/// second, and passes every check (rms piston speed 0.300 m/s ± 3% both times; short-circuit
/// damping 3780 N·s/m ± 2% with the firmware dead); its JUnit has one test case per check.
fn bench_acceptance_plan() {
    let plan = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../plans/bench-acceptance.toml"
    );
    let out = std::env::temp_dir().join(format!("recd-bench-plan-{}", std::process::id()));
    let o = recd(&["test", plan, "--out", out.to_str().expect("utf-8")]);
    let table = String::from_utf8_lossy(&o.stdout);
    eprintln!("{table}");
    assert!(
        o.status.success(),
        "{}\n{table}",
        String::from_utf8_lossy(&o.stderr)
    );
    let junit = std::fs::read_to_string(out.join("junit.xml")).expect("junit.xml");
    assert_eq!(junit.matches("<testcase ").count(), 4, "{junit}");
    assert!(!junit.contains("<failure"), "{junit}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).expect("results"))
            .expect("json");
    let killed = &r["steps"][1]["summary"];
    assert_ne!(killed["firmware_at_start"], "Active", "{killed}");
    let _ = std::fs::remove_dir_all(&out);
}

/// True HIL over vcan on the simulation clock: `bench --profile quarter-car --lockstep`
/// integrates the quarter car with the force that `rig-sim` measures on its REC damper (under
/// `firmware`), and commands the rig with the piston displacement. Every tick waits for the
/// force that answers its setpoint, so no tick integrates an old force, and on the same road
/// (class C, 35 km/h, seed 1) the ride equals the model-in-the-loop run of `recd sim` (the same
/// REC damper and firmware, integrated inside the plant) within 2%: the difference is the force
/// arriving one rig tick late (in process the same loop is within 1.5%,
/// `host/tests/bench_native.rs`). Under skyhook, HOST_CONTROL carries the quarter car's body
/// velocity (checked in the bench's log).
fn quarter_car_hil_over_vcan() {
    let fw = start_firmware(BUS, 0);
    let rig = start_rig_sim();
    let out = lockstep_bench("quarter-car:C:35", &["--duration", "10.5"]);
    let fw_report = json_of(&fw.wait_exit(Duration::from_secs(30)));
    // Skyhook on the same chain: HOST_CONTROL carries the quarter car's body velocity (its ride
    // is not compared with MIL here: skyhook's force follows the body, and the rig's one tick of
    // force delay moves its weighted body acceleration 2.3% from MIL's, beyond this test's 2%).
    let fw = start_firmware(BUS, 0);
    let log = std::env::temp_dir().join(format!("recd-hil-{}.mcap", std::process::id()));
    let sky = json_of(&lockstep_bench(
        "quarter-car:C:35",
        &[
            "--duration",
            "3",
            "--controller",
            "skyhook",
            "--log",
            log.to_str().expect("utf8"),
        ],
    ));
    assert_served_cleanly(&json_of(&fw.wait_exit(Duration::from_secs(30))));
    let _ = rig.terminate();
    assert_eq!(
        sky["firmware_states"],
        serde_json::json!(["Active"]),
        "{sky}"
    );
    let checked = log_read::assert_body_velocity_sent(&log, Corner::default());
    assert!(
        checked >= 150,
        "{checked} HOST_CONTROL frames beside a plant record"
    );
    let _ = std::fs::remove_file(&log);
    let v = json_of(&out);
    let q = &v["quarter_car"];
    assert!(q.is_object(), "{v}");
    assert!(
        (q["hil_time_s"].as_f64().expect("t") - 10.0).abs() < 0.01,
        "{q}"
    );
    let mil = sim(&[
        "--road",
        "C",
        "--speed",
        "35",
        "--duration",
        "10",
        "--seed",
        "1",
    ]);
    eprintln!("  quarter car over vcan (lockstep): {q}");
    assert_eq!(v["firmware_at_start"], "Active", "{v}");
    assert_eq!(q["stale_force_ticks"], 0, "{q}");
    assert_eq!(
        v["firmware_states"],
        serde_json::json!(["Active"]),
        "{v}\nfirmware: {fw_report}"
    );
    assert_served_cleanly(&fw_report);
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
            (hil / reference - 1.0).abs() < 0.02,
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
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if !have_iface(BUS) {
        if std::env::var_os("RECD_IN_GUEST").is_some() {
            eprintln!("vcan tests: inside the guest but {BUS} is missing");
            std::process::exit(1);
        }
        // What the guest boots, and the npm readers of the log checks (it has no network), come
        // from `cargo xtask setup`: checked here, before the boot, failing in one line naming it.
        hil_tests::tools::require_for(xtask::needs::VCAN_GUEST);
        hil_tests::log_read::js_readers();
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
    // Name filters (any of them matches), as cargo test's.
    let filters: Vec<&String> = args
        .iter()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let tests: [(&str, fn()); 18] = [
        (
            "lockstep_over_vcan_matches_loopback",
            lockstep_over_vcan_matches_loopback,
        ),
        (
            "nedc_over_vcan_matches_loopback",
            nedc_over_vcan_matches_loopback,
        ),
        (
            "lockstep_with_a_cpu_hog_matches_loopback",
            lockstep_with_a_cpu_hog_matches_loopback,
        ),
        (
            "lockstep_with_a_stopped_host_matches_loopback",
            lockstep_with_a_stopped_host_matches_loopback,
        ),
        (
            "failsafe_latencies_match_loopback",
            failsafe_latencies_match_loopback,
        ),
        (
            "firmware_exits_when_its_host_is_killed",
            firmware_exits_when_its_host_is_killed,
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
        ("bench_acceptance_plan", bench_acceptance_plan),
        ("quarter_car_hil_over_vcan", quarter_car_hil_over_vcan),
        (
            "replay_onto_the_bus_is_watched_live",
            live::replay_onto_the_bus_is_watched_live,
        ),
        ("readme_examples_over_vcan", readme::examples_over_vcan),
    ];
    let (mut passed, mut failed) = (0, 0);
    for (name, f) in tests {
        if !filters.is_empty() && !filters.iter().any(|f| name.contains(f.as_str())) {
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

#[path = "vcan/live.rs"]
mod live;
#[path = "vcan/readme.rs"]
mod readme;
