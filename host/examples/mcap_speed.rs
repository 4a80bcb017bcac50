//! Side-by-side: `recd replay LOG.mcap --verify` as it is (the own streaming reader of
//! `recd_log::mcap_stream`: a reading thread, two decompression threads, the plant chunks left
//! undecoded) against the same verification on the `mcap` crate's sans-IO reader
//! (`mcap::sans_io::LinearReader` + `mcap::parse_record`), in one run, `ROUNDS` interleaved rounds
//! (medians reported). Also each reader alone (every message of the file, no re-run), and what
//! each recovers from a copy of the log cut at 60% (a crash).
//!
//!     recd sim --cycle nedc --log nedc.mcap
//!     cargo run --release -p host --example mcap_speed -- nedc.mcap [ROUNDS]
//!
//! The library side does the replay's per-message work (channels classified by topic, frames
//! parsed and grouped by tick, `/run/params` parsed, the configuration fixed at the first frame)
//! on its reading thread, and re-runs the firmware on a thread of its own fed batches of 2048
//! ticks, so reading and re-running overlap as they do in `replay --verify`; it checks each
//! chunk's CRC before handing over its records (`prevalidate_chunk_crcs`), as the own reader does.

use firmware::{Corner, Firmware, Frame};
use mcap::records::{op, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use recd_engine::params::RunParams;
use recd_log::{ros1, topics};
use std::io::Read;
use std::path::Path;
use std::sync::mpsc::{channel, sync_channel};
use std::time::Instant;

/// What a verification found.
#[derive(Debug, PartialEq)]
struct Found {
    ticks: u64,
    mismatches: u64,
}

/// The real `recd replay LOG --verify --json` (in process).
fn own_verify(path: &Path) -> Found {
    let spec = recd_engine::spec::ReplaySpec {
        log: path.to_path_buf(),
        verify: true,
        ..Default::default()
    };
    let plan = spec.plan().expect("plan");
    let s = recd_engine::runs::replay::run(&plan, &Default::default()).expect("replays");
    assert!(s.streamed);
    Found {
        ticks: s.ticks,
        mismatches: s.mismatches,
    }
}

/// The ticks of a stretch of the log, flat (as the replay's `Ticks`).
#[derive(Default)]
struct Batch {
    /// (time, end of its inbound frames, end of its outbound frames).
    ticks: Vec<(u64, usize, usize)>,
    inbound: Vec<Frame>,
    outbound: Vec<Frame>,
}

impl Batch {
    fn push(&mut self, t_us: u64, inbound: bool, f: Frame) {
        if self.ticks.last().is_none_or(|(t, _, _)| *t != t_us) {
            self.ticks
                .push((t_us, self.inbound.len(), self.outbound.len()));
        }
        if inbound {
            self.inbound.push(f);
        } else {
            self.outbound.push(f);
        }
        if let Some(last) = self.ticks.last_mut() {
            (last.1, last.2) = (self.inbound.len(), self.outbound.len());
        }
    }

    fn clear(&mut self) {
        self.ticks.clear();
        self.inbound.clear();
        self.outbound.clear();
    }
}

/// Hands `reader` the next piece of `file` it asks for (at least 64 KiB: one read a chunk,
/// not one a record); false on a read error.
fn feed(reader: &mut LinearReader, file: &mut std::fs::File, need: usize) -> bool {
    match file.read(reader.insert(need.max(1 << 16))) {
        Ok(n) => {
            reader.notify_read(n);
            true
        }
        Err(_) => false,
    }
}

fn linear_reader() -> LinearReader {
    LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(1 << 32),
    )
}

