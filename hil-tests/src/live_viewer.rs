//! A viewer of `recd --live`, written here from the Foxglove WebSocket protocol's specification
//! (ws-protocol v1: `serverInfo`, `advertise`, `subscribe`, binary message data) over
//! `tungstenite`'s client, independent of the server's code: the in-process bench test and the
//! guest's `recd replay --bus --live` test watch with it.

use serde_json::Value;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;

/// What the viewer saw: the server's capabilities and each message as (topic, time ns, bytes).
#[derive(Debug, Default)]
pub struct Seen {
    /// `serverInfo`'s `capabilities`.
    pub capabilities: Value,
    /// Each message of a subscribed topic: (topic, log time ns, payload).
    pub messages: Vec<(String, u64, Vec<u8>)>,
}

impl Seen {
    /// The messages of `topic`, in the order they came.
    pub fn of(&self, topic: &str) -> Vec<&(String, u64, Vec<u8>)> {
        self.messages.iter().filter(|m| m.0 == topic).collect()
    }
}

/// A viewer of `127.0.0.1:port` subscribing to `topics`: it connects as soon as the server
/// listens (the accepted connection is its readiness: started before the server, it misses
/// nothing of a latched topic and little of the rest), within 30 s, and reads until the server
/// closes.
pub fn viewer(port: u16, topics: &'static [&'static str]) -> std::thread::JoinHandle<Seen> {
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

/// A free port of this machine (bound and let go: the server under test binds it next).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    l.local_addr().expect("address").port()
}
