//! `--live [ADDR:PORT]`: a run's log topics served, while it runs, over the Foxglove WebSocket
//! protocol (ws-protocol v1: Foxglove, Lichtblick and PlotJuggler connect to it; docs/live.md
//! says how).
//!
//! What a viewer gets: the topics and schemas of the MCAP log ([`crate::log::TOPICS`]), each
//! message at its log time (simulated time, ns), and the server's clock (the protocol's `time`
//! capability) on that same simulated time: a lockstep run is seen in simulation time and paces
//! nothing. Rates: `/plant` and `/firmware/status` are decimated to one message per
//! [`PLANT_PERIOD_US`] and [`STATUS_PERIOD_US`] of simulated time (100 Hz, what a plot draws;
//! the log keeps every tick), the time with each `/plant` message; `/firmware/state` and the
//! JSON documents (`/run/params`, `/run/summary`, latched: a viewer that subscribes late gets
//! the last one) whole; the raw frames (`/can/host_to_firmware`, `/can/firmware_to_host`) every
//! one, but only while someone subscribes to them (on request).
//!
//! What it must never do: slow the 1 kHz loop, or let a viewer decide its memory. The loop only
//! pushes into the log's ring, as it does for the files (in real time that ring drops and
//! counts); the log's writer thread feeds this server through [`crate::log::Tap`], after the
//! files, and never waits for a socket: each client has a queue of at most [`CLIENT_BACKLOG`]
//! messages, whose oldest is dropped (and counted, [`LiveSummary::client_drops`]) when a
//! viewer reads slower than the stream. Each client is served by a thread of its own
//! (`recd-live-client`), at most [`MAX_CLIENTS`] at once, counted from the TCP connection (one
//! still in its handshake, bounded to 5 s, counts; one more is answered 503 and closed);
//! requests are bounded to 64 KiB.
//!
//! Why not the `foxglove` crate: its server (0.8 to 0.30) negotiates only the subprotocols
//! `foxglove.sdk.v1` and `foxglove.sdk.v1.1` and answers `foxglove.websocket.v1`, which
//! Lichtblick, PlotJuggler and `@foxglove/ws-protocol` offer, with HTTP 400. This server speaks
//! the v1 messages under both names (`foxglove.websocket.v1`, `foxglove.sdk.v1`).

mod client;
mod hub;

use crate::error::HostError;
use crate::log::{ros1, topics, Dir, Record, StateChanges, Tap, Topic};
use hub::Hub;
use serde::Serialize;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// `/plant`'s period on the live view, µs of simulated time (100 Hz).
pub const PLANT_PERIOD_US: u64 = 10_000;
/// `/firmware/status`'s period on the live view, µs of simulated time (100 Hz).
pub const STATUS_PERIOD_US: u64 = 10_000;
/// Messages a client's queue holds before its oldest is dropped: 10 s of the decimated topics,
/// about 0.6 s of the raw frames.
pub const CLIENT_BACKLOG: usize = 2048;
/// Connections served at once (viewers, and connections still in their handshake); one more
/// is answered HTTP 503 and closed.
pub const MAX_CLIENTS: usize = 8;
/// The address `--live` binds without a value: this machine only, the protocol's usual port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// A channel served: its topic, its id (`index + 1`), whether its last message is latched.
#[derive(Debug)]
struct Channel {
    index: usize,
    topic: Topic,
    latched: bool,
}

const fn channel(index: usize, topic: Topic, latched: bool) -> Channel {
    Channel {
        index,
        topic,
        latched,
    }
}

/// Every channel, advertised in this order (ids 1 to 7); the indices below name them.
const CHANNELS: [Channel; 7] = [
    channel(0, topics::HOST_TO_FIRMWARE, false),
    channel(1, topics::FIRMWARE_TO_HOST, false),
    channel(2, topics::PLANT, false),
    channel(3, topics::FW_STATUS, false),
    channel(4, topics::FW_STATE, true),
    channel(5, topics::RUN_PARAMS, true),
    channel(6, topics::RUN_SUMMARY, true),
];
const TX: usize = 0;
const RX: usize = 1;
const PLANT: usize = 2;
const STATUS: usize = 3;
const STATE: usize = 4;

/// What the live view did, for the run's summary (docs/contract.md §5.3 `live`).
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct LiveSummary {
    /// The address served, `ADDR:PORT` (the port the system chose for port 0).
    pub address: String,
    /// Viewers that connected during the run.
    pub clients: u64,
    /// Messages queued for viewers (each viewer's copy counts; the clock included).
    pub messages_published: u64,
    /// Messages dropped from the front of a viewer's full queue (a viewer slower than the
    /// stream), over all viewers.
    pub client_drops: u64,
}