/// `replay --verify` on `LinearReader`.
fn library_verify(path: &Path) -> Found {
    let mut file = std::fs::File::open(path).expect("open");
    let mut reader = linear_reader();
    // Channel id → 1 inbound frames, 2 outbound frames, 3 parameters, 0 other.
    let mut uses: Vec<u8> = Vec::new();
    let (batch_tx, batch_rx) = sync_channel::<Batch>(2);
    let (spent_tx, spent_rx) = channel::<Batch>();
    let (start_tx, start_rx) = sync_channel::<(RunParams, Corner)>(1);
    std::thread::scope(|scope| {
        let rerun = scope.spawn(move || {
            let Ok((params, corner)) = start_rx.recv() else {
                return Found {
                    ticks: 0,
                    mismatches: 0,
                };
            };
            let mut fw = Firmware::new(params.firmware_config(corner));
            let mut found = Found {
                ticks: 0,
                mismatches: 0,
            };
            for b in batch_rx.iter() {
                let (mut i0, mut o0) = (0, 0);
                for &(t_us, i1, o1) in &b.ticks {
                    let got = fw.step(t_us, &b.inbound[i0..i1]);
                    let logged = &b.outbound[o0..o1];
                    found.ticks += 1;
                    found.mismatches += got.iter().zip(logged).filter(|(a, b)| a != b).count()
                        as u64
                        + got.len().abs_diff(logged.len()) as u64;
                    (i0, o0) = (i1, o1);
                }
                let _ = spent_tx.send(b);
            }
            found
        });
        let mut start_tx = Some(start_tx);
        let mut params: Option<serde_json::Value> = None;
        let mut batch = Batch::default();
        let mut truncated = false;
        while let Some(event) = reader.next_event() {
            let (opcode, data) = match event {
                Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    if feed(&mut reader, &mut file, need) {
                        continue;
                    }
                    truncated = true;
                    break;
                }
                Err(_) => {
                    truncated = true;
                    break;
                }
            };
            match (opcode, mcap::parse_record(opcode, data)) {
                (op::CHANNEL, Ok(Record::Channel(c))) => {
                    let id = usize::from(c.id);
                    if uses.len() <= id {
                        uses.resize(id + 1, 0);
                    }
                    uses[id] = match c.topic.as_str() {
                        t if t == topics::HOST_TO_FIRMWARE.name => 1,
                        t if t == topics::FIRMWARE_TO_HOST.name => 2,
                        t if t == topics::RUN_PARAMS.name => 3,
                        _ => 0,
                    };
                }
                (op::MESSAGE, Ok(Record::Message { header, data })) => {
                    let class = uses.get(usize::from(header.channel_id)).copied();
                    match class {
                        Some(c @ (1 | 2)) => {
                            if let Some(tx) = start_tx.take() {
                                let toml = params.as_ref().and_then(|p| p["params_toml"].as_str());
                                let run = toml.map_or_else(RunParams::default, |t| {
                                    RunParams::from_toml(path, t).expect("logged params")
                                });
                                let corner = params
                                    .as_ref()
                                    .and_then(|p| p["corner"].as_u64())
                                    .and_then(|c| Corner::new(c as u8))
                                    .unwrap_or_default();
                                tx.send((run, corner)).expect("re-run");
                            }
                            let t_us = header.log_time / 1000;
                            let new_tick = batch.ticks.last().is_none_or(|(t, _, _)| *t != t_us);
                            if new_tick && batch.ticks.len() >= 2048 {
                                let mut fresh = spent_rx.try_recv().unwrap_or_default();
                                fresh.clear();
                                batch_tx
                                    .send(std::mem::replace(&mut batch, fresh))
                                    .expect("re-run");
                            }
                            if let Some(f) = ros1::parse_can_frame(&data) {
                                batch.push(t_us, c == 1, f);
                            }
                        }
                        Some(3) => params = serde_json::from_slice(&data).ok(),
                        _ => {}
                    }
                }
                _ => {}
            }
        }
        if truncated {
            // The last tick of a cut log is left out, as the replay does.
            if batch.ticks.pop().is_some() {
                let prev = batch.ticks.last().map_or((0, 0), |(_, i, o)| (*i, *o));
                batch.inbound.truncate(prev.0);
                batch.outbound.truncate(prev.1);
            }
        }
        drop(start_tx);
        let _ = batch_tx.send(batch);
        drop(batch_tx);
        rerun.join().expect("re-run thread")
    })
}

