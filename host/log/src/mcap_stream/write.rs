//! The MCAP writer: records serialised straight into the open chunk, chunks compressed and
//! indexed as they close.

use super::*;

/// Errors of the writer (I/O, or a message on a channel that was never added).
#[derive(Debug, thiserror::Error)]
pub enum McapWriteError {
    /// The file could not be written.
    #[error("{0}")]
    Io(#[from] io::Error),
    /// A message names a channel id that `add_channel` did not return.
    #[error("message on unknown channel {0}")]
    UnknownChannel(u16),
    /// A schema or channel id ran out (more than 65535).
    #[error("too many schemas or channels")]
    TooMany,
}

pub(super) struct ChunkIndex {
    start_ns: u64,
    end_ns: u64,
    offset: u64,
    length: u64,
    /// (channel id, file offset of its Message Index record), by channel id.
    message_indexes: Vec<(u16, u64)>,
    message_index_length: u64,
    compressed: u64,
    uncompressed: u64,
}

/// The writer. `W` is written sequentially (no seeking): a pipe would do.
///
/// Kept against the `mcap` crate's `Writer` (0.26.0, the current release), measured side by side
/// on the real work, writing the messages of a `recd sim --cycle nedc --log` (6,265,804 messages,
/// 179.6 MB of payload) to a file, 5 interleaved rounds, medians, on this project's 2-core VM
/// (`cargo run --release -p recd-log --example mcap_write_speed -- nedc.mcap 5`): this writer
/// 1.634 s (3.83 M messages/s, 252.2 MB), the crate's 7.254 s (0.86 M messages/s, 241.8 MB; zstd
/// level 1, its fastest positive level, with its default compression threads, 1 MiB chunks):
/// 4.4 times as long.
pub struct McapStream<W: Write> {
    out: W,
    pos: u64,
    /// Open chunks: 0 for ordinary channels, 1 for the bulk ones.
    chunks: [OpenChunk; 2],
    chunk_target: usize,
    compressed: Vec<u8>,
    /// Message Index records of the chunk just written (reused buffer).
    index_records: Vec<u8>,
    channel_group: Vec<u8>,
    bulk: Vec<u16>,
    metadata: Vec<(u64, u64, String)>,
    zstd: zstd::stream::raw::Encoder<'static>,
    schemas: Vec<Vec<u8>>,
    channels: Vec<Vec<u8>>,
    channel_counts: Vec<u64>,
    chunk_indexes: Vec<ChunkIndex>,
    times: Option<(u64, u64)>,
    messages: u64,
}

/// A chunk being filled.
pub(super) struct OpenChunk {
    buf: Vec<u8>,
    times: Option<(u64, u64)>,
    /// By channel id: (log time, offset in `buf`) of each of its messages in this chunk (the
    /// vectors keep their capacity from chunk to chunk).
    index: Vec<Vec<(u64, u64)>>,
}

impl OpenChunk {
    fn new(capacity: usize) -> Self {
        Self {
            buf: Vec::with_capacity(capacity),
            times: None,
            index: Vec::new(),
        }
    }
}

pub(super) fn put_str(buf: &mut Vec<u8>, s: &str) {
    buf.extend_from_slice(&(s.len() as u32).to_le_bytes());
    buf.extend_from_slice(s.as_bytes());
}

/// Appends `op`, a length placeholder, lets `body` fill the record and patches the length.
pub(super) fn record(buf: &mut Vec<u8>, op: u8, body: impl FnOnce(&mut Vec<u8>)) {
    buf.push(op);
    let at = buf.len();
    buf.extend_from_slice(&[0; 8]);
    body(buf);
    let len = (buf.len() - at - 8) as u64;
    buf[at..at + 8].copy_from_slice(&len.to_le_bytes());
}

impl<W: Write> McapStream<W> {
    /// Writes the magic and the Header record. `chunk_target` is the uncompressed size at which a
    /// chunk closes.
    pub fn new(mut out: W, library: &str, chunk_target: usize) -> Result<Self, McapWriteError> {
        let mut head = Vec::with_capacity(64);
        head.extend_from_slice(MAGIC);
        record(&mut head, OP_HEADER, |b| {
            put_str(b, "");
            put_str(b, library);
        });
        out.write_all(&head)?;
        Ok(Self {
            out,
            pos: head.len() as u64,
            chunks: [
                OpenChunk::new(chunk_target + (64 << 10)),
                OpenChunk::new(chunk_target + (64 << 10)),
            ],
            chunk_target,
            index_records: Vec::new(),
            channel_group: Vec::new(),
            bulk: Vec::new(),
            metadata: Vec::new(),
            compressed: Vec::with_capacity(zstd::zstd_safe::compress_bound(
                chunk_target + (64 << 10),
            )),
            zstd: zstd::stream::raw::Encoder::new(ZSTD_LEVEL)?,
            schemas: Vec::new(),
            channels: Vec::new(),
            channel_counts: Vec::new(),
            chunk_indexes: Vec::new(),
            times: None,
            messages: 0,
        })
    }

