//! Frames written as candump `-l` or Vector ASC text, for `recd convert` (what a colleague's
//! tool reads: can-utils' `canplayer`, python-can, asammdf's bus-logging import, CANalyzer).
//!
//! candump lines carry the frames' own times (seconds since the epoch where the source had
//! them). ASC times are seconds since the first frame, the header's `date` line (UTC) saying when
//! that was; identifiers are hexadecimal, 29-bit ones marked `x`, CAN FD frames on `CANFD`
//! lines. Both are written as the readers of this crate read them back, frame for frame.

use crate::BusFrame;
use std::fmt::Write as _;

/// The text formats written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextFormat {
    /// `candump -l`.
    Candump,
    /// Vector ASC.
    Asc,
}

/// Appends one candump line for `f` on interface `iface`.
pub fn candump_line(out: &mut String, f: &BusFrame, iface: &str) {
    let _ = write!(
        out,
        "({}.{:06}) {iface} ",
        f.time_ns / 1_000_000_000,
        f.time_ns % 1_000_000_000 / 1000
    );
    let _ = if f.extended {
        write!(out, "{:08X}", f.id)
    } else {
        write!(out, "{:03X}", f.id)
    };
    out.push_str(if f.fd { "##0" } else { "#" });
    for b in f.payload() {
        let _ = write!(out, "{b:02X}");
    }
    out.push('\n');
}

/// The civil date of a day count from 1970-01-01 (Howard Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The ASC header for a measurement that began `start_ns` after the epoch.
pub fn asc_header(start_ns: u64) -> String {
    const DAYS: [&str; 7] = ["Thu", "Fri", "Sat", "Sun", "Mon", "Tue", "Wed"];
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let secs = i64::try_from(start_ns / 1_000_000_000).unwrap_or(0);
    let ms = start_ns % 1_000_000_000 / 1_000_000;
    let days = secs.div_euclid(86_400);
    let (y, m, d) = civil_from_days(days);
    let rem = secs.rem_euclid(86_400);
    let (h, mi, s) = (rem / 3600, rem % 3600 / 60, rem % 60);
    let (h12, ampm) = match h {
        0 => (12, "am"),
        1..=11 => (h, "am"),
        12 => (12, "pm"),
        _ => (h - 12, "pm"),
    };
    let date = format!(
        "{} {} {d:02} {h12:02}:{mi:02}:{s:02}.{ms:03} {ampm} {y}",
        DAYS[days.rem_euclid(7) as usize],
        MONTHS[(m - 1) as usize]
    );
    format!(
        "date {date}\nbase hex  timestamps absolute\nno internal events logged\n\
         // version 9.0.0\nBegin Triggerblock {date}\n   0.000000 Start of measurement\n"
    )
}

/// The ASC footer.
pub const ASC_FOOTER: &str = "End TriggerBlock\n";

/// Appends one ASC line for `f`, `start_ns` being the measurement's start.
pub fn asc_line(out: &mut String, f: &BusFrame, start_ns: u64) {
    let t = f.time_ns.saturating_sub(start_ns);
    let _ = write!(
        out,
        "{:>4}.{:06} ",
        t / 1_000_000_000,
        t % 1_000_000_000 / 1000
    );
    let id = if f.extended {
        format!("{:X}x", f.id)
    } else {
        format!("{:X}", f.id)
    };
    let channel = f.channel.max(1);
    if f.fd {
        let dlc = match f.len {
            0..=8 => f.len,
            l => 9 + FD_DLC.iter().position(|&x| x >= l).unwrap_or(6) as u8,
        };
        let _ = write!(
            out,
            "CANFD {channel:>3} Rx   {id:>9} 0 0 {dlc:x} {:>2}",
            f.len
        );
    } else {
        let _ = write!(out, "{channel}  {id:<15} Rx   d {:x}", f.len);
    }
    for b in f.payload() {
        let _ = write!(out, " {b:02X}");
    }
    out.push('\n');
}

const FD_DLC: [u8; 7] = [12, 16, 20, 24, 32, 48, 64];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_the_calendar() {
        // 1 797 936 627 s after the epoch is Tuesday 2026-12-22 10:50:27 UTC (`date -u -d @…`).
        let h = asc_header(1_797_936_627_125_000_000);
        assert!(
            h.starts_with("date Tue Dec 22 10:50:27.125 am 2026\n"),
            "{h}"
        );
        assert!(asc_header(0).starts_with("date Thu Jan 01 12:00:00.000 am 1970"));
    }

    #[test]
    fn lines_read_back_as_the_same_frames() {
        let frames = [
            BusFrame::new(1_797_936_627_125_000_000, 0x123, false, &[1, 2, 3]),
            BusFrame::new(1_797_936_627_126_000_000, 0x18FE_F100, true, &[0xAA; 8]),
            BusFrame::new(1_797_936_627_127_000_000, 0x7FF, false, &[0x55; 12]),
            BusFrame::new(1_797_936_627_128_000_000, 0x10, false, &[]),
        ];
        let (mut can, mut asc) = (String::new(), asc_header(frames[0].time_ns));
        for f in &frames {
            candump_line(&mut can, f, "can0");
            asc_line(&mut asc, f, frames[0].time_ns);
        }
        asc.push_str(ASC_FOOTER);
        let read = |text: &str, asc: bool| {
            let mut out = Vec::new();
            let path = std::path::Path::new("t");
            let mut push = |f: &BusFrame| {
                out.push(*f);
                Ok(())
            };
            if asc {
                crate::asc::for_each(path, text.as_bytes(), &mut push)
            } else {
                crate::candump::for_each(path, text.as_bytes(), &mut push)
            }
            .expect(text);
            out
        };
        assert_eq!(read(&can, false), frames);
        let back = read(&asc, true);
        for (a, b) in frames.iter().zip(&back) {
            assert_eq!(a.time_ns - frames[0].time_ns, b.time_ns);
            assert_eq!(
                (a.id, a.extended, a.fd, a.payload()),
                (b.id, b.extended, b.fd, b.payload())
            );
        }
        assert_eq!(back.len(), frames.len());
    }
}
