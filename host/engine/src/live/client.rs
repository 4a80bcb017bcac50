//! One viewer's connection, on a thread of its own: the WebSocket handshake (the subprotocol
//! negotiated), `serverInfo` and `advertise`, then its queue sent while its `subscribe` and
//! `unsubscribe` requests are read; at the run's end what is queued, then a close.

use super::hub::{Client, Hub};
use super::{Channel, CHANNELS};
use std::io::ErrorKind;
use std::net::TcpStream;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// The subprotocols served, preferred first: the ws-protocol's name (Lichtblick, PlotJuggler,
/// `@foxglove/ws-protocol`) and the Foxglove SDK's name for the same protocol (the Foxglove app).
pub(super) const SUBPROTOCOLS: [&str; 2] = ["foxglove.websocket.v1", "foxglove.sdk.v1"];
/// How long a client's thread waits for its queue before reading its requests.
const POLL: Duration = Duration::from_millis(5);
/// A viewer's request is a few hundred bytes; anything larger is refused.
const MAX_REQUEST_BYTES: usize = 64 * 1024;
/// After the run's end, how long a client has to take what is queued.
pub(super) const CLOSE_GRACE: Duration = Duration::from_secs(2);

fn negotiate(req: &Request, mut res: Response) -> Result<Response, ErrorResponse> {
    let offered: Vec<String> = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|h| h.to_str().ok())
        .flat_map(|h| h.split(',').map(|p| p.trim().to_string()))
        .collect();
    let Some(chosen) = SUBPROTOCOLS
        .iter()
        .find(|p| offered.iter().any(|o| o == *p))
    else {
        let mut refusal = ErrorResponse::new(Some(format!(
            "recd serves the Foxglove WebSocket protocol: offer one of {}",
            SUBPROTOCOLS.join(", ")
        )));
        *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
        return Err(refusal);
    };
    res.headers_mut().insert(
        "sec-websocket-protocol",
        tungstenite::http::HeaderValue::from_static(chosen),
    );
    Ok(res)
}

fn server_info(session: &str) -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": "recd",
        "capabilities": ["time"],
        "supportedEncodings": [],
        "metadata": {"clock": "simulated time"},
        "sessionId": session,
    })
    .to_string()
}

fn advertise() -> String {
    let channels: Vec<serde_json::Value> = CHANNELS
        .iter()
        .map(|c: &Channel| {
            let t = &c.topic;
            serde_json::json!({
                "id": c.index + 1,
                "topic": t.name,
                "encoding": t.message_encoding,
                "schemaName": t.schema.name,
                "schema": t.schema.data,
                "schemaEncoding": t.schema.encoding,
            })
        })
        .collect();
    serde_json::json!({"op": "advertise", "channels": channels}).to_string()
}

/// A client's request, as far as this server acts on it (the rest is ignored, as the protocol
/// lets a server do with capabilities it did not advertise).
fn request(hub: &Hub, client: &Client, text: &str) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return;
    };
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                let (Some(id), Some(channel)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                    continue;
                };
                let (Ok(id), Some(k)) = (u32::try_from(id), channel.checked_sub(1)) else {
                    continue;
                };
                if let Ok(k) = usize::try_from(k) {
                    if k < CHANNELS.len() {
                        hub.subscribe(client, k, id);
                    }
                }
            }
        }
        Some("unsubscribe") => {
            for id in v["subscriptionIds"].as_array().into_iter().flatten() {
                if let Some(id) = id.as_u64().and_then(|id| u32::try_from(id).ok()) {
                    hub.unsubscribe(client, id);
                }
            }
        }
        _ => {}
    }
}

/// Serves one connection to its end; errors end it (a viewer that went away).
pub(super) fn serve(stream: TcpStream, hub: &Arc<Hub>, session: &str, max_clients: usize) {
    let _ = stream.set_nodelay(true);
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_REQUEST_BYTES))
        .max_frame_size(Some(MAX_REQUEST_BYTES));
    // The handshake within a bound: a connection that says nothing is not served.
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let Ok(mut ws) = tungstenite::accept_hdr_with_config(stream, negotiate, Some(config)) else {
        return;
    };
    let Some(client) = hub.join(max_clients) else {
        let _ = ws.close(None);
        let _ = ws.flush();
        return;
    };
    let _ = ws
        .get_ref()
        .set_read_timeout(Some(Duration::from_millis(1)));
    let ok = ws.send(Message::text(server_info(session))).is_ok()
        && ws.send(Message::text(advertise())).is_ok()
        && pump(&mut ws, hub, &client);
    if ok {
        let _ = ws.close(None);
        let _ = ws.flush();
    }
    hub.leave(&client);
}

/// Sends the queue and reads requests until the run's end (then the queue is sent within
/// [`CLOSE_GRACE`]) or the client's; false when the connection failed.
fn pump(ws: &mut WebSocket<TcpStream>, hub: &Hub, client: &Client) -> bool {
    let mut closing_since: Option<Instant> = None;
    loop {
        let (batch, closing) = {
            let mut s = client.wait(POLL);
            (std::mem::take(&mut s.queue), s.closing)
        };
        for m in batch {
            if ws.write(Message::binary(m)).is_err() {
                return false;
            }
        }
        if ws.flush().is_err() {
            return false;
        }
        if closing {
            let since = *closing_since.get_or_insert_with(Instant::now);
            if client.lock().queue.is_empty() || since.elapsed() > CLOSE_GRACE {
                return true;
            }
            continue;
        }
        match ws.read() {
            Ok(Message::Text(t)) => request(hub, client, t.as_str()),
            Ok(Message::Close(_)) => return false,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return false,
        }
    }
}
