//! Vector ASC logs (CANalyzer/CANoe's ASCII logging format, and python-can's `ASCWriter`).
//!
//! The header's `base hex|dec` sets the identifiers' base and `timestamps absolute|relative`
//! whether each time is from the start of the measurement or from the line before. The frame
//! lines read are
//! - classical: `TIME CHANNEL ID[x] Rx|Tx d DLC BYTES…` (anything after the bytes, Vector's
//!   `Length = … BitCount = …`, is ignored), `x` marking a 29-bit identifier;
//! - CAN FD: `TIME CANFD CHANNEL Rx|Tx ID[x] [NAME] BRS ESI DLC LENGTH BYTES…`.
//!
//! Remote frames (`r`), error frames, statistics, `Start of measurement`, comments (`//`) and
//! every other event are skipped; a line with a direction where a frame line has it is a frame
//! line and must parse, else it is an error naming the line and the field. Times are since the
//! start of the measurement (the `date` line is not read).

use crate::{fd_length, hex_byte, hex_u32, BusFrame, LogError};
use std::path::Path;

/// The header's settings, as far as they change how lines read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Settings {
    hex: bool,
    relative: bool,
}

/// Seconds with an optional fraction, as ns (see [`crate::seconds_ns`]; negative times are
/// errors).
fn seconds_ns(text: &str) -> Option<u64> {
    let (secs, frac) = text.split_once('.').unwrap_or((text, ""));
    crate::seconds_ns(secs, frac)
}

/// An identifier in the file's base, `x` marking a 29-bit one.
fn identifier(text: &str, hex: bool) -> Result<(u32, bool), String> {
    let (digits, extended) = match text.strip_suffix(['x', 'X']) {
        Some(d) => (d, true),
        None => (text, false),
    };
    let value = if hex {
        hex_u32(digits, 8)
    } else if !digits.is_empty() && digits.len() <= 9 && digits.bytes().all(|b| b.is_ascii_digit())
    {
        digits.parse().ok()
    } else {
        None
    };
    let id =
        value.ok_or_else(|| format!("identifier `{text}` is not a number in the file's base"))?;
    let max = if extended { 0x1FFF_FFFF } else { 0x7FF };
    if id > max {
        return Err(format!("identifier `{text}` is out of range"));
    }
    Ok((id, extended))
}

/// `count` data bytes from `fields`.
fn bytes<'a>(
    fields: &mut impl Iterator<Item = &'a str>,
    count: usize,
    frame: &mut BusFrame,
) -> Result<(), String> {
    for i in 0..count {
        let b = fields
            .next()
            .ok_or_else(|| format!("{count} data bytes announced, {i} found"))?;
        frame.data[i] = hex_byte(b).ok_or_else(|| format!("data byte `{b}` is not hex"))?;
    }
    // At most 64: fits.
    frame.len = count as u8;
    Ok(())
}

fn channel(text: &str) -> Result<u16, String> {
    text.parse()
        .map_err(|_| format!("channel `{text}` is not a number"))
}

fn is_direction(t: Option<&&str>) -> bool {
    matches!(t, Some(&("Rx" | "Tx" | "rx" | "tx")))
}

/// A classical frame line's fields after the time; `None` for a remote frame.
fn classical(f: &[&str], s: Settings, time_ns: u64) -> Result<Option<BusFrame>, String> {
    let (id, extended) = identifier(f[1], s.hex)?;
    let mut frame = BusFrame::new(time_ns, id, extended, &[]);
    frame.channel = channel(f[0])?;
    match f.get(3).copied() {
        Some("d" | "D") => {}
        Some("r" | "R") => return Ok(None),
        other => {
            return Err(format!(
                "frame type `{}` is not `d` or `r`",
                other.unwrap_or("")
            ))
        }
    }
    let dlc_text = f.get(4).ok_or("no DLC")?;
    let dlc =
        hex_u32(dlc_text, 1).ok_or_else(|| format!("DLC `{dlc_text}` is not one hex digit"))?;
    // Classical CAN: a DLC of 9–15 still means 8 bytes.
    let count = (dlc as usize).min(8);
    bytes(&mut f[5..].iter().copied(), count, &mut frame)?;
    Ok(Some(frame))
}

/// A CAN FD line's fields after `TIME CANFD`.
fn fd(f: &[&str], s: Settings, time_ns: u64) -> Result<BusFrame, String> {
    let chan = channel(f[0])?;
    let (id, extended) = identifier(f.get(2).ok_or("no identifier")?, s.hex)?;
    let mut rest = f[3..].iter().copied().peekable();
    // An optional symbolic name stands before the BRS flag (a single 0 or 1).
    if rest.peek().is_some_and(|t| *t != "0" && *t != "1") {
        rest.next();
    }
    let _brs = rest.next().ok_or("no BRS flag")?;
    let _esi = rest.next().ok_or("no ESI flag")?;
    let dlc_text = rest.next().ok_or("no DLC")?;
    let dlc = hex_u32(dlc_text, 1)
        .and_then(|d| fd_length(d as u8))
        .ok_or_else(|| format!("DLC `{dlc_text}` is not one hex digit"))?;
    let len_text = rest.next().ok_or("no data length")?;
    let len: usize = len_text
        .parse()
        .map_err(|_| format!("data length `{len_text}` is not a number"))?;
    if len > usize::from(dlc) {
        return Err(format!(
            "data length {len} is more than DLC {dlc_text} allows"
        ));
    }
    crate::frame_length(len)?;
    let mut frame = BusFrame::new(time_ns, id, extended, &[]);
    frame.channel = chan;
    frame.fd = true;
    bytes(&mut rest, len, &mut frame)?;
    Ok(frame)
}

