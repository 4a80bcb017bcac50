//! The `recd` run-log format, as a contract of its own: what a run writes (MCAP with `ros1msg`
//! schemas and zstd chunks, and `candump -l` text) and how it is read back. The simulator, the
//! firmware process, the bench and the replay write and read their logs only through this crate,
//! and outside readers (Foxglove, the `mcap` Python package, python-can) read what it writes; the
//! topics and their schemas are in one table, [`TOPICS`].
//!
//! What it must never do: block, allocate or do I/O in [`LogSink::push`], which the 1 kHz loop
//! calls (a push is a copy into a preallocated ring; real-time runs drop and count rather than
//! wait); lose what was already written when a run crashes (chunks closed and files flushed twice
//! a second); panic on a bad log (a damaged or truncated file reads to a clear end or a
//! [`LogError`] naming the file). It knows nothing of the command line or the host's errors.
//!
//! The loop pushes fixed-size [`Record`]s into a bounded, lock-free single-producer ring
//! (`rtrb`, preallocated: a push is a copy and an atomic store, no allocation, no syscall, never a
//! lock); the writer thread polls it (every millisecond when it is empty). Lockstep runs use
//! back-pressure (a full ring waits: the log is complete); real-time runs drop and count instead
//! ([`Backpressure::Drop`]). The JSON documents (parameters, summary) travel on a side channel
//! tagged with the number of records pushed before them, and are written at that position.
//!
//! Crash safety: the writer closes the current MCAP chunk and flushes both files at least once a
//! second of wall time, so a run killed with SIGKILL leaves a file whose every message older than
//! about a second a standard MCAP reader recovers (the summary section is missing; readers that
//! stream from the start do not need it).
//!
//! The MCAP file is written by [`mcap_stream`] (zstd chunks of 1 MiB, level −1); the candump
//! lines by [`candump`]. `log_time` is simulated (or firmware) time; `publish_time` is the
//! kernel's receive timestamp for frames read from SocketCAN, else the wall clock when the record
//! was written.

pub mod candump;
pub mod mcap_stream;
pub mod topics;

pub use topics::{ros1, schema, Schema, Topic, TOPICS};

use firmware::protocol::FwStatus;
use firmware::Frame;
use mcap_stream::{McapStream, McapWriteError};
use models::{PhaseLoads, PlantSample};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Direction of a logged frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dir {
    /// Stage and host node → firmware (what the firmware received).
    HostToFirmware,
    /// Firmware → stage and host node.
    FirmwareToHost,
}

/// The plant state as logged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantRecord {
    /// The sample.
    pub sample: PlantSample,
    /// Loads applied during the tick that ended at the sample, Ω.
    pub load_ohm: [f64; 3],
}

/// One log entry (fixed size, no heap).
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)] // boxing the plant variant would allocate per tick
pub enum Record {
    /// A CAN frame.
    Frame {
        /// Simulated time, µs.
        t_us: u64,
        /// Direction.
        dir: Dir,
        /// The frame.
        frame: Frame,
        /// Kernel receive time (ns since the Unix epoch) of a frame read from SocketCAN, 0 if
        /// none (sent frames, the loopback bus).
        rx_ns: u64,
    },
    /// The plant at the end of a tick.
    Plant {
        /// Simulated time, µs.
        t_us: u64,
        /// State.
        plant: PlantRecord,
    },
    /// A decoded FW_STATUS.
    Status {
        /// Simulated time, µs.
        t_us: u64,
        /// The status.
        status: FwStatus,
    },
    /// The firmware state carried by LOAD_COMMAND changed.
    StateChange {
        /// Simulated time, µs.
        t_us: u64,
        /// Before.
        from: u8,
        /// After.
        to: u8,
        /// Latched faults last reported in FW_STATUS.
        faults: u16,
    },
}

/// What to do when the writer falls behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backpressure {
    /// Wait for it (lockstep: complete logs).
    Block,
    /// Drop and count (real time: never block the loop).
    Drop,
}

/// What the writer did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LogStats {
    /// Messages written to the MCAP file.
    pub mcap_messages: u64,
    /// Lines written to the candump file.
    pub candump_lines: u64,
    /// Records dropped because the writer fell behind.
    pub dropped: u64,
    /// Bytes of the MCAP file.
    pub mcap_bytes: u64,
}

