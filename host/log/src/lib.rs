//! The `recd` run-log format, as a contract of its own: what a run writes (MCAP with `ros1msg`
//! schemas and zstd chunks, and `candump -l` text) and how it is read back. The simulator, the
//! firmware process, the bench and the replay write and read their logs only through this crate,
//! and outside readers (Foxglove, the `mcap` Python package, python-can) read what it writes; the
//! topics and their schemas are in one table, [`TOPICS`].
//!
//! What it must never do: block, allocate or do I/O in [`LogSink::push`], which the 1 kHz loop
//! calls (a push is a copy into a preallocated ring; real-time runs drop and count rather than
//! wait); lose what was already written when a run crashes (chunks closed and files flushed twice
//! a second); panic on a bad log, or let a log's sizes decide its memory: logs come from other
//! people's machines, so the readers stream them with every length checked against a limit
//! before use ([`mcap_stream::MAX_RECORD_BYTES`], [`mcap_stream::MAX_CHUNK_BYTES`],
//! [`candump::MAX_LINE_BYTES`]); a truncated file reads to a clear end, a damaged or hostile one
//! to an error naming it. It knows nothing of the command line or the host's errors.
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
//! stream from the start do not need it). Durability against a power cut or a kernel crash: the
//! writer also syncs both files to the disk every [`SYNC_INTERVAL`] of wall time (on its own
//! thread: the loop never waits for a disk), and when the log ends it syncs them and their
//! folders, so a finished log is on the disk when `finish` returns.
//!
//! The MCAP file is written by [`mcap_stream`] (zstd chunks of 1 MiB, level −1); the candump
//! lines by [`candump`]. `log_time` is simulated (or firmware) time; `publish_time` is the
//! kernel's receive timestamp for frames read from SocketCAN, else the wall clock when the record
//! was written.
//!
//! A log is read back message by message, decoded by topic, with [`messages::for_each`]; the
//! frames it hands over decode with the firmware's wire codec (`firmware::protocol::decode`).
//! Here a log of three LOAD_COMMAND frames, written and read back:
//!
//! ```
//! use firmware::protocol::{decode, encode, LoadCommand, Message as Wire, WireState};
//! use firmware::{Corner, LoadResistance};
//! use recd_log::messages::{self, Message};
//! use recd_log::{Backpressure, Dir, LogSink};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("frames.mcap");
//! let corner = Corner::default();
//! let now = std::time::SystemTime::now();
//! let mut sink = LogSink::start(Some(path.clone()), None, "vcan0", now, Backpressure::Block)?
//!     .expect("a sink: a path was given");
//! for (k, ohm) in [0.0f32, 4.7, 12.5].into_iter().enumerate() {
//!     let command = LoadCommand {
//!         load: [LoadResistance::from_ohm(ohm); 3],
//!         state: WireState::Active,
//!     };
//!     let frame = encode(&Wire::LoadCommand(command), corner, k as u8);
//!     sink.frames_sent(k as u64 * 1000, Dir::FirmwareToHost, &[frame]);
//! }
//! sink.finish()?;
//!
//! let mut r_l_ohm = Vec::new();
//! messages::for_each(std::fs::File::open(&path)?, |m| {
//!     if let Message::Frame { dir: Dir::FirmwareToHost, frame, .. } = m {
//!         if let Ok(Wire::LoadCommand(c)) = decode(&frame, corner).map(|d| d.message) {
//!             r_l_ohm.push(c.load[0].ohm());
//!         }
//!     }
//! })?;
//! assert_eq!(r_l_ohm, [0.0, 4.7, 12.5]);
//! # Ok(())
//! # }
//! ```

pub mod bus;
pub mod candump;
mod durable;
pub mod mcap_stream;
pub mod messages;
pub mod topics;
mod writer;

pub use durable::SYNC_INTERVAL;
pub use topics::{ros1, schema, Schema, StateChanges, Topic, TOPICS};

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

/// A live consumer of the log (the engine's `--live` Foxglove server): the writer thread hands
/// it every record and document after writing them to the files, in the same order. It runs on
/// the writer thread, never on the loop's, and must not block (a slow viewer drops, it does not
/// hold the writer back). It is dropped when the log finishes, after the summary document.
pub trait Tap: Send {
    /// A record, at its simulated time.
    fn record(&mut self, r: &Record);
    /// A JSON document (`/run/params`, `/run/summary`).
    fn document(&mut self, topic: &str, json: &str);
}

/// The files of a log: any of the MCAP log, the candump and the MF4.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogFiles {
    /// The MCAP file (`--log`).
    pub mcap: Option<PathBuf>,
    /// The `candump -l` file (`--candump`).
    pub candump: Option<PathBuf>,
    /// The ASAM MDF 4 file (`--mf4`): the frames as CAN bus logging and the plant's signals
    /// with units (`recd_vehicle::mf4`). It is assembled when the log finishes: a run killed
    /// before leaves none (the MCAP and candump files are the ones a crash keeps).
    pub mf4: Option<PathBuf>,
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
        let files = LogFiles {
            mcap: mcap_path,
            candump: candump_path,
            mf4: None,
        };
        Self::start_files(files, iface, epoch, mode)
    }

    /// [`LogSink::start`] with any of the three files.
    pub fn start_files(
        files: LogFiles,
        iface: &str,
        epoch: SystemTime,
        mode: Backpressure,
    ) -> Result<Option<Self>, LogError> {
        Self::start_tapped(files, None, iface, epoch, mode)
    }

    /// [`LogSink::start_files`] with a [`Tap`] beside the files; `None` when there is neither a
    /// file nor a tap.
    pub fn start_tapped(
        files: LogFiles,
        tap: Option<Box<dyn Tap>>,
        iface: &str,
        epoch: SystemTime,
        mode: Backpressure,
    ) -> Result<Option<Self>, LogError> {
        let LogFiles {
            mcap: mcap_path,
            candump: candump_path,
            mf4: mf4_path,
        } = files;
        if mcap_path.is_none() && candump_path.is_none() && mf4_path.is_none() && tap.is_none() {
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
        let epoch_ns = epoch
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default()
            .as_nanos() as u64;
        let mf4 = match &mf4_path {
            Some(p) => {
                let channels = topics::ros1::PLANT_CHANNELS
                    .iter()
                    .map(|(name, unit)| recd_vehicle::mf4::FloatChannel {
                        name: (*name).to_string(),
                        unit: (*unit).to_string(),
                    })
                    .collect();
                let w = recd_vehicle::mf4::Mf4Writer::create(p, epoch_ns, false, Some(channels))
                    .map_err(|e| io_err(p, e))?;
                Some((p.clone(), w))
            }
            None => None,
        };
        let (ring, records) = rtrb::RingBuffer::<Record>::new(RING);
        let (json_tx, json_rx) = mpsc::channel::<JsonDoc>();
        let done = Arc::new(AtomicBool::new(false));
        let iface = iface.to_string();
        let writer_done = Arc::clone(&done);
        let handle = std::thread::Builder::new()
            .name("recd-log".into())
            .spawn(move || {
                writer::writer_thread(
                    records,
                    json_rx,
                    &writer_done,
                    writer::Files {
                        mcap: mcap_file,
                        candump: candump_file,
                        mf4,
                        tap,
                    },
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
