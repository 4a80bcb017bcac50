//! `recd replay --bus --live` over vcan (issue 27): a run's log played to a `recd firmware` on
//! the bus while a viewer (`hil_tests::live_viewer`, a ws-protocol client written from the
//! specification) watches the re-run.

use super::{sim, BUS};
use hil_tests::live_viewer::{free_port, viewer};
use hil_tests::*;

/// A 4 s comfort run's log (a CRC fault injected at 3 s) replayed in lockstep onto the bus,
/// watched live and logged: the viewer gets the firmware's answers as `/firmware/status`, each
/// the very status the original run logged at that time (the firmware is deterministic, the
/// replay bit for bit), on the run's 10 ms status grid and in time order, the latched
/// `/run/params` of command `replay`, `/firmware/state` into Fault at the injected fault, and the
/// replay's report (no mismatch) as `/run/summary`, then the close; the replay's summary counts
/// the viewer and drops nothing.
pub fn replay_onto_the_bus_is_watched_live() {
    let dir = std::env::temp_dir().join(format!("recd-vcan-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("run.mcap");
    let log_s = log.to_str().expect("utf8");
    sim(&["--duration", "4", "--inject", "crc@3", "--log", log_s]);
    let original = log_read::topic_messages(&log, "/firmware/status");
    assert!(original.len() >= 390, "{} statuses in 4 s", original.len());

    let port = free_port();
    let watching = viewer(
        port,
        &[
            "/firmware/status",
            "/firmware/state",
            "/run/params",
            "/run/summary",
        ],
    );
    let fw = start_firmware(BUS, 0);
    let address = format!("127.0.0.1:{port}");
    let r = json_of(&recd(&[
        "replay", log_s, "--bus", BUS, "--live", &address, "--json",
    ]));
    let _ = fw.wait_exit(std::time::Duration::from_secs(30));
    let seen = watching.join().expect("the viewer");
    assert_eq!(r["mismatches"], 0, "{r}");
    assert_eq!(
        (
            r["live"]["clients"].as_u64(),
            r["live"]["client_drops"].as_u64()
        ),
        (Some(1), Some(0)),
        "{r}"
    );

    let got = seen.of("/firmware/status");
    eprintln!(
        "  the viewer got {} of the run's {} statuses",
        got.len(),
        original.len()
    );
    // The viewer subscribes some ms into the replay; it then sees the rest.
    assert!(
        got.len() * 10 >= original.len() * 8,
        "{} statuses",
        got.len()
    );
    for pair in got.windows(2) {
        assert_eq!(pair[1].1 - pair[0].1, 10_000_000, "the 10 ms status grid");
    }
    for (_, t_ns, bytes) in &got {
        let want = original.iter().find(|(t, _)| *t == t_ns / 1000);
        assert_eq!(want.map(|w| &w.1), Some(bytes), "the status at {t_ns} ns");
    }
    let state = seen.of("/firmware/state");
    let fault = state
        .iter()
        .find(|m| m.2.get(1) == Some(&3))
        .expect("a change into Fault");
    assert!(
        (3_000_000_000..3_100_000_000).contains(&fault.1),
        "Fault at {} ns",
        fault.1
    );
    let params = seen.of("/run/params");
    let params: serde_json::Value =
        serde_json::from_slice(&params.first().expect("params").2).expect("JSON");
    assert_eq!(params["command"], "replay");
    let end = seen.of("/run/summary");
    let end: serde_json::Value =
        serde_json::from_slice(&end.first().expect("summary").2).expect("JSON");
    assert_eq!(
        (end["mismatches"].as_u64(), end["ticks"].as_u64()),
        (Some(0), Some(4000)),
        "{end}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
