//! `--live`: a running `recd sim` watched as Foxglove, Lichtblick or PlotJuggler watch it, by
//! Foxglove's own protocol client (`@foxglove/ws-protocol` over `ws`, in node:
//! `tests/live/client.cjs`), whose messages are decoded with the schemas the server advertised;
//! a viewer that stops reading; a busy port. docs/live.md, docs/contract.md §5.1.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// `recd ARGS --live 127.0.0.1:0 --json`, started; its address once its readiness line came,
/// and the channel the rest of its stderr comes on.
struct Run {
    child: Child,
    url: String,
    stderr: mpsc::Receiver<String>,
}

fn start(args: &[&str]) -> Run {
    let mut child = Command::new(hil_tests::recd_path())
        .args(args)
        .args(["--live", "127.0.0.1:0", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("recd starts");
    let (tx, rx) = mpsc::channel();
    let stderr = child.stderr.take().expect("stderr");
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    // The readiness line, not a sleep: clients can connect from then on.
    let url = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("recd says it serves");
        if let Some(url) = line.strip_prefix("recd live: serving ") {
            break url.to_string();
        }
    };
    Run {
        child,
        url,
        stderr: rx,
    }
}

impl Run {
    /// Its summary, after it ended by itself.
    fn summary(self) -> Value {
        let out = self.child.wait_with_output().expect("recd output");
        let rest: Vec<String> = self.stderr.try_iter().collect();
        assert!(out.status.success(), "recd failed: {}", rest.join("\n"));
        serde_json::from_slice(&out.stdout).expect("the summary is JSON")
    }
}

/// `node tests/live/client.cjs URL MODE TOPIC…`, started.
fn client(url: &str, mode: &str, topics: &[&str]) -> Child {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/live/client.cjs");
    Command::new("node")
        .arg(script)
        .args([url, mode])
        .args(topics)
        .env("NODE_PATH", hil_tests::log_read::js_readers())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("node runs")
}

fn ns(v: &Value) -> u64 {
    v.as_str().expect("a time").parse().expect("ns")
}

/// A viewer connected to `recd sim --realtime --live` for its 5 s (from when node is up: the
/// viewer must connect within 3 s) gets what the log has, as
/// the MCAP log has it: every topic of the log advertised under its log schema, the server's
/// clock (capability `time`) on simulated time; `/plant` and `/firmware/status` at 100 Hz of
/// simulated time with none missing (each message 10 ms after the one before), decoded as the
/// log schema says (the piston speed's rms over the samples within 15% of the run's own over
/// every tick; the firmware Active without faults); `/run/params`, published before the viewer
/// came, latched; the run's summary as the last document, at the run's end (t = 5 s); then the
/// connection closes, and the client, which reads until then, ends by itself.
#[test]
fn a_viewer_sees_the_run_in_simulated_time() {
    let run = start(&["sim", "--duration", "5", "--realtime", "--no-rt-priority"]);
    let topics = [
        "/plant",
        "/firmware/status",
        "/firmware/state",
        "/run/params",
        "/run/summary",
    ];
    let viewer = client(&run.url, "read", &topics);
    let summary = run.summary();
    let out = viewer.wait_with_output().expect("client output");
    assert!(out.status.success(), "the client ended with {}", out.status);
    let seen: Value = serde_json::from_slice(&out.stdout).expect("client JSON");

    assert_eq!(seen["capabilities"], serde_json::json!(["time"]));
    let advertised = seen["channels"].as_array().expect("channels");
    let logged: Vec<_> = recd_engine::log::TOPICS
        .iter()
        .filter(|t| t.name != recd_engine::log::topics::BUS.name)
        .collect();
    assert_eq!(advertised.len(), logged.len(), "{advertised:?}");
    for t in logged {
        let c = advertised
            .iter()
            .find(|c| c["topic"] == t.name)
            .unwrap_or_else(|| panic!("{} advertised", t.name));
        assert_eq!(c["encoding"], t.message_encoding, "{}", t.name);
        assert_eq!(c["schemaName"], t.schema.name, "{}", t.name);
        assert_eq!(c["schemaEncoding"], t.schema.encoding, "{}", t.name);
    }

    for topic in ["/plant", "/firmware/status"] {
        let t = &seen["topics"][topic];
        let count = t["count"].as_u64().expect("count");
        let span_ns = ns(&t["last_ns"]) - ns(&t["first_ns"]);
        eprintln!("{topic}: {count} messages over {span_ns} ns of simulated time");
        assert!(count >= 200, "{topic}: {count} messages in 5 s");
        assert_eq!(span_ns % 10_000_000, 0, "{topic}: a 10 ms grid");
        assert_eq!(span_ns / 10_000_000 + 1, count, "{topic}: none missing");
    }
    let plant = &seen["topics"]["/plant"];
    let speeds: Vec<f64> = plant["values"]
        .as_array()
        .expect("speeds")
        .iter()
        .map(|v| v.as_f64().expect("a decoded f32"))
        .collect();
    let rms = (speeds.iter().map(|v| v * v).sum::<f64>() / speeds.len() as f64).sqrt();
    let whole = summary["rms_piston_speed_mps"].as_f64().expect("rms");
    eprintln!("rms piston speed: live {rms:.4} m/s, the run's {whole:.4} m/s");
    assert!((rms / whole - 1.0).abs() < 0.15, "{rms} vs {whole}");
    assert_eq!(
        seen["last_time_ns"], plant["last_ns"],
        "the clock is the plant's"
    );
    let status = &seen["topics"]["/firmware/status"]["first"];
    assert_eq!(status["state"], 2, "Active: {status}");
    assert_eq!(status["faults"], 0, "{status}");
    assert_eq!(seen["topics"]["/firmware/state"]["first"]["to"], 2);

    let params = &seen["topics"]["/run/params"];
    assert_eq!(params["count"], 1);
    assert_eq!(params["first"]["command"], "sim");
    let end = &seen["topics"]["/run/summary"];
    assert_eq!(end["count"], 1);
    assert_eq!(ns(&end["first_ns"]), 5_000_000_000);
    assert_eq!(end["first"]["sim_time_s"].as_f64(), Some(5.0));
    assert_eq!(summary["sim_time_s"].as_f64(), Some(5.0));

    let live = &summary["live"];
    assert_eq!(live["clients"], 1, "{live}");
    assert_eq!(live["client_drops"], 0, "{live}");
    assert!(live["address"].as_str().is_some_and(is_a_chosen_local_port));
}

fn is_a_chosen_local_port(address: &str) -> bool {
    address.starts_with("127.0.0.1:") && !address.ends_with(":0")
}

/// A viewer that subscribes to everything, the raw frames included, and then stops reading
/// does not hold the loop back: the run keeps the real-time loop's own bounds (those of
/// `realtime_loop_holds_its_deadlines` in tests/cli.rs: median tick under 100 µs late, at most
/// 10% of ticks missing their deadline, a run with a tick 20 ms late run again), its physics is
/// the lockstep run's bit for bit, and it ends on time although that viewer never reads again.
#[test]
fn a_viewer_that_stops_reading_does_not_hold_the_loop() {
    let json = |out: std::process::Output| -> Value {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("JSON")
    };
    let lockstep = json(hil_tests::recd(&["sim", "--duration", "4", "--json"]));
    let what = "real time with a stalled viewer, disturbed by stalls of this machine";
    let v = hil_tests::retry::real_time_attempts(what, |attempt| {
        let run = start(&["sim", "--duration", "4", "--realtime", "--no-rt-priority"]);
        let mut viewer = client(
            &run.url,
            "stall",
            &[
                "/plant",
                "/firmware/status",
                "/can/host_to_firmware",
                "/can/firmware_to_host",
            ],
        );
        let v = run.summary();
        let _ = viewer.kill();
        let _ = viewer.wait();
        let worst_ms = v["loop_lateness_us"]["max"].as_f64().expect("max") / 1e3;
        eprintln!(
            "stalled viewer, attempt {attempt}: lateness {} µs, {} deadline misses, live {}",
            v["loop_lateness_us"], v["deadline_misses"], v["live"]
        );
        if worst_ms < 20.0 {
            Ok(v)
        } else {
            Err(format!("worst tick {worst_ms:.1} ms late"))
        }
    });
    let p50 = v["loop_lateness_us"]["p50"].as_f64().expect("p50");
    assert!(p50 < 100.0, "median tick {p50} µs late");
    let misses = v["deadline_misses"].as_u64().expect("misses");
    assert!(
        misses <= 400,
        "{misses} of 4000 ticks missed their deadline"
    );
    assert_eq!(v["live"]["clients"], 1);
    assert!(v["live"]["messages_published"].as_u64().expect("count") > 4000);
    for key in ["rms_piston_speed_mps", "harvested_energy_j", "frames_sent"] {
        assert_eq!(v[key], lockstep[key], "{key}");
    }
}

/// Lockstep with `--live` paces nothing (no viewer: the run goes as fast as it can, faster than
/// real time) and its physics is that of the run without it; the summary says what was served.
#[test]
fn lockstep_with_live_is_not_paced() {
    let plain = hil_tests::recd(&["sim", "--duration", "30", "--json"]);
    assert!(plain.status.success());
    let plain: Value = serde_json::from_slice(&plain.stdout).expect("JSON");
    let live = start(&["sim", "--duration", "30"]).summary();
    let factor = live["realtime_factor"].as_f64().expect("factor");
    eprintln!("lockstep with --live: {factor:.1} times real time");
    assert!(factor > 2.0, "paced: {factor}");
    for key in ["rms_piston_speed_mps", "harvested_energy_j", "frames_sent"] {
        assert_eq!(live[key], plain[key], "{key}");
    }
    assert_eq!(live["live"]["clients"], 0);
    assert!(plain["live"].is_null());
}

/// A port another process holds, an address not of this machine, and a malformed address exit
/// 2 naming `--live` before the run starts: no log file is written.
#[test]
fn an_address_that_cannot_be_served_is_refused_before_the_run() {
    let held = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let busy = held.local_addr().expect("addr").to_string();
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("run.mcap");
    let log = log.to_str().expect("utf-8");
    for (address, says) in [
        (busy.as_str(), "in use"),
        ("192.0.2.1:8765", "cannot serve"),
        ("localhost", "ADDR:PORT"),
    ] {
        let out = hil_tests::recd(&["sim", "--duration", "1", "--log", log, "--live", address]);
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("--live {address}: {err}");
        assert_eq!(out.status.code(), Some(2), "{address}: {err}");
        assert!(err.contains("--live"), "{address}: {err}");
        assert!(err.contains(says), "{address}: {err}");
        assert!(
            !std::path::Path::new(log).exists(),
            "{address}: a log written"
        );
    }
    // A replay without a bus runs nothing to watch.
    let out = hil_tests::recd(&["replay", "run.mcap", "--verify", "--live"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--live") && err.contains("bus"), "{err}");
}
