//! A `recd` MCAP log read back message by message, each decoded by its topic: a CAN frame, a
//! plant state, a JSON document. A program reads a series (the piston speed, `R_L`) or the
//! frames without knowing the channels' ids or the schemas' byte layout; the reading is
//! [`crate::mcap_stream::read_messages_from`]'s (streamed, bounded, a file cut short read to its
//! cut).
//!
//! ```
//! use recd_log::messages::{self, Message};
//! use recd_log::{plant_record, Backpressure, LogSink, Record};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("run.mcap");
//! let now = std::time::SystemTime::now();
//! let mut sink = LogSink::start(Some(path.clone()), None, "vcan0", now, Backpressure::Block)?
//!     .expect("a sink: a path was given");
//! for k in 0..3u32 {
//!     let sample = models::PlantSample {
//!         piston_velocity_mps: 0.25 * f64::from(k),
//!         ..Default::default()
//!     };
//!     let plant = plant_record(&sample, &models::PhaseLoads::SHORT);
//!     sink.push(Record::Plant { t_us: u64::from(k) * 1000, plant });
//! }
//! sink.finish()?;
//!
//! let mut speed_mps = Vec::new();
//! let end = messages::for_each(std::fs::File::open(&path)?, |m| {
//!     if let Message::Plant { t_us, state } = m {
//!         speed_mps.push((t_us, state.piston_velocity_mps));
//!     }
//! })?;
//! assert_eq!(speed_mps, [(0, 0.0), (1000, 0.25), (2000, 0.5)]);
//! assert_eq!(end.truncated, None);
//! # Ok(())
//! # }
//! ```

use crate::mcap_stream::{read_messages_from, Event, McapReadError, ReadEnd};
use crate::topics::{self, ros1};
use crate::Dir;
use firmware::Frame;
use std::io::Read;

/// One message of a log, decoded by its topic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message<'a> {
    /// A CAN frame ([`topics::HOST_TO_FIRMWARE`] or [`topics::FIRMWARE_TO_HOST`]); decode it
    /// with `firmware::protocol::decode`.
    Frame {
        /// Log time (simulated or firmware time), µs.
        t_us: u64,
        /// Which way it went.
        dir: Dir,
        /// The frame.
        frame: Frame,
    },
    /// A frame of a vehicle log converted to MCAP ([`topics::BUS`]), its time the log time.
    Bus(recd_vehicle::BusFrame),
    /// The plant at the end of a tick ([`topics::PLANT`]).
    Plant {
        /// Log time, µs.
        t_us: u64,
        /// The state, as logged (`float32`).
        state: ros1::PlantState,
    },
    /// A JSON document ([`topics::RUN_PARAMS`], [`topics::RUN_SUMMARY`]).
    Json {
        /// Log time, µs.
        t_us: u64,
        /// Its topic.
        topic: &'a str,
        /// The document (not checked to be JSON).
        json: &'a str,
    },
    /// A message of any other topic ([`topics::FW_STATUS`], [`topics::FW_STATE`], another
    /// writer's), undecoded: its schema is in [`topics::TOPICS`].
    Other {
        /// Log time, µs.
        t_us: u64,
        /// Its topic (empty for a channel the file never declared).
        topic: &'a str,
        /// The payload.
        data: &'a [u8],
    },
}

/// Bytes of topic names a read holds (its channels' names, for [`Message::Other`]): a file
/// declaring more is [`McapReadError::Malformed`] (a log's sizes never decide the reader's
/// memory; `recd`'s own topics take 100 bytes).
pub const MAX_TOPIC_BYTES: usize = 1 << 20;

/// What a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Carries {
    Frames(Dir),
    Bus,
    Plant,
    Json,
    Other,
}

fn carries(topic: &str) -> Carries {
    match topic {
        t if t == topics::HOST_TO_FIRMWARE.name => Carries::Frames(Dir::HostToFirmware),
        t if t == topics::FIRMWARE_TO_HOST.name => Carries::Frames(Dir::FirmwareToHost),
        t if t == topics::PLANT.name => Carries::Plant,
        t if t == topics::BUS.name => Carries::Bus,
        t if t == topics::RUN_PARAMS.name || t == topics::RUN_SUMMARY.name => Carries::Json,
        _ => Carries::Other,
    }
}

/// The channels declared so far, by id, and the bytes of their names.
#[derive(Default)]
struct Channels {
    by_id: Vec<(Carries, String)>,
    name_bytes: usize,
}

