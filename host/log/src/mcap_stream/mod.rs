//! A streaming MCAP writer made for the 1 kHz log: records are serialised straight into an
//! uncompressed chunk buffer, and each chunk is compressed with one zstd call when it closes.
//!
//! Why not the `mcap` crate's writer (the crate is the tests' independent reader): it feeds every
//! record through a streaming compressor, three small writes per message, and at four messages
//! per simulated millisecond that per-call overhead, not the compression, was most of the
//! logging cost. Here a message costs a `memcpy` into the chunk buffer.
//!
//! The file follows the MCAP spec (<https://mcap.dev/spec>): magic, Header, the Schema and
//! Channel records in the data section (before the first message that uses them, outside
//! chunks, so a reader streaming a crashed file has them), zstd Chunks with their uncompressed
//! CRC, each followed by its Message Index records (one per channel in the chunk: log time and
//! offset of each message), DataEnd, then a summary section (schemas, channels, statistics, chunk
//! indexes pointing at those message indexes) and the Footer. The message indexes are what an
//! indexed reader needs (`@mcap/core`'s `McapIndexedReader`, which Foxglove and Lichtblick use
//! for a local file with chunk indexes, refuses a chunk index without them); they are not
//! compressed, 16 bytes a message: the whole-NEDC log grows from 152 MB to 252 MB with them,
//! while `sim --log` runs as fast as before (real-time factor 366/377 without, 366/354 with, in
//! one run) and `replay --verify` skips them (0.82 s before, 0.78–0.80 s after). Data- and summary-section CRCs are 0 ("not computed", as the
//! spec allows); chunk CRCs are computed.
//!
//! The compression level is zstd's fastest regular level's faster neighbour, `-1` (`--fast=1`):
//! measured on a NEDC log it compresses at 770 MB/s against 470 MB/s for level 1, for a 2%
//! larger file.

use std::collections::BTreeMap;
use std::io::{self, Read, Write};

/// MCAP magic (start and end of the file).
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_MESSAGE_INDEX: u8 = 0x07;
const OP_CHUNK_INDEX: u8 = 0x08;
const OP_STATISTICS: u8 = 0x0B;
const OP_METADATA: u8 = 0x0C;
const OP_METADATA_INDEX: u8 = 0x0D;
const OP_DATA_END: u8 = 0x0F;

/// Name of the Metadata record that lists the channels chunked on their own (see
/// [`McapStream::add_bulk_channel`]); its one key is [`LAYOUT_KEY`], the value the channel ids,
/// comma-separated.
pub const LAYOUT_NAME: &str = "recd.layout";
/// See [`LAYOUT_NAME`].
pub const LAYOUT_KEY: &str = "own_chunks";

/// zstd level of the chunks (see the module docs).
pub const ZSTD_LEVEL: i32 = -1;

mod read;
mod write;

pub use read::*;
pub use write::*;

#[cfg(test)]
mod tests;
