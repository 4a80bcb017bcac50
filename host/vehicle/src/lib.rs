//! Vehicle CAN logs from other people's tools, for `recd`: the logs a test car's logger writes
//! (SocketCAN's `candump -l`, Vector ASC and BLF, ASAM MDF 4 bus logging), read frame by frame ([`for_each_frame`]), and
//! a signal of them decoded with the vehicle's DBC ([`dbc::SignalDecoder`]), so that a logged
//! drive becomes the simulation's drive cycle ([`cycle::read_cycle`], `recd sim --cycle drive.blf
//! --dbc vehicle.dbc --speed-signal MESSAGE.SIGNAL`) and the frames can be written as candump or
//! ASC ([`mod@write`]) or ASAM MDF 4 ([`mf4`]) for a colleague's tool (`recd convert`).
//!
//! What it must never do: trust a file. Every log and DBC comes from another machine: the
//! readers stream (one line of at most [`MAX_LINE_BYTES`], or one BLF object of at most
//! [`blf::MAX_OBJECT_BYTES`], inflated to at most [`blf::MAX_CONTAINER_BYTES`], in memory at a
//! time), check every field before use and end in a [`LogError`] naming the file, the line or
//! byte, and what is wrong, never in a panic; what a cycle keeps is bounded
//! ([`cycle::MAX_SAMPLES`]). It writes nothing but the one file it is asked to write (the MF4 writer's scratch
//! files beside it are removed whatever happens). It knows
//! nothing of the command line or of `recd`'s own MCAP log (`recd-log`).
//!
//! Formats (what each reader takes, and what it skips, is in its module's docs):
//! - candump `-l` ([`candump`]): `(SECONDS.FRACTION) IFACE ID#DATA`, 11- and 29-bit identifiers,
//!   CAN FD (`ID##FDATA`); remote and error frames skipped.
//! - Vector ASC ([`asc`]): `base hex|dec`, `timestamps absolute|relative`, classical and `CANFD`
//!   lines; events (error frames, statistics, comments) skipped.
//! - Vector BLF ([`blf`]): the `LOGG` file header, `LOBJ` objects, log containers stored or
//!   zlib-compressed, `CAN_MESSAGE`, `CAN_MESSAGE2`, `CAN_FD_MESSAGE`, `CAN_FD_MESSAGE_64`; every
//!   other object skipped by its declared size.
//! - ASAM MDF 4 ([`mf4_read`]): the `CAN_DataFrame` bus-logging groups of any data group, data
//!   stored, listed or zipped; every other group skipped by its record size.
//!
//! Why these readers are written here: the BLF and ASC readers on crates.io (`ablf` 0.2,
//! classical CAN only; `blf_asc` 0.2; `fb-codec` 0.2) are young single-author releases, and what
//! recd needs of them is small (data frames, nothing else) while its rule for foreign files
//! (bounded memory, an error naming the byte, never a panic) is easier to hold, and to test, in a
//! few hundred lines of its own. They follow the formats' own descriptions: can-utils' `lib.c`
//! for candump, Vector's ASCII logging format for ASC, and the object layouts of Vector's
//! `binlog_objects.h` (as python-can's `blf.py` reads and writes them) for BLF; the tests check
//! them against python-can's writers. The DBC is parsed by the `can-dbc` crate.

pub mod asc;
pub mod blf;
pub mod candump;
pub mod cycle;
pub mod dbc;
pub mod mf4;
pub mod mf4_read;
pub mod write;

use std::path::{Path, PathBuf};
use thiserror::Error;

/// The longest text line the readers accept, bytes (a CAN FD ASC line with 64 data bytes and
/// Vector's trailing timing fields is under 400).
pub const MAX_LINE_BYTES: usize = 1024;

