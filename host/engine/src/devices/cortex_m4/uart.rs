//! The harness's UART output as the host reads it (the framing is `firmware/cortex-m4/src/lib.rs`'s):
//! lines of `PAYLOAD CRC32HEX`, byte-stuffed, checked as they arrive, bounded in size, closed by
//! an end marker that counts them. A damaged, forged or missing line is an error, never a result.

use super::{emulator_error, field};
use crate::error::HostError;

/// The longest UART line accepted (the longest the harness sends is a panic's, some 200 bytes).
pub(super) const MAX_LINE_BYTES: usize = 1024;
/// The UART's lines as the harness frames them (see `firmware/cortex-m4/src/lib.rs`), checked
/// as they arrive: each line's CRC-32, the end marker's count, the bounds.
pub(super) struct UartLines {
    /// Bytes of an unfinished line.
    partial: Vec<u8>,
    /// The checked lines' payloads, unescaped, less their CRCs.
    pub(super) lines: Vec<Vec<u8>>,
    /// Bytes received.
    total_bytes: usize,
    /// The most bytes accepted.
    max_bytes: usize,
    /// The end marker arrived, and said the run succeeded.
    pub(super) ended: Option<bool>,
    /// The first damaged line (kept, not returned at once: a fault line may follow the line
    /// the fault cut short, and says more).
    pub(super) damaged: Option<String>,
}

/// What a fault handler's line starts with.
const FAULT_TAGS: [&str; 3] = ["PANIC", "HARDFAULT", "UNEXPECTED EXCEPTION"];

impl UartLines {
    pub(super) fn new(max_bytes: usize) -> Self {
        Self {
            partial: Vec::new(),
            lines: Vec::new(),
            total_bytes: 0,
            max_bytes,
            ended: None,
            damaged: None,
        }
    }

    /// Takes bytes from the UART; `Ok(true)` once the end marker has arrived (what follows it
    /// is not read).
    pub(super) fn feed(&mut self, mut bytes: &[u8]) -> Result<bool, HostError> {
        self.total_bytes += bytes.len();
        if self.total_bytes > self.max_bytes {
            return Err(emulator_error(format!(
                "the emulated firmware sent more than {} bytes on its UART",
                self.max_bytes
            )));
        }
        while let Some(n) = bytes.iter().position(|&b| b == b'\n') {
            self.partial.extend_from_slice(&bytes[..n]);
            bytes = &bytes[n + 1..];
            let raw = std::mem::take(&mut self.partial);
            if self.line(&raw)? {
                return Ok(true);
            }
        }
        self.partial.extend_from_slice(bytes);
        if self.partial.len() > MAX_LINE_BYTES {
            return Err(emulator_error(format!(
                "the emulated firmware sent a line of more than {MAX_LINE_BYTES} bytes on its UART"
            )));
        }
        Ok(false)
    }

    /// One line; `Ok(true)` for the end marker.
    fn line(&mut self, raw: &[u8]) -> Result<bool, HostError> {
        if raw.len() > MAX_LINE_BYTES {
            return Err(emulator_error(format!(
                "the emulated firmware sent a line of more than {MAX_LINE_BYTES} bytes on its UART"
            )));
        }
        if raw.is_empty() {
            // A fault handler starts its line on a fresh one.
            return Ok(false);
        }
        let n = self.lines.len() + 1;
        // A fault stops the run whatever else the line holds.
        if FAULT_TAGS.iter().any(|t| raw.starts_with(t.as_bytes())) {
            let text = String::from_utf8_lossy(raw);
            let shown = text.rsplit_once(' ').map_or(&*text, |(payload, _)| payload);
            return Err(emulator_error(format!(
                "the emulated firmware stopped: {shown}"
            )));
        }
        let checked = unescape(raw).and_then(|line| {
            let at = line.iter().rposition(|&b| b == b' ')?;
            let crc = std::str::from_utf8(&line[at + 1..]).ok()?;
            let good = crc.len() == 8
                && u32::from_str_radix(crc, 16).is_ok_and(|c| c == crc32fast::hash(&line[..at]));
            good.then(|| line[..at].to_vec())
        });
        let Some(payload) = checked else {
            self.damaged.get_or_insert_with(|| {
                format!(
                    "line {n} of the emulated firmware's UART output is damaged: {:?}",
                    String::from_utf8_lossy(&raw[..raw.len().min(80)])
                )
            });
            return Ok(false);
        };
        if let Some(end) = payload.strip_prefix(b"END ") {
            if let Some(why) = self.damaged.take() {
                return Err(emulator_error(why));
            }
            let end = String::from_utf8_lossy(end);
            let pairs: Vec<(&str, &str)> = end
                .split_whitespace()
                .filter_map(|kv| kv.split_once('='))
                .collect();
            let counted = field(&pairs, "lines")?;
            if counted != self.lines.len() as u64 {
                return Err(emulator_error(format!(
                    "the emulated firmware sent {counted} lines, {} arrived",
                    self.lines.len()
                )));
            }
            self.ended = Some(field(&pairs, "ok")? == 1);
            return Ok(true);
        }
        self.lines.push(payload);
        Ok(false)
    }
}

