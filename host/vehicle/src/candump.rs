//! `candump -l` logs as can-utils (and python-can's `CanutilsLogWriter`) write them, one frame a
//! line: `(SECONDS.FRACTION) IFACE ID#DATA`, optionally followed by a direction (`R` or `T`).
//!
//! - `ID` is three hexadecimal digits (11 bits) or eight (29 bits; the error flag 0x2000_0000
//!   marks an error frame, skipped).
//! - `ID#DATA` is a classical frame of 0–8 bytes, `ID#R` (with an optional length digit) a remote
//!   frame (skipped), `ID##FDATA` a CAN FD frame (`F` one hex digit of flags) of a CAN FD
//!   length.
//! - The fraction has 1–9 digits (candump writes 6); blank lines and lines starting with `#` or
//!   `;` are skipped. Anything else is an error naming the line and the field.

use crate::{hex_byte, hex_u32, is_fd_length, BusFrame, LogError};
use std::path::Path;

/// SocketCAN's error-frame flag in a 29-bit-wide identifier field.
const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// What [`parse_line`] found on a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    /// A data frame.
    Frame(BusFrame),
    /// A remote or error frame, a comment or a blank line.
    Skipped,
}

/// Seconds and a 1–9 digit fraction, as ns.
fn timestamp_ns(text: &str) -> Result<u64, String> {
    let inner = text
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(|| format!("timestamp `{text}` is not `(SECONDS.FRACTION)`"))?;
    let (secs, frac) = inner
        .split_once('.')
        .ok_or_else(|| format!("timestamp `{inner}` has no fraction"))?;
    if frac.is_empty() {
        return Err(format!("timestamp `{inner}` has no fraction digits"));
    }
    crate::seconds_ns(secs, frac).ok_or_else(|| {
        format!("timestamp `{inner}` is not up to 10 digits of seconds and 1–9 of fraction")
    })
}

/// Data bytes as pairs of hexadecimal digits.
fn data_bytes(text: &str, out: &mut [u8; 64]) -> Result<usize, String> {
    if !text.len().is_multiple_of(2) || text.len() > 128 {
        return Err(format!("data `{text}` is not 0–64 bytes of two hex digits"));
    }
    for (i, pair) in text.as_bytes().chunks(2).enumerate() {
        let pair = std::str::from_utf8(pair).map_err(|_| "data is not ASCII".to_string())?;
        out[i] = hex_byte(pair).ok_or_else(|| format!("data byte `{pair}` is not hex"))?;
    }
    Ok(text.len() / 2)
}

/// Parses one line of a candump log.
pub fn parse_line(text: &str) -> Result<Line, String> {
    let t = text.trim();
    if t.is_empty() || t.starts_with('#') || t.starts_with(';') {
        return Ok(Line::Skipped);
    }
    let mut fields = t.split_ascii_whitespace();
    let time_ns = timestamp_ns(fields.next().unwrap_or_default())?;
    let _iface = fields.next().ok_or("no interface name")?;
    let frame = fields.next().ok_or("no frame `ID#DATA`")?;
    match fields.next() {
        None | Some("R" | "T") => {}
        Some(extra) => return Err(format!("unexpected `{extra}` after the frame")),
    }
    if fields.next().is_some() {
        return Err("more fields than `(TIME) IFACE ID#DATA [R|T]`".to_string());
    }
    let (id_text, rest) = frame
        .split_once('#')
        .ok_or_else(|| format!("frame `{frame}` has no `#`"))?;
    let extended = match id_text.len() {
        3 => false,
        8 => true,
        _ => return Err(format!("identifier `{id_text}` is not 3 or 8 hex digits")),
    };
    let raw = hex_u32(id_text, 8).ok_or_else(|| format!("identifier `{id_text}` is not hex"))?;
    if extended && raw & CAN_ERR_FLAG != 0 {
        return Ok(Line::Skipped);
    }
    if (extended && raw > 0x1FFF_FFFF) || (!extended && raw > 0x7FF) {
        return Err(format!("identifier `{id_text}` is out of range"));
    }
    let mut frame = BusFrame::new(time_ns, raw, extended, &[]);
    if let Some(fd) = rest.strip_prefix('#') {
        let mut chars = fd.char_indices();
        match chars.next() {
            Some((_, c)) if c.is_ascii_hexdigit() => {}
            _ => {
                return Err(format!(
                    "CAN FD frame `{frame_text}` has no flags digit",
                    frame_text = t
                ))
            }
        }
        let len = data_bytes(&fd[1..], &mut frame.data)?;
        if !is_fd_length(len) {
            return Err(format!("{len} bytes is no CAN FD data length"));
        }
        frame.fd = true;
        // At most 64: fits.
        frame.len = len as u8;
    } else if rest.starts_with('R') || rest.starts_with('r') {
        return Ok(Line::Skipped);
    } else {
        let len = data_bytes(rest, &mut frame.data)?;
        if len > 8 {
            return Err(format!("{len} data bytes in a classical frame (at most 8)"));
        }
        frame.len = len as u8;
    }
    Ok(Line::Frame(frame))
}