/// One CAN frame of a vehicle log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusFrame {
    /// Time of the frame, ns: since the Unix epoch where the log says when it began (candump,
    /// BLF), else since the start of the measurement (ASC).
    pub time_ns: u64,
    /// The identifier, 11 or 29 bits.
    pub id: u32,
    /// A 29-bit identifier.
    pub extended: bool,
    /// A CAN FD frame.
    pub fd: bool,
    /// Data bytes used, 0–8 (classical) or 0–64 (FD).
    pub len: u8,
    /// The data, `len` bytes valid, the rest zero.
    pub data: [u8; 64],
    /// The channel (ASC, BLF: 1-based as the logger numbers them; candump: 0).
    pub channel: u16,
}

impl BusFrame {
    /// The data bytes.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    /// A frame with `data` (at most 64 bytes; more are cut off) and every other field given.
    pub fn new(time_ns: u64, id: u32, extended: bool, data: &[u8]) -> Self {
        let len = data.len().min(64);
        let mut bytes = [0; 64];
        bytes[..len].copy_from_slice(&data[..len]);
        Self {
            time_ns,
            id,
            extended,
            fd: len > 8,
            // At most 64: fits.
            len: len as u8,
            data: bytes,
            channel: 0,
        }
    }
}

/// The CAN FD data lengths, by DLC 9–15.
const FD_LENGTHS: [u8; 7] = [12, 16, 20, 24, 32, 48, 64];

/// The data length of `dlc` (0–15) in a CAN FD frame.
pub fn fd_length(dlc: u8) -> Option<u8> {
    match dlc {
        0..=8 => Some(dlc),
        9..=15 => Some(FD_LENGTHS[usize::from(dlc - 9)]),
        _ => None,
    }
}

/// Whether `len` is a data length a CAN FD frame can have.
pub fn is_fd_length(len: usize) -> bool {
    len <= 8 || FD_LENGTHS.iter().any(|&l| usize::from(l) == len)
}

/// The readers' check of a stored data length: a frame of 13 bytes does not exist on a bus, so
/// a log holding one is damaged (refused, not padded or cut).
pub(crate) fn frame_length(len: usize) -> Result<(), String> {
    if is_fd_length(len) {
        Ok(())
    } else {
        Err(format!(
            "a data length of {len} bytes is not a CAN FD length (0-8, 12, 16, 20, 24, 32, 48, 64)"
        ))
    }
}

/// Why a vehicle log, its DBC or the signal asked for cannot be used. Every variant names the
/// file.
#[derive(Debug, Error)]
pub enum LogError {
    /// The file cannot be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// A text log's line is not what its format allows.
    #[error("{}, line {line}: {what}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        what: String,
    },
    /// A binary log is damaged or truncated at a byte.
    #[error("{}, byte {offset}: {what}", path.display())]
    Binary {
        /// The file.
        path: PathBuf,
        /// Offset of the object or field, bytes from the start of the file.
        offset: u64,
        /// What is wrong.
        what: String,
    },
    /// The file is no log format recd reads.
    #[error("{}: {what}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was expected.
        what: String,
    },
    /// The DBC does not parse, or the signal asked for cannot be decoded from it.
    #[error("{}: {what}", path.display())]
    Dbc {
        /// The DBC file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The log's speed samples do not make a drive cycle.
    #[error("{}: {what}", path.display())]
    Cycle {
        /// The log.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// A log's format, by its first bytes (BLF, MF4) or else its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `candump -l` text (`.log`, or any text file whose first frame line is one).
    Candump,
    /// Vector ASC (`.asc`).
    Asc,
    /// Vector BLF (`.blf`; `LOGG` magic).
    Blf,
    /// ASAM MDF 4 (`.mf4`; `MDF     ` or `UnFinMF ` magic): its CAN bus logging.
    Mf4,
}

impl Format {
    /// The format of `path`: BLF and MF4 by their magic, ASC by the `.asc` name, else candump.
    pub fn detect(path: &Path) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut head = [0u8; 8];
        let mut file = std::fs::File::open(path).map_err(io)?;
        let n = read_up_to(&mut file, &mut head).map_err(io)?;
        if head[..n].starts_with(b"LOGG") {
            return Ok(Self::Blf);
        }
        if head[..n].starts_with(b"MDF ") || head[..n].starts_with(b"UnFinMF") {
            return Ok(Self::Mf4);
        }
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        Ok(match ext.as_deref() {
            Some("asc") => Self::Asc,
            Some("blf") => Self::Blf,
            _ => Self::Candump,
        })
    }
}