/// A line's bytes as sent, less the harness's byte stuffing (`DB DC` for a newline, `DB DD`
/// for `DB`); `None` for a `DB` followed by anything else.
fn unescape(raw: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(raw.len());
    let mut bytes = raw.iter();
    while let Some(&b) = bytes.next() {
        out.push(match b {
            ESCAPE => match bytes.next()? {
                0xDC => b'\n',
                0xDD => ESCAPE,
                _ => return None,
            },
            b => b,
        });
    }
    Some(out)
}

/// The byte that starts an escaped byte in a UART line (`firmware/cortex-m4`'s `ESCAPE`).
const ESCAPE: u8 = 0xDB;

#[cfg(test)]
mod tests {
    use super::*;

    /// A line as the harness frames it, with its CRC-32 from the check value of the standard
    /// (CRC-32 of "123456789" is CBF43926) where the payload is that.
    fn framed(payload: &str) -> Vec<u8> {
        format!("{payload} {:08X}\n", crc32fast::hash(payload.as_bytes())).into_bytes()
    }

    #[test]
    fn lines_are_checked_counted_and_ended() {
        assert_eq!(framed("123456789"), b"123456789 CBF43926\n");
        let mut u = UartLines::new(1 << 20);
        let mut all = framed("O 00");
        all.extend(framed("M4 ticks=1"));
        all.extend(framed("END lines=2 ok=1"));
        all.extend(b"after the end: not read\n");
        // In pieces that split lines anywhere.
        let (a, b) = all.split_at(7);
        assert!(!u.feed(a).expect("part"));
        assert!(u.feed(b).expect("rest"));
        assert_eq!(u.lines, [&b"O 00"[..], b"M4 ticks=1"]);
        assert_eq!(u.ended, Some(true));
    }

    fn refusal(bytes: &[u8], max: usize) -> String {
        let mut u = UartLines::new(max);
        match u.feed(bytes) {
            Err(e) => e.to_string(),
            Ok(ended) => panic!("accepted (ended: {ended}): {:?}", u.lines),
        }
    }

    #[test]
    fn damaged_lost_forged_and_endless_output_is_refused() {
        // One bit flipped in the payload; a line with no CRC at all: refused at the end marker.
        let mut flipped = framed("O 0102");
        flipped[3] ^= 1;
        flipped.extend(framed("END lines=1 ok=1"));
        assert!(refusal(&flipped, 1 << 20).contains("line 1 of"), "flipped");
        let mut bare = b"O 00\n".to_vec();
        bare.extend(framed("END lines=1 ok=1"));
        assert!(refusal(&bare, 1 << 20).contains("damaged"));
        // A line the end marker does not count.
        let mut lost = framed("O 00");
        lost.extend(framed("END lines=2 ok=1"));
        assert!(refusal(&lost, 1 << 20).contains("sent 2 lines, 1 arrived"));
        // A fault, after the line it cut short (as the fault handler sends it).
        let mut fault = b"O 0".to_vec();
        fault.extend(b"\n");
        fault.extend(framed("HARDFAULT pc=0x00000100 lr=0x00000200"));
        let why = refusal(&fault, 1 << 20);
        assert!(why.contains("stopped: HARDFAULT pc=0x00000100"), "{why}");
        // Too long a line, too much output.
        assert!(refusal(&[b'x'; MAX_LINE_BYTES + 1], 1 << 20).contains("more than 1024"));
        let many: Vec<u8> = (0..100).flat_map(|_| framed("L")).collect();
        assert!(refusal(&many, 500).contains("more than 500 bytes"));
    }

    #[test]
    fn binary_payloads_are_unstuffed_before_their_crc_is_checked() {
        // A payload with a newline and the escape byte in it, stuffed as the harness sends it.
        let payload = [b'T', 1, 0x0A, 0xDB, 0x20, 7];
        let crc = crc32fast::hash(&payload);
        let mut sent = vec![b'T', 1, 0xDB, 0xDC, 0xDB, 0xDD, 0x20, 7];
        sent.extend(format!(" {crc:08X}\n").bytes());
        sent.extend(framed("END lines=1 ok=1"));
        let mut u = UartLines::new(1 << 20);
        assert!(u.feed(&sent).expect("good"));
        assert_eq!(u.lines, [payload.to_vec()]);
        // An escape byte followed by anything else is damage.
        sent[3] = 0x41;
        assert!(refusal(&sent, 1 << 20).contains("damaged"));
    }

    #[test]
    fn a_failed_end_marker_is_kept() {
        let mut u = UartLines::new(1 << 20);
        let mut bytes = framed("M4 error=bad-tape-crc");
        bytes.extend(framed("END lines=1 ok=0"));
        assert!(u.feed(&bytes).expect("well-formed"));
        assert_eq!(u.ended, Some(false));
    }
}
