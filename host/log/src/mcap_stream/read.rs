//! The MCAP readers: the whole-file and streaming readers, tolerant of a file cut short.
//!
//! A log comes from someone else's machine: every field is hostile. What the readers hold is
//! bounded whatever the file says:
//!
//! - a record is read into memory only if the reader needs it (Chunk, Channel, Message,
//!   Metadata) and claims at most [`MAX_RECORD_BYTES`]; any other record (an Attachment, the
//!   Header, an unknown opcode) is skipped by reading past it, never held, whatever its length;
//! - a chunk's records are at most [`MAX_CHUNK_BYTES`]: a chunk declaring more is refused, and its
//!   decompression writes into a buffer of the declared size, so a decompression bomb stops
//!   there (zstd one-shot; the peek at a chunk's first record decodes 11 bytes with a window of
//!   at most [`MAX_CHUNK_BYTES`]);
//! - a few chunks are in flight at a time (the reading thread, [`WORKERS`] decompression threads
//!   with one item queued on each side), their buffers recycled: the readers' memory does not
//!   grow with the file or the number of its chunks (peak RSS of `recd replay`, by GNU time:
//!   101 MiB on a stream of 64 chunks at the limit, 22 MiB on a chunk hiding 8 GiB of zeros,
//!   16 MiB on a 600 s log; the files are those of `host/tests/hostile_logs.rs`);
//! - the summary section and its indexes are never read (a linear reader stops at DataEnd), so
//!   an index pointing outside the file, or anywhere, cannot mislead it.
//!
//! A file that *ends* early (a crash: cut before its footer, inside a record or a chunk) reads
//! to the last complete record and says where it was cut ([`ReadEnd::truncated`]). A file that
//! is *wrong* (a chunk failing its CRC or not decompressing to its declared size, a record
//! longer than the limits, a record in a chunk cut short, a Message or Channel record too short
//! for its fields) stops with [`McapReadError::Malformed`] naming the byte offset; an unknown
//! compression with [`McapReadError::Unsupported`] naming it. Chunks a caller skips (the
//! plant state under `replay --verify`) are neither decompressed nor checked. Nothing in a file
//! makes the readers panic (`tests.rs`: any bytes overwritten, any cut; bombs; huge lengths).

use super::*;

/// One message as the fast reader hands it over (borrowed from the file or the chunk buffer).
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    /// Channel id.
    pub channel_id: u16,
    /// `log_time`, ns.
    pub log_time_ns: u64,
    /// `publish_time`, ns.
    pub publish_time_ns: u64,
    /// Payload.
    pub data: &'a [u8],
}

/// What the fast reader hands over.
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// A Channel record.
    Channel {
        /// Its id.
        id: u16,
        /// Its topic.
        topic: &'a str,
    },
    /// A Message record.
    Message(RawMessage<'a>),
}

/// Why the reader stopped without reading the whole file (a file cut short is not an error: see
/// [`ReadEnd::truncated`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum McapReadError {
    /// A chunk compression this reader does not do (the name as the file gives it, escaped and
    /// cut to 40 characters).
    #[error("chunk compression {0} is not supported (recd reads zstd and uncompressed chunks; re-compress the file's chunks with zstd)")]
    Unsupported(String),
    /// Not an MCAP file.
    #[error("no MCAP magic")]
    NotMcap,
    /// The file is damaged or hostile: what is wrong, and at which byte.
    #[error("{0}")]
    Malformed(String),
    /// The file could not be read.
    #[error("read error: {0}")]
    Io(String),
}

/// Largest record the reader reads into memory (a chunk of [`MAX_CHUNK_BYTES`] records that
/// does not compress, with its header): a longer Chunk, Channel, Message or Metadata record is
/// [`McapReadError::Malformed`].
pub const MAX_RECORD_BYTES: u64 = MAX_CHUNK_BYTES + (64 << 10);

