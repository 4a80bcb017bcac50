//! What the publisher (the log writer's thread) and the client threads share: the channels, each
//! client's subscriptions and its bounded queue of encoded messages (the oldest dropped, and
//! counted, when it is full), the latched documents and the counters.

use super::{Channel, CHANNELS, CLIENT_BACKLOG};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// Binary opcode of a message (ws-protocol "Message Data").
const OP_MESSAGE_DATA: u8 = 0x01;
/// Binary opcode of the server's time (ws-protocol "Time").
const OP_TIME: u8 = 0x02;

/// One client's end: what it subscribed and what waits to be sent to it.
#[derive(Debug, Default)]
pub(super) struct ClientState {
    /// The client's subscription id per channel (index into [`CHANNELS`]).
    pub subscriptions: [Option<u32>; CHANNELS.len()],
    /// Encoded binary messages, oldest first, at most [`CLIENT_BACKLOG`].
    pub queue: VecDeque<Vec<u8>>,
    /// Messages dropped from the front of a full queue.
    pub dropped: u64,
    /// The run ended: send what is queued, then close.
    pub closing: bool,
}

/// A client's queue and the condition its thread waits on.
#[derive(Debug, Default)]
pub(super) struct Client {
    state: Mutex<ClientState>,
    ready: Condvar,
}

impl Client {
    /// The state, locked (a client thread that panicked leaves it usable: nothing in it can be
    /// half-updated across a panic).
    pub fn lock(&self) -> MutexGuard<'_, ClientState> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Waits up to `timeout` for a message or the end.
    pub fn wait(&self, timeout: std::time::Duration) -> MutexGuard<'_, ClientState> {
        let guard = self.lock();
        if !guard.queue.is_empty() || guard.closing {
            return guard;
        }
        match self.ready.wait_timeout(guard, timeout) {
            Ok((g, _)) => g,
            Err(e) => e.into_inner().0,
        }
    }

    fn push(&self, message: Vec<u8>) -> bool {
        let mut s = self.lock();
        s.queue.push_back(message);
        let dropped = s.queue.len() > CLIENT_BACKLOG;
        if dropped {
            s.queue.pop_front();
            s.dropped += 1;
        }
        drop(s);
        self.ready.notify_one();
        dropped
    }
}

/// A latched message: its time (ns) and payload.
type Latched = Option<(u64, Vec<u8>)>;

/// The server's shared state.
#[derive(Debug, Default)]
pub(super) struct Hub {
    clients: Mutex<Vec<Arc<Client>>>,
    /// Subscriptions per channel over all clients: a channel nobody watches costs nothing.
    watchers: [AtomicU32; CHANNELS.len()],
    /// The last message of each latched channel (the documents), sent to a late subscriber.
    latched: Mutex<[Latched; CHANNELS.len()]>,
    pub closing: AtomicBool,
    pub connections: AtomicU64,
    pub published: AtomicU64,
    pub dropped: AtomicU64,
}

fn message_data(subscription: u32, t_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut m = Vec::with_capacity(13 + payload.len());
    m.push(OP_MESSAGE_DATA);
    m.extend_from_slice(&subscription.to_le_bytes());
    m.extend_from_slice(&t_ns.to_le_bytes());
    m.extend_from_slice(payload);
    m
}

impl Hub {
    fn clients(&self) -> MutexGuard<'_, Vec<Arc<Client>>> {
        self.clients
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// A new client, or `None` when `max` are connected.
    pub fn join(&self, max: usize) -> Option<Arc<Client>> {
        let mut clients = self.clients();
        if clients.len() >= max || self.closing.load(Ordering::Acquire) {
            return None;
        }
        let c = Arc::new(Client::default());
        if self.closing.load(Ordering::Acquire) {
            c.lock().closing = true;
        }
        clients.push(Arc::clone(&c));
        self.connections.fetch_add(1, Ordering::Relaxed);
        Some(c)
    }

    /// A client gone: its subscriptions no longer count, its drops stay counted.
    pub fn leave(&self, client: &Arc<Client>) {
        self.clients().retain(|c| !Arc::ptr_eq(c, client));
        let s = client.lock();
        for (k, sub) in s.subscriptions.iter().enumerate() {
            if sub.is_some() {
                self.watchers[k].fetch_sub(1, Ordering::Relaxed);
            }
        }
    }

    /// `client` subscribes `channel` (an index) as `id`; a latched document goes out at once.
    pub fn subscribe(&self, client: &Client, channel: usize, id: u32) {
        let latched = self.latched.lock().ok().and_then(|l| l[channel].clone());
        let mut s = client.lock();
        if s.subscriptions[channel].replace(id).is_none() {
            self.watchers[channel].fetch_add(1, Ordering::Relaxed);
        }
        drop(s);
        if let Some((t_ns, payload)) = latched {
            self.count(client.push(message_data(id, t_ns, &payload)));
        }
    }