/// Every message of the file through the own reader (nothing skipped): (messages, truncated).
fn own_read_all(path: &Path) -> (u64, bool) {
    let file = std::fs::File::open(path).expect("open");
    let src = std::io::BufReader::with_capacity(64 << 10, file);
    let mut n = 0u64;
    let end = recd_log::mcap_stream::read_messages_from(
        src,
        |_| false,
        |e| n += u64::from(matches!(e, recd_log::mcap_stream::Event::Message(_))),
    )
    .expect("mcap");
    (n, end.truncated.is_some())
}

/// Every message of the file through `LinearReader` (`prevalidate`: each chunk's CRC checked
/// before its records are handed over, else as they come): (messages, truncated).
fn library_read_all(path: &Path, prevalidate: bool) -> (u64, bool) {
    let mut file = std::fs::File::open(path).expect("open");
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(prevalidate)
            .with_record_length_limit(1 << 32),
    );
    let mut n = 0u64;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if let (op::MESSAGE, Ok(Record::Message { .. })) =
                    (opcode, mcap::parse_record(opcode, data))
                {
                    n += 1;
                }
            }
            Ok(LinearReadEvent::ReadRequest(need)) => {
                if !feed(&mut reader, &mut file, need) {
                    return (n, true);
                }
            }
            Err(_) => return (n, true),
        }
    }
    (n, false)
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64())
}

fn main() {
    let mut args = std::env::args().skip(1);
    let log = args.next().expect("usage: mcap_speed LOG.mcap [ROUNDS]");
    let rounds: usize = args.next().map_or(5, |r| r.parse().expect("ROUNDS"));
    let log = Path::new(&log);
    let size_mb = std::fs::metadata(log).expect("log").len() as f64 / 1e6;

    // A crash: the same log cut at 60%.
    let cut = std::env::temp_dir().join(format!("mcap-speed-cut-{}.mcap", std::process::id()));
    let bytes = std::fs::read(log).expect("read");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).expect("write the cut copy");
    drop(bytes);
    println!(
        "cut at 60%: own reader {:?}, LinearReader prevalidating {:?}, LinearReader streaming {:?} (messages, truncated)",
        own_read_all(&cut),
        library_read_all(&cut, true),
        library_read_all(&cut, false)
    );
    println!(
        "cut at 60%: replay --verify own {:?}, on LinearReader {:?}",
        own_verify(&cut),
        library_verify(&cut)
    );
    let _ = std::fs::remove_file(&cut);

    let (mut own, mut lib, mut own_read, mut lib_read) = (vec![], vec![], vec![], vec![]);
    for round in 0..rounds {
        // Alternate which goes first.
        for k in 0..2 {
            if (round + k) % 2 == 0 {
                let (found, s) = timed(|| own_verify(log));
                assert_eq!(found.mismatches, 0);
                own.push(s);
                let ((n, _), s) = timed(|| own_read_all(log));
                own_read.push((s, n));
            } else {
                let (found, s) = timed(|| library_verify(log));
                assert_eq!(found.mismatches, 0);
                lib.push(s);
                let ((n, _), s) = timed(|| library_read_all(log, true));
                lib_read.push((s, n));
            }
        }
    }
    let (o, l) = (median(&mut own), median(&mut lib));
    let n = own_read[0].1;
    assert_eq!(n, lib_read[0].1, "both readers see every message");
    let mut or: Vec<f64> = own_read.iter().map(|x| x.0).collect();
    let mut lr: Vec<f64> = lib_read.iter().map(|x| x.0).collect();
    let (or, lr) = (median(&mut or), median(&mut lr));
    println!(
        "{}: {size_mb:.0} MB, {n} messages, {rounds} rounds (medians)\n  replay --verify: own reader {o:.3} s, LinearReader {l:.3} s: the library takes {:+.0}%\n  every message read: own reader {or:.3} s, LinearReader {lr:.3} s: {:+.0}%",
        log.display(),
        (l / o - 1.0) * 100.0,
        (lr / or - 1.0) * 100.0,
    );
}