impl Channels {
    /// Declares channel `id`; false when the names would exceed [`MAX_TOPIC_BYTES`].
    fn declare(&mut self, id: u16, topic: &str) -> bool {
        let id = usize::from(id);
        if self.by_id.len() <= id {
            self.by_id.resize(id + 1, (Carries::Other, String::new()));
        }
        let held = self.name_bytes - self.by_id[id].1.len() + topic.len();
        if held > MAX_TOPIC_BYTES {
            return false;
        }
        self.name_bytes = held;
        self.by_id[id] = (carries(topic), topic.to_string());
        true
    }

    fn get(&self, id: u16) -> (Carries, &str) {
        self.by_id
            .get(usize::from(id))
            .map_or((Carries::Other, ""), |(c, t)| (*c, t.as_str()))
    }
}

/// A message decoded by what its channel carries; `None` if its payload is not its schema's.
fn decode<'a>(what: Carries, topic: &'a str, t_ns: u64, data: &'a [u8]) -> Option<Message<'a>> {
    let t_us = t_ns / 1000;
    match what {
        Carries::Bus => ros1::parse_bus_frame(t_ns, data).map(Message::Bus),
        Carries::Frames(dir) => {
            ros1::parse_can_frame(data).map(|frame| Message::Frame { t_us, dir, frame })
        }
        Carries::Plant => ros1::parse_plant(data).map(|state| Message::Plant { t_us, state }),
        Carries::Json => {
            std::str::from_utf8(data)
                .ok()
                .map(|json| Message::Json { t_us, topic, json })
        }
        Carries::Other => Some(Message::Other { t_us, topic, data }),
    }
}

