//! `candump -l` text: one line per frame, `(SECONDS.MICROS) IFACE ID#HEX`, the format of
//! can-utils' `candump -l` (and what `canplayer` and python-can read). Only classical frames
//! with 11-bit (three hex digit) identifiers occur in a `recd` log.
//!
//! A candump file comes from someone else's machine: [`Reader`] reads it a line at a time, each
//! line at most [`MAX_LINE_BYTES`] (a longer one, a file without newlines included, is an error
//! once that much is read: memory stays at one line), and [`parse_line`] checks every field
//! byte by byte (any bytes, multi-byte UTF-8 anywhere included, are an error naming the field,
//! never a panic): seconds that are not digits or overflow the µs clock, a fraction not six
//! digits, an identifier not three hex digits of 11 bits, data not 0–8 hex bytes (so no DLC
//! above 8). Timestamps need not increase: the caller orders frames by time.

use crate::LogError;
use firmware::{CanId, Frame};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// Longest line read, bytes: four times a CAN FD line of 64 data bytes (about 180 bytes), so
/// any line `candump -l` writes, trailing blanks included.
pub const MAX_LINE_BYTES: usize = 1024;

/// Why a candump line is not one `recd` reads.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    /// Nothing on the line.
    #[error("empty line")]
    Empty,
    /// A timestamp and nothing else.
    #[error("no interface")]
    NoInterface,
    /// No `ID#DATA` field.
    #[error("no frame")]
    NoFrame,
    /// The timestamp is not in parentheses.
    #[error("timestamp `{0}` is not `(SECONDS.MICROS)`")]
    Timestamp(String),
    /// The timestamp has no `.`.
    #[error("timestamp `{0}` has no fraction")]
    NoFraction(String),
    /// The seconds are not a number.
    #[error("timestamp `{0}`: bad seconds")]
    Seconds(String),
    /// The time does not fit the µs clock (u64 µs, about 584,000 years).
    #[error("timestamp `{0}` is out of range")]
    TimeRange(String),
    /// The line is longer than [`MAX_LINE_BYTES`].
    #[error("longer than {MAX_LINE_BYTES} bytes: not a candump line")]
    TooLong,
    /// The line is not UTF-8 text.
    #[error("not text (neither MCAP nor candump)")]
    NotText,
    /// The fraction is not six digits.
    #[error("timestamp `{0}`: expected six digits of microseconds")]
    Micros(String),
    /// The frame field has no `#`.
    #[error("`{0}` is not ID#DATA")]
    NotIdData(String),
    /// Not three hex digits.
    #[error("identifier `{0}`: only 11-bit (3 hex digit) identifiers are used")]
    IdWidth(String),
    /// Not hex.
    #[error("identifier `{0}` is not hex")]
    IdNotHex(String),
    /// Above 0x7FF.
    #[error("identifier {0:X} is not 11-bit")]
    IdRange(u16),
    /// An odd number of digits, or more than eight bytes.
    #[error("data `{0}` is not 0–8 hex bytes")]
    DataLength(String),
    /// Not hex.
    #[error("data `{0}` is not hex")]
    DataNotHex(String),
}