/// Records the ring holds: at four records per tick, about 8 s of a 1 kHz run.
const RING: usize = 1 << 15;

/// A JSON document and the number of records pushed before it.
struct JsonDoc {
    position: u64,
    topic: &'static str,
    json: String,
}

/// The loop's end of the log.
pub struct LogSink {
    ring: rtrb::Producer<Record>,
    json_tx: Option<mpsc::Sender<JsonDoc>>,
    done: Arc<AtomicBool>,
    pushed: u64,
    dropped: u64,
    mode: Backpressure,
    handle: Option<JoinHandle<Result<LogStats, LogError>>>,
}

/// Why a log could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A log file could not be created, written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: MCAP write failed: {source}")]
    McapWrite {
        /// The file.
        path: PathBuf,
        /// Why.
        source: McapWriteError,
    },
    /// The writer thread could not start, or died.
    #[error("{0}")]
    Writer(String),
    /// A line of a candump log is not `(SECONDS.MICROS) IFACE ID#HEX`.
    #[error("{path}: line {line}: {why}")]
    Candump {
        /// The file.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What is wrong with it.
        why: candump::LineError,
    },
}

fn io_err(path: &Path, source: std::io::Error) -> LogError {
    LogError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl LogSink {
    /// Opens the files (a bad path is reported now, before the run) and starts the writer.
    /// `iface` labels candump lines; `epoch` is the wall time of simulated t = 0.
    pub fn start(
        mcap_path: Option<PathBuf>,
        candump_path: Option<PathBuf>,
        iface: &str,
        epoch: SystemTime,
        mode: Backpressure,
    ) -> Result<Option<Self>, LogError> {
        if mcap_path.is_none() && candump_path.is_none() {
            return Ok(None);
        }
        let mcap_file = match &mcap_path {
            Some(p) => Some((p.clone(), File::create(p).map_err(|e| io_err(p, e))?)),
            None => None,
        };
        let candump_file = match &candump_path {
            Some(p) => Some((p.clone(), File::create(p).map_err(|e| io_err(p, e))?)),
            None => None,
        };
        let (ring, records) = rtrb::RingBuffer::<Record>::new(RING);
        let (json_tx, json_rx) = mpsc::channel::<JsonDoc>();
        let done = Arc::new(AtomicBool::new(false));
        let iface = iface.to_string();
        let epoch_ns = epoch
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default()
            .as_nanos() as u64;
        let writer_done = Arc::clone(&done);
        let handle = std::thread::Builder::new()
            .name("recd-log".into())
            .spawn(move || {
                writer_thread(
                    records,
                    json_rx,
                    &writer_done,
                    mcap_file,
                    candump_file,
                    iface,
                    epoch_ns,
                )
            })
            .map_err(|e| LogError::Writer(format!("cannot start the log writer: {e}")))?;
        Ok(Some(Self {
            ring,
            json_tx: Some(json_tx),
            done,
            pushed: 0,
            dropped: 0,
            mode,
            handle: Some(handle),
        }))
    }

    /// Frames this process sent (or, in a replay, fed the firmware) at tick `t_us`, in `dir`:
    /// no receive time.
    pub fn frames_sent(&mut self, t_us: u64, dir: Dir, frames: &[Frame]) {
        for f in frames {
            self.push(Record::Frame {
                t_us,
                dir,
                frame: *f,
                rx_ns: 0,
            });
        }
    }

    /// Adds one record: no allocation, no I/O, no lock. With [`Backpressure::Drop`] a full ring
    /// drops the record (counted); with [`Backpressure::Block`] it waits for the writer.
    #[inline]
    pub fn push(&mut self, r: Record) {
        let mut r = r;
        loop {
            match self.ring.push(r) {
                Ok(()) => {
                    self.pushed += 1;
                    return;
                }
                Err(rtrb::PushError::Full(back)) => {
                    let writer_gone = self.handle.as_ref().is_none_or(JoinHandle::is_finished);
                    if self.mode == Backpressure::Drop || writer_gone {
                        self.dropped += 1;
                        return;
                    }
                    r = back;
                    std::thread::yield_now();
                }
            }
        }
    }

    /// A JSON document on `topic` (run parameters, summary): not for the per-tick path. It is
    /// written after every record pushed before it.
    pub fn json(&mut self, topic: &'static str, json: String) {
        if let Some(tx) = &self.json_tx {
            let _ = tx.send(JsonDoc {
                position: self.pushed,
                topic,
                json,
            });
        }
    }

    fn close(&mut self) -> Option<Result<LogStats, LogError>> {
        drop(self.json_tx.take());
        self.done.store(true, Ordering::Release);
        self.handle.take().map(|h| match h.join() {
            Ok(r) => r,
            Err(_) => Err(LogError::Writer("the log writer thread died".into())),
        })
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes the run's parameters (`/run/params`, JSON): `recd_version` (this crate's, which is
    /// the workspace's, `recd`'s), `command`, `params_toml` (the whole configuration as TOML:
    /// what `replay --verify` re-runs the firmware with) and the command's own `fields` (an
    /// object). Call it before the first record.
    pub fn run_params(&mut self, command: &str, params_toml: &str, fields: serde_json::Value) {
        let mut doc = serde_json::json!({
            "recd_version": env!("CARGO_PKG_VERSION"),
            "command": command,
            "params_toml": params_toml,
        });
        if let (Some(doc), serde_json::Value::Object(fields)) = (doc.as_object_mut(), fields) {
            doc.extend(fields);
        }
        self.json(topics::RUN_PARAMS.name, doc.to_string());
    }

    /// Writes the run's summary (`/run/summary`, JSON) as the last message, then
    /// [`LogSink::finish`].
    pub fn finish_with_summary<T: serde::Serialize>(
        mut self,
        summary: &T,
    ) -> Result<LogStats, LogError> {
        // Serialising the summaries (plain numbers and strings) cannot fail.
        self.json(
            topics::RUN_SUMMARY.name,
            serde_json::to_string(summary).unwrap_or_default(),
        );
        self.finish()
    }

    /// Flushes everything, closes the files and returns the writer's counts.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        let stats = match self.close() {
            Some(r) => r?,
            None => return Err(LogError::Writer("the log writer thread died".into())),
        };
        if self.dropped > 0 {
            tracing::warn!(
                dropped = self.dropped,
                "the log writer fell behind: records dropped (counted in the summary)"
            );
        }
        tracing::debug!(dropped = self.dropped, "log closed");
        Ok(LogStats {
            dropped: self.dropped,
            ..stats
        })
    }
}