/// Streams the frames of a candump log to `each`; the number of frames.
pub fn for_each(
    path: &Path,
    src: impl std::io::BufRead,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
) -> Result<u64, LogError> {
    let mut frames = 0;
    crate::for_each_line(
        path,
        src,
        &mut |line, text| match parse_line(text).map_err(|what| LogError::Line {
            path: path.to_path_buf(),
            line,
            what,
        })? {
            Line::Frame(f) => {
                frames += 1;
                each(&f)
            }
            Line::Skipped => Ok(()),
        },
    )?;
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(text: &str) -> BusFrame {
        match parse_line(text) {
            Ok(Line::Frame(f)) => f,
            other => panic!("{text}: {other:?}"),
        }
    }

    #[test]
    fn reads_the_can_utils_forms() {
        // Examples of can-utils' lib.c documentation.
        let f = frame("(1436509052.249713) vcan0 044#2A366C2BBA");
        assert_eq!(f.time_ns, 1_436_509_052_249_713_000);
        assert_eq!((f.id, f.extended, f.fd), (0x044, false, false));
        assert_eq!(f.payload(), &[0x2A, 0x36, 0x6C, 0x2B, 0xBA]);
        let f = frame("(0.5) can1 18FEF100#0102030405060708 R");
        assert_eq!(
            (f.time_ns, f.id, f.extended),
            (500_000_000, 0x18FE_F100, true)
        );
        let f = frame("(1.000000) can0 123##1112233445566778899AABBCC");
        assert!(f.fd);
        assert_eq!(f.len, 12);
        assert_eq!(frame("(1.0) can0 7FF#").len, 0);
        for skipped in [
            "",
            "# comment",
            "(1.0) can0 123#R",
            "(1.0) can0 20000080#0000000000000000",
        ] {
            assert_eq!(parse_line(skipped), Ok(Line::Skipped), "{skipped}");
        }
    }

    #[test]
    fn refuses_what_candump_never_writes() {
        for bad in [
            "1.0 can0 123#00",
            "(1) can0 123#00",
            "(1.0) can0 1234#00",
            "(1.0) can0 800#00",
            "(1.0) can0 123#0",
            "(1.0) can0 123#0011223344556677889",
            "(1.0) can0 123#001122334455667788",
            "(1.0) can0 123##1001122334455667788",
            "(1.0) can0 123#GG",
            "(1.0) can0 123#00 X",
            "(1.0) can0 123#00 R extra",
            "(1.0) can0",
            "(1.0000000000) can0 123#00",
            // Found by the fuzzer: 12 digits of seconds overflowed the ns clock.
            "(179797936627.107000) can0 123#00",
            "(99999999999.0) can0 123#00",
            "(1.0) can0 12é#00",
        ] {
            assert!(parse_line(bad).is_err(), "{bad}");
        }
    }
}