/// Largest chunk, in bytes of records (its declared uncompressed size): 16 MiB, sixteen times
/// the chunks `recd` writes and more than other writers' defaults (the `mcap` crate and
/// Foxglove's writers use under 1 MiB). A chunk declaring more is
/// [`McapReadError::Malformed`], whatever its compressed size.
pub const MAX_CHUNK_BYTES: u64 = 16 << 20;

/// A name from the file, fit for a message: escaped, at most 40 characters.
fn shown(name: &str) -> String {
    let short: String = name.chars().take(40).collect();
    let more = if short.len() < name.len() { "…" } else { "" };
    format!("{short:?}{more}")
}

/// Streams every Channel and Message record of an MCAP file (held in memory) to `on`; see
/// [`read_messages_from`].
pub fn read_messages(
    bytes: &[u8],
    on: impl FnMut(Event<'_>),
) -> Result<Option<String>, McapReadError> {
    read_messages_from(bytes, |_| false, on).map(|end| end.truncated)
}

/// How a read ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadEnd {
    /// `None` for a complete file, else why reading stopped early.
    pub truncated: Option<String>,
    /// Chunks of skipped bulk channels left undecoded.
    pub chunks_skipped: u64,
}

/// What the reading threads hand to the parsing one.
pub(super) enum Item<T> {
    /// The records of a chunk (decompressed), with the chunk's byte offset in the file.
    Records(u64, Vec<u8>),
    /// A chunk's records digested by a worker (see [`read_digested_from`]).
    Digested(T),
    /// A chunk body still to decompress (between the reading thread and a worker), at a byte
    /// offset of the file, with the caller's classes of the channels declared so far.
    Chunk(u64, Vec<u8>, Classes),
    /// A chunk of skipped bulk channels, left compressed.
    Skipped,
    /// A record outside chunks, at a byte offset.
    Record(u64, u8, Vec<u8>),
    /// The end: `None` for a complete data section, else where the file was cut.
    End(Option<String>),
    /// A file this reader refuses (damaged, hostile, an unknown compression).
    Failed(McapReadError),
}