impl Drop for LogSink {
    /// A sink dropped without [`LogSink::finish`] (an error path) still lets the writer write
    /// what it holds and close the files: nothing already logged is lost.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

struct Mcap {
    path: PathBuf,
    w: McapStream<BufWriter<File>>,
    ch_tx: u16,
    ch_rx: u16,
    ch_plant: u16,
    ch_status: u16,
    ch_state: u16,
    ch_json: BTreeMap<&'static str, u16>,
    json_schema: u16,
    seq: u32,
}

fn mcap_err(path: &Path, source: McapWriteError) -> LogError {
    LogError::McapWrite {
        path: path.to_path_buf(),
        source,
    }
}

/// Uncompressed size at which a chunk closes (it also closes at every crash-safety flush).
const CHUNK_BYTES: usize = 1 << 20;

impl Mcap {
    /// Writes the header, every schema of [`TOPICS`] and the channels of those not declared on
    /// demand, in the table's order.
    fn open(path: PathBuf, file: File) -> Result<Self, LogError> {
        let e = |err| mcap_err(&path, err);
        let mut w = McapStream::new(BufWriter::with_capacity(1 << 20, file), "recd", CHUNK_BYTES)
            .map_err(e)?;
        let mut schemas: Vec<(&str, u16)> = Vec::new();
        for t in &TOPICS {
            if !schemas.iter().any(|(name, _)| *name == t.schema.name) {
                let s = &t.schema;
                let id = w
                    .add_schema(s.name, s.encoding, s.data.as_bytes())
                    .map_err(e)?;
                schemas.push((s.name, id));
            }
        }
        let schema_id = |s: &Schema| {
            schemas
                .iter()
                .find(|(name, _)| *name == s.name)
                .map_or(0, |(_, id)| *id)
        };
        let mut channels = [0u16; TOPICS.len()];
        for (k, t) in TOPICS.iter().enumerate().filter(|(_, t)| !t.on_demand) {
            let s = schema_id(&t.schema);
            channels[k] = if t.bulk {
                w.add_bulk_channel(s, t.name, t.message_encoding)
            } else {
                w.add_channel(s, t.name, t.message_encoding)
            }
            .map_err(e)?;
        }
        let channel = |topic: Topic| {
            TOPICS
                .iter()
                .position(|t| *t == topic)
                .map_or(0, |k| channels[k])
        };
        Ok(Self {
            ch_tx: channel(topics::HOST_TO_FIRMWARE),
            ch_rx: channel(topics::FIRMWARE_TO_HOST),
            ch_plant: channel(topics::PLANT),
            ch_status: channel(topics::FW_STATUS),
            ch_state: channel(topics::FW_STATE),
            ch_json: BTreeMap::new(),
            json_schema: schema_id(&schema::JSON),
            seq: 0,
            w,
            path,
        })
    }

