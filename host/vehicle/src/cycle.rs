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
//!
//! Two further signals of the same log may be named, each decoded as the speed is:
//! - A road class (`road_class_signal`): the ISO 8608 class as its index, 0 = A … 7 = H (a
//!   value that is not one of those integers is an error naming its time; the unit is not
//!   read). Each speed sample takes the class last logged at or before it, held until the
//!   next; samples before the first class logged keep the run's own class (`--road`).
//! - A measured body acceleration (`body_accel_signal`, unit `m/s^2` or `g`): kept as a series
//!   on the cycle's time (the same t = 0), for the run to compare its simulated body
//!   acceleration against ([`Measured`]).

use crate::dbc::SignalDecoder;
use crate::{for_each_frame, LogError};
use models::cycle::{CyclePoint, DriveCycle};
use models::road::RoadClass;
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
    /// A road-class signal, `MESSAGE.SIGNAL` (0 = A … 7 = H).
    pub road_class_signal: Option<&'a str>,
    /// A measured body-acceleration signal, `MESSAGE.SIGNAL`.
    pub body_accel_signal: Option<&'a str>,
}

/// A measured signal of the log on the cycle's time base.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// `MESSAGE.SIGNAL`.
    pub name: String,
    /// (s from the cycle's start, value in SI units), in time order; samples before the
    /// cycle's first speed sample are dropped.
    pub samples: Vec<(f64, f64)>,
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
    /// Road-class samples read (0 without a road-class signal).
    pub road_class_samples: usize,
    /// The measured body acceleration, m/s², if its signal was named.
    pub body_accel: Option<Measured>,
}

/// m/s² per unit of a DBC acceleration unit, or `None` if `unit` is no acceleration.
pub fn mps2_per_unit(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "m/s^2" | "m/s²" | "m/s2" | "mps2" | "m/(s^2)" => Some(1.0),
        "g" => Some(9.806_65),
        _ => None,
    }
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
/// first at t = 0, each with the last of `classes` (time-ordered) at or before it; a gap longer
/// than `max_gap_s` is an error naming its time. Also the first sample's log time, ns.
fn to_points(
    mut samples: Vec<(u64, f64)>,
    signal: &str,
    max_gap_s: f64,
    classes: &[(u64, RoadClass)],
) -> Result<(Vec<CyclePoint>, u64), String> {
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
    let class_at = |t: u64| {
        let n = classes.partition_point(|c| c.0 <= t);
        n.checked_sub(1).map(|k| classes[k].1)
    };
    let points = samples
        .iter()
        .map(|&(t, v)| CyclePoint {
            time_s: (t - t0) as f64 * 1e-9,
            speed_kmh: v,
            road_class: class_at(t),
        })
        .collect();
    Ok((points, t0))
}

/// One signal read from a log: its decoder, its scale to SI (or km/h), its samples (ns, value).
struct Series {
    decoder: SignalDecoder,
    scale: f64,
    samples: Vec<(u64, f64)>,
}

impl Series {
    /// The signal `name` of `dbc`; `scale_of` its unit's scale, `None` refused as not `kind`.
    fn new(
        dbc: &can_dbc::DBC,
        dbc_path: &Path,
        name: &str,
        scale_of: fn(&str) -> Option<f64>,
        kind: &str,
    ) -> Result<Self, LogError> {
        let decoder = SignalDecoder::new(dbc, dbc_path, name)?;
        let scale = scale_of(&decoder.unit).ok_or_else(|| LogError::Dbc {
            path: dbc_path.to_path_buf(),
            what: format!(
                "`{}` has the unit `{}`, not {kind}",
                decoder.name, decoder.unit
            ),
        })?;
        Ok(Self {
            decoder,
            scale,
            samples: Vec::new(),
        })
    }

    /// Takes the frame's sample of the signal, if it has one: finite, at most [`MAX_SAMPLES`].
    fn take(&mut self, f: &crate::BusFrame) -> Result<(), String> {
        let Some(v) = self.decoder.decode(f) else {
            return Ok(());
        };
        let name = &self.decoder.name;
        if self.samples.len() == MAX_SAMPLES {
            return Err(format!("more than {MAX_SAMPLES} samples of `{name}`"));
        }
        if !v.is_finite() {
            let t = f.time_ns as f64 * 1e-9;
            return Err(format!("`{name}` is {v} at {t:.6} s of the log"));
        }
        self.samples.push((f.time_ns, v * self.scale));
        Ok(())
    }