/// Reads a header line into `s`; whether it was one.
fn header(t: &str, s: &mut Settings) -> Result<bool, String> {
    let first = t.split_ascii_whitespace().next().unwrap_or("");
    if first == "base" {
        let words: Vec<&str> = t.split_ascii_whitespace().take(5).collect();
        s.hex = match words.get(1) {
            Some(&"hex") => true,
            Some(&"dec") => false,
            other => {
                return Err(format!(
                    "base `{}` is not `hex` or `dec`",
                    other.unwrap_or(&"")
                ))
            }
        };
        s.relative = match (words.get(2), words.get(3)) {
            (Some(&"timestamps"), Some(&"relative")) => true,
            (Some(&"timestamps"), Some(&"absolute")) | (None, None) => false,
            _ => return Err("expected `timestamps absolute` or `timestamps relative`".into()),
        };
        return Ok(true);
    }
    Ok(t.is_empty()
        || t.starts_with("//")
        || matches!(first, "date" | "Begin" | "End" | "internal" | "no"))
}

/// Streams the frames of an ASC log to `each`; the number of frames.
pub fn for_each(
    path: &Path,
    src: impl std::io::BufRead,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
) -> Result<u64, LogError> {
    let mut s = Settings {
        hex: true,
        relative: false,
    };
    let mut last_ns = 0u64;
    let mut frames = 0;
    crate::for_each_line(path, src, &mut |line, text| {
        let bad = |what: String| LogError::Line {
            path: path.to_path_buf(),
            line,
            what,
        };
        let t = text.trim();
        if header(t, &mut s).map_err(bad)? {
            return Ok(());
        }
        let fields: Vec<&str> = t.split_ascii_whitespace().take(80).collect();
        let Some(time_ns) = seconds_ns(fields[0]) else {
            return Err(bad(format!("`{}` is not a time in seconds", fields[0])));
        };
        let time_ns = if s.relative {
            last_ns.saturating_add(time_ns)
        } else {
            time_ns
        };
        last_ns = time_ns;
        let frame = if fields.len() > 4 && fields[1] == "CANFD" && is_direction(fields.get(3)) {
            Some(fd(&fields[2..], s, time_ns).map_err(bad)?)
        } else if fields.len() > 3 && is_direction(fields.get(3)) {
            classical(&fields[1..], s, time_ns).map_err(bad)?
        } else {
            None
        };
        match frame {
            Some(f) => {
                frames += 1;
                each(&f)
            }
            None => Ok(()),
        }
    })?;
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<BusFrame>, LogError> {
        let mut out = Vec::new();
        for_each(Path::new("t.asc"), text.as_bytes(), &mut |f| {
            out.push(*f);
            Ok(())
        })?;
        Ok(out)
    }

    #[test]
    fn reads_vectors_frame_lines() {
        let text = "date Mon Dec 22 10:50:27.000 am 2026\nbase hex  timestamps absolute\n\
            internal events logged\n// version 9.0.0\nBegin Triggerblock Mon Dec 22 2026\n\
            \x20  0.000000 Start of measurement\n\
            \x20  0.010000 1  123             Rx   d 3 01 02 FF  Length = 0 BitCount = 0\n\
            \x20  0.020000 2  18FEF100x       Tx   d 8 00 11 22 33 44 55 66 77\n\
            \x20  0.025000 1  ErrorFrame\n\
            \x20  0.030000 1  124             Rx   r\n\
            \x20  0.040000 CANFD   1 Rx        7ff                                   1 0 9 12 \
            00 01 02 03 04 05 06 07 08 09 0a 0b        0    0        0        0\n\
            End TriggerBlock\n";
        let f = read(text).expect("reads");
        assert_eq!(f.len(), 3);
        assert_eq!(
            (f[0].time_ns, f[0].id, f[0].channel),
            (10_000_000, 0x123, 1)
        );
        assert_eq!(f[0].payload(), &[1, 2, 0xFF]);
        assert_eq!(
            (f[1].id, f[1].extended, f[1].channel),
            (0x18FE_F100, true, 2)
        );
        assert_eq!((f[2].id, f[2].fd, f[2].len), (0x7FF, true, 12));
        assert_eq!(f[2].payload()[11], 0x0B);
    }

    #[test]
    fn decimal_bases_and_relative_times() {
        let text = "base dec timestamps relative\n0.5 1 291 Rx d 1 AA\n0.25 1 291 Rx d 1 BB\n";
        let f = read(text).expect("reads");
        assert_eq!((f[0].id, f[0].time_ns), (0x123, 500_000_000));
        assert_eq!(f[1].time_ns, 750_000_000);
    }

    #[test]
    fn a_broken_frame_line_names_its_line() {
        for (text, what) in [
            (
                "base hex timestamps absolute\n0.1 1 123 Rx d 8 01 02\n",
                "8 data bytes announced",
            ),
            ("0.1 1 12G Rx d 1 00\n", "identifier"),
            ("0.1 1 800 Rx d 1 00\n", "out of range"),
            ("0.1 1 123 Rx q 1 00\n", "frame type"),
            ("-1 1 123 Rx d 1 00\n", "not a time"),
            ("base oct\n", "base"),
            ("0.1 CANFD 1 Rx 123 1 0 8 9 00\n", "more than DLC"),
            // 13 bytes under DLC F (64): no bus carries such a frame (the fuzz target found
            // it handed over as a frame).
            (
                "0.1 CANFD 1 Rx 123 1 0 f 13 00 01 02 03 04 05 06 07 08 09 0a 0b 0c\n",
                "not a CAN FD length",
            ),
        ] {
            let e = read(text).expect_err(text).to_string();
            assert!(e.contains("line ") && e.contains(what), "{text}: {e}");
        }
    }
}
