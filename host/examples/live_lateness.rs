//! The real-time loop's tick lateness with and without `--live` (issue 27): `recd sim --realtime`
//! alone, with `--log` (the log writer's thread that also feeds `--live`), with `--live` and no
//! viewer, with `--live` and one viewer that reads everything it subscribed (`/plant`,
//! `/firmware/status`, both raw frame topics), and with `--live` and one viewer that subscribed
//! to the same and then stopped reading; interleaved rounds in one run, so the machine's load is
//! shared alike. The viewer is the test's, `host/tests/live/client.cjs` (node, with the npm
//! packages `cargo xtask setup` installs).
//!
//! `cargo build --release -p host && cargo run --release -p host --example live_lateness -- 30 3`
//! (seconds per run, rounds). As root the loop gets SCHED_FIFO, as the bench runs it.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

fn recd() -> PathBuf {
    let exe = std::env::current_exe().expect("exe");
    let release = exe.parent().and_then(Path::parent).expect("target/release");
    release.join("recd")
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace")
        .to_path_buf()
}

/// A viewer of `url`: `read` or `stall`.
fn viewer(url: &str, mode: &str) -> Child {
    let root = workspace();
    Command::new("node")
        .arg(root.join("host/tests/live/client.cjs"))
        .args([url, mode])
        .args([
            "/plant",
            "/firmware/status",
            "/can/host_to_firmware",
            "/can/firmware_to_host",
        ])
        .env("NODE_PATH", root.join("target/tmp/js-readers/node_modules"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("node runs")
}

/// One real-time run of `seconds` with `extra` flags, served live to a viewer in `mode`, if any.
fn run(seconds: u32, extra: &[&str], mode: Option<&str>) -> Value {
    let duration = seconds.to_string();
    let mut cmd = Command::new(recd());
    cmd.args(["sim", "--realtime", "--duration", &duration, "--json"]);
    cmd.args(extra);
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("recd runs");
    let mut client = None;
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines();
    if extra.contains(&"--live") {
        // The readiness line, then the viewer.
        for line in lines.by_ref().map_while(Result::ok) {
            if let Some(url) = line.strip_prefix("recd live: serving ") {
                client = mode.map(|m| viewer(url, m));
                break;
            }
        }
    }
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).count());
    let out = child.wait_with_output().expect("recd output");
    let _ = rest.join();
    if let Some(mut c) = client {
        let _ = c.kill();
        let _ = c.wait();
    }
    assert!(out.status.success(), "recd failed");
    serde_json::from_slice(&out.stdout).expect("summary")
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seconds: u32 = args.next().map_or(30, |s| s.parse().expect("seconds"));
    let rounds: u32 = args.next().map_or(3, |s| s.parse().expect("rounds"));
    let log = std::env::temp_dir().join("recd-live-lateness.mcap");
    let log = log.to_str().expect("utf-8").to_string();
    let live = ["--live", "127.0.0.1:0"];
    let cases: [(&str, Vec<&str>, Option<&str>); 5] = [
        ("no log, no --live", vec![], None),
        ("--log", vec!["--log", &log], None),
        ("--live, no viewer", live.to_vec(), None),
        ("--live, a viewer reading", live.to_vec(), Some("read")),
        (
            "--live, a viewer that stopped",
            live.to_vec(),
            Some("stall"),
        ),
    ];
    println!("recd sim --realtime --duration {seconds}, {rounds} interleaved rounds");
    for round in 1..=rounds {
        for (name, extra, mode) in &cases {
            let v = run(seconds, extra, *mode);
            let l = &v["loop_lateness_us"];
            let live = &v["live"];
            println!(
                "round {round}  {name:<30} p50 {:>6} us  p99 {:>7} us  max {:>9} us  misses {:>5} of {}  steal {}%  live: {} messages, {} dropped",
                l["p50"],
                l["p99"],
                l["max"],
                v["deadline_misses"],
                seconds * 1000,
                v["cpu_steal_pct"],
                live["messages_published"],
                live["client_drops"],
            );
        }
    }
}
