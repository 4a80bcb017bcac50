//! `candump -l` text: one line per frame, `(SECONDS.MICROS) IFACE ID#HEX`, the format of
//! can-utils' `candump -l` (and what `canplayer` and python-can read). Only classical frames
//! with 11-bit (three hex digit) identifiers occur in a `recd` log.

use crate::LogError;
use firmware::{CanId, Frame};
use std::path::Path;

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
    let secs: u64 = secs.parse().map_err(|_| LineError::Seconds(ts.into()))?;
    if micros.len() != 6 || !micros.bytes().all(|b| b.is_ascii_digit()) {
        return Err(LineError::Micros(ts.into()));
    }
    let micros: u64 = micros.parse().map_err(|_| LineError::Micros(ts.into()))?;
    let (id, data) = body
        .split_once('#')
        .ok_or_else(|| LineError::NotIdData(body.into()))?;
    if id.len() != 3 {
        return Err(LineError::IdWidth(id.into()));
    }
    let id = u16::from_str_radix(id, 16).map_err(|_| LineError::IdNotHex(id.into()))?;
    let id = CanId::new(id).ok_or(LineError::IdRange(id))?;
    if data.len() % 2 != 0 || data.len() > 16 {
        return Err(LineError::DataLength(data.into()));
    }
    let mut bytes = [0u8; 8];
    for i in 0..data.len() / 2 {
        bytes[i] = u8::from_str_radix(&data[2 * i..2 * i + 2], 16)
            .map_err(|_| LineError::DataNotHex(data.into()))?;
    }
    let frame = Frame::new(id, &bytes[..data.len() / 2])
        .ok_or_else(|| LineError::DataLength(data.into()))?;
    Ok((secs * 1_000_000 + micros, frame))
}

/// Every frame of a candump log `text` read from `path`, in file order: (µs, frame). Blank lines
/// are skipped; the first bad line is an error naming the file and the line.
///
/// Our own parser, not `socketcan::dump::Reader`, because the library is slower on the real
/// work (`examples/candump_speed.rs`: the same text, medians of interleaved rounds in one run,
/// release build, 2-vCPU AMD EPYC shared with another build): on the candump log of a whole NEDC
/// run (`recd sim --cycle nedc --candump`, 248 MB, 4,967,801 lines) it took 1.693 s against
/// 1.285 s here from the text in memory (+32%), and 2.266 s against 1.533 s from the file
/// (+48%); an earlier run, 7 rounds, 1.892 s against 1.550 s (+22%). It allocates an interface
/// name and a payload per line, and its errors name no field (`Invalid CAN frame`).
pub fn read(path: &Path, text: &str) -> Result<Vec<(u64, Frame)>, LogError> {
    let mut out = Vec::with_capacity(text.len() / 36);
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let (t, f) = parse_line(line).map_err(|why| LogError::Candump {
            path: path.to_path_buf(),
            line: i + 1,
            why,
        })?;
        out.push((t, f));
    }
    Ok(out)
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
}
