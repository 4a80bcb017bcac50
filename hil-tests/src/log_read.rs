//! Reads back what a run logged, through the `mcap` crate's reader (not the host's own code):
//! the HOST_CONTROL frames a host sent and the plant's body velocity, by simulated time.

use firmware::protocol::{decode, HostControl, Kind, Message};
use firmware::{CanId, Corner, Frame};
use std::collections::BTreeMap;
use std::path::Path;

fn messages(path: &Path, topic: &str, mut each: impl FnMut(u64, &[u8], &[u8])) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a readable message");
        if m.channel.topic == topic {
            let schema = m.channel.schema.as_ref().map_or(&[][..], |s| &s.data[..]);
            each(m.log_time / 1000, schema, &m.data);
        }
    }
}

/// Every message of `topic`, as `(t_us, payload)`, in the file's order.
pub fn topic_messages(path: &Path, topic: &str) -> Vec<(u64, Vec<u8>)> {
    let mut out = Vec::new();
    messages(path, topic, |t_us, _, data| out.push((t_us, data.to_vec())));
    out
}

/// `(t_us, HOST_CONTROL)` for each HOST_CONTROL of `corner` on `/can/host_to_firmware`
/// (`recd/CanFrame`: id u16 LE, length, 8 data bytes).
pub fn host_controls(path: &Path, corner: Corner) -> Vec<(u64, HostControl)> {
    let mut out = Vec::new();
    messages(path, "/can/host_to_firmware", |t_us, _, data| {
        assert_eq!(data.len(), 11, "recd/CanFrame is 11 bytes");
        let id = CanId::new(u16::from_le_bytes([data[0], data[1]])).expect("an 11-bit id");
        if id != Kind::HostControl.id(corner) {
            return;
        }
        let frame = Frame::new(id, &data[3..3 + usize::from(data[2])]).expect("a frame");
        match decode(&frame, corner).map(|d| d.message) {
            Ok(Message::HostControl(h)) => out.push((t_us, h)),
            other => panic!("HOST_CONTROL at {t_us} µs does not decode: {other:?}"),
        }
    });
    out
}

/// The body (sprung mass) velocity of each `/plant` record by `t_us`, m/s: the field
/// `sprung_velocity_mps` found by name in the channel's `recd/PlantState` schema (float32
/// scalars before it).
pub fn body_velocities(path: &Path) -> BTreeMap<u64, f64> {
    let mut out = BTreeMap::new();
    messages(path, "/plant", |t_us, schema, data| {
        let schema = std::str::from_utf8(schema).expect("a text schema");
        let index = schema
            .lines()
            .position(|l| l == "float32 sprung_velocity_mps")
            .expect("sprung_velocity_mps in recd/PlantState");
        assert!(
            schema
                .lines()
                .take(index)
                .all(|l| l.starts_with("float32 ")),
            "scalar float32 fields before it: {schema}"
        );
        let at = 4 * index;
        let v = f32::from_le_bytes(data[at..at + 4].try_into().expect("4 bytes"));
        out.insert(t_us, f64::from(v));
    });
    out
}

/// Checks that every HOST_CONTROL in the log at `path` carries the body velocity the plant logged
/// at the same tick (mm/s, rounded: within 1 mm/s of the float32 record) and that the body moved
/// (rms over 5 mm/s); returns the number of HOST_CONTROL frames checked against a plant record.
pub fn assert_body_velocity_sent(path: &Path, corner: Corner) -> usize {
    let body = body_velocities(path);
    let controls = host_controls(path, corner);
    let mut checked = 0;
    let mut sum_sq = 0.0;
    for (t_us, h) in &controls {
        let Some(v) = body.get(t_us) else { continue };
        let sent = f64::from(h.body_velocity_mmps);
        assert!(
            (sent - v * 1000.0).abs() <= 1.0,
            "HOST_CONTROL at {t_us} µs: body velocity {sent} mm/s, the plant's {:.1} mm/s",
            v * 1000.0
        );
        sum_sq += sent * sent;
        checked += 1;
    }
    assert!(checked > 0, "no HOST_CONTROL at a plant record's time");
    let rms = (sum_sq / checked as f64).sqrt();
    assert!(
        rms > 5.0,
        "rms body velocity sent {rms:.2} mm/s: the body did not move"
    );
    checked
}

/// The `node_modules` of Foxglove's MCAP readers, installed by `cargo xtask setup` (the npm
/// packages of `xtask::needs::JS_PACKAGES` in `target/tmp/js-readers`); fails, naming the set-up
/// command, where they are missing. Inside the emulated guest (no network) they are read from the
/// shared working tree.
pub fn js_readers() -> std::path::PathBuf {
    crate::tools::js_modules()
}

/// What [`indexed_read`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndexedRead {
    /// Messages read (every one decoded by its schema).
    pub messages: u64,
    /// The file's Statistics record's message count.
    pub statistics_messages: u64,
    /// Messages `readMessages` returned for the middle third of the time span.
    pub in_range: u64,
    /// Messages of the full pass within that range.
    pub in_range_expected: u64,
}

/// Reads `path` as Foxglove does (`hil-tests/readers/indexed.cjs`: `@mcap/core`'s
/// `McapIndexedReader`, each message decoded by `@foxglove/rosmsg-serialization` or as JSON);
/// panics with the reader's message when it cannot.
pub fn indexed_read(path: &Path) -> IndexedRead {
    indexed_read_dumping(path, None)
}

/// Every message of `path` as Foxglove's reader decodes it by its schema (as
/// [`indexed_read`], which it also checks): `{topic, log_time_ns, message}` each, in the
/// reader's order; the dump is written beside the log.
pub fn foxglove_decoded(path: &Path) -> Vec<serde_json::Value> {
    let dump = path.with_extension("decoded.jsonl");
    indexed_read_dumping(path, Some(&dump));
    let text = std::fs::read_to_string(&dump).expect("the reader's dump");
    text.lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

fn indexed_read_dumping(path: &Path, dump: Option<&Path>) -> IndexedRead {
    let modules = js_readers();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("readers/indexed.cjs");
    let out = std::process::Command::new(crate::tools::command("node"))
        .arg(&script)
        .arg(path)
        .args(dump)
        .env("NODE_PATH", &modules)
        .output()
        .expect("node runs");
    assert!(
        out.status.success(),
        "Foxglove's indexed reader cannot play {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the reader's JSON");
    let n = |p: &str| v.pointer(p).and_then(serde_json::Value::as_u64).expect(p);
    IndexedRead {
        messages: n("/messages"),
        statistics_messages: n("/statistics_messages"),
        in_range: n("/range/messages"),
        in_range_expected: n("/range/expected"),
    }
}

/// [`indexed_read`], checked: every message of the Statistics record read and decoded, and the
/// time-range read exactly the messages in the range (and some).
pub fn assert_plays_in_foxglove(path: &Path) -> IndexedRead {
    let r = indexed_read(path);
    assert_eq!(
        r.messages,
        r.statistics_messages,
        "{}: {r:?}",
        path.display()
    );
    assert_eq!(r.in_range, r.in_range_expected, "{}: {r:?}", path.display());
    assert!(r.in_range > 0, "{}: {r:?}", path.display());
    r
}
