//! Logs and replay (issue 5): MCAP and candump written during a run, read back by independent
//! readers (the `mcap` Python package, python-can), and `replay --verify` as a regression check.

mod common;

use common::{recd, s};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("recd-log-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    d
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

/// A Python with the independent readers (the `mcap` package and python-can; see
/// [`common::python`]).
fn python_with_readers() -> &'static Path {
    static PYTHON: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PYTHON.get_or_init(|| common::python("py-readers"))
}

fn python(code: &str, arg: &Path) -> String {
    let out = Command::new(python_with_readers())
        .args(["-c", code, s(arg)])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A 10-minute NEDC run, logged both ways, replays with zero mismatches; a flipped bit in one
/// outbound payload is caught and named; both files read back by independent readers.
#[test]
fn ten_minute_nedc_log_replays_and_is_readable_by_others() {
    let d = dir();
    let (mcap, candump) = (d.join("nedc.mcap"), d.join("nedc.log"));
    let o = recd(&[
        "sim",
        "--cycle",
        "nedc",
        "--duration",
        "600",
        "--log",
        s(&mcap),
        "--candump",
        s(&candump),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = json(&o);
    assert_eq!(run["log_dropped_records"], 0);

    for log in [&mcap, &candump] {
        let o = recd(&["replay", s(log), "--verify", "--json"]);
        assert!(
            o.status.success(),
            "{}: {}",
            log.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        let r = json(&o);
        assert_eq!(r["mismatches"], 0, "{r}");
        assert_eq!(r["ticks"], 600_000);
        // Every frame the host sent and received is in the log, its clock frames (one a tick)
        // included.
        assert_eq!(run["sim_clock_frames"], 600_000);
        let frames = run["frames_sent"].as_u64().expect("n")
            + run["frames_received"].as_u64().expect("n")
            + run["sim_clock_frames"].as_u64().expect("n");
        assert_eq!(
            r["frames_in"].as_u64().expect("n") + r["frames_out"].as_u64().expect("n"),
            frames
        );
    }

    // Independent MCAP reader: every message readable, the same count recd recovers.
    let n_py: u64 = python(
        "import sys\nfrom mcap.reader import make_reader\nr = make_reader(open(sys.argv[1], 'rb'))\nprint(sum(1 for _ in r.iter_messages()))",
        &mcap,
    )
    .trim()
    .parse()
    .expect("count");
    let ours = json(&recd(&["replay", s(&mcap), "--json"]));
    assert_eq!(n_py, ours["messages_recovered"].as_u64().expect("n"));
    // Topics and schemas a viewer needs.
    let topics = python(
        "import sys\nfrom mcap.reader import make_reader\nr = make_reader(open(sys.argv[1], 'rb'))\ns = r.get_summary()\nprint(sorted((c.topic, s.schemas[c.schema_id].encoding) for c in s.channels.values()))",
        &mcap,
    );
    for t in [
        "/can/host_to_firmware",
        "/can/firmware_to_host",
        "/plant",
        "/firmware/status",
        "/run/params",
        "/run/summary",
    ] {
        assert!(topics.contains(t), "{t} missing: {topics}");
    }

    // python-can reads the candump file as recd does: same frames, same times.
    let py = python(
        "import sys, can\nfor m in can.LogReader(sys.argv[1]):\n    print('%d %03X %s' % (round(m.timestamp * 1e6), m.arbitration_id, m.data.hex().upper()))",
        &candump,
    );
    let text = std::fs::read_to_string(&candump).expect("read");
    let mut n = 0;
    for (line, py_line) in text.lines().zip(py.lines()) {
        let (t, f) = recd_engine::log::candump::parse_line(line).expect("recd parses");
        let ours = format!(
            "{t} {:03X} {}",
            f.id.raw(),
            f.payload()
                .iter()
                .map(|b| format!("{b:02X}"))
                .collect::<String>()
        );
        assert_eq!(ours, py_line);
        n += 1;
    }
    assert_eq!(n, text.lines().count());
    assert_eq!(n, py.lines().count());

    // One bit flipped in one outbound payload (a LOAD_COMMAND in the middle): caught, named.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let k = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.contains(" 100#"))
        .nth(300_000)
        .map(|(i, _)| i)
        .expect("a LOAD_COMMAND");
    let hash = lines[k].find('#').expect("#");
    let digit = lines[k].as_bytes()[hash + 1];
    let flipped = if digit == b'0' { '1' } else { '0' };
    lines[k].replace_range(hash + 1..hash + 2, &flipped.to_string());
    let bad = d.join("flipped.log");
    std::fs::write(&bad, lines.join("\n") + "\n").expect("write");
    let o = recd(&["replay", s(&bad), "--verify"]);
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("id 100") && out.contains("1 mismatches"),
        "{out}"
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("id 100"), "{err}");
}

/// A log's `/firmware/status` and `/firmware/state` messages: (time µs, bytes) each.
type Messages = Vec<(u64, Vec<u8>)>;

fn firmware_topics(log: &Path) -> (Messages, Messages) {
    use recd_log::messages::Message;
    let (mut status, mut state) = (Vec::new(), Vec::new());
    recd_log::messages::for_each(std::fs::File::open(log).expect("log"), |m| {
        if let Message::Other { t_us, topic, data } = m {
            match topic {
                "/firmware/status" => status.push((t_us, data.to_vec())),
                "/firmware/state" => state.push((t_us, data.to_vec())),
                _ => {}
            }
        }
    })
    .expect("reads");
    (status, state)
}

/// The log carries its configuration: replaying with another voltage limit or status period
/// reports the mismatches it causes; the logged one reports none.
#[test]
fn replay_with_changed_parameters_reports_mismatches() {
    let d = dir();
    let mcap = d.join("params.mcap");
    // A harvest run on a rough road: terminal voltages reach tens of volts.
    let o = recd(&[
        "sim",
        "--road",
        "D",
        "--speed",
        "80",
        "--controller",
        "harvest",
        "--duration",
        "20",
        "--log",
        s(&mcap),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = d.join("again.mcap");
    let o = recd(&["replay", s(&mcap), "--verify", "--json", "--log", s(&again)]);
    assert!(o.status.success());
    assert_eq!(json(&o)["mismatches"], 0);
    // The re-run's log decodes the firmware's statuses as the run's log did: the same
    // messages at the same times, and the same state changes.
    let (ran, rerun) = (firmware_topics(&mcap), firmware_topics(&again));
    eprintln!(
        "statuses {} / {}, state changes {} / {}",
        ran.0.len(),
        rerun.0.len(),
        ran.1.len(),
        rerun.1.len()
    );
    assert!(ran.0.len() >= 1900, "{} statuses in 20 s", ran.0.len());
    assert_eq!(rerun.0.len(), ran.0.len());
    assert!(
        rerun.0 == ran.0,
        "the re-run's /firmware/status differs from the run's"
    );
    assert!(!ran.1.is_empty());
    assert_eq!(rerun.1, ran.1, "/firmware/state");
    // The re-run's own log replays too, with the same frames.
    let o = recd(&["replay", s(&again), "--verify", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = json(&o);
    assert_eq!(r["mismatches"], 0);
    assert_eq!(r["ticks"], 20_000);
    for (name, toml) in [
        ("limit.toml", "[firmware]\nvoltage_limit_v = 20.0\n"),
        ("status.toml", "[firmware]\nstatus_period_ms = 20\n"),
    ] {
        let p = d.join(name);
        std::fs::write(&p, toml).expect("write");
        let o = recd(&["replay", s(&mcap), "--verify", "--params", s(&p), "--json"]);
        assert_eq!(o.status.code(), Some(1), "{name}");
        let r = json(&o);
        assert!(r["mismatches"].as_u64().expect("n") > 0, "{name}: {r}");
        assert!(!r["first_mismatches"].as_array().expect("list").is_empty());
    }
}

/// A run killed with SIGKILL leaves a log from which a standard reader, and `recd replay`,
/// recover every message older than about one second.
#[test]
fn sigkilled_run_loses_at_most_the_last_second() {
    let d = dir();
    let mcap = d.join("killed.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(["sim", "--duration", "1000000", "--log", s(&mcap), "--json"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("starts");
    // Let it log for three seconds (the run itself would take days).
    std::thread::sleep(Duration::from_millis(3000));
    assert!(
        child.try_wait().expect("status").is_none(),
        "the run ended before it was killed"
    );
    let kill_wall = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock")
        .as_secs_f64();
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    let r = json(&recd(&["replay", s(&mcap), "--json"]));
    assert!(
        r["truncated"].is_string(),
        "a killed run has no footer: {r}"
    );
    let last = r["last_message_wall_s"].as_f64().expect("wall time");
    // The writer closes its chunk and flushes every 0.5 s of wall time (and whenever a 1 MiB chunk
    // fills): at most 1 s lost, however loaded the machine (measured here: 0.01–0.03 s).
    eprintln!(
        "SIGKILL: the last message recovered is {:.3} s older than the kill",
        kill_wall - last
    );
    assert!(
        kill_wall - last <= 1.0,
        "the last recovered message is {:.2} s older than the kill",
        kill_wall - last
    );
    assert!(r["messages_recovered"].as_u64().expect("n") > 10_000);
    // The standard reader agrees (streaming, without the missing summary).
    let n_py: u64 = python(
        "import sys\nfrom mcap.stream_reader import StreamReader\nfrom mcap.records import Message\nn = 0\ntry:\n    for rec in StreamReader(open(sys.argv[1], 'rb'), skip_magic=False).records:\n        n += isinstance(rec, Message)\nexcept Exception:\n    pass\nprint(n)",
        &mcap,
    )
    .trim()
    .parse()
    .expect("count");
    assert_eq!(n_py, r["messages_recovered"].as_u64().expect("n"));
    // And replay --verify works on what was recovered.
    let o = recd(&["replay", s(&mcap), "--verify", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&o)["mismatches"], 0);
}

#[test]
fn bad_logs_are_bad_input() {
    let d = dir();
    let p = d.join("garbage.log");
    std::fs::write(
        &p,
        "(1700000000.000000) vcan0 110#0102\nthis is not candump\n",
    )
    .expect("write");
    let o = recd(&["replay", s(&p), "--verify"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("line 2"));
    let o = recd(&["replay", "/nonexistent/x.mcap"]);
    assert_eq!(o.status.code(), Some(2));
    let o = recd(&["sim", "--duration", "1", "--log", "/nonexistent/dir/x.mcap"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/dir/x.mcap"));
}

/// A verification that checked nothing does not pass: an empty file (or /dev/null) is not a log
/// (exit 2), nor is a `.mcap` file without the MCAP magic; a log with no firmware frames to
/// compare exits 1, saying so.
#[test]
fn verifying_nothing_fails() {
    let d = dir();
    let empty = d.join("EMPTY.mcap");
    std::fs::write(&empty, b"").expect("write");
    for log in [empty.as_path(), Path::new("/dev/null")] {
        let o = recd(&["replay", s(log), "--verify"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", log.display());
        assert!(err.contains("empty"), "{err}");
    }
    let text = d.join("text.mcap");
    std::fs::write(&text, "(1700000000.000000) vcan0 110#0102030405060708\n").expect("write");
    let o = recd(&["replay", s(&text), "--verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("MCAP magic"), "{err}");
    // A candump log of HOST_CONTROL frames only: a log, but nothing the firmware sent.
    let corner = firmware::Corner::default();
    let mut lines = String::new();
    for k in 0..5u8 {
        let hc = recd_engine::devices::host_node::host_control(
            recd_engine::devices::host_node::Controller::Comfort,
            0.0,
            false,
        );
        let f = firmware::protocol::encode(&hc, corner, k);
        recd_engine::log::candump::write_line(&mut lines, u64::from(k) * 10_000_000, "vcan0", &f);
    }
    let host_only = d.join("host-only.log");
    std::fs::write(&host_only, lines).expect("write");
    let o = recd(&["replay", s(&host_only), "--verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("nothing was checked"), "{err}");
}

/// `--verify` re-runs the firmware while it reads the log (one pass, batches of ticks handed to
/// a re-run thread); reading the whole log first (the path `--bus` takes) gives the same report:
/// on a run with faults and resets in it, with another configuration (mismatches), and on a
/// copy of the log cut in the middle of a chunk.
#[test]
fn streamed_and_whole_log_verification_agree() {
    let d = dir();
    let mcap = d.join("agree.mcap");
    let o = recd(&[
        "sim",
        "--duration",
        "30",
        "--inject",
        "crc@5",
        "--inject",
        "overvoltage@12",
        "--log",
        s(&mcap),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&mcap).expect("read");
    let cut = d.join("agree-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).expect("write");
    let limit = d.join("agree-limit.toml");
    std::fs::write(&limit, "[firmware]\nvoltage_limit_v = 5.0\n").expect("write");
    for (log, params) in [(&mcap, None), (&mcap, Some(&limit)), (&cut, None)] {
        let spec = recd_engine::spec::ReplaySpec {
            log: log.clone(),
            verify: true,
            params: params.cloned(),
            ..Default::default()
        };
        let plan = spec.plan().expect("plan");
        let timeless = |streaming: bool| {
            let options = recd_engine::runs::replay::ReplayOptions {
                whole_log: !streaming,
                ..Default::default()
            };
            let mut r = recd_engine::runs::replay::run(&plan, &options).expect("replays");
            (r.wall_time_s, r.read_time_s, r.throughput) = (0.0, 0.0, 0.0);
            r
        };
        let (mut streamed, whole) = (timeless(true), timeless(false));
        assert!(streamed.streamed && !whole.streamed, "{}", log.display());
        streamed.streamed = false;
        assert_eq!(streamed, whole, "{}", log.display());
        assert!(streamed.ticks > 10_000, "{streamed:?}");
        assert_eq!(streamed.mismatches > 0, params.is_some(), "{streamed:?}");
        assert_eq!(streamed.truncated.is_some(), log == &cut, "{streamed:?}");
    }
}

/// The logs of `recd sim` and of `recd replay --log` play in Foxglove's indexed reader
/// (`@mcap/core`'s `McapIndexedReader`, npm): every message counted in the file's statistics is
/// read and decoded by its schema, and a time-range read returns exactly the messages in the range
/// (the bench's and the firmware's logs: `tests/bench_native.rs`, the vcan tests).
#[test]
fn sim_and_replay_logs_play_in_foxglove() {
    let d = dir().join("foxglove");
    std::fs::create_dir_all(&d).expect("dir");
    let (run, rerun) = (d.join("run.mcap"), d.join("rerun.mcap"));
    let o = recd(&[
        "sim",
        "--duration",
        "5",
        "--inject",
        "crc@2",
        "--log",
        s(&run),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = recd(&["replay", s(&run), "--verify", "--log", s(&rerun), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for log in [&run, &rerun] {
        let r = hil_tests::log_read::assert_plays_in_foxglove(log);
        eprintln!("{}: {r:?}", log.display());
        // 5 s at 1 kHz, at least four frames a tick (PHASE_VOLTAGE, PHASE_CURRENT, SIM_CLOCK,
        // LOAD_COMMAND).
        assert!(r.messages > 4 * 5000, "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