    /// An error unless at least two samples were read among `frames`.
    fn need_two(&self, frames: u64) -> Result<(), String> {
        let d = &self.decoder;
        if self.samples.len() >= 2 {
            return Ok(());
        }
        let kind = if d.extended { "29-bit" } else { "11-bit" };
        Err(format!(
            "{} samples of `{}` (frames with the {kind} identifier 0x{:X}) among {frames} frames: a cycle needs two",
            self.samples.len(),
            d.name,
            d.id
        ))
    }
}

/// A road-class sample as its class: the ISO 8608 index 0 (A) to 7 (H).
fn road_class(name: &str, (t, v): (u64, f64)) -> Result<(u64, RoadClass), String> {
    let k = v.round();
    match RoadClass::ALL.get(k as usize) {
        Some(c) if (v - k).abs() < 1e-6 && k >= 0.0 => Ok((t, *c)),
        _ => Err(format!(
            "`{name}` is {v} at {:.6} s of the log: a road class is its ISO 8608 index, 0 = A to 7 = H",
            t as f64 * 1e-9
        )),
    }
}

/// A measured series from the log time `t0_ns` (the cycle's start) on, on the cycle's time.
fn measured(mut a: Series, t0_ns: u64, frames: u64) -> Result<Measured, String> {
    a.samples.sort_by_key(|s| s.0);
    a.samples.retain(|s| s.0 >= t0_ns);
    a.need_two(frames)
        .map_err(|e| format!("from the first speed sample on, {e}"))?;
    Ok(Measured {
        name: a.decoder.name,
        samples: a
            .samples
            .iter()
            .map(|&(t, v)| ((t - t0_ns) as f64 * 1e-9, v))
            .collect(),
    })
}

/// Reads the speed signal of `src.log` as a drive cycle named after the log's file name, with
/// the further signals `src` names.
pub fn read_cycle(src: &CycleSource<'_>) -> Result<LoggedCycle, LogError> {
    let dbc = crate::dbc::parse(src.dbc)?;
    let mut speed = Series::new(
        &dbc,
        src.dbc,
        src.speed_signal,
        kmh_per_unit,
        "a speed (km/h, m/s or mph)",
    )?;
    let mut class = src
        .road_class_signal
        .map(|n| Series::new(&dbc, src.dbc, n, |_| Some(1.0), "a class"))
        .transpose()?;
    let mut accel = src
        .body_accel_signal
        .map(|n| {
            Series::new(
                &dbc,
                src.dbc,
                n,
                mps2_per_unit,
                "an acceleration (m/s^2 or g)",
            )
        })
        .transpose()?;
    let bad = |what: String| LogError::Cycle {
        path: src.log.to_path_buf(),
        what,
    };
    let frames = for_each_frame(src.log, &mut |f| {
        for s in [Some(&mut speed), class.as_mut(), accel.as_mut()]
            .into_iter()
            .flatten()
        {
            s.take(f).map_err(bad)?;
        }
        Ok(())
    })?;
    for s in [Some(&speed), accel.as_ref()].into_iter().flatten() {
        s.need_two(frames).map_err(bad)?;
    }
    let mut classes = match &class {
        Some(c) => c
            .samples
            .iter()
            .map(|&s| road_class(&c.decoder.name, s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(bad)?,
        None => Vec::new(),
    };
    classes.sort_by_key(|c| c.0);
    let magnitudes = speed.samples.iter().map(|&(t, v)| (t, v.abs())).collect();
    let (points, t0) =
        to_points(magnitudes, &speed.decoder.name, src.max_gap_s, &classes).map_err(bad)?;
    let used = points.len();
    let name = src.log.file_name().map_or_else(
        || src.log.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let cycle = DriveCycle::from_points(&name, points).map_err(|e| bad(e.to_string()))?;
    let body_accel = accel
        .map(|a| measured(a, t0, frames))
        .transpose()
        .map_err(bad)?;
    Ok(LoggedCycle {
        cycle,
        frames,
        samples: used,
        road_class_samples: classes.len(),
        body_accel,
    })
}