/// The value of one hex digit.
fn hex_digit(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// Parses one `candump -l` line: `(SECONDS.MICROS) IFACE ID#HEX`; returns (µs, frame).
pub fn parse_line(line: &str) -> Result<(u64, Frame), LineError> {
    let mut parts = line.split_whitespace();
    let ts = parts.next().ok_or(LineError::Empty)?;
    let _iface = parts.next().ok_or(LineError::NoInterface)?;
    let body = parts.next().ok_or(LineError::NoFrame)?;
    let ts = ts
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(|| LineError::Timestamp(ts.into()))?;
    let (secs, micros) = ts
        .split_once('.')
        .ok_or_else(|| LineError::NoFraction(ts.into()))?;
    if secs.is_empty() || !secs.bytes().all(|b| b.is_ascii_digit()) {
        return Err(LineError::Seconds(ts.into()));
    }
    if micros.len() != 6 || !micros.bytes().all(|b| b.is_ascii_digit()) {
        return Err(LineError::Micros(ts.into()));
    }
    let micros: u64 = micros.parse().map_err(|_| LineError::Micros(ts.into()))?;
    let t_us = secs
        .parse::<u64>()
        .ok()
        .and_then(|s| s.checked_mul(1_000_000))
        .and_then(|us| us.checked_add(micros))
        .ok_or_else(|| LineError::TimeRange(ts.into()))?;
    let (id, data) = body
        .split_once('#')
        .ok_or_else(|| LineError::NotIdData(body.into()))?;
    let &[a, b, c] = id.as_bytes() else {
        return Err(LineError::IdWidth(id.into()));
    };
    let id = match (hex_digit(a), hex_digit(b), hex_digit(c)) {
        (Some(a), Some(b), Some(c)) => u16::from(a) << 8 | u16::from(b) << 4 | u16::from(c),
        _ => return Err(LineError::IdNotHex(id.into())),
    };
    let id = CanId::new(id).ok_or(LineError::IdRange(id))?;
    let digits = data.as_bytes();
    if digits.len() % 2 != 0 || digits.len() > 16 {
        return Err(LineError::DataLength(data.into()));
    }
    let mut bytes = [0u8; 8];
    for (byte, pair) in bytes.iter_mut().zip(digits.chunks_exact(2)) {
        let (Some(hi), Some(lo)) = (hex_digit(pair[0]), hex_digit(pair[1])) else {
            return Err(LineError::DataNotHex(data.into()));
        };
        *byte = hi << 4 | lo;
    }
    let frame = Frame::new(id, &bytes[..digits.len() / 2])
        .ok_or_else(|| LineError::DataLength(data.into()))?;
    Ok((t_us, frame))
}

/// The frames of a candump log, one line at a time from any reader: (µs, frame) in file order,
/// blank lines skipped; the first bad line (or read error) is the last item, an error naming the
/// file and the line. Holds one line (at most [`MAX_LINE_BYTES`]), whatever the input.
///
/// Our own parser, not `socketcan::dump::Reader`, because the library is slower on the real
/// work (`examples/candump_speed.rs`: the same text, medians of interleaved rounds in one run,
/// release build, 2-vCPU AMD EPYC): on the candump log of a whole NEDC run (`recd sim --cycle
/// nedc --candump`, 248 MB, 4,967,801 lines), 7 rounds, it took 1.674 s against 1.169 s here
/// from the text in memory (+43%), and 1.690 s against 1.248 s from the file, both line by line
/// (+36%). The library allocates an interface name and a payload per line, and
/// its errors name no field (`Invalid CAN frame`).
pub struct Reader<R> {
    src: R,
    path: PathBuf,
    line: usize,
    buf: Vec<u8>,
    done: bool,
}

impl<R: BufRead> Reader<R> {
    /// Reads `src`, the contents of `path` (named in errors).
    pub fn new(path: &Path, src: R) -> Self {
        Reader {
            src,
            path: path.to_path_buf(),
            line: 0,
            buf: Vec::with_capacity(128),
            done: false,
        }
    }

    /// The last line read (1-based): after the whole file, how many lines it has.
    pub fn lines_read(&self) -> usize {
        self.line
    }

    fn bad(&mut self, why: LineError) -> Option<Result<(u64, Frame), LogError>> {
        self.done = true;
        Some(Err(LogError::Candump {
            path: self.path.clone(),
            line: self.line,
            why,
        }))
    }
}

impl<R: BufRead> Iterator for Reader<R> {
    type Item = Result<(u64, Frame), LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        use std::io::Read;
        while !self.done {
            self.buf.clear();
            // One byte past the limit tells a line that is too long from one that fits.
            let limit = MAX_LINE_BYTES as u64 + 1;
            let n = match self
                .src
                .by_ref()
                .take(limit)
                .read_until(b'\n', &mut self.buf)
            {
                Ok(n) => n,
                Err(source) => {
                    self.done = true;
                    return Some(Err(LogError::Io {
                        path: self.path.clone(),
                        source,
                    }));
                }
            };
            if n == 0 {
                self.done = true;
                return None;
            }
            self.line += 1;
            let content = self.buf.strip_suffix(b"\n").unwrap_or(&self.buf);
            if content.len() > MAX_LINE_BYTES {
                return self.bad(LineError::TooLong);
            }
            let Ok(text) = std::str::from_utf8(content) else {
                return self.bad(LineError::NotText);
            };
            let text = text.trim();
            if text.is_empty() {
                continue;
            }
            return match parse_line(text) {
                Ok(frame) => Some(Ok(frame)),
                Err(why) => self.bad(why),
            };
        }
        None
    }
}