    fn write(
        &mut self,
        channel_id: u16,
        t_us: u64,
        wall_ns: u64,
        data: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), LogError> {
        self.seq = self.seq.wrapping_add(1);
        self.w
            .message(channel_id, self.seq, t_us * 1000, wall_ns, data)
            .map_err(|e| mcap_err(&self.path, e))
    }
}

struct Sinks {
    mcap: Option<Mcap>,
    candump: Option<(PathBuf, BufWriter<File>)>,
    stats: LogStats,
    line: String,
    last_state: Option<u8>,
    iface: String,
    epoch_ns: u64,
}

impl Sinks {
    fn record(&mut self, r: &Record, wall_ns: u64) -> Result<(), LogError> {
        let (mcap, candump, stats, line, last_state, iface, epoch_ns) = (
            &mut self.mcap,
            &mut self.candump,
            &mut self.stats,
            &mut self.line,
            &mut self.last_state,
            &self.iface,
            self.epoch_ns,
        );
        match r {
            Record::Frame {
                t_us,
                dir,
                frame,
                rx_ns,
            } => {
                if let Some(m) = mcap.as_mut() {
                    let ch = if *dir == Dir::HostToFirmware {
                        m.ch_tx
                    } else {
                        m.ch_rx
                    };
                    let publish = if *rx_ns != 0 { *rx_ns } else { wall_ns };
                    m.write(ch, *t_us, publish, |b| ros1::can_frame(b, frame))?;
                    stats.mcap_messages += 1;
                }
                if let Some((p, w)) = candump.as_mut() {
                    line.clear();
                    candump::write_line(line, epoch_ns + t_us * 1000, iface, frame);
                    w.write_all(line.as_bytes()).map_err(|e| io_err(p, e))?;
                    stats.candump_lines += 1;
                }
            }
            Record::Plant { t_us, plant } => {
                if let Some(m) = mcap.as_mut() {
                    m.write(m.ch_plant, *t_us, wall_ns, |b| ros1::plant(b, plant))?;
                    stats.mcap_messages += 1;
                }
            }
            Record::Status { t_us, status } => {
                if let Some(m) = mcap.as_mut() {
                    m.write(m.ch_status, *t_us, wall_ns, |b| ros1::status(b, status))?;
                    stats.mcap_messages += 1;
                }
            }
            Record::StateChange {
                t_us,
                from,
                to,
                faults,
            } => {
                if *last_state == Some(*to) {
                    return Ok(());
                }
                *last_state = Some(*to);
                if let Some(m) = mcap.as_mut() {
                    m.write(m.ch_state, *t_us, wall_ns, |b| {
                        b.extend_from_slice(&[*from, *to]);
                        b.extend_from_slice(&faults.to_le_bytes());
                    })?;
                    stats.mcap_messages += 1;
                }
            }
        }
        Ok(())
    }

