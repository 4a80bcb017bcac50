//! Side-by-side: writing a run log with recd-log's own MCAP writer (`McapStream`: records
//! serialised into the chunk buffer, one zstd frame per chunk at level −1, the plant state in
//! chunks of its own, each chunk followed by its Message Index records) against the `mcap`
//! crate's `Writer` (zstd at its fastest positive level, 1, with its default compression
//! threads; 1 MiB chunks as ours; message indexes on), in one run, `ROUNDS` interleaved rounds
//! (medians reported).
//!
//!     recd sim --cycle nedc --log nedc.mcap
//!     cargo run --release -p recd-log --example mcap_write_speed -- nedc.mcap [ROUNDS]
//!
//! The messages are those of a real `recd sim --cycle nedc --log` (read once into memory, with
//! their channels, times and payloads), written in the log's order into a file in the system's
//! temporary folder by each writer; both files are read back by the `mcap` crate and must hold
//! every message. The time is the writer's alone: what the log thread of `recd sim --log` spends.

use recd_log::mcap_stream::{read_messages, Event, McapStream};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One channel of the log: topic, message encoding, schema (name, encoding, text).
struct Channel {
    topic: String,
    message_encoding: String,
    schema: (String, String, Vec<u8>),
}

/// The log's messages, flat: (channel index, log time, publish time, payload range).
struct Log {
    channels: Vec<Channel>,
    messages: Vec<(usize, u64, u64, std::ops::Range<usize>)>,
    payload: Vec<u8>,
}

/// Reads the log's channels (with the `mcap` crate's summary) and its messages (with our reader).
fn load(path: &Path) -> Log {
    let bytes = std::fs::read(path).expect("read the log");
    let summary = mcap::read::Summary::read(&bytes)
        .expect("summary")
        .expect("a complete log");
    let mut ids: BTreeMap<u16, usize> = BTreeMap::new();
    let mut channels = Vec::new();
    for (id, ch) in &summary.channels {
        let schema = ch.schema.as_ref().map_or_else(
            || (String::new(), String::new(), Vec::new()),
            |s| (s.name.clone(), s.encoding.clone(), s.data.to_vec()),
        );
        ids.insert(*id, channels.len());
        channels.push(Channel {
            topic: ch.topic.clone(),
            message_encoding: ch.message_encoding.clone(),
            schema,
        });
    }
    let mut messages = Vec::new();
    let mut payload = Vec::new();
    read_messages(&bytes, |e| {
        if let Event::Message(m) = e {
            let start = payload.len();
            payload.extend_from_slice(m.data);
            let ch = ids
                .get(&m.channel_id)
                .copied()
                .expect("a channel of the summary");
            messages.push((ch, m.log_time_ns, m.publish_time_ns, start..payload.len()));
        }
    })
    .expect("readable");
    Log {
        channels,
        messages,
        payload,
    }
}

/// Schema ids by schema name, added once each.
fn schema_ids(
    log: &Log,
    mut add: impl FnMut(&(String, String, Vec<u8>)) -> u16,
) -> BTreeMap<String, u16> {
    let mut ids = BTreeMap::new();
    for c in &log.channels {
        if !ids.contains_key(&c.schema.0) {
            let id = add(&c.schema);
            ids.insert(c.schema.0.clone(), id);
        }
    }
    ids
}

/// Writes the log with `McapStream` as recd's log thread does (the plant topic as its bulk
/// channel); returns the seconds it took.
fn write_own(log: &Log, out: &Path) -> f64 {
    let started = Instant::now();
    let file = std::fs::File::create(out).expect("create");
    let mut w =
        McapStream::new(BufWriter::with_capacity(1 << 20, file), "recd", 1 << 20).expect("writer");
    let schemas = schema_ids(log, |s| w.add_schema(&s.0, &s.1, &s.2).expect("schema"));
    let channels: Vec<u16> = log
        .channels
        .iter()
        .map(|c| {
            let s = schemas[&c.schema.0];
            if c.topic == recd_log::topics::PLANT.name {
                w.add_bulk_channel(s, &c.topic, &c.message_encoding)
            } else {
                w.add_channel(s, &c.topic, &c.message_encoding)
            }
            .expect("channel")
        })
        .collect();
    for (seq, (ch, log_time, publish_time, range)) in log.messages.iter().enumerate() {
        let data = &log.payload[range.clone()];
        w.message(channels[*ch], seq as u32, *log_time, *publish_time, |b| {
            b.extend_from_slice(data)
        })
        .expect("message");
    }
    w.finish().expect("finish");
    started.elapsed().as_secs_f64()
}

