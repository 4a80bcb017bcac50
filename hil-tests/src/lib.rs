//! Helpers for the whole-system tests over vcan: locating the `recd` binary, running it as a
//! process, reading its JSON, and a raw socket to put frames on the bus.
//!
//! What it must never do: pass a test that did not run. Without vcan the tests re-run
//! themselves inside the qemu guest (`hil-tests/guest-run`); if that cannot boot, they fail.

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};

/// The `recd` binary of the same build (`target/<profile>/recd`, next to `deps/`).
pub fn recd_path() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let dir = exe
        .parent()
        .and_then(|p| p.parent())
        .expect("target/<profile>");
    let path = dir.join("recd");
    assert!(
        path.exists(),
        "{} not found: build it first (`cargo build --release -p host`, or run the whole `cargo test --release --workspace`)",
        path.display()
    );
    path
}

/// Runs `recd ARGS` to completion.
pub fn recd(args: &[&str]) -> Output {
    Command::new(recd_path())
        .args(args)
        .output()
        .expect("recd runs")
}

/// Starts `recd ARGS` in the background (stdout piped for its JSON).
pub fn spawn_recd(args: &[&str]) -> Child {
    Command::new(recd_path())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("recd starts")
}

/// Parses a successful run's JSON.
pub fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "recd failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

/// Sends SIGTERM to a child and returns its output.
pub fn terminate(child: Child) -> Output {
    let pid = child.id();
    let _ = Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status();
    child.wait_with_output().expect("child exits")
}

/// Starts `recd firmware` on `iface` for `corner` and waits until it listens.
pub fn start_firmware(iface: &str, corner: u8) -> Child {
    let c = corner.to_string();
    let child = spawn_recd(&[
        "firmware",
        "--bus",
        iface,
        "--corner",
        &c,
        "--sample-timeout-ms",
        "1000",
        "--json",
    ]);
    // It opens its socket at once; give the process a moment to get there.
    std::thread::sleep(std::time::Duration::from_millis(300));
    child
}

/// Whether `iface` exists here.
pub fn have_iface(iface: &str) -> bool {
    std::path::Path::new("/sys/class/net").join(iface).exists()
}

/// Keys of a sim summary that depend on the machine, not on the run.
pub const MACHINE_KEYS: [&str; 5] = [
    "wall_time_s",
    "realtime_factor",
    "bus",
    "round_trip_us",
    "missed_commands",
];

/// The summary without the machine-dependent keys.
pub fn physics_of(v: &serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    let mut m = v.as_object().expect("object").clone();
    for k in MACHINE_KEYS {
        m.remove(k);
    }
    m
}