/// Reads exactly `buf.len()` bytes; `Ok(false)` at a clean end of input before the first byte.
pub(super) fn read_full(src: &mut impl Read, buf: &mut [u8]) -> io::Result<bool> {
    let mut got = 0;
    while got < buf.len() {
        match src.read(&mut buf[got..]) {
            Ok(0) => {
                return if got == 0 {
                    Ok(false)
                } else {
                    Err(io::ErrorKind::UnexpectedEof.into())
                }
            }
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(true)
}

/// Reads a record body of `len` bytes into `body` (its old contents overwritten); false if the
/// input ends first. Grows the buffer a piece (at most 16 MiB) at a time as the bytes arrive.
pub(super) fn read_body(src: &mut impl Read, body: &mut Vec<u8>, len: u64) -> io::Result<bool> {
    const PIECE: u64 = 16 << 20;
    let Ok(len) = usize::try_from(len) else {
        return Ok(false);
    };
    let mut got = 0;
    while got < len {
        let want = (len - got).min(PIECE as usize);
        if body.len() < got + want {
            body.resize(got + want, 0);
        }
        match read_full(src, &mut body[got..got + want]) {
            Ok(true) => {}
            Ok(false) => return Ok(false),
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(false),
            Err(e) => return Err(e),
        }
        got += want;
    }
    body.truncate(len);
    Ok(true)
}

/// Streams every Channel and Message record of an MCAP file to `on`, in file order, inside zstd
/// or uncompressed chunks or not. The file is read sequentially and never held whole: a
/// helper thread reads and decompresses the next chunk while this one hands over the last.
///
/// Returns `None` for a complete file, or where it was cut (a crash): everything before that
/// point has been handed over. Stops at DataEnd (the summary section repeats what the data
/// section had). A damaged or hostile file is an error (see the module docs for the limits):
/// what came before the damage has been handed over.
///
/// This is the replay's reader: the `mcap` crate's `MessageStream` allocates per message and
/// needs the whole file in memory, and its sans-IO `LinearReader` (with `parse_record`), which
/// does neither, is slower on the real work: `host/examples/mcap_speed.rs` runs `recd replay
/// nedc.mcap --verify` as it is and the same verification on `LinearReader` (the replay's
/// per-message work on its reading thread, the re-run overlapped on another, each chunk's CRC
/// checked before its records are handed over), interleaved in one run. On the log of a whole
/// NEDC run (`recd sim --cycle nedc --log`, 252 MB, 6,265,804 messages; release build, 2-vCPU
/// AMD EPYC shared with another build), `mcap` 0.24.0, medians of 7 rounds: 0.489 s here,
/// 0.948 s on `LinearReader` (+94%); of 5 rounds, 0.763 s and 1.410 s (+85%). Reading every
/// message alone: 0.285 s and 0.667 s. With `mcap` 0.26.0 (the current release), the machine
/// unloaded, 5 rounds: 0.461 s and 1.146 s (+149%); every message alone 0.233 s and 1.010 s. It runs on one thread and cannot leave the plant chunks compressed (two
/// thirds of the file). On a copy cut at 60% (a crash) it hands over the same 3,872,044
/// messages of the complete chunks when it checks CRCs first (a part of the cut chunk as well
/// when it checks them at the chunk's end), then `UnexpectedEof`: the same as here.
///
/// `skip(topic)`: channels the caller does not need. Chunks that a [`LAYOUT_NAME`] record says
/// hold only bulk channels, all of them skipped, are not decompressed (a peek at their first
/// record decides); their messages are not handed over and are counted in
/// [`ReadEnd::chunks_skipped`]. Messages of skipped channels in other chunks are still handed
/// over.
pub fn read_messages_from(
    src: impl Read + Send,
    skip: impl Fn(&str) -> bool + Send,
    mut on: impl FnMut(Event<'_>),
) -> Result<ReadEnd, McapReadError> {
    read_digested_from(
        src,
        skip,
        |_| 0,
        |_, _| None::<()>,
        |piece| {
            if let Piece::Event(e) = piece {
                on(e);
            }
        },
    )
}

/// The caller's class of each channel id below 64 (0: not declared, or ids the caller does not
/// classify), as `classify` gave it when the Channel record was read.
pub type Classes = [u8; 64];

/// What [`read_digested_from`] hands over.
#[derive(Debug)]
pub enum Piece<'a, T> {
    /// A record: of a chunk the digest left to the caller, or outside chunks.
    Event(Event<'a>),
    /// A chunk's records as a worker digested them.
    Digest(T),
}

/// [`read_messages_from`], with the parsing of each chunk's records done by the decompression
/// threads, on the records while they are in that thread's cache: `digest(classes, records)`
/// turns a chunk's records into a `T` (with `classes`, from `classify(topic)`, for the channels
/// declared before the chunk), or gives `None` to have them handed over one by one instead (a
/// record it does not expect). Digests and events come in file order.
pub fn read_digested_from<T: Send>(
    mut src: impl Read + Send,
    skip: impl Fn(&str) -> bool + Send,
    classify: impl Fn(&str) -> u8 + Send,
    digest: impl Fn(&Classes, &[u8]) -> Option<T> + Sync,
    mut on: impl FnMut(Piece<'_, T>),
) -> Result<ReadEnd, McapReadError> {
    let mut magic = [0u8; 8];
    if !matches!(read_full(&mut src, &mut magic), Ok(true)) || &magic != MAGIC {
        return Err(McapReadError::NotMcap);
    }
    // Chunks to decompress go to the workers in turn (the others, e.g. skipped chunks, pass
    // through either); the order queue says which worker has the next item, so items come back
    // in file order. One item in flight per queue: bounded memory.
    use std::sync::mpsc::{channel, sync_channel};
    let (order_tx, order_rx) = channel::<usize>();
    let (raw_tx, raw_rx): (Vec<_>, Vec<_>) =
        (0..WORKERS).map(|_| sync_channel::<Item<T>>(1)).unzip();
    let (done_tx, done_rx): (Vec<_>, Vec<_>) =
        (0..WORKERS).map(|_| sync_channel::<Item<T>>(1)).unzip();
    let (back_tx, back_rx): (Vec<_>, Vec<_>) = (0..WORKERS).map(|_| channel::<Vec<u8>>()).unzip();
    let (spent_tx, spent_rx) = channel::<Vec<u8>>();
    std::thread::scope(|scope| {
        scope.spawn(move || read_items(src, &raw_tx, &order_tx, &spent_rx, &skip, &classify));
        let digest = &digest;
        for ((raw, done), back) in raw_rx.into_iter().zip(done_tx).zip(back_rx) {
            let spent = spent_tx.clone();
            scope.spawn(move || decompress_items(&raw, &done, &back, &spent, digest));
        }
        drop(spent_tx);
        let mut end: Result<Option<String>, McapReadError> =
            Ok(Some("the reader stopped".to_string()));
        let mut skipped = 0u64;
        'items: while let Ok(w) = order_rx.recv() {
            let Ok(item) = done_rx[w].recv() else {
                break;
            };
            match item {
                Item::Records(pos, buf) => {
                    if let Err(e) = dispatch_chunk(pos, &buf, &mut |e| on(Piece::Event(e))) {
                        end = Err(e);
                        break 'items;
                    }
                    let _ = back_tx[w].send(buf);
                }
                Item::Digested(d) => on(Piece::Digest(d)),
                Item::Record(pos, op, body) => {
                    if let Err(why) = dispatch(op, &body, &mut |e| on(Piece::Event(e))) {
                        end = Err(McapReadError::Malformed(format!(
                            "the record at byte {pos}: {why}"
                        )));
                        break;
                    }
                }
                Item::Chunk(..) => {}
                Item::Skipped => skipped += 1,
                Item::End(why) => {
                    end = Ok(why);
                    break;
                }
                Item::Failed(e) => {
                    end = Err(e);
                    break;
                }
            }
        }
        // Dropping the receivers stops the other threads at their next send.
        drop(done_rx);
        end.map(|truncated| ReadEnd {
            truncated,
            chunks_skipped: skipped,
        })
    })
}

/// Every record of a decompressed chunk (at byte `pos` of the file) to `on`; the first
/// malformed one is an error naming the chunk and the offset.
fn dispatch_chunk(
    pos: u64,
    buf: &[u8],
    on: &mut impl FnMut(Event<'_>),
) -> Result<(), McapReadError> {
    let mut at = 0;
    loop {
        let why = match next_record(buf, at) {
            Ok(Some((op, body, next))) => match dispatch(op, body, on) {
                Ok(()) => {
                    at = next;
                    continue;
                }
                Err(why) => why,
            },
            Ok(None) => return Ok(()),
            Err(why) => why,
        };
        return Err(McapReadError::Malformed(format!(
            "the chunk at byte {pos}: its record at offset {at}: {why}"
        )));
    }
}

/// Decompression threads (the parsing thread is the third; two cores here).
pub(super) const WORKERS: usize = 2;

/// The reading thread: records in file order; chunks to decompress to the workers in turn, each
/// item's worker on `order`. Chunks of skipped bulk channels are recognised here (a peek at
/// their first record) and passed on as [`Item::Skipped`].
pub(super) fn read_items<T>(
    mut src: impl Read,
    to: &[std::sync::mpsc::SyncSender<Item<T>>],
    order: &std::sync::mpsc::Sender<usize>,
    spent: &std::sync::mpsc::Receiver<Vec<u8>>,
    skip: &dyn Fn(&str) -> bool,
    classify: &dyn Fn(&str) -> u8,
) {
    // Channels (id < 64) the caller skips, and those the layout puts in chunks of their own.
    let (mut skipped, mut bulk) = (0u64, 0u64);
    let mut classes: Classes = [0; 64];
    let mut pos = MAGIC.len() as u64;
    let mut w = 0; // the worker that takes the next chunk to decompress
                   // A body buffer this thread can reuse at once (a skipped chunk's).
    let mut spare: Option<Vec<u8>> = None;
    let mut peek = peek_decoder();
    let end = loop {
        // Chunk bodies come back from the workers: no allocation, zeroing or page faults per
        // chunk once the first few are in circulation.
        let body = spare
            .take()
            .or_else(|| spent.try_recv().ok())
            .unwrap_or_default();
        let (op, body, len) = match next_raw(&mut src, pos, body) {
            Ok(raw) => raw,
            Err(stop) => break stop,
        };
        let mask = skipped & bulk;
        let item = match op {
            OP_CHUNK
                if mask != 0
                    && first_channel(&body, peek.as_mut())
                        .is_some_and(|c| c < 64 && mask & (1 << c) != 0) =>
            {
                spare = Some(body);
                Item::Skipped
            }
            OP_CHUNK => {
                let chunk = Item::Chunk(pos, body, classes);
                pos = pos.saturating_add(9 + len);
                if order.send(w).is_err() || to[w].send(chunk).is_err() {
                    return;
                }
                w = (w + 1) % to.len();
                continue;
            }
            OP_CHANNEL => {
                note_channel(&body, skip, classify, &mut skipped, &mut classes);
                Item::Record(pos, op, body)
            }
            OP_MESSAGE => Item::Record(pos, op, body),
            OP_METADATA => {
                if let Some(ids) = layout_of(&body) {
                    bulk = ids;
                }
                spare = Some(body);
                pos = pos.saturating_add(9 + len);
                continue;
            }
            // A record skipped unread (`next_raw` read past it).
            _ => {
                spare = Some(body);
                pos = pos.saturating_add(9).saturating_add(len);
                continue;
            }
        };
        pos = pos.saturating_add(9 + len);
        if order.send(w).is_err() || to[w].send(item).is_err() {
            return;
        }
    };
    if order.send(w).is_ok() {
        let _ = to[w].send(end);
    }
}

/// The decoder that peeks at a chunk's first bytes: it decodes 11 bytes, and a window above a
/// chunk's limit is refused, not allocated.
fn peek_decoder() -> Option<zstd::stream::raw::Decoder<'static>> {
    zstd::stream::raw::Decoder::new().ok().and_then(|mut d| {
        d.set_parameter(zstd::stream::raw::DParameter::WindowLogMax(24))
            .ok()
            .map(|()| d)
    })
}

/// A Channel record: whether the caller skips the channel, and its class (ids under 64).
fn note_channel(
    body: &[u8],
    skip: &dyn Fn(&str) -> bool,
    classify: &dyn Fn(&str) -> u8,
    skipped: &mut u64,
    classes: &mut Classes,
) {
    if let (Some(id), Some((topic, _))) = (u16_at(body, 0), str_at(body, 4)) {
        if id < 64 {
            if skip(topic) {
                *skipped |= 1 << id;
            }
            classes[usize::from(id)] = classify(topic);
        }
    }
}

/// Records the reader reads into memory; any other is read past, unheld.
fn held(op: u8) -> bool {
    matches!(op, OP_CHUNK | OP_CHANNEL | OP_MESSAGE | OP_METADATA)
}

/// The next record at byte `pos`: (opcode, body, length), its body read into `body` (a recycled
/// buffer) if the reader needs it ([`held`]), else skipped unread (`body` comes back as it
/// was). Or how reading ends there: the end of the data section (DataEnd or Footer, their bodies
/// unread), a file cut inside a header or a record, a record longer than [`MAX_RECORD_BYTES`],
/// a read error.
fn next_raw<T>(
    src: &mut impl Read,
    pos: u64,
    mut body: Vec<u8>,
) -> Result<(u8, Vec<u8>, u64), Item<T>> {
    let cut = |what: &str| Item::End(Some(format!("the file is cut {what} at byte {pos}")));
    let io_error = |e: io::Error| Item::Failed(McapReadError::Io(format!("at byte {pos}: {e}")));
    let mut head = [0u8; 9];
    match read_full(src, &mut head) {
        Ok(true) => {}
        Ok(false) => return Err(cut("before its footer")),
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
            return Err(cut("inside a record header"))
        }
        Err(e) => return Err(io_error(e)),
    }
    let (op, len) = (
        head[0],
        u64::from_le_bytes(head[1..9].try_into().unwrap_or_default()),
    );
    if matches!(op, OP_DATA_END | OP_FOOTER) {
        return Err(Item::End(None));
    }
    if !held(op) {
        // Read past, in the reader's buffer: any length, no allocation.
        return match io::copy(&mut src.by_ref().take(len), &mut io::sink()) {
            Ok(n) if n == len => Ok((op, body, len)),
            Ok(_) => Err(cut("inside a record")),
            Err(e) => Err(io_error(e)),
        };
    }
    if len > MAX_RECORD_BYTES {
        return Err(Item::Failed(McapReadError::Malformed(format!(
            "the record at byte {pos} (opcode 0x{op:02X}) claims {len} bytes, more than the {MAX_RECORD_BYTES} a record may have"
        ))));
    }
    // Straight into the (recycled) buffer: only its growth is zeroed, and a large read bypasses
    // the caller's buffered reader. The buffer grows in pieces as the bytes arrive: a length
    // beyond the end of the file allocates no more than the file holds.
    match read_body(src, &mut body, len) {
        Ok(true) => Ok((op, body, len)),
        Ok(false) => Err(cut("inside a record")),
        Err(e) => Err(io_error(e)),
    }
}

/// A decompression worker: chunks become records, the rest passes through.
pub(super) fn decompress_items<T>(
    from: &std::sync::mpsc::Receiver<Item<T>>,
    to: &std::sync::mpsc::SyncSender<Item<T>>,
    back: &std::sync::mpsc::Receiver<Vec<u8>>,
    spent: &std::sync::mpsc::Sender<Vec<u8>>,
    digest: &(impl Fn(&Classes, &[u8]) -> Option<T> + Sync),
) {
    let mut zstd = zstd::bulk::Decompressor::new().ok();
    // The buffer of the last digested chunk (a buffer handed over comes back on `back`).
    let mut kept: Option<Vec<u8>> = None;
    for item in from.iter() {
        let item = match item {
            Item::Chunk(pos, body, classes) => {
                let mut out = kept
                    .take()
                    .or_else(|| back.try_recv().ok())
                    .unwrap_or_default();
                let item = match zstd.as_mut().map(|z| chunk_records(&body, &mut out, z)) {
                    Some(Ok(())) => match digest(&classes, &out) {
                        Some(d) => {
                            kept = Some(out);
                            Item::Digested(d)
                        }
                        None => Item::Records(pos, out),
                    },
                    Some(Err(McapReadError::Malformed(why))) => Item::Failed(
                        McapReadError::Malformed(format!("the chunk at byte {pos} {why}")),
                    ),
                    Some(Err(e)) => Item::Failed(e),
                    None => Item::Failed(McapReadError::Io(
                        "no zstd decompressor could be made".into(),
                    )),
                };
                let _ = spent.send(body);
                item
            }
            other => other,
        };
        if to.send(item).is_err() {
            return;
        }
    }
}

/// The Message records of a chunk's records (what a digest of [`read_digested_from`] walks):
/// each one in order, `Err(())` for any other record or a malformed one (the iterator then
/// ends).
pub fn chunk_messages(records: &[u8]) -> impl Iterator<Item = Result<RawMessage<'_>, ()>> + '_ {
    let mut at = 0;
    let mut done = false;
    std::iter::from_fn(move || {
        if done {
            return None;
        }
        let message = match next_record(records, at) {
            Ok(None) => return None,
            Ok(Some((OP_MESSAGE, body, next))) => {
                at = next;
                match (u16_at(body, 0), u64_at(body, 6), u64_at(body, 14)) {
                    (Some(channel_id), Some(log_time_ns), Some(publish_time_ns)) => {
                        Ok(RawMessage {
                            channel_id,
                            log_time_ns,
                            publish_time_ns,
                            data: &body[22..],
                        })
                    }
                    _ => Err(()),
                }
            }
            Ok(Some(_)) | Err(_) => Err(()),
        };
        done = message.is_err();
        Some(message)
    })
}

/// A record in a buffer: opcode, body, offset of the next record.
pub(super) type RecordAt<'a> = (u8, &'a [u8], usize);

/// The record at `pos`: `Ok(None)` at the end of `bytes`, `Err` for a record cut short.
pub(super) fn next_record(bytes: &[u8], pos: usize) -> Result<Option<RecordAt<'_>>, String> {
    if pos >= bytes.len() {
        return Ok(None);
    }
    let head = bytes
        .get(pos..pos + 9)
        .ok_or_else(|| format!("the file is cut inside a record header at byte {pos}"))?;
    let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
    let end = usize::try_from(len)
        .ok()
        .and_then(|l| (pos + 9).checked_add(l))
        .filter(|e| *e <= bytes.len())
        .ok_or_else(|| format!("the file is cut inside a record at byte {pos}"))?;
    Ok(Some((head[0], &bytes[pos + 9..end], end)))
}