/// The client threads and a handle on each one's socket (to end a stalled one).
type Served = Arc<Mutex<Vec<(TcpStream, JoinHandle<()>)>>>;

/// A bound live server: made before the run (a busy port is refused then), fed through its
/// [`Live::tap`], stopped by [`Live::finish`] once the log has finished.
#[derive(Debug)]
pub struct Live {
    hub: Arc<Hub>,
    address: SocketAddr,
    accept: Option<JoinHandle<()>>,
    served: Served,
}

fn refused(address: SocketAddr, why: impl std::fmt::Display) -> HostError {
    HostError::BadValue {
        option: "--live",
        why: format!("{address}: cannot serve: {why}"),
    }
}

impl Live {
    /// Binds `address` and starts accepting viewers. Prints the readiness line
    /// `recd live: serving ws://ADDR:PORT` on stderr once they can connect.
    pub fn bind(address: SocketAddr) -> Result<Self, HostError> {
        let listener = TcpListener::bind(address).map_err(|e| refused(address, e))?;
        let address = listener.local_addr().map_err(|e| refused(address, e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| refused(address, e))?;
        let hub = Arc::new(Hub::default());
        let served: Served = Arc::default();
        let session = format!("recd-{}", std::process::id());
        let accept = {
            let (hub, served) = (Arc::clone(&hub), Arc::clone(&served));
            std::thread::Builder::new()
                .name("recd-live".into())
                .spawn(move || accept_loop(&listener, &hub, &served, &session))
                .map_err(|e| refused(address, e))?
        };
        eprintln!("recd live: serving ws://{address}");
        Ok(Self {
            hub,
            address,
            accept: Some(accept),
            served,
        })
    }

    /// The address served (the chosen port for port 0).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The log's tap that publishes to this server's viewers.
    pub fn tap(&self) -> Result<Box<dyn Tap>, HostError> {
        Ok(Box::new(LiveTap {
            hub: Arc::clone(&self.hub),
            plant: Every::new(PLANT_PERIOD_US),
            status: Every::new(STATUS_PERIOD_US),
            last_state: StateChanges::default(),
            last_t_us: 0,
            bytes: Vec::with_capacity(128),
        }))
    }

    /// Ends the live view: every viewer gets what is queued for it (within a grace of 2 s),
    /// then its connection closes (the run's end); says what it served. Call it after the log
    /// has finished, so the summary document went out first.
    pub fn finish(mut self) -> LiveSummary {
        self.hub.close();
        if let Some(a) = self.accept.take() {
            let _ = a.join();
        }
        let served = std::mem::take(
            &mut *self
                .served
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        );
        // A viewer that stopped reading blocks its thread in a write: its socket is shut down
        // once the grace has passed.
        let deadline = std::time::Instant::now() + client::CLOSE_GRACE + Duration::from_millis(500);
        for (stream, thread) in served {
            while !thread.is_finished() && std::time::Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = stream.shutdown(std::net::Shutdown::Both);
            let _ = thread.join();
        }
        LiveSummary {
            address: self.address.to_string(),
            clients: self.hub.connections.load(Ordering::Relaxed),
            messages_published: self.hub.published.load(Ordering::Relaxed),
            client_drops: self.hub.dropped.load(Ordering::Relaxed),
        }
    }
}

fn accept_loop(listener: &TcpListener, hub: &Arc<Hub>, served: &Served, session: &str) {
    while !hub.closing.load(Ordering::Acquire) {
        match listener.accept() {
            Ok((stream, _)) => {
                let mut s = served
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                s.retain(|(_, t)| !t.is_finished());
                // The limit holds for connections, not only for viewers that finished their
                // handshake: a flood of silent connections costs no thread past the limit.
                if s.len() >= MAX_CLIENTS {
                    refuse_busy(stream);
                    continue;
                }
                let _ = stream.set_nonblocking(false);
                let Ok(handle) = stream.try_clone() else {
                    continue;
                };
                let (hub, session) = (Arc::clone(hub), session.to_string());
                let thread = std::thread::Builder::new()
                    .name("recd-live-client".into())
                    .spawn(move || client::serve(stream, &hub, &session, MAX_CLIENTS));
                if let Ok(thread) = thread {
                    s.push((handle, thread));
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// A connection past [`MAX_CLIENTS`]: told so in one HTTP line (a fresh socket's buffer takes
/// it without waiting) and closed.
fn refuse_busy(stream: TcpStream) {
    use std::io::Write;
    let _ = stream.set_nonblocking(true);
    let _ = (&stream).write(
        b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
    );
    let _ = stream.shutdown(std::net::Shutdown::Both);
}

/// A decimator on simulated time: one message per `period_us`, the first record at or after
/// the end of the previous period (a gap in the records does not bunch messages after it).
#[derive(Debug, Clone, Copy)]
struct Every {
    period_us: u64,
    next_us: u64,
}

impl Every {
    const fn new(period_us: u64) -> Self {
        Self {
            period_us,
            next_us: 0,
        }
    }

    /// Whether a record at `t_us` is published.
    fn due(&mut self, t_us: u64) -> bool {
        if t_us < self.next_us {
            return false;
        }
        self.next_us = t_us.saturating_add(self.period_us);
        true
    }
}

/// The writer thread's end: records to channels, decimated (module docs).
struct LiveTap {
    hub: Arc<Hub>,
    plant: Every,
    status: Every,
    last_state: StateChanges,
    /// The latest record's time: the documents' message time.
    last_t_us: u64,
    bytes: Vec<u8>,
}

impl LiveTap {
    fn publish(&self, channel: usize, t_us: u64) {
        self.hub
            .publish(&CHANNELS[channel], t_us.saturating_mul(1000), &self.bytes);
    }
}

impl Tap for LiveTap {
    fn record(&mut self, r: &Record) {
        self.bytes.clear();
        match r {
            Record::Frame {
                t_us, dir, frame, ..
            } => {
                self.last_t_us = *t_us;
                let k = if *dir == Dir::HostToFirmware { TX } else { RX };
                if self.hub.watched(&CHANNELS[k]) {
                    ros1::can_frame(&mut self.bytes, frame);
                    self.publish(k, *t_us);
                }
            }
            Record::Plant { t_us, plant } => {
                self.last_t_us = *t_us;
                if self.plant.due(*t_us) {
                    self.hub.time(t_us.saturating_mul(1000));
                    ros1::plant(&mut self.bytes, plant);
                    self.publish(PLANT, *t_us);
                }
            }
            Record::Status { t_us, status } => {
                self.last_t_us = *t_us;
                if self.status.due(*t_us) {
                    ros1::status(&mut self.bytes, status);
                    self.publish(STATUS, *t_us);
                }
            }
            Record::StateChange {
                t_us,
                from,
                to,
                faults,
            } => {
                self.last_t_us = *t_us;
                if self.last_state.admit(*to) {
                    ros1::state_change(&mut self.bytes, *from, *to, *faults);
                    self.publish(STATE, *t_us);
                }
            }
        }
    }

    fn document(&mut self, topic: &str, json: &str) {
        if let Some(c) = CHANNELS.iter().find(|c| c.topic.name == topic) {
            self.hub
                .publish(c, self.last_t_us.saturating_mul(1000), json.as_bytes());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Every, Live, MAX_CLIENTS};
    use std::io::Read;
    use std::net::TcpStream;
    use std::time::Duration;

    /// Connections that never speak hold at most [`MAX_CLIENTS`] threads: the next one is
    /// answered 503 at once (it is not kept waiting for the 5 s handshake bound), and none of
    /// them counts as a viewer.
    #[test]
    fn silent_connections_past_the_limit_are_refused_at_accept() {
        let live = Live::bind("127.0.0.1:0".parse().expect("address")).expect("bind");
        let silent: Vec<TcpStream> = (0..MAX_CLIENTS)
            .map(|_| TcpStream::connect(live.address()).expect("connect"))
            .collect();
        let mut extra = TcpStream::connect(live.address()).expect("connect");
        extra
            .set_read_timeout(Some(Duration::from_secs(3)))
            .expect("timeout");
        let mut answer = String::new();
        extra
            .read_to_string(&mut answer)
            .expect("the server answers and closes within 3 s");
        assert!(
            answer.starts_with("HTTP/1.1 503"),
            "the connection past the limit got {answer:?}"
        );
        let summary = live.finish();
        assert_eq!(summary.clients, 0);
        drop(silent);
    }

    /// 1 kHz records thinned to 100 Hz: one in ten, on the 10 ms grid; after a gap of 35 ms
    /// the next record is published at once and the grid restarts from it.
    #[test]
    fn every_keeps_one_record_per_period() {
        let mut every = Every::new(10_000);
        let kept: Vec<u64> = (0..50u64)
            .map(|k| k * 1000)
            .filter(|&t| every.due(t))
            .collect();
        assert_eq!(kept, [0, 10_000, 20_000, 30_000, 40_000]);
        assert!(every.due(85_000));
        assert!(!every.due(94_000));
        assert!(every.due(95_000));
    }
}