    /// `client` ends subscription `id`.
    pub fn unsubscribe(&self, client: &Client, id: u32) {
        let mut s = client.lock();
        for (k, sub) in s.subscriptions.iter_mut().enumerate() {
            if *sub == Some(id) {
                *sub = None;
                self.watchers[k].fetch_sub(1, Ordering::Relaxed);
            }
        }
    }

    /// Anyone subscribed to `channel`?
    pub fn watched(&self, channel: &Channel) -> bool {
        self.watchers[channel.index].load(Ordering::Relaxed) > 0
    }

    fn count(&self, dropped: bool) {
        self.published.fetch_add(1, Ordering::Relaxed);
        if dropped {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// `payload` at `t_ns` to every client subscribed to `channel`; kept for late subscribers
    /// where the channel is latched.
    pub fn publish(&self, channel: &Channel, t_ns: u64, payload: &[u8]) {
        if channel.latched {
            if let Ok(mut l) = self.latched.lock() {
                l[channel.index] = Some((t_ns, payload.to_vec()));
            }
        }
        if !self.watched(channel) {
            return;
        }
        for c in self.clients().iter() {
            let sub = c.lock().subscriptions[channel.index];
            if let Some(id) = sub {
                self.count(c.push(message_data(id, t_ns, payload)));
            }
        }
    }

    /// The server's clock (simulated time) to every client.
    pub fn time(&self, t_ns: u64) {
        let mut m = Vec::with_capacity(9);
        m.push(OP_TIME);
        m.extend_from_slice(&t_ns.to_le_bytes());
        for c in self.clients().iter() {
            self.count(c.push(m.clone()));
        }
    }

    /// The run ended: every client sends what it has queued, then closes.
    pub fn close(&self) {
        self.closing.store(true, Ordering::Release);
        for c in self.clients().iter() {
            c.lock().closing = true;
            c.ready.notify_one();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(m: &[u8]) -> (u32, u64, &[u8]) {
        assert_eq!(m[0], OP_MESSAGE_DATA);
        let id = u32::from_le_bytes(m[1..5].try_into().expect("4 bytes"));
        let t = u64::from_le_bytes(m[5..13].try_into().expect("8 bytes"));
        (id, t, &m[13..])
    }

    /// A viewer that reads nothing keeps the newest [`CLIENT_BACKLOG`] messages; every older
    /// one is dropped and counted, for it and in the hub's total; a channel it did not subscribe
    /// reaches it not at all.
    #[test]
    fn a_full_queue_drops_its_oldest_and_counts_them() {
        let hub = Hub::default();
        let c = hub.join(1).expect("room for one");
        assert!(hub.join(1).is_none(), "a second client past the limit");
        let plant = &CHANNELS[super::super::PLANT];
        assert!(!hub.watched(plant));
        hub.publish(plant, 1, b"unseen");
        hub.subscribe(&c, plant.index, 7);
        assert!(hub.watched(plant));
        let extra = 25u64;
        for t in 0..CLIENT_BACKLOG as u64 + extra {
            hub.publish(plant, t, &t.to_le_bytes());
        }
        hub.publish(&CHANNELS[super::super::STATUS], 0, b"not subscribed");
        let s = c.lock();
        assert_eq!(s.queue.len(), CLIENT_BACKLOG);
        assert_eq!(s.dropped, extra);
        let (id, t, payload) = data(&s.queue[0]);
        assert_eq!((id, t, payload), (7, extra, &extra.to_le_bytes()[..]));
        let last = CLIENT_BACKLOG as u64 + extra - 1;
        assert_eq!(data(&s.queue[CLIENT_BACKLOG - 1]).1, last);
        drop(s);
        assert_eq!(hub.dropped.load(Ordering::Relaxed), extra);
        assert_eq!(
            hub.published.load(Ordering::Relaxed),
            CLIENT_BACKLOG as u64 + extra
        );
        hub.leave(&c);
        assert!(!hub.watched(plant), "a client gone watches nothing");
    }

    /// A latched document reaches a viewer that subscribes after it was published, under the
    /// viewer's own subscription id; an unsubscribed channel stops.
    #[test]
    fn a_late_subscriber_gets_the_latched_document() {
        let hub = Hub::default();
        let params = &CHANNELS[5];
        assert!(params.latched && params.topic.name == "/run/params");
        hub.publish(params, 0, br#"{"command":"sim"}"#);
        let c = hub.join(2).expect("a client");
        hub.subscribe(&c, params.index, 3);
        hub.unsubscribe(&c, 3);
        hub.publish(params, 5, b"{}");
        let s = c.lock();
        assert_eq!(s.queue.len(), 1);
        assert_eq!(data(&s.queue[0]), (3, 0, &br#"{"command":"sim"}"#[..]));
    }
}
