//! The recd-log MCAP readers (`recd_log::mcap_stream`) on any bytes, every item consumed: the
//! whole file in memory (`read_messages`), the same bytes streamed through a reader that hands
//! over a few bytes per call (`read_messages_from`), and digested by the decompression threads
//! as `recd replay --verify` does (`read_digested_from` with `chunk_messages`). No panic, and
//! all three see the same records and the same end. The replay's skip of the plant's chunks
//! runs too.
#![no_main]

use libfuzzer_sys::fuzz_target;
use recd_log::mcap_stream::{
    chunk_messages, read_digested_from, read_messages, read_messages_from, Event, Piece,
};
use std::io::Read;

/// A record as the readers hand it over: a channel (id, topic) or a message (channel, times,
/// payload).
#[derive(Debug, Clone, PartialEq, Eq)]
enum Seen {
    Channel(u16, String),
    Message(u16, u64, u64, Vec<u8>),
}

fn seen(e: Event<'_>) -> Seen {
    match e {
        Event::Channel { id, topic } => Seen::Channel(id, topic.to_string()),
        Event::Message(m) => Seen::Message(
            m.channel_id,
            m.log_time_ns,
            m.publish_time_ns,
            m.data.to_vec(),
        ),
    }
}

/// Hands over at most `piece` bytes per call, as a pipe or a slow disk may.
struct Trickle<'a> {
    bytes: &'a [u8],
    piece: usize,
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = buf.len().min(self.piece).min(self.bytes.len());
        buf[..n].copy_from_slice(&self.bytes[..n]);
        self.bytes = &self.bytes[n..];
        Ok(n)
    }
}

fuzz_target!(|bytes: &[u8]| {
    let mut whole = Vec::new();
    let whole_end = read_messages(bytes, |e| whole.push(seen(e)));

    let mut streamed = Vec::new();
    let trickle = Trickle {
        bytes,
        piece: 1 + bytes.len() % 13,
    };
    let streamed_end = read_messages_from(trickle, |_| false, |e| streamed.push(seen(e)));
    assert_eq!(
        streamed_end.clone().map(|end| end.truncated),
        whole_end,
        "streamed in pieces, the same end as in memory"
    );
    assert_eq!(streamed, whole, "streamed in pieces, the same records");
    if let Ok(end) = &streamed_end {
        assert_eq!(end.chunks_skipped, 0, "nothing skipped when nothing is");
    }

    // As the replay reads: each chunk's messages parsed by the worker that decompressed it.
    let mut digested = Vec::new();
    let digested_end = read_digested_from(
        bytes,
        |_| false,
        |topic| u8::from(topic.starts_with("/can/")),
        |classes, records| {
            chunk_messages(records)
                .map(|m| {
                    m.map(|m| {
                        let _ = classes[usize::from(m.channel_id) % 64];
                        Seen::Message(
                            m.channel_id,
                            m.log_time_ns,
                            m.publish_time_ns,
                            m.data.to_vec(),
                        )
                    })
                })
                .collect::<Result<Vec<_>, ()>>()
                .ok()
        },
        |piece| match piece {
            Piece::Event(e) => digested.push(seen(e)),
            Piece::Digest(messages) => digested.extend(messages),
        },
    );
    assert_eq!(digested_end.map(|end| end.truncated), whole_end);
    assert_eq!(digested, whole, "digested by the workers, the same records");

    // The replay's skip of the plant's own chunks (left compressed, unchecked: a damaged one
    // is not seen, so no comparison with the reads above).
    let _ = read_messages_from(bytes, |topic| topic == "/plant", |e| drop(seen(e)));
});
