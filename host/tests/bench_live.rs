//! `recd bench --live` in process: the lockstep quarter-car bench of tests/bench_native.rs
//! (`bench_on` against a rig on a channel bus) served live, watched by a viewer written here
//! from the Foxglove WebSocket protocol's specification (ws-protocol v1: `serverInfo`,
//! `advertise`, `subscribe`, binary message data and time), over `tungstenite`'s client.

use firmware::protocol::{decode, encode, Message, RigFeedback};
use firmware::Corner;
use recd_engine::bus::{ChannelBus, FrameBus};
use recd_engine::devices::host_node::Controller;
use recd_engine::log::ros1;
use recd_engine::params::RunParams;
use recd_engine::runs::bench::{bench_on, BenchOptions};
use serde_json::Value;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;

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

/// What the viewer saw: the server's capabilities and each message as (topic, time ns, bytes).
#[derive(Debug, Default)]
struct Seen {
    capabilities: Value,
    messages: Vec<(String, u64, Vec<u8>)>,
}

/// A viewer of `port` subscribing to `topics`: it connects as soon as the server listens (the
/// accepted connection is its readiness) and reads until the server closes.
fn viewer(port: u16, topics: &'static [&'static str]) -> std::thread::JoinHandle<Seen> {
    std::thread::spawn(move || {
        let started = Instant::now();
        let stream = loop {
            match TcpStream::connect(("127.0.0.1", port)) {
                Ok(s) => break s,
                Err(e) => {
                    assert!(
                        started.elapsed() < Duration::from_secs(30),
                        "no server: {e}"
                    );
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        };
        let mut request = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .expect("request");
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            "foxglove.websocket.v1".parse().expect("header"),
        );
        let (mut ws, response) = tungstenite::client(request, stream).expect("handshake");
        assert_eq!(
            response.headers()["sec-websocket-protocol"],
            "foxglove.websocket.v1"
        );
        let mut seen = Seen::default();
        let mut subscribed: Vec<(u64, String)> = Vec::new();
        while let Ok(m) = ws.read() {
            match m {
                tungstenite::Message::Text(t) => {
                    let v: Value = serde_json::from_str(t.as_str()).expect("JSON");
                    match v["op"].as_str() {
                        Some("serverInfo") => seen.capabilities = v["capabilities"].clone(),
                        Some("advertise") => {
                            for c in v["channels"].as_array().expect("channels") {
                                let topic = c["topic"].as_str().expect("topic");
                                if topics.contains(&topic) {
                                    let id = subscribed.len() as u64;
                                    subscribed.push((id, topic.to_string()));
                                    let sub = serde_json::json!({"op": "subscribe",
                                        "subscriptions": [{"id": id, "channelId": c["id"]}]});
                                    ws.send(tungstenite::Message::text(sub.to_string()))
                                        .expect("subscribe");
                                }
                            }
                        }
                        _ => {}
                    }
                }
                tungstenite::Message::Binary(b) if b.first() == Some(&1) && b.len() >= 13 => {
                    let id = u64::from(u32::from_le_bytes(b[1..5].try_into().expect("4")));
                    let t = u64::from_le_bytes(b[5..13].try_into().expect("8"));
                    let topic = &subscribed.iter().find(|(k, _)| *k == id).expect("a sub").1;
                    seen.messages.push((topic.clone(), t, b[13..].to_vec()));
                }
                tungstenite::Message::Close(_) => break,
                _ => {}
            }
        }
        seen
    })
}

/// A free port of this machine (bound and let go: the bench binds it next).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    l.local_addr().expect("address").port()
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
    let of = |topic: &str| -> Vec<&(String, u64, Vec<u8>)> {
        seen.messages.iter().filter(|m| m.0 == topic).collect()
    };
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