pub(super) fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}
pub(super) fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}
pub(super) fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}
pub(super) fn str_at(b: &[u8], at: usize) -> Option<(&str, usize)> {
    let n = u32_at(b, at)? as usize;
    let s = std::str::from_utf8(b.get(at + 4..(at + 4).checked_add(n)?)?).ok()?;
    Some((s, at + 4 + n))
}

/// The bulk channel ids (< 64) of a [`LAYOUT_NAME`] Metadata record body, as a bit set.
pub(super) fn layout_of(body: &[u8]) -> Option<u64> {
    let (name, at) = str_at(body, 0)?;
    if name != LAYOUT_NAME {
        return None;
    }
    let map_len = u32_at(body, at)? as usize;
    let end = at + 4 + map_len;
    let mut k = at + 4;
    while k < end {
        let (key, next) = str_at(body, k)?;
        let (value, next) = str_at(body, next)?;
        if key == LAYOUT_KEY {
            let mut bits = 0u64;
            for id in value.split(',').filter_map(|v| v.parse::<u16>().ok()) {
                if id < 64 {
                    bits |= 1 << id;
                }
            }
            return Some(bits);
        }
        k = next;
    }
    None
}

/// The channel of the first record of a chunk body, if it is a Message: a peek that
/// decompresses only the first zstd block (with the reading thread's one decoder, reset).
pub(super) fn first_channel(
    body: &[u8],
    peek: Option<&mut zstd::stream::raw::Decoder<'static>>,
) -> Option<u16> {
    use zstd::stream::raw::{InBuffer, Operation, OutBuffer};
    let (compression, at) = str_at(body, 28)?;
    let n = usize::try_from(u64_at(body, at)?).ok()?;
    let data = body.get(at + 8..(at + 8).checked_add(n)?)?;
    let mut head = [0u8; 11];
    match compression {
        "" => head.copy_from_slice(data.get(..11)?),
        "zstd" => {
            let d = peek?;
            d.reinit().ok()?;
            let mut input = InBuffer::around(data);
            let mut out = OutBuffer::around(&mut head[..]);
            // A block at a time: the first one holds the first record.
            for _ in 0..4 {
                d.run(&mut input, &mut out).ok()?;
                if out.pos() == 11 || input.pos() == data.len() {
                    break;
                }
            }
            if out.pos() < 11 {
                return None;
            }
        }
        _ => return None,
    }
    (head[0] == OP_MESSAGE).then(|| u16::from_le_bytes([head[9], head[10]]))
}

