//! The `recd` binary as a user runs it: exit statuses, messages, JSON schema.

mod common;

use common::{assert_bad_input, json_ok, recd, stderr};
use std::path::PathBuf;

fn temp_file(name: &str, body: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recd-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, body).expect("write");
    path
}

fn shipped_csv() -> String {
    format!(
        "{}/../models/data/rec-damper-fe-10hz.csv",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn sim_json_has_the_spec_keys() {
    let o = recd(&["sim", "--damper", "hydraulic", "--duration", "5", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    for key in [
        "sim_time_s",
        "wall_time_s",
        "realtime_factor",
        "road_class",
        "speed_kmh",
        "cycle",
        "damper",
        "controller",
        "bus",
        "rms_piston_speed_mps",
        "rms_weighted_body_accel_mps2",
        "rms_road_holding",
        "max_road_holding",
        "mean_load_power_w",
        "mean_coil_loss_w",
        "mean_iron_loss_w",
        "mean_damper_power_w",
        "harvested_energy_j",
        "frames_sent",
        "frames_received",
        "e2e_errors",
        "failsafe_events",
        "deadline_misses",
        "loop_lateness_us",
        "bus_load_pct",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["sim_time_s"], 5.0);
    assert_eq!(v["road_class"], "C");
    assert_eq!(v["speed_kmh"], 35.0);
    assert_eq!(v["damper"], "hydraulic");
    // Defaults (docs/contract.md §5.2): ISO C at 35 km/h, 0.583 km in 60 s.
    let o = recd(&["sim", "--damper", "passive:2000", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["sim_time_s"], 60.0);
    assert!((v["distance_m"].as_f64().expect("number") - 35.0 / 3.6 * 60.0).abs() < 1e-6);
}

#[test]
fn nedc_cycle_runs_its_length() {
    let o = recd(&["sim", "--damper", "hydraulic", "--cycle", "nedc", "--json"]);
    let v = json_ok(&o);
    assert_eq!(v["sim_time_s"], 1180.0);
    assert_eq!(v["cycle"], "nedc");
    let km = v["distance_m"].as_f64().expect("number") / 1000.0;
    assert!((km - 11.03).abs() < 0.02, "{km}");
}

#[test]
fn user_cycle_csv_and_its_errors() {
    let good = temp_file(
        "trace.csv",
        "time_s,speed_kmh,road_class\n0,0,B\n10,36,B\n20,36,D\n",
    );
    let o = recd(&["sim", "--cycle", good.to_str().expect("utf8"), "--json"]);
    let v = json_ok(&o);
    assert_eq!(v["sim_time_s"], 20.0);
    assert_eq!(v["cycle"], "trace.csv");
    for (body, needles) in [
        ("time_s,speed_kmh\n0,1\n5,-2\n", vec!["line 3", "speed_kmh"]),
        (
            "time_s,speed_kmh\n0,1\n5,2\n4,2\n",
            vec!["line 4", "time_s", "does not increase"],
        ),
        (
            "time_s,speed_kmh\n0,1\n5,fast\n",
            vec!["line 3", "speed_kmh", "fast"],
        ),
        ("t,speed_kmh\n0,1\n5,2\n", vec!["time_s"]),
    ] {
        let f = temp_file("bad-cycle.csv", body);
        assert_bad_input(
            &recd(&["sim", "--cycle", f.to_str().expect("utf8")]),
            &needles,
        );
    }
}

#[test]
fn bad_sim_arguments_exit_2() {
    assert_bad_input(&recd(&["sim", "--road", "Z"]), &["--road", "Z"]);
    assert_bad_input(
        &recd(&["sim", "--damper", "passive:soft"]),
        &["--damper", "soft"],
    );
    assert_bad_input(&recd(&["sim", "--damper", "passive:-5"]), &["--damper"]);
    assert_bad_input(&recd(&["sim", "--damper", "magic"]), &["--damper", "magic"]);
    assert_bad_input(&recd(&["sim", "--duration=-1"]), &["--duration"]);
    assert_bad_input(&recd(&["sim", "--speed", "nan"]), &["--speed"]);
    assert_bad_input(
        &recd(&["sim", "--cycle", "/nonexistent/cycle.csv"]),
        &["/nonexistent/cycle.csv"],
    );
    assert_bad_input(&recd(&["sim", "--frobnicate"]), &["--frobnicate"]);
    let p = temp_file("bad.toml", "[rec]\nr_i_ohm = -3.0\n");
    assert_bad_input(
        &recd(&["sim", "--params", p.to_str().expect("utf8")]),
        &["rec.r_i_ohm"],
    );
    let p = temp_file("garbage.toml", "[rec\n");
    assert_bad_input(
        &recd(&["sim", "--params", p.to_str().expect("utf8")]),
        &["garbage.toml"],
    );
}

#[test]
fn calibrate_shipped_table_json_and_round_trip_into_sim() {
    let out = std::env::temp_dir().join(format!("recd-cal-{}.toml", std::process::id()));
    let o = recd(&[
        "calibrate",
        &shipped_csv(),
        "--json",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let v = json_ok(&o);
    for key in [
        "k_e_vs_per_m",
        "c_iron_ns_per_m",
        "r_i_ohm",
        "inductance_h",
        "rms_rel_error",
        "points",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let points = v["points"].as_array().expect("array");
    assert_eq!(points.len(), 12);
    for p in points {
        assert!(
            p.get("measured_damping_ns_per_m").is_some()
                && p.get("fitted_damping_ns_per_m").is_some()
        );
    }
    // The FE damper's winding realises the paper's R_i = 16.667 Ω to a whole turn per coil, and
    // the reduced model fits the FE table within 1% (docs/contract.md §2.6).
    let r_i = v["r_i_ohm"].as_f64().expect("number");
    assert!((r_i / 16.667 - 1.0).abs() < 0.01, "{r_i}");
    assert!(v["rms_rel_error"].as_f64().expect("number") < 0.01);
    let toml_text = std::fs::read_to_string(&out).expect("written");
    assert!(toml_text.contains("[rec]") && toml_text.contains("k_e_vs_per_m"));
    let o = recd(&[
        "sim",
        "--duration",
        "1",
        "--params",
        out.to_str().expect("utf8"),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = recd(&["calibrate", &shipped_csv()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("K_e"));
}

#[test]
fn malformed_fe_tables_exit_2_naming_row_and_column() {
    let cases = [
        (
            "load_resistance_ohm,load_power_w\n0,1\n1,2\n2,3\n",
            vec!["damping_ns_per_m", "line 1"],
        ),
        (
            "load_resistance_ohm,damping_ns_per_m\n0,3000\n5,n/a\n10,2000\n",
            vec!["line 3", "damping_ns_per_m", "n/a"],
        ),
        (
            "load_resistance_ohm,damping_ns_per_m\n0,3000\n-5,2500\n10,2000\n",
            vec!["line 3", "load_resistance_ohm", "negative"],
        ),
        (
            "load_resistance_ohm,damping_ns_per_m\n0,3000\n5,2500\n",
            vec!["2 data row", "3 parameters"],
        ),
    ];
    for (body, needles) in cases {
        let f = temp_file("fe.csv", body);
        assert_bad_input(&recd(&["calibrate", f.to_str().expect("utf8")]), &needles);
    }
    assert_bad_input(
        &recd(&["calibrate", "/nonexistent/fe.csv"]),
        &["/nonexistent/fe.csv"],
    );
}

#[test]
fn params_prints_parseable_defaults() {
    let o = recd(&["params"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let f = temp_file("defaults.toml", &text);
    let o = recd(&[
        "sim",
        "--duration",
        "1",
        "--params",
        f.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn rec_closed_loop_from_the_command_line() {
    let o = recd(&["sim", "--duration", "3", "--inject", "crc@1.5", "--json"]);
    let v = json_ok(&o);
    assert_eq!(v["damper"], "rec");
    assert_eq!(v["controller"], "comfort");
    assert_eq!(v["bus"], "loopback");
    let events = v["failsafe_events"].as_array().expect("list");
    assert_eq!(events.len(), 1);
    assert!(events[0]["fault"].as_str().expect("name").contains("e2e"));
    assert!(events[0]["latency_ms"].as_f64().expect("number") <= 10.0);
    assert!(v["e2e_errors"].as_u64().expect("count") > 0);
    let o = recd(&[
        "sim",
        "--duration",
        "2",
        "--controller",
        "blend:0.3",
        "--corner",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("blend:0.3"));
}

#[test]
fn bad_closed_loop_arguments_exit_2() {
    assert_bad_input(
        &recd(&["sim", "--controller", "blend:2"]),
        &["--controller", "between 0 and 1"],
    );
    assert_bad_input(
        &recd(&["sim", "--controller", "lazy"]),
        &["--controller", "lazy"],
    );
    assert_bad_input(&recd(&["sim", "--inject", "melt@3"]), &["--inject", "melt"]);
    assert_bad_input(
        &recd(&["sim", "--inject", "crc"]),
        &["--inject", "FAULT@SECONDS"],
    );
    assert_bad_input(&recd(&["sim", "--corner", "7"]), &["--corner", "7"]);
    assert_bad_input(
        &recd(&["sim", "--damper", "hydraulic", "--inject", "crc@1"]),
        &["--inject", "--damper rec"],
    );
    let p = temp_file("fw.toml", "[firmware]\nvoltage_limit_v = 500.0\n");
    assert_bad_input(
        &recd(&["sim", "--params", p.to_str().expect("utf8")]),
        &["voltage_limit_v", "overvoltage_v"],
    );
    let p = temp_file("fw2.toml", "[firmware]\nsensor_timeout = 5\n");
    assert_bad_input(
        &recd(&["sim", "--params", p.to_str().expect("utf8")]),
        &["sensor_timeout"],
    );
}

#[test]
fn firmware_limits_from_params_take_effect() {
    // A 2 ms sensor timeout trips sooner than the default 5 ms.
    let p = temp_file("fast.toml", "[firmware]\nsensor_timeout_ms = 2\n");
    let o = recd(&[
        "sim",
        "--duration",
        "2",
        "--inject",
        "sensor-silent@1",
        "--params",
        p.to_str().expect("utf8"),
        "--json",
    ]);
    let v = json_ok(&o);
    let latency = v["failsafe_events"][0]["latency_ms"]
        .as_f64()
        .expect("event");
    assert!(latency <= 4.0, "{latency}");
    let o = recd(&[
        "sim",
        "--duration",
        "2",
        "--inject",
        "sensor-silent@1",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let default_latency = v["failsafe_events"][0]["latency_ms"]
        .as_f64()
        .expect("event");
    assert!(default_latency > latency);
}

#[test]
fn stage_timeout_from_params_takes_effect() {
    // A dead firmware: the stage shorts once its command timeout has passed, 5 ms by default
    // (docs/contract.md §4.4), 20 ms when `[stage] command_timeout_ms = 20`.
    let latency = |extra: &[&str]| {
        let mut args = vec![
            "sim",
            "--duration",
            "2",
            "--inject",
            "firmware-silent@1",
            "--json",
        ];
        args.extend_from_slice(extra);
        let o = recd(&args);
        let v = json_ok(&o);
        assert_eq!(v["failsafe_events"][0]["fault"], "stage_timeout", "{v}");
        v["failsafe_events"][0]["latency_ms"]
            .as_f64()
            .expect("event")
    };
    let default_ms = latency(&[]);
    assert!((5.0..=6.0).contains(&default_ms), "{default_ms}");
    let p = temp_file("slow-stage.toml", "[stage]\ncommand_timeout_ms = 20\n");
    let slow_ms = latency(&["--params", p.to_str().expect("utf8")]);
    assert!((20.0..=21.0).contains(&slow_ms), "{slow_ms}");
    // Zero, and unknown keys, are bad input.
    for (name, text) in [
        ("zero-stage.toml", "[stage]\ncommand_timeout_ms = 0\n"),
        ("typo-stage.toml", "[stage]\ncommand_timeout = 5\n"),
    ] {
        let p = temp_file(name, text);
        let o = recd(&[
            "sim",
            "--duration",
            "1",
            "--params",
            p.to_str().expect("utf8"),
        ]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        assert!(stderr(&o).contains("stage"), "{name}: {}", stderr(&o));
    }
}

/// The lockstep and host-loss options of the bus processes are checked before any bus is
/// opened (so this runs without CAN): a bound of zero, and a lockstep bench without a rig bus of
/// its own, are bad input naming the option.
#[test]
fn bad_lockstep_options_exit_2() {
    assert_bad_input(
        &recd(&["firmware", "--bus", "vcan0", "--host-lost-ms", "0"]),
        &["--host-lost-ms"],
    );
    assert_bad_input(
        &recd(&["firmware", "--bus", "vcan0", "--sample-timeout-ms=-1"]),
        &["--sample-timeout-ms"],
    );
    // One lockstep run needs the lockstep clock: a real-time firmware has no runs to end.
    assert_bad_input(
        &recd(&["firmware", "--bus", "vcan0", "--once"]),
        &["--once", "--lockstep"],
    );
    let bench = ["bench", "--bus", "vcan0", "--profile", "sine:4.5:15"];
    assert_bad_input(
        &recd(&[&bench[..], &["--lockstep"]].concat()),
        &["--lockstep", "--rig-bus"],
    );
    assert_bad_input(
        &recd(&[&bench[..], &["--lockstep", "--rig-bus", "vcan0"]].concat()),
        &["--lockstep", "--rig-bus"],
    );
    assert_bad_input(
        &recd(&[&bench[..], &["--rig-bus", "vcan1", "--rig-lost-ms", "0"]].concat()),
        &["--rig-lost-ms"],
    );
    assert_bad_input(
        &recd(&["rig-sim", "--bus", "vcan0", "--command-wait-ms", "0"]),
        &["--command-wait-ms"],
    );
    assert_bad_input(
        &recd(&["rig-sim", "--bus", "vcan0", "--host-lost-ms", "nan"]),
        &["--host-lost-ms"],
    );
}

/// In lockstep the host ends its part of every tick with SIM_CLOCK carrying the tick's time
/// (read back from the candump log with the protocol's decoder); a real-time run sends none.
#[test]
fn lockstep_announces_each_tick_last() {
    use firmware::protocol::{decode, Kind, Message};
    let log = temp_file("clock.log", "");
    let o = recd(&[
        "sim",
        "--duration",
        "0.05",
        "--candump",
        log.to_str().expect("utf8"),
        "--json",
    ]);
    let v = json_ok(&o);
    assert_eq!(v["sim_clock_frames"], 50);
    let corner = firmware::Corner::default();
    let text = std::fs::read_to_string(&log).expect("log");
    let mut clocks = Vec::new();
    let mut host_frames_since_clock = 0;
    let mut t0 = None;
    for line in text.lines() {
        let (t_us, frame) = recd_engine::log::candump::parse_line(line).expect("candump");
        let kind = Kind::from_id(frame.id, corner).expect("a frame of ours");
        if kind == Kind::SimClock {
            let Ok(Message::SimClock(c)) = decode(&frame, corner).map(|d| d.message) else {
                panic!("a bad clock frame: {line}");
            };
            let t0 = *t0.get_or_insert(t_us);
            assert_eq!(c.time_us, t_us - t0, "the clock carries its tick's time");
            assert!(!c.end);
            assert!(
                host_frames_since_clock >= 2,
                "the sample precedes the clock"
            );
            clocks.push(c.time_us);
            host_frames_since_clock = 0;
        } else if kind.firmware_input() {
            host_frames_since_clock += 1;
        }
    }
    let expected: Vec<u64> = (0..50).map(|k| k * 1000).collect();
    assert_eq!(clocks, expected);
    assert_eq!(host_frames_since_clock, 0, "every tick ends with its clock");
}

/// docs/contract.md §5.2: RUST_LOG controls tracing output, on stderr; `--json` stays valid JSON on
/// stdout.
#[test]
fn rust_log_traces_on_stderr_and_json_stays_clean() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(["sim", "--duration", "0.5", "--json"])
        .env("RUST_LOG", "debug")
        .output()
        .expect("recd runs");
    assert!(out.status.success(), "{out:?}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(v["sim_time_s"], 0.5);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("DEBUG") && err.contains("command=\"sim\"") && err.contains("start"),
        "{err}"
    );
    // Without RUST_LOG: only warnings, and a plain lockstep run has none.
    let quiet = std::process::Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(["sim", "--duration", "0.5", "--json"])
        .env_remove("RUST_LOG")
        .output()
        .expect("recd runs");
    assert!(quiet.status.success());
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
}

/// Real time where time is real (this machine, not the emulated guest): `recd sim --realtime` on
/// the loopback bus keeps wall-clock pace (real-time factor 0.9–1.05), its median tick is less
/// than 100 µs late and at most 10% of its ticks miss their deadline (measured: 1–2% in a
/// release build, 5% in a debug build, beside the other CLI tests), no command is missed, and
/// the physics is the lockstep run's bit for bit (the firmware is in process: lateness moves
/// the ticks in wall time, not in simulated time). A run that a stall of this machine disturbed
/// (a tick more than 20 ms late) is run again; every attempt is printed, two disturbed fail
/// (`hil_tests::retry`).
#[test]
fn realtime_loop_holds_its_deadlines() {
    let run = |extra: &[&str]| {
        let mut args = vec!["sim", "--duration", "2", "--json"];
        args.extend_from_slice(extra);
        json_ok(&recd(&args))
    };
    let lockstep = run(&[]);
    let what = "real time disturbed by stalls of this machine";
    let v = hil_tests::retry::real_time_attempts(what, |attempt| {
        let v = run(&["--realtime", "--no-rt-priority"]);
        let worst_ms = v["loop_lateness_us"]["max"].as_f64().expect("max") / 1e3;
        eprintln!(
            "real time, attempt {attempt}: lateness {} µs, {} deadline misses, {} missed commands, CPU steal {}%",
            v["loop_lateness_us"], v["deadline_misses"], v["missed_commands"], v["cpu_steal_pct"]
        );
        if worst_ms < 20.0 {
            Ok(v)
        } else {
            Err(format!("worst tick {worst_ms:.1} ms late"))
        }
    });
    let rt = v["realtime_factor"].as_f64().expect("rtf");
    assert!((0.9..1.05).contains(&rt), "real-time factor {rt}");
    let p50 = v["loop_lateness_us"]["p50"].as_f64().expect("p50");
    assert!(p50 < 100.0, "median tick {p50} µs late");
    let misses = v["deadline_misses"].as_u64().expect("misses");
    assert!(
        misses <= 200,
        "{misses} of 2000 ticks missed their deadline"
    );
    assert_eq!(v["missed_commands"], 0);
    // The steal over the run is reported beside the misses (Linux has /proc/stat); lockstep
    // has none.
    let steal = v["cpu_steal_pct"]
        .as_f64()
        .expect("a real-time run reports its steal");
    assert!((0.0..=100.0).contains(&steal), "steal {steal}%");
    assert!(lockstep["cpu_steal_pct"].is_null());
    assert!(v["failsafe_events"].as_array().expect("list").is_empty());
    for key in [
        "rms_piston_speed_mps",
        "rms_weighted_body_accel_mps2",
        "harvested_energy_j",
    ] {
        assert_eq!(v[key], lockstep[key], "{key}");
    }
}
