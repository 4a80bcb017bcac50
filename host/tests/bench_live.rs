//! `recd bench --live` in process: the lockstep quarter-car bench of tests/bench_native.rs
//! (`bench_on` against a rig on a channel bus) served live, watched by a viewer written here
//! from the Foxglove WebSocket protocol's specification (`hil_tests::live_viewer`: ws-protocol
//! v1 over `tungstenite`'s client).

use firmware::protocol::{decode, encode, Message, RigFeedback};
use firmware::Corner;
use hil_tests::live_viewer::{free_port, viewer};
use recd_engine::bus::{ChannelBus, FrameBus};
use recd_engine::devices::host_node::Controller;
use recd_engine::log::ros1;
use recd_engine::params::RunParams;
use recd_engine::runs::bench::{bench_on, BenchOptions};
use serde_json::Value;
use std::time::Duration;

/// A rig that answers every setpoint with a linear damper's force (1500 N·s/m) until the bench
/// drops its end.
fn rig(end: ChannelBus) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let corner = Corner::default();
        let (mut prev, mut counter) = (None::<f64>, 0u8);
        while let Some(f) = end.recv_timeout(Duration::from_secs(5)) {
            let Ok(Message::RigSetpoint(sp)) = decode(&f, corner).map(|d| d.message) else {
                continue;
            };
            let z = f64::from(sp.displacement_m());
            let v = prev.map_or(0.0, |p| (z - p) / 1e-3);
            prev = Some(z);
            let fb = RigFeedback::from_si((1500.0 * v) as f32, z as f32);
            let _ = end.send_frame(&encode(&Message::RigFeedback(fb), corner, counter));
            counter = (counter + 1) & 0x0F;
        }
    })
}

/// The viewer of a lockstep quarter-car bench gets the clock capability; `/plant` from the
/// bench's quarter car, decoded as `recd/PlantState`, on a 10 ms grid of the bench's clock; the
/// latched `/run/params` of command `bench`; the bench's summary as `/run/summary` at the end,
/// the summary `bench_on` returns (but for its own `live`, which is made after); then the
/// connection closes. The summary counts the viewer and drops nothing.
#[test]
fn a_viewer_watches_a_lockstep_bench() {
    let port = free_port();
    let o = BenchOptions {
        bus: "in-process".into(),
        rig_bus: None,
        profile: "quarter-car:C:35".parse().expect("profile"),
        duration_s: 8.0,
        controller: Controller::Comfort,
        corner: Corner::default(),
        feedback_timeout_ms: 10.0,
        log: None,
        live: Some(std::net::SocketAddr::from(([127, 0, 0, 1], port))),
        rt_priority: false,
        params: RunParams::default(),
        seed: 7,
        quiet: true,
        hil_wait: recd_engine::runs::bench::HIL_FEEDBACK_WAIT,
        lockstep: Some(Duration::from_millis(500)),
    };
    let watching = viewer(port, &["/plant", "/run/params", "/run/summary"]);
    let (mut bench_end, rig_end) = ChannelBus::pair();
    let rig = rig(rig_end);
    let summary = bench_on(&o, &mut bench_end, None).expect("bench runs");
    drop(bench_end);
    rig.join().expect("rig");
    let seen = watching.join().expect("viewer");

    assert_eq!(seen.capabilities, serde_json::json!(["time"]));
    let of = |topic: &str| seen.of(topic);
    let plant = of("/plant");
    eprintln!("/plant: {} messages", plant.len());
    // Lockstep runs at ~30x real time here: the viewer subscribes some ms of the run in.
    assert!(plant.len() >= 10, "{} plant messages", plant.len());
    for pair in plant.windows(2) {
        assert!(pair[1].1 > pair[0].1, "time goes forward");
        assert_eq!((pair[1].1 - pair[0].1) % 10_000_000, 0, "a 10 ms grid");
    }
    for (_, _, bytes) in &plant {
        let p = ros1::parse_plant(bytes).expect("a recd/PlantState");
        assert!(p.piston_velocity_mps.is_finite());
    }
    let params = of("/run/params");
    assert_eq!(params.len(), 1);
    let params: Value = serde_json::from_slice(&params[0].2).expect("JSON");
    assert_eq!(params["command"], "bench");
    let end = of("/run/summary");
    assert_eq!(end.len(), 1);
    let end: Value = serde_json::from_slice(&end[0].2).expect("JSON");
    let returned = serde_json::to_value(&summary).expect("summary");
    for key in ["profile", "feedback_frames", "arming_ms", "firmware_states"] {
        assert_eq!(end[key], returned[key], "{key}");
    }
    // Numbers as JSON carries them (the last digit of a float may differ when read back).
    for key in ["rms_piston_speed_mps", "equivalent_damping_ns_per_m"] {
        let (a, b) = (end[key].as_f64(), returned[key].as_f64());
        let (a, b) = (a.expect(key), b.expect(key));
        assert!((a / b - 1.0).abs() < 1e-12, "{key}: {a} vs {b}");
    }
    assert!(
        end["live"].is_null(),
        "the live summary is made after the log's"
    );
    let live = summary.live.expect("the live summary");
    assert_eq!((live.clients, live.client_drops), (1, 0));
    assert!(live.messages_published >= plant.len() as u64 + 2);
}