/// Puts the records of a chunk body into `out` (decompressed if needed), at most its declared
/// size, which is at most [`MAX_CHUNK_BYTES`]: `Malformed` (with what is wrong, to follow "the
/// chunk at byte N") for a header that does not add up, a size over the limit, data that does
/// not decompress to the declared size (a bomb stops at it), a failed CRC; `Unsupported` for a
/// compression this reader does not do.
pub(super) fn chunk_records(
    body: &[u8],
    out: &mut Vec<u8>,
    zstd: &mut zstd::bulk::Decompressor<'static>,
) -> Result<(), McapReadError> {
    let bad = |why: String| Err(McapReadError::Malformed(why));
    let parse = || -> Option<(u64, u32, &str, &[u8])> {
        let size = u64_at(body, 16)?;
        let crc = u32_at(body, 24)?;
        let (compression, at) = str_at(body, 28)?;
        let n = usize::try_from(u64_at(body, at)?).ok()?;
        let start = at.checked_add(8)?;
        Some((
            size,
            crc,
            compression,
            body.get(start..start.checked_add(n)?)?,
        ))
    };
    let Some((size, crc, compression, data)) = parse() else {
        return bad("has a header that does not fit its record".into());
    };
    if size > MAX_CHUNK_BYTES {
        return bad(format!(
            "declares {size} bytes of records, more than the {MAX_CHUNK_BYTES} a chunk may hold"
        ));
    }
    let size = size as usize; // at most MAX_CHUNK_BYTES
    out.clear();
    match compression {
        "" if data.len() == size => out.extend_from_slice(data),
        "" => {
            return bad(format!(
                "declares {size} bytes of records but holds {}",
                data.len()
            ))
        }
        "zstd" => {
            // The output is capped at the declared size: a frame that would decode to more
            // stops. (A Vec's spare capacity, left by an earlier and larger chunk, is no cap:
            // the slice is.)
            out.resize(size, 0);
            match zstd.decompress_to_buffer(data, &mut out[..]) {
                Ok(n) if n == size => {}
                Ok(n) => {
                    return bad(format!(
                        "decompresses to {n} bytes, not the {size} it declares"
                    ))
                }
                Err(e) => {
                    return bad(format!(
                        "does not decompress to the {size} bytes it declares ({e})"
                    ))
                }
            }
        }
        other => return Err(McapReadError::Unsupported(shown(other))),
    }
    if crc != 0 && crc32fast::hash(out) != crc {
        return bad("fails its CRC".into());
    }
    Ok(())
}

/// Hands a Channel or Message record to `on` (others are ignored); what is wrong with one too
/// short for its fields.
pub(super) fn dispatch(op: u8, body: &[u8], on: &mut impl FnMut(Event<'_>)) -> Result<(), String> {
    match op {
        OP_CHANNEL => {
            let (Some(id), Some((topic, _))) = (u16_at(body, 0), str_at(body, 4)) else {
                return Err(format!(
                    "a Channel record of {} bytes without its id and a UTF-8 topic",
                    body.len()
                ));
            };
            on(Event::Channel { id, topic });
        }
        OP_MESSAGE => {
            let (Some(channel_id), Some(log_time_ns), Some(publish_time_ns)) =
                (u16_at(body, 0), u64_at(body, 6), u64_at(body, 14))
            else {
                return Err(format!(
                    "a Message record of {} bytes, shorter than its 22-byte header",
                    body.len()
                ));
            };
            on(Event::Message(RawMessage {
                channel_id,
                log_time_ns,
                publish_time_ns,
                data: &body[22..],
            }));
        }
        _ => {}
    }
    Ok(())
}