/// Every frame of a candump log `text` read from `path`, in file order (see [`Reader`], which
/// reads a file without holding it).
pub fn read(path: &Path, text: &str) -> Result<Vec<(u64, Frame)>, LogError> {
    Reader::new(path, text.as_bytes()).collect()
}

/// Appends one `candump -l` line, `(SECONDS.MICROS) IFACE ID#HEX\n`, for a frame at `time_ns`
/// (ns since the Unix epoch): no allocation beyond `out`'s own growth.
pub fn write_line(out: &mut String, time_ns: u64, iface: &str, f: &Frame) {
    const HEX: &[u8; 16] = b"0123456789ABCDEF";
    out.push('(');
    push_decimal(out, time_ns / 1_000_000_000);
    out.push('.');
    let micros = (time_ns / 1000) % 1_000_000;
    for p in [100_000, 10_000, 1_000, 100, 10, 1] {
        out.push((b'0' + ((micros / p) % 10) as u8) as char);
    }
    out.push_str(") ");
    out.push_str(iface);
    out.push(' ');
    let id = f.id.raw();
    for shift in [8, 4, 0] {
        out.push(HEX[usize::from((id >> shift) & 0xF)] as char);
    }
    out.push('#');
    for b in f.payload() {
        out.push(HEX[usize::from(b >> 4)] as char);
        out.push(HEX[usize::from(b & 0xF)] as char);
    }
    out.push('\n');
}

