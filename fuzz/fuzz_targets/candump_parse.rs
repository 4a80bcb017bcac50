//! `recd_log::candump` on any bytes (as text, invalid UTF-8 replaced): no panic; a line that
//! parses is, field for field, the `candump -l` line of what it returned (seconds as decimal
//! digits that give the time without wrapping, the identifier and data as hex), and the writer's
//! line of it parses back to the same; `read` of the whole text gives the lines' frames in
//! order, or the first bad line's number (a line over `MAX_LINE_BYTES` is a bad line).
#![no_main]

use libfuzzer_sys::fuzz_target;
use recd_log::candump::{parse_line, read, write_line, MAX_LINE_BYTES};
use recd_log::LogError;
use std::path::Path;

/// The line `candump -l` writes for (`t_us`, `frame`) on `iface`, from the writer for the frame
/// and from the time's value for the timestamp (which the writer takes in ns, so it cannot
/// write every µs time).
fn canonical(t_us: u64, iface: &str, frame: &firmware::Frame) -> String {
    let mut body = String::new();
    write_line(&mut body, 0, iface, frame);
    let body = body.split_once(") ").expect("the writer's timestamp").1;
    format!(
        "({}.{:06}) {}",
        t_us / 1_000_000,
        t_us % 1_000_000,
        body.trim_end()
    )
}

/// `line`'s first three fields as `candump -l` would write them: seconds without leading
/// zeros, hex in upper case.
fn normalised(line: &str) -> String {
    let mut fields = line.split_whitespace();
    let (ts, iface, body) = (
        fields.next().unwrap_or(""),
        fields.next().unwrap_or(""),
        fields.next().unwrap_or(""),
    );
    let ts = match ts.strip_prefix('(') {
        Some(rest) => {
            let secs = rest.split('.').next().unwrap_or("");
            let trimmed = secs.trim_start_matches('0');
            let trimmed = if trimmed.is_empty() && !secs.is_empty() {
                "0"
            } else {
                trimmed
            };
            format!("({trimmed}{}", &rest[secs.len()..])
        }
        None => ts.to_string(),
    };
    format!("{ts} {iface} {}", body.to_ascii_uppercase())
}

fuzz_target!(|bytes: &[u8]| {
    let text = String::from_utf8_lossy(bytes);
    let mut expected = Vec::new();
    let mut first_bad = None;
    // Lines as the reader takes them: split at '\n' only, a line longer than MAX_LINE_BYTES
    // (a '\r' before the '\n' counted) refused before it is parsed.
    for (i, raw) in text.split('\n').enumerate() {
        let line = raw.trim();
        if raw.len() > MAX_LINE_BYTES {
            first_bad.get_or_insert(i + 1);
            continue;
        }
        if line.is_empty() {
            continue;
        }
        match parse_line(line) {
            Ok((t_us, frame)) => {
                assert!(frame.len <= 8 && frame.payload().len() == usize::from(frame.len));
                let iface = line.split_whitespace().nth(1).expect("an interface");
                assert_eq!(
                    normalised(line),
                    canonical(t_us, iface, &frame),
                    "a line that parses is the candump -l line of what it gave"
                );
                if let Some(t_ns) = t_us.checked_mul(1000) {
                    let mut again = String::new();
                    write_line(&mut again, t_ns, "vcan0", &frame);
                    assert_eq!(parse_line(again.trim_end()), Ok((t_us, frame)));
                }
                if first_bad.is_none() {
                    expected.push((t_us, frame));
                }
            }
            Err(_) => {
                first_bad.get_or_insert(i + 1);
            }
        }
    }
    match (read(Path::new("fuzz.log"), &text), first_bad) {
        (Ok(frames), None) => assert_eq!(frames, expected),
        (Err(LogError::Candump { line, .. }), Some(bad)) => assert_eq!(line, bad),
        (other, bad) => panic!("read gave {other:?}, the first bad line is {bad:?}"),
    }
});
