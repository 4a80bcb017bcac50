//! The comparison of a re-run with its log: frame by frame, and for a mismatch the signals that
//! differ.

use super::ReplaySummary;
use firmware::{Corner, Frame};
use serde::Serialize;

/// One difference between the log and the re-run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Mismatch {
    /// Tick time, s.
    pub t_s: f64,
    /// Identifier (hex).
    pub id: String,
    /// The logged payload (hex), or null if the re-run sent a frame the log lacks.
    pub logged: Option<String>,
    /// The re-run's payload (hex), or null if it did not send the logged frame.
    pub replayed: Option<String>,
    /// The signals that differ, `NAME: LOGGED -> REPLAYED` in raw units (both frames decoded;
    /// empty where either does not decode).
    pub signals: Vec<String>,
}

/// The signals in which two frames of one kind differ, by name (see [`Mismatch::signals`]).
pub fn signal_diff(corner: Corner, logged: &Frame, got: &Frame) -> Vec<String> {
    use firmware::protocol::{decode, Described};
    let (Ok(l), Ok(g)) = (decode(logged, corner), decode(got, corner)) else {
        return Vec::new();
    };
    // `NAME=VALUE` tokens of the golden-vector text form; arrays are one token.
    let text = |d| {
        Described { decoded: d, corner }
            .to_string()
            .replace(", ", ",")
    };
    let (lt, gt) = (text(&l), text(&g));
    let pairs = |t: &str| -> Vec<(String, String)> {
        t.split(' ')
            .filter_map(|kv| kv.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    };
    let (lp, gp) = (pairs(&lt), pairs(&gt));
    if lp.len() != gp.len() {
        return vec![format!("message: {lt} -> {gt}")];
    }
    lp.into_iter()
        .zip(gp)
        .filter(|(a, b)| a != b)
        .map(|((k, a), (_, b))| format!("{k}: {a} -> {b}"))
        .collect()
}

/// What a re-run does with each tick: log it and judge it (time, inbound, logged, re-run's).
pub(super) type Compare<'a> = dyn FnMut(&mut Verdict, u64, &[Frame], &[Frame], &[Frame]) + 'a;

/// The comparison of a re-run with the log: counts, and the first mismatches.
#[derive(Debug, Default)]
pub(super) struct Verdict {
    /// The log's corner (to name the signals of a mismatching frame).
    corner: Corner,
    /// Ticks compared so far.
    pub(super) ticks: u64,
    frames_compared: u64,
    mismatches: u64,
    first: Vec<Mismatch>,
}

impl Verdict {
    pub(super) fn new(corner: Corner) -> Self {
        Self {
            corner,
            ..Self::default()
        }
    }

    /// A tick: the logged outbound frames against the re-run's, in order.
    pub(super) fn tick(&mut self, show: usize, t_us: u64, logged: &[Frame], got: &[Frame]) {
        self.ticks += 1;
        for i in 0..got.len().max(logged.len()) {
            self.compare_one(show, t_us as f64 * 1e-6, logged.get(i), got.get(i));
        }
    }

    /// One frame (either side may be missing).
    pub(super) fn compare_one(
        &mut self,
        show: usize,
        t_s: f64,
        logged: Option<&Frame>,
        got: Option<&Frame>,
    ) {
        self.frames_compared += 1;
        if logged != got {
            self.mismatches += 1;
            if self.first.len() < show {
                self.first.push(Mismatch {
                    t_s,
                    id: format!("{:03X}", logged.or(got).map_or(0, |f| f.id.raw())),
                    logged: logged.map(hex),
                    replayed: got.map(hex),
                    signals: match (logged, got) {
                        (Some(l), Some(g)) => signal_diff(self.corner, l, g),
                        _ => Vec::new(),
                    },
                });
            }
        }
    }

    pub(super) fn write_into(self, s: &mut ReplaySummary) {
        s.ticks = self.ticks;
        s.frames_compared = self.frames_compared;
        s.mismatches = self.mismatches;
        s.first_mismatches = self.first;
    }
}

fn hex(f: &Frame) -> String {
    f.payload().iter().map(|b| format!("{b:02X}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mismatch names the signals that differ, in raw units, and nothing else.
    #[test]
    fn mismatches_name_the_differing_signals() {
        use firmware::protocol::{encode, FwStatus, Message};
        let c = Corner::default();
        let status = |velocity_mmps: i16| FwStatus {
            velocity_mmps,
            ..FwStatus::default()
        };
        let a = encode(&Message::FwStatus(status(120)), c, 3);
        let b = encode(&Message::FwStatus(status(-7)), c, 3);
        assert_eq!(signal_diff(c, &a, &b), vec!["velocity_mmps: 120 -> -7"]);
        let later = encode(&Message::FwStatus(status(120)), c, 4);
        assert_eq!(signal_diff(c, &a, &later), vec!["counter: 3 -> 4"]);
        assert!(signal_diff(c, &a, &a).is_empty());
        // A frame that does not decode (bad CRC) has no signals to name.
        let mut bad = b;
        bad.data[7] ^= 0xFF;
        assert!(signal_diff(c, &a, &bad).is_empty());
    }
}