    fn json(&mut self, doc: &JsonDoc, wall_ns: u64) -> Result<(), LogError> {
        let (mcap, stats, topic, json) = (&mut self.mcap, &mut self.stats, doc.topic, &doc.json);
        if let Some(m) = mcap.as_mut() {
            let id = match m.ch_json.get(topic) {
                Some(id) => *id,
                None => {
                    let id =
                        m.w.add_channel(m.json_schema, topic, "json")
                            .map_err(|e| mcap_err(&m.path, e))?;
                    m.ch_json.insert(topic, id);
                    id
                }
            };
            m.write(id, 0, wall_ns, |b| b.extend_from_slice(json.as_bytes()))?;
            stats.mcap_messages += 1;
        }
        Ok(())
    }
}

fn wall_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
        .as_nanos() as u64
}

fn writer_thread(
    mut records: rtrb::Consumer<Record>,
    json_rx: Receiver<JsonDoc>,
    done: &AtomicBool,
    mcap_file: Option<(PathBuf, File)>,
    candump_file: Option<(PathBuf, File)>,
    iface: String,
    epoch_ns: u64,
) -> Result<LogStats, LogError> {
    let mut sinks = Sinks {
        mcap: match mcap_file {
            Some((p, f)) => Some(Mcap::open(p, f)?),
            None => None,
        },
        candump: candump_file.map(|(p, f)| (p, BufWriter::with_capacity(1 << 20, f))),
        stats: LogStats::default(),
        line: String::with_capacity(64),
        last_state: None,
        iface,
        epoch_ns,
    };
    let mut docs: std::collections::VecDeque<JsonDoc> = std::collections::VecDeque::new();
    let mut consumed = 0u64;
    let mut last_flush = Instant::now();
    loop {
        // Seen before looking at the ring: if set, every push happened before this load.
        let finishing = done.load(Ordering::Acquire);
        docs.extend(json_rx.try_iter());
        let wall_ns = wall_now_ns();
        while docs.front().is_some_and(|d| d.position <= consumed) {
            if let Some(d) = docs.pop_front() {
                sinks.json(&d, wall_ns)?;
            }
        }
        let available = records.slots() as u64;
        let take = match docs.front() {
            Some(d) => available.min(d.position - consumed),
            None => available,
        };
        if take > 0 {
            if let Ok(chunk) = records.read_chunk(take as usize) {
                let (a, b) = chunk.as_slices();
                for r in a.iter().chain(b) {
                    sinks.record(r, wall_ns)?;
                }
                chunk.commit_all();
                consumed += take;
            }
        } else if finishing {
            break;
        } else {
            std::thread::sleep(Duration::from_millis(1));
        }
        if last_flush.elapsed() >= Duration::from_millis(500) {
            flush(&mut sinks.mcap, &mut sinks.candump)?;
            last_flush = Instant::now();
        }
    }
    // Documents sent after the last record (the summary).
    docs.extend(json_rx.try_iter());
    let wall_ns = wall_now_ns();
    for d in docs {
        sinks.json(&d, wall_ns)?;
    }
    let mut stats = sinks.stats;
    flush(&mut None, &mut sinks.candump)?;
    if let Some(m) = sinks.mcap {
        let file = m.w.finish().map_err(|e| mcap_err(&m.path, e))?;
        drop(file);
        stats.mcap_bytes = std::fs::metadata(&m.path).map(|md| md.len()).unwrap_or(0);
    }
    Ok(stats)
}

fn flush(
    mcap: &mut Option<Mcap>,
    candump: &mut Option<(PathBuf, BufWriter<File>)>,
) -> Result<(), LogError> {
    if let Some(m) = mcap {
        // Closes the chunk and flushes the file: everything so far survives a crash.
        m.w.flush().map_err(|e| mcap_err(&m.path, e))?;
    }
    if let Some((p, w)) = candump {
        w.flush().map_err(|e| io_err(p, e))?;
    }
    Ok(())
}

