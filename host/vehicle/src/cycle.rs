//! A logged drive as the simulation's drive cycle: the vehicle-speed signal of a log, decoded with
//! the vehicle's DBC, as a [`DriveCycle`].
//!
//! The choices, as a test engineer bringing a drive log would expect them:
//! - Every frame of the speed message (on any channel) gives one sample; the first sample is
//!   t = 0 of the cycle. Samples are put in time order (a logger with several channels may
//!   write them slightly out of order); of samples at the same time the last is kept.
//! - The signal's DBC unit says what it measures: `km/h` (also `kph`, `kmh`, `km/hr`), `m/s`
//!   or `mph` (`mi/h`); any other unit is refused, since a wheel speed in rpm or a scaled count
//!   would silently be wrong. The speed is taken as its magnitude (a reversing car drives over
//!   the road just the same).
//! - The cycle is the samples joined by straight lines, so the plant, which looks the speed up
//!   at every step (1 ms), sees the log linearly interpolated to its step, and no sample is
//!   smoothed away. A gap between samples longer than `max_gap_s` (default
//!   [`DEFAULT_MAX_GAP_S`]: a logger that dropped the message) is an error naming its time,
//!   rather than a straight line across it.
//! - At most [`MAX_SAMPLES`] samples are kept (an hour at 1 kHz): memory stays bounded whatever
//!   the file says.

use crate::dbc::SignalDecoder;
use crate::{for_each_frame, LogError};
use models::cycle::{CyclePoint, DriveCycle};
use std::path::Path;

/// The most speed samples a cycle keeps.
pub const MAX_SAMPLES: usize = 4_000_000;
/// The longest gap between speed samples accepted by default, s.
pub const DEFAULT_MAX_GAP_S: f64 = 1.0;

/// What a vehicle log as a cycle asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleSource<'a> {
    /// The log (candump, ASC, BLF).
    pub log: &'a Path,
    /// The vehicle's DBC.
    pub dbc: &'a Path,
    /// The speed signal, `MESSAGE.SIGNAL`.
    pub speed_signal: &'a str,
    /// The longest gap between samples, s.
    pub max_gap_s: f64,
}

/// A cycle read from a log, and what was read.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedCycle {
    /// The drive cycle.
    pub cycle: DriveCycle,
    /// Data frames in the log.
    pub frames: u64,
    /// Speed samples used.
    pub samples: usize,
}

/// km/h per unit of a DBC speed unit, or `None` if `unit` is no speed.
pub fn kmh_per_unit(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "km/h" | "kph" | "kmh" | "km/hr" | "kmph" => Some(1.0),
        "m/s" | "mps" => Some(3.6),
        "mph" | "mi/h" => Some(1.609_344),
        _ => None,
    }
}

/// The samples (ns, km/h) in time order, the last of equal times kept, as breakpoints from the
/// first at t = 0; a gap longer than `max_gap_s` is an error naming its time.
fn to_points(
    mut samples: Vec<(u64, f64)>,
    signal: &str,
    max_gap_s: f64,
) -> Result<Vec<CyclePoint>, String> {
    samples.sort_by_key(|s| s.0);
    samples.dedup_by(|later, earlier| {
        let same = later.0 == earlier.0;
        if same {
            earlier.1 = later.1;
        }
        same
    });
    let t0 = samples.first().map_or(0, |s| s.0);
    let limit_ns = (max_gap_s * 1e9) as u64;
    if let Some(w) = samples.windows(2).find(|w| w[1].0 - w[0].0 > limit_ns) {
        return Err(format!(
            "no sample of `{signal}` for {:.3} s from {:.3} s of the cycle ({:.6} s of the log): more than the {max_gap_s} s allowed (--max-gap)",
            (w[1].0 - w[0].0) as f64 * 1e-9,
            (w[0].0 - t0) as f64 * 1e-9,
            w[0].0 as f64 * 1e-9,
        ));
    }
    Ok(samples
        .iter()
        .map(|&(t, v)| CyclePoint {
            time_s: (t - t0) as f64 * 1e-9,
            speed_kmh: v,
            road_class: None,
        })
        .collect())
}

/// Reads the speed signal of `src.log` as a drive cycle named after the log's file name.
pub fn read_cycle(src: &CycleSource<'_>) -> Result<LoggedCycle, LogError> {
    let dbc = crate::dbc::parse(src.dbc)?;
    let decoder = SignalDecoder::new(&dbc, src.dbc, src.speed_signal)?;
    let scale = kmh_per_unit(&decoder.unit).ok_or_else(|| LogError::Dbc {
        path: src.dbc.to_path_buf(),
        what: format!(
            "`{}` has the unit `{}`, not a speed (km/h, m/s or mph)",
            decoder.name, decoder.unit
        ),
    })?;
    let bad = |what: String| LogError::Cycle {
        path: src.log.to_path_buf(),
        what,
    };
    let mut samples: Vec<(u64, f64)> = Vec::new();
    let frames = for_each_frame(src.log, &mut |f| {
        if let Some(v) = decoder.decode(f) {
            if samples.len() == MAX_SAMPLES {
                return Err(bad(format!(
                    "more than {MAX_SAMPLES} samples of `{}`",
                    decoder.name
                )));
            }
            if !v.is_finite() {
                return Err(bad(format!(
                    "`{}` is {v} at {:.6} s of the log",
                    decoder.name,
                    f.time_ns as f64 * 1e-9
                )));
            }
            samples.push((f.time_ns, (v * scale).abs()));
        }
        Ok(())
    })?;
    if samples.len() < 2 {
        let kind = if decoder.extended { "29-bit" } else { "11-bit" };
        return Err(bad(format!(
            "{} samples of `{}` (frames with the {kind} identifier 0x{:X}) among {frames} frames: a cycle needs two",
            samples.len(),
            decoder.name,
            decoder.id
        )));
    }
    let points = to_points(samples, &decoder.name, src.max_gap_s).map_err(bad)?;
    let used = points.len();
    let name = src.log.file_name().map_or_else(
        || src.log.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let cycle = DriveCycle::from_points(&name, points).map_err(|e| bad(e.to_string()))?;
    Ok(LoggedCycle {
        cycle,
        frames,
        samples: used,
    })
}