/// Appends the decimal digits of `v`.
fn push_decimal(out: &mut String, mut v: u64) {
    let mut tmp = [0u8; 20];
    let mut i = tmp.len();
    loop {
        i -= 1;
        tmp[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    for &d in &tmp[i..] {
        out.push(d as char);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_parse_and_garbage_is_rejected() {
        let (t, f) = parse_line("(1700000000.000123) vcan0 110#0102030405060708").expect("valid");
        assert_eq!(t, 1_700_000_000_000_123);
        assert_eq!(f.id.raw(), 0x110);
        assert_eq!(f.payload(), &[1, 2, 3, 4, 5, 6, 7, 8]);
        for bad in [
            "1700000000.000123 vcan0 110#01",
            "(1700000000.123) vcan0 110#01",
            "(1700000000.000123) vcan0 110-01",
            "(1700000000.000123) vcan0 1100#01",
            "(1700000000.000123) vcan0 110#0",
            "(1700000000.000123) vcan0 110#zz",
            "(1700000000.000123) vcan0 110#010203040506070809",
            "(1700000000.000123) vcan0 800#01",
            "(1700000000.000123)",
        ] {
            assert!(parse_line(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_written_line_reads_back() {
        let f = Frame::new(CanId::new(0x21F).expect("id"), &[0xDE, 0xAD]).expect("frame");
        let mut line = String::new();
        write_line(&mut line, 1_700_000_000_123_456_000, "vcan0", &f);
        assert_eq!(line, "(1700000000.123456) vcan0 21F#DEAD\n");
        assert_eq!(parse_line(line.trim()), Ok((1_700_000_000_123_456, f)));
        let empty = Frame::new(CanId::new(0x7).expect("id"), &[]).expect("frame");
        line.clear();
        write_line(&mut line, 5_000, "can1", &empty);
        assert_eq!(line, "(0.000005) can1 007#\n");
        assert_eq!(parse_line(line.trim()), Ok((5, empty)));
    }

    #[test]
    fn a_bad_line_is_named_with_its_file_and_number() {
        let text = "(1.000000) vcan0 110#01\n\n(1.001000) vcan0 110#zz\n";
        let e = read(Path::new("x.log"), text).expect_err("bad");
        assert_eq!(e.to_string(), "x.log: line 3: data `zz` is not hex");
        let ok = read(Path::new("x.log"), "(1.000000) vcan0 110#01\n\n").expect("good");
        assert_eq!(ok.len(), 1);
    }

    /// Hostile lines are errors naming the field, never a panic: multi-byte characters in any
    /// field (the data field was sliced by bytes), seconds that overflow the µs clock (were
    /// wrapped), a sign before the seconds, the identifier or the data, more than eight data bytes.
    #[test]
    fn hostile_lines_are_errors_not_panics() {
        for (line, why) in [
            // Four bytes each: a character across the byte pairs.
            ("(1.000000) vcan0 110#0é0", "data `0é0` is not hex"),
            ("(1.000000) vcan0 110#0€", "data `0€` is not hex"),
            ("(1.000000) vcan0 110#01é", "data `01é` is not hex"),
            ("(1.000000) vcan0 110#0é", "data `0é` is not 0–8 hex bytes"),
            ("(1.000000) vcan0 1é#01", "identifier `1é` is not hex"),
            ("(1.00000é) vcan0 110#01", "expected six digits"),
            ("(é.000000) vcan0 110#01", "bad seconds"),
            ("(+1.000000) vcan0 110#01", "bad seconds"),
            // Signs that `from_str_radix` takes (the fuzzer's find, fuzz/artifacts/).
            ("(1.000000) vcan0 +10#01", "identifier `+10` is not hex"),
            ("(1.000000) vcan0 110#+0", "data `+0` is not hex"),
            (
                "(18446744073709.551616) vcan0 110#01",
                "timestamp `18446744073709.551616` is out of range",
            ),
            (
                "(99999999999999999999.000000) vcan0 110#01",
                "is out of range",
            ),
            (
                "(1.000000) vcan0 110#000102030405060708",
                "not 0–8 hex bytes",
            ),
        ] {
            let e = parse_line(line).expect_err(line).to_string();
            assert!(e.contains(why), "{line}: {e}");
        }
        // The largest time that fits is read exactly.
        let (t, _) = parse_line("(18446744073709.551615) vcan0 110#01").expect("fits");
        assert_eq!(t, u64::MAX);
    }

    /// A line longer than the limit (a file with no newline at all) is an error once the limit
    /// is read, whatever follows; a line of exactly the limit is read; bytes that are not UTF-8
    /// are named as such.
    #[test]
    fn the_line_reader_is_bounded() {
        /// An endless source with no newline: reading it whole would never end.
        struct Endless;
        impl std::io::Read for Endless {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                buf.fill(b'a');
                Ok(buf.len())
            }
        }
        let mut r = Reader::new(Path::new("x.log"), std::io::BufReader::new(Endless));
        let e = r.next().expect("an item").expect_err("too long");
        assert_eq!(
            e.to_string(),
            format!("x.log: line 1: longer than {MAX_LINE_BYTES} bytes: not a candump line")
        );
        assert!(r.next().is_none(), "the reader stops at its error");

        let line = "(1.000000) vcan0 110#01";
        let padded = format!("{line}{}\n", " ".repeat(MAX_LINE_BYTES - line.len()));
        let ok = read(Path::new("x.log"), &(padded.clone() + &padded)).expect("fits");
        assert_eq!(ok.len(), 2);
        let long = format!("{line}{}\n", " ".repeat(MAX_LINE_BYTES + 1 - line.len()));
        let e = read(Path::new("x.log"), &(padded + &long)).expect_err("too long");
        assert!(
            e.to_string().starts_with("x.log: line 2: longer than"),
            "{e}"
        );

        let bytes = b"(1.000000) vcan0 110#01\n(1.000000) vcan0 110#\xff\xfe\n";
        let e = Reader::new(Path::new("x.log"), &bytes[..])
            .collect::<Result<Vec<_>, _>>()
            .expect_err("binary");
        assert_eq!(
            e.to_string(),
            "x.log: line 2: not text (neither MCAP nor candump)"
        );
    }
}