/// The plant record of a tick.
pub fn plant_record(sample: &PlantSample, loads: &PhaseLoads) -> PlantRecord {
    PlantRecord {
        sample: *sample,
        load_ohm: loads.resistance_ohm,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::CanId;

    fn count_mcap(path: &Path) -> (u64, bool) {
        let bytes = std::fs::read(path).expect("read");
        let mut n = 0;
        let mut complete = true;
        for m in mcap::MessageStream::new(&bytes).expect("mcap") {
            match m {
                Ok(_) => n += 1,
                Err(_) => {
                    complete = false;
                    break;
                }
            }
        }
        (n, complete)
    }

    /// The file declares exactly the table's topics and schemas (the contract outside readers
    /// rely on), the on-demand ones when first written, and a plant record's payload is the
    /// size its schema says (26 `float32`).
    #[test]
    fn the_file_declares_the_table() {
        let path = std::env::temp_dir().join(format!("recd-log-table-{}.mcap", std::process::id()));
        let mut sink = LogSink::start(
            Some(path.clone()),
            None,
            "vcan0",
            SystemTime::now(),
            Backpressure::Block,
        )
        .expect("opens")
        .expect("a sink");
        sink.run_params("test", "[firmware]\n", serde_json::json!({"corner": 0}));
        sink.push(Record::Plant {
            t_us: 0,
            plant: plant_record(&PlantSample::default(), &PhaseLoads::SHORT),
        });
        sink.finish_with_summary(&serde_json::json!({"ok": true}))
            .expect("finishes");
        let bytes = std::fs::read(&path).expect("read");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        let mut channels: Vec<_> = summary.channels.values().collect();
        channels.sort_by_key(|c| c.id);
        assert_eq!(channels.len(), TOPICS.len());
        for (c, t) in channels.iter().zip(&TOPICS) {
            assert_eq!(c.topic, t.name);
            assert_eq!(c.message_encoding, t.message_encoding);
            let s = c.schema.as_ref().expect("a schema");
            assert_eq!(
                (s.name.as_str(), s.encoding.as_str(), &s.data[..]),
                (t.schema.name, t.schema.encoding, t.schema.data.as_bytes())
            );
        }
        let plant = mcap::MessageStream::new(&bytes)
            .expect("mcap")
            .map(|m| m.expect("message"))
            .find(|m| m.channel.topic == topics::PLANT.name)
            .expect("the plant record");
        assert_eq!(plant.data.len(), 26 * 4);
        let _ = std::fs::remove_file(&path);
    }

    /// Every record pushed reaches the file, in both back-pressure modes, tail included, and
    /// each JSON document lands exactly where it was sent among the records.
    #[test]
    fn every_record_reaches_the_file() {
        for mode in [Backpressure::Block, Backpressure::Drop] {
            let path = std::env::temp_dir().join(format!(
                "recd-log-unit-{}-{mode:?}.mcap",
                std::process::id()
            ));
            let mut sink =
                LogSink::start(Some(path.clone()), None, "vcan0", SystemTime::now(), mode)
                    .expect("opens")
                    .expect("a sink");
            let frame = Frame::new(CanId::new(0x110).expect("id"), &[1, 2, 3, 4, 5, 6, 7, 8])
                .expect("frame");
            let n = 3 * RING as u64 + 290;
            sink.json("/run/params", "{}".into());
            for k in 0..n {
                if k == 1234 {
                    sink.json("/run/mid", "{}".into());
                }
                sink.push(Record::Frame {
                    t_us: k * 1000,
                    dir: Dir::HostToFirmware,
                    frame,
                    rx_ns: 0,
                });
                // Paced so that the ring never fills, however slow the writer on a loaded
                // machine: what is checked is that nothing the ring took is lost.
                while sink.ring.slots() < 1000 {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            sink.json("/run/summary", "{}".into());
            let stats = sink.finish().expect("finishes");
            assert_eq!(stats.dropped, 0, "{mode:?}");
            let (count, complete) = count_mcap(&path);
            assert!(complete, "{mode:?}");
            assert_eq!(count, n + 3, "{mode:?}");
            let bytes = std::fs::read(&path).expect("read");
            let topics: Vec<String> = mcap::MessageStream::new(&bytes)
                .expect("mcap")
                .map(|m| m.expect("message").channel.topic.clone())
                .collect();
            assert_eq!(topics[0], "/run/params");
            assert_eq!(topics[1 + 1234], "/run/mid");
            assert_eq!(topics[topics.len() - 1], "/run/summary");
            assert_eq!(topics.iter().filter(|t| t.starts_with("/run")).count(), 3);
            let _ = std::fs::remove_file(&path);
        }
    }
}