/// Writes the log with the `mcap` crate's `Writer`; returns the seconds it took.
fn write_crate(log: &Log, out: &Path) -> f64 {
    let started = Instant::now();
    let file = std::fs::File::create(out).expect("create");
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .chunk_size(Some(1 << 20))
        .library("recd")
        .create(BufWriter::with_capacity(1 << 20, file))
        .expect("writer");
    let schemas = schema_ids(log, |s| w.add_schema(&s.0, &s.1, &s.2).expect("schema"));
    let none = BTreeMap::new();
    let channels: Vec<u16> = log
        .channels
        .iter()
        .map(|c| {
            w.add_channel(schemas[&c.schema.0], &c.topic, &c.message_encoding, &none)
                .expect("channel")
        })
        .collect();
    for (seq, (ch, log_time, publish_time, range)) in log.messages.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: channels[*ch],
            sequence: seq as u32,
            log_time: *log_time,
            publish_time: *publish_time,
        };
        w.write_to_known_channel(&header, &log.payload[range.clone()])
            .expect("message");
    }
    w.finish().expect("finish");
    started.elapsed().as_secs_f64()
}

/// Messages the `mcap` crate reads back from a written file.
fn count(path: &Path) -> usize {
    let bytes = std::fs::read(path).expect("read back");
    let mut n = 0;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        m.expect("message");
        n += 1;
    }
    n
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = PathBuf::from(
        args.next()
            .expect("usage: mcap_write_speed LOG.mcap [ROUNDS]"),
    );
    let rounds: usize = args.next().map_or(5, |r| r.parse().expect("ROUNDS"));
    let log = load(&path);
    let n = log.messages.len();
    println!(
        "{}: {} channels, {n} messages, {:.1} MB of payload",
        path.display(),
        log.channels.len(),
        log.payload.len() as f64 / 1e6
    );
    let dir = std::env::temp_dir();
    let (own_out, crate_out) = (
        dir.join("recd-write-own.mcap"),
        dir.join("recd-write-crate.mcap"),
    );
    let (mut own, mut lib) = (Vec::new(), Vec::new());
    for r in 0..rounds {
        // Alternate which goes first, so neither always meets a warm page cache.
        if r % 2 == 0 {
            own.push(write_own(&log, &own_out));
            lib.push(write_crate(&log, &crate_out));
        } else {
            lib.push(write_crate(&log, &crate_out));
            own.push(write_own(&log, &own_out));
        }
        println!(
            "round {}: own {:.3} s, mcap crate {:.3} s",
            r + 1,
            own[r],
            lib[r]
        );
    }
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len()) as f64 / 1e6;
    assert_eq!(count(&own_out), n, "own writer: every message reads back");
    assert_eq!(count(&crate_out), n, "mcap crate: every message reads back");
    let (o, l) = (median(own), median(lib));
    println!(
        "own McapStream: {o:.3} s ({:.0} k messages/s), {:.1} MB",
        n as f64 / o / 1e3,
        size(&own_out)
    );
    println!(
        "mcap::Writer:   {l:.3} s ({:.0} k messages/s), {:.1} MB",
        n as f64 / l / 1e3,
        size(&crate_out)
    );
    println!("mcap crate / own: {:.2}", l / o);
    let _ = std::fs::remove_file(own_out);
    let _ = std::fs::remove_file(crate_out);
}