/// Reads into `buf` until it is full or the file ends; the bytes read.
fn read_up_to(r: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Streams the data frames of the log at `path` (any [`Format`]) to `each`, in file order; the
/// number handed over. Remote and error frames and other events are skipped.
pub fn for_each_frame(
    path: &Path,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
) -> Result<u64, LogError> {
    let format = Format::detect(path)?;
    let file = std::fs::File::open(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let reader = |file| std::io::BufReader::with_capacity(1 << 16, file);
    match format {
        Format::Candump => candump::for_each(path, reader(file), each),
        Format::Asc => asc::for_each(path, reader(file), each),
        Format::Blf => blf::for_each(path, reader(file), each),
        // Read by position, not as a stream.
        Format::Mf4 => mf4_read::for_each(path, file, each),
    }
}

/// Reads a text log a line at a time (at most [`MAX_LINE_BYTES`] each, as UTF-8), calling
/// `each(line_number, line)`; the reading shared by [`candump`] and [`asc`].
pub(crate) fn for_each_line(
    path: &Path,
    mut src: impl std::io::BufRead,
    each: &mut dyn FnMut(u64, &str) -> Result<(), LogError>,
) -> Result<(), LogError> {
    let mut buf = Vec::with_capacity(256);
    let mut line = 0u64;
    loop {
        buf.clear();
        let n = std::io::BufRead::read_until(
            &mut std::io::Read::take(&mut src, MAX_LINE_BYTES as u64 + 1),
            b'\n',
            &mut buf,
        )
        .map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if n == 0 {
            return Ok(());
        }
        line += 1;
        let bad = |what: String| LogError::Line {
            path: path.to_path_buf(),
            line,
            what,
        };
        if buf.last() != Some(&b'\n') && buf.len() > MAX_LINE_BYTES {
            return Err(bad(format!("longer than {MAX_LINE_BYTES} bytes")));
        }
        let text = std::str::from_utf8(&buf).map_err(|_| bad("not UTF-8 text".to_string()))?;
        each(line, text.trim_end_matches(['\n', '\r']))?;
    }
}

/// Decimal seconds and a fraction of 0–9 digits (`""` for none) as ns: at most 10 digits of
/// seconds (to the year 2286, within 64 bits of ns), digits only; the candump and ASC times.
pub(crate) fn seconds_ns(secs: &str, frac: &str) -> Option<u64> {
    let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if secs.is_empty() || secs.len() > 10 || !digits(secs) || frac.len() > 9 || !digits(frac) {
        return None;
    }
    let mut f: u64 = if frac.is_empty() {
        0
    } else {
        frac.parse().ok()?
    };
    for _ in frac.len()..9 {
        f *= 10;
    }
    secs.parse::<u64>()
        .ok()?
        .checked_mul(1_000_000_000)?
        .checked_add(f)
}

/// A hexadecimal field of at most `max_digits` digits (no sign, no prefix).
pub(crate) fn hex_u32(text: &str, max_digits: usize) -> Option<u32> {
    if text.is_empty() || text.len() > max_digits || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    u32::from_str_radix(text, 16).ok()
}

/// A data byte: two hexadecimal digits (one, as ASC writers sometimes leave it, is accepted).
pub(crate) fn hex_byte(text: &str) -> Option<u8> {
    hex_u32(text, 2).map(|v| v as u8)
}
