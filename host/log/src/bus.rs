//! A vehicle log's frames as MCAP (`recd convert drive.blf drive.mcap`): one topic,
//! [`topics::BUS`], of [`schema::BUS_FRAME`] messages at the frames' log times, for Foxglove,
//! Lichtblick or PlotJuggler and for `recd convert` back to candump, ASC or MF4. Not a run log:
//! it has no plant, no run parameters, nothing `recd replay` can re-run.

use crate::mcap_stream::{McapStream, McapWriteError};
use crate::topics::{self, ros1, schema};
use recd_vehicle::BusFrame;
use std::io::Write;

/// Uncompressed size at which a chunk closes.
const CHUNK_BYTES: usize = 1 << 20;

/// Writes frames as [`topics::BUS`] messages.
pub struct BusMcap<W: Write> {
    w: McapStream<W>,
    channel: u16,
    seq: u32,
}

impl<W: Write> BusMcap<W> {
    /// Writes the header, the schema and the channel to `out`.
    pub fn new(out: W) -> Result<Self, McapWriteError> {
        let s = schema::BUS_FRAME;
        let mut w = McapStream::new(out, "recd", CHUNK_BYTES)?;
        let schema_id = w.add_schema(s.name, s.encoding, s.data.as_bytes())?;
        let channel = w.add_channel(schema_id, topics::BUS.name, topics::BUS.message_encoding)?;
        Ok(Self { w, channel, seq: 0 })
    }

    /// Appends one frame at its time (log and publish time alike).
    pub fn frame(&mut self, f: &BusFrame) -> Result<(), McapWriteError> {
        self.seq = self.seq.wrapping_add(1);
        self.w
            .message(self.channel, self.seq, f.time_ns, f.time_ns, |out| {
                ros1::bus_frame(out, f)
            })
    }

    /// Closes the last chunk and writes the summary; the output.
    pub fn finish(self) -> Result<W, McapWriteError> {
        self.w.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{self, Message};

    /// Frames of every kind a vehicle log has come back as themselves, and the file is one
    /// the independent `mcap` crate reads: one channel of the schema's name and text.
    #[test]
    fn frames_read_back_and_the_mcap_crate_reads_the_file() {
        let mut classical = BusFrame::new(1_000, 0x123, false, &[1, 2, 3]);
        classical.channel = 2;
        let extended = BusFrame::new(2_500, 0x18FE_F100, true, &[0xAA; 8]);
        let fd = BusFrame::new(7_000_000_001, 0x7FF, false, &[7; 64]);
        let empty = BusFrame::new(9_000_000_000, 0, true, &[]);
        let frames = [classical, extended, fd, empty];
        let mut w = BusMcap::new(Vec::new()).expect("writer");
        for f in &frames {
            w.frame(f).expect("frame");
        }
        let bytes = w.finish().expect("finish");
        let mut back = Vec::new();
        messages::for_each(&bytes[..], |m| {
            if let Message::Bus(f) = m {
                back.push(f);
            }
        })
        .expect("reads");
        assert_eq!(back, frames);
        let stream = mcap::MessageStream::new(&bytes).expect("mcap reads it");
        let mut n = 0;
        for m in stream {
            let m = m.expect("message");
            assert_eq!(m.channel.topic, "/can/bus");
            let s = m.channel.schema.as_ref().expect("schema");
            assert_eq!(
                (s.name.as_str(), s.encoding.as_str()),
                ("recd/BusFrame", "ros1msg")
            );
            assert_eq!(m.log_time, frames[n].time_ns);
            n += 1;
        }
        assert_eq!(n, frames.len());
    }

    /// A message that is not a frame a bus carries is an error naming the topic.
    #[test]
    fn a_frame_no_bus_carries_is_refused() {
        let mut ok = Vec::new();
        ros1::bus_frame(&mut ok, &BusFrame::new(0, 0x7FF, false, &[1; 12]));
        assert!(ros1::parse_bus_frame(0, &ok).is_some_and(|f| f.fd && f.len == 12));
        let mut bad_len = ok.clone();
        bad_len[8] = 13;
        bad_len.push(0);
        let mut classical_long = ok.clone();
        classical_long[5] = 0;
        let mut big_id = ok.clone();
        big_id[..4].copy_from_slice(&0x800u32.to_le_bytes());
        let mut flag = ok.clone();
        flag[4] = 2;
        let mut tail = ok.clone();
        tail.push(0);
        for bad in [
            bad_len,
            classical_long,
            big_id,
            flag,
            tail,
            ok[..11].to_vec(),
        ] {
            assert_eq!(ros1::parse_bus_frame(0, &bad), None, "{bad:?}");
        }
    }
}