    fn write_out(&mut self, bytes: &[u8]) -> Result<(), McapWriteError> {
        self.out.write_all(bytes)?;
        self.pos += bytes.len() as u64;
        Ok(())
    }

    /// Adds a schema (written now, outside any chunk); returns its id (from 1).
    pub fn add_schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Result<u16, McapWriteError> {
        let id = u16::try_from(self.schemas.len() + 1).map_err(|_| McapWriteError::TooMany)?;
        let mut rec = Vec::new();
        record(&mut rec, OP_SCHEMA, |b| {
            b.extend_from_slice(&id.to_le_bytes());
            put_str(b, name);
            put_str(b, encoding);
            b.extend_from_slice(&(data.len() as u32).to_le_bytes());
            b.extend_from_slice(data);
        });
        self.close_chunks()?;
        self.write_out(&rec)?;
        self.schemas.push(rec);
        Ok(id)
    }

    /// Adds a channel (no metadata; written now, outside any chunk); returns its id (from 0).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
    ) -> Result<u16, McapWriteError> {
        self.add_channel_in(schema_id, topic, message_encoding, 0)
    }

    /// Adds a channel whose messages go into chunks of their own (shared only with the other
    /// bulk channels), and writes a [`LAYOUT_NAME`] Metadata record that says so: a reader that
    /// does not need these channels can skip their chunks undecoded (the plant state is two
    /// thirds of a run log, and `replay --verify` needs only the frames).
    pub fn add_bulk_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
    ) -> Result<u16, McapWriteError> {
        let id = self.add_channel_in(schema_id, topic, message_encoding, 1)?;
        self.bulk.push(id);
        let ids: Vec<String> = self.bulk.iter().map(u16::to_string).collect();
        let value = ids.join(",");
        let mut rec = Vec::new();
        record(&mut rec, OP_METADATA, |b| {
            put_str(b, LAYOUT_NAME);
            let mut map = Vec::new();
            put_str(&mut map, LAYOUT_KEY);
            put_str(&mut map, &value);
            b.extend_from_slice(&(map.len() as u32).to_le_bytes());
            b.extend_from_slice(&map);
        });
        let offset = self.pos;
        self.write_out(&rec)?;
        self.metadata
            .push((offset, rec.len() as u64, LAYOUT_NAME.to_string()));
        Ok(id)
    }

    fn add_channel_in(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        group: u8,
    ) -> Result<u16, McapWriteError> {
        let id = u16::try_from(self.channels.len()).map_err(|_| McapWriteError::TooMany)?;
        let mut rec = Vec::new();
        record(&mut rec, OP_CHANNEL, |b| {
            b.extend_from_slice(&id.to_le_bytes());
            b.extend_from_slice(&schema_id.to_le_bytes());
            put_str(b, topic);
            put_str(b, message_encoding);
            b.extend_from_slice(&0u32.to_le_bytes()); // empty metadata map
        });
        self.close_chunks()?;
        self.write_out(&rec)?;
        self.channels.push(rec);
        self.channel_counts.push(0);
        self.channel_group.push(group);
        Ok(id)
    }

    /// Appends one message; `data` serialises its payload into the chunk buffer (no copy, no
    /// allocation once the buffer has grown to the chunk size).
    pub fn message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), McapWriteError> {
        let Some(count) = self.channel_counts.get_mut(usize::from(channel_id)) else {
            return Err(McapWriteError::UnknownChannel(channel_id));
        };
        *count += 1;
        self.messages += 1;
        let ch = usize::from(channel_id);
        let g = usize::from(self.channel_group[ch].min(1));
        let chunk = &mut self.chunks[g];
        if chunk.index.len() <= ch {
            chunk.index.resize_with(ch + 1, Vec::new);
        }
        chunk.index[ch].push((log_time_ns, chunk.buf.len() as u64));
        record(&mut chunk.buf, OP_MESSAGE, |b| {
            b.extend_from_slice(&channel_id.to_le_bytes());
            b.extend_from_slice(&sequence.to_le_bytes());
            b.extend_from_slice(&log_time_ns.to_le_bytes());
            b.extend_from_slice(&publish_time_ns.to_le_bytes());
            data(b);
        });
        let widen = |t: Option<(u64, u64)>| match t {
            None => Some((log_time_ns, log_time_ns)),
            Some((a, b)) => Some((a.min(log_time_ns), b.max(log_time_ns))),
        };
        chunk.times = widen(chunk.times);
        self.times = widen(self.times);
        if chunk.buf.len() >= self.chunk_target {
            self.close_chunk(g)?;
        }
        Ok(())
    }

    /// Compresses and writes every open chunk.
    fn close_chunks(&mut self) -> Result<(), McapWriteError> {
        self.close_chunk(0)?;
        self.close_chunk(1)
    }

    /// Compresses and writes open chunk `g`, if it holds anything.
    fn close_chunk(&mut self, g: usize) -> Result<(), McapWriteError> {
        let Some((start_ns, end_ns)) = self.chunks[g].times.take() else {
            return Ok(());
        };
        let chunk = &mut self.chunks[g].buf;
        let crc = crc32fast::hash(chunk);
        self.compressed.clear();
        // Room for the whole frame: the compressor never waits for space.
        let bound = zstd::zstd_safe::compress_bound(chunk.len()) + 1024;
        if self.compressed.capacity() < bound {
            self.compressed.reserve(bound);
        }
        compress_chunk(&mut self.zstd, chunk, &mut self.compressed)?;
        let uncompressed = chunk.len() as u64;
        chunk.clear();
        let mut head = Vec::with_capacity(64);
        record(&mut head, OP_CHUNK, |b| {
            b.extend_from_slice(&start_ns.to_le_bytes());
            b.extend_from_slice(&end_ns.to_le_bytes());
            b.extend_from_slice(&uncompressed.to_le_bytes());
            b.extend_from_slice(&crc.to_le_bytes());
            put_str(b, "zstd");
            b.extend_from_slice(&(self.compressed.len() as u64).to_le_bytes());
        });
        // The record's length covers the compressed bytes that follow the head.
        let len = (head.len() - 9 + self.compressed.len()) as u64;
        head[1..9].copy_from_slice(&len.to_le_bytes());
        let offset = self.pos;
        self.out.write_all(&head)?;
        self.out.write_all(&self.compressed)?;
        let length = (head.len() + self.compressed.len()) as u64;
        self.pos += length;
        // The chunk's Message Index records, right after it.
        self.index_records.clear();
        let mut message_indexes = Vec::new();
        for (id, entries) in self.chunks[g].index.iter_mut().enumerate() {
            if entries.is_empty() {
                continue;
            }
            message_indexes.push((id as u16, self.pos + self.index_records.len() as u64));
            record(&mut self.index_records, OP_MESSAGE_INDEX, |b| {
                b.extend_from_slice(&(id as u16).to_le_bytes());
                b.extend_from_slice(&((entries.len() * 16) as u32).to_le_bytes());
                for (t, at) in entries.iter() {
                    b.extend_from_slice(&t.to_le_bytes());
                    b.extend_from_slice(&at.to_le_bytes());
                }
            });
            entries.clear();
        }
        self.out.write_all(&self.index_records)?;
        let message_index_length = self.index_records.len() as u64;
        self.pos += message_index_length;
        self.chunk_indexes.push(ChunkIndex {
            start_ns,
            end_ns,
            offset,
            length,
            message_indexes,
            message_index_length,
            compressed: self.compressed.len() as u64,
            uncompressed,
        });
        Ok(())
    }

    /// Closes the open chunk and flushes the sink: everything so far survives a crash.
    pub fn flush(&mut self) -> Result<(), McapWriteError> {
        self.close_chunks()?;
        self.out.flush()?;
        Ok(())
    }

    /// The sink (to sync the file under it, say).
    pub fn get_ref(&self) -> &W {
        &self.out
    }

    /// Writes DataEnd, the summary section and the Footer; returns the sink.
    pub fn finish(mut self) -> Result<W, McapWriteError> {
        self.close_chunks()?;
        let mut tail = Vec::new();
        record(&mut tail, OP_DATA_END, |b| {
            b.extend_from_slice(&0u32.to_le_bytes())
        });
        let summary_start = self.pos + tail.len() as u64;
        for s in &self.schemas {
            tail.extend_from_slice(s);
        }
        for c in &self.channels {
            tail.extend_from_slice(c);
        }
        let (t0, t1) = self.times.unwrap_or((0, 0));
        record(&mut tail, OP_STATISTICS, |b| {
            b.extend_from_slice(&self.messages.to_le_bytes());
            b.extend_from_slice(&(self.schemas.len() as u16).to_le_bytes());
            b.extend_from_slice(&(self.channels.len() as u32).to_le_bytes());
            b.extend_from_slice(&0u32.to_le_bytes()); // attachments
            b.extend_from_slice(&(self.metadata.len() as u32).to_le_bytes());
            b.extend_from_slice(&(self.chunk_indexes.len() as u32).to_le_bytes());
            b.extend_from_slice(&t0.to_le_bytes());
            b.extend_from_slice(&t1.to_le_bytes());
            let counts: BTreeMap<u16, u64> = self
                .channel_counts
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(id, n)| (id as u16, *n))
                .collect();
            b.extend_from_slice(&((counts.len() * 10) as u32).to_le_bytes());
            for (id, n) in counts {
                b.extend_from_slice(&id.to_le_bytes());
                b.extend_from_slice(&n.to_le_bytes());
            }
        });
        for c in &self.chunk_indexes {
            record(&mut tail, OP_CHUNK_INDEX, |b| {
                b.extend_from_slice(&c.start_ns.to_le_bytes());
                b.extend_from_slice(&c.end_ns.to_le_bytes());
                b.extend_from_slice(&c.offset.to_le_bytes());
                b.extend_from_slice(&c.length.to_le_bytes());
                b.extend_from_slice(&((c.message_indexes.len() * 10) as u32).to_le_bytes());
                for (id, at) in &c.message_indexes {
                    b.extend_from_slice(&id.to_le_bytes());
                    b.extend_from_slice(&at.to_le_bytes());
                }
                b.extend_from_slice(&c.message_index_length.to_le_bytes());
                put_str(b, "zstd");
                b.extend_from_slice(&c.compressed.to_le_bytes());
                b.extend_from_slice(&c.uncompressed.to_le_bytes());
            });
        }
        for (offset, length, name) in &self.metadata {
            record(&mut tail, OP_METADATA_INDEX, |b| {
                b.extend_from_slice(&offset.to_le_bytes());
                b.extend_from_slice(&length.to_le_bytes());
                put_str(b, name);
            });
        }
        record(&mut tail, OP_FOOTER, |b| {
            b.extend_from_slice(&summary_start.to_le_bytes());
            b.extend_from_slice(&0u64.to_le_bytes()); // no summary offsets
            b.extend_from_slice(&0u32.to_le_bytes()); // summary CRC not computed
        });
        tail.extend_from_slice(MAGIC);
        self.write_out(&tail)?;
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Compresses a chunk's records into `out` (empty, with room for the compress bound) as one
/// zstd frame with its content size in the header, the first record in a block of its own: a
/// reader that only needs to know whose chunk this is ([`first_channel`]) decodes a few dozen
/// bytes, not the first 128 KiB block.
pub(super) fn compress_chunk(
    enc: &mut zstd::stream::raw::Encoder<'static>,
    records: &[u8],
    out: &mut Vec<u8>,
) -> io::Result<()> {
    use zstd::stream::raw::{InBuffer, Operation, OutBuffer};
    let stalled = || io::Error::other("zstd made no progress (output buffer full)");
    enc.reinit()?;
    enc.set_pledged_src_size(Some(records.len() as u64))?;
    let first = u64_at(records, 1)
        .and_then(|l| usize::try_from(l).ok())
        .map_or(records.len(), |l| l.saturating_add(9).min(records.len()));
    let mut output = OutBuffer::around(out);
    for (part, flush) in [(&records[..first], true), (&records[first..], false)] {
        let mut input = InBuffer::around(part);
        while input.pos() < part.len() {
            let before = (input.pos(), output.pos());
            enc.run(&mut input, &mut output)?;
            if (input.pos(), output.pos()) == before {
                return Err(stalled());
            }
        }
        if flush {
            while enc.flush(&mut output)? > 0 {
                if output.pos() == output.capacity() {
                    return Err(stalled());
                }
            }
        }
    }
    while enc.finish(&mut output, true)? > 0 {
        if output.pos() == output.capacity() {
            return Err(stalled());
        }
    }
    Ok(())
}