/// Hands every message of the MCAP log read from `src` to `on`, decoded by its topic, in file
/// order: each topic's messages in the order they were logged, but the plant states, chunked
/// apart from the other topics ([`topics::Topic::bulk`]), interleave with them a chunk at a
/// time, not by time (sort by `t_us` to merge them). Returns how the read ended
/// ([`ReadEnd::truncated`]: where a crashed run's file was cut; everything before it was handed
/// over).
///
/// A damaged or hostile file is an error, as for [`read_messages_from`]; so is a frame or plant
/// message whose payload is not its schema's (not a classical CAN frame, not
/// [`ros1::PLANT_STATE_BYTES`] bytes), a JSON document that is not UTF-8, and channels whose
/// names exceed [`MAX_TOPIC_BYTES`]: nothing after it is handed over, and the error says which.
pub fn for_each(
    src: impl Read + Send,
    mut on: impl FnMut(Message<'_>),
) -> Result<ReadEnd, McapReadError> {
    let mut channels = Channels::default();
    let mut bad: Option<String> = None;
    let end = read_messages_from(
        src,
        |_| false,
        |e| match e {
            _ if bad.is_some() => {}
            Event::Channel { id, topic } => {
                if !channels.declare(id, topic) {
                    bad = Some(format!(
                        "its channels' topics take more than {MAX_TOPIC_BYTES} bytes"
                    ));
                }
            }
            Event::Message(m) => {
                let (what, topic) = channels.get(m.channel_id);
                match decode(what, topic, m.log_time_ns, m.data) {
                    Some(message) => on(message),
                    None => {
                        bad = Some(format!(
                        "a {topic} message at log time {} ns does not fit its schema ({} bytes)",
                        m.log_time_ns,
                        m.data.len()
                    ))
                    }
                }
            }
        },
    )?;
    match bad {
        Some(why) => Err(McapReadError::Malformed(why)),
        None => Ok(end),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_stream::McapStream;
    use crate::{plant_record, Backpressure, LogSink, PlantRecord, Record};
    use firmware::protocol::FwStatus;
    use firmware::CanId;
    use models::{PhaseLoads, PlantSample};
    use std::time::SystemTime;

    /// What a sink writes comes back by topic, in order: the frames with their direction, the
    /// plant states' signals (as `float32`), the JSON documents, the other topics raw; a plant
    /// message of the wrong size is an error naming it.
    #[test]
    fn a_log_reads_back_by_topic() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("run.mcap");
        let mut sink = LogSink::start(
            Some(path.clone()),
            None,
            "vcan0",
            SystemTime::now(),
            Backpressure::Block,
        )
        .expect("opens")
        .expect("a sink");
        sink.run_params("test", "", serde_json::json!({}));
        let frame = Frame::new(CanId::new(0x110).expect("id"), &[1, 2, 3]).expect("frame");
        sink.frames_sent(1000, Dir::HostToFirmware, &[frame]);
        let sample = PlantSample {
            piston_velocity_mps: -0.5,
            ..PlantSample::default()
        };
        let loads = PhaseLoads {
            resistance_ohm: [1.0, 2.0, 4.0],
        };
        sink.push(Record::Plant {
            t_us: 1000,
            plant: plant_record(&sample, &loads),
        });
        sink.push(Record::Status {
            t_us: 2000,
            status: FwStatus::default(),
        });
        sink.frames_sent(2000, Dir::FirmwareToHost, &[frame]);
        sink.finish_with_summary(&serde_json::json!({"ok": true}))
            .expect("finishes");

        let mut seen = Vec::new();
        let end = for_each(std::fs::File::open(&path).expect("open"), |m| {
            seen.push(match m {
                Message::Frame { t_us, dir, frame } => {
                    format!("{t_us} {dir:?} {:x}", frame.id.raw())
                }
                Message::Plant { t_us, state } => format!(
                    "{t_us} plant {} {:?}",
                    state.piston_velocity_mps, state.load_ohm
                ),
                Message::Json { t_us, topic, json } => format!("{t_us} {topic} {}", json.len()),
                Message::Other { t_us, topic, data } => format!("{t_us} {topic} {}", data.len()),
                Message::Bus(f) => format!("bus {f:?}"),
            });
        })
        .expect("reads");
        assert_eq!(end, ReadEnd::default());
        // The plant states are chunked apart: their place among the others is the chunks'.
        let (plant, others): (Vec<String>, Vec<String>) =
            seen.into_iter().partition(|m| m.contains(" plant "));
        assert_eq!(plant, ["1000 plant -0.5 [1.0, 2.0, 4.0]"]);
        let summary = serde_json::json!({"ok": true}).to_string().len();
        assert_eq!(others.len(), 5, "{others:?}");
        assert!(others[0].starts_with("0 /run/params "), "{others:?}");
        assert_eq!(
            others[1..],
            [
                "1000 HostToFirmware 110".to_string(),
                "2000 /firmware/status 19".into(),
                "2000 FirmwareToHost 110".into(),
                format!("0 /run/summary {summary}"),
            ]
        );
    }

    /// Other writers' topics come with their names, up to [`MAX_TOPIC_BYTES`] of names in all;
    /// a file declaring more is refused.
    #[test]
    fn topic_names_are_held_up_to_a_bound() {
        let half = "x".repeat(MAX_TOPIC_BYTES / 2);
        let file = |names: &[&str]| {
            let mut w = McapStream::new(Vec::new(), "test", 1 << 20).expect("writer");
            let schema = w.add_schema("raw", "", b"").expect("schema");
            for (k, name) in names.iter().enumerate() {
                let ch = w.add_channel(schema, name, "raw").expect("channel");
                w.message(ch, 1, k as u64 * 1000, 0, |b| b.push(k as u8))
                    .expect("message");
            }
            w.finish().expect("finish")
        };
        let mut seen = Vec::new();
        let ok = file(&["/a", &half[2..], &half]);
        for_each(&ok[..], |m| {
            if let Message::Other { t_us, topic, data } = m {
                seen.push((t_us, topic.len(), data.to_vec()));
            }
        })
        .expect("reads");
        let n = MAX_TOPIC_BYTES / 2;
        assert_eq!(
            seen,
            [(0, 2, vec![0]), (1, n - 2, vec![1]), (2, n, vec![2])]
        );
        let over = file(&["/a", &half[1..], &half]);
        let e = for_each(&over[..], |_| {}).expect_err("refused");
        assert_eq!(
            e,
            McapReadError::Malformed(format!(
                "its channels' topics take more than {MAX_TOPIC_BYTES} bytes"
            ))
        );
    }

    /// A plant message of the wrong size stops the read with an error naming its topic and
    /// time; what came before it was handed over.
    #[test]
    fn a_message_off_its_schema_is_an_error() {
        let mut w = McapStream::new(Vec::new(), "test", 1 << 20).expect("writer");
        let s = topics::schema::PLANT_STATE;
        let schema = w
            .add_schema(s.name, s.encoding, s.data.as_bytes())
            .expect("schema");
        let ch = w
            .add_channel(schema, topics::PLANT.name, "ros1")
            .expect("channel");
        let good = PlantRecord {
            sample: PlantSample::default(),
            load_ohm: [1.0; 3],
        };
        w.message(ch, 1, 1_000_000, 0, |b| ros1::plant(b, &good))
            .expect("message");
        w.message(ch, 2, 2_000_000, 0, |b| b.extend_from_slice(&[0; 8]))
            .expect("message");
        w.message(ch, 3, 3_000_000, 0, |b| ros1::plant(b, &good))
            .expect("message");
        let bytes = w.finish().expect("finish");
        let mut times = Vec::new();
        let e = for_each(&bytes[..], |m| {
            if let Message::Plant { t_us, .. } = m {
                times.push(t_us);
            }
        })
        .expect_err("refused");
        assert_eq!(times, [1000]);
        assert_eq!(
            e,
            McapReadError::Malformed(
                "a /plant message at log time 2000000 ns does not fit its schema (8 bytes)".into()
            )
        );
    }
}
