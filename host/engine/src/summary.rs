//! The JSON run summary of docs/contract.md §5.3, and its text form.

use models::metrics::RideSummary;
use serde::Serialize;

/// The keys of a [`SimSummary`] that are results, in docs/contract.md §5.3 order: every key but
/// the wall-clock ones ([`WALL_CLOCK_KEYS`]) and `seed` (the run's input, which a sweep's table
/// has among its case columns), the nested `ride` keys flattened as the JSON has them. They are
/// the columns of a sweep's table and the keys a plan's checks may name.
///
/// Derived from the type, not listed by hand: a default summary is serialized once and its keys
/// are read back in order, so a field added to [`SimSummary`] or to `RideSummary` is a column
/// with no other change. The names live for the process (about 30 short strings, made once).
///
/// ```
/// let columns = recd_engine::summary::summary_columns();
/// assert_eq!(columns.first(), Some(&"sim_time_s"));
/// assert!(columns.contains(&"rms_weighted_body_accel_mps2"));
/// assert!(!columns.contains(&"wall_time_s") && !columns.contains(&"seed"));
/// ```
pub fn summary_columns() -> &'static [&'static str] {
    static COLUMNS: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
    COLUMNS.get_or_init(|| {
        serialized_keys(&SimSummary::default())
            .into_iter()
            .filter(|k| k != "seed" && !WALL_CLOCK_KEYS.contains(&k.as_str()))
            .map(|k| &*Box::leak(k.into_boxed_str()))
            .collect()
    })
}

/// The top-level keys of `value` as JSON, in the order it serializes them (flattened fields
/// included): read back by a visitor that keeps each key and skips its value, so the order is
/// the type's, whatever map serde_json builds.
fn serialized_keys<T: Serialize>(value: &T) -> Vec<String> {
    struct Keys(Vec<String>);
    impl<'de> serde::Deserialize<'de> for Keys {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct Visit;
            impl<'de> serde::de::Visitor<'de> for Visit {
                type Value = Keys;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a JSON object")
                }
                fn visit_map<A: serde::de::MapAccess<'de>>(
                    self,
                    mut map: A,
                ) -> Result<Keys, A::Error> {
                    let mut keys = Vec::new();
                    while let Some(key) = map.next_key::<String>()? {
                        map.next_value::<serde::de::IgnoredAny>()?;
                        keys.push(key);
                    }
                    Ok(Keys(keys))
                }
            }
            d.deserialize_map(Visit)
        }
    }
    serde_json::to_string(value)
        .ok()
        .and_then(|json| serde_json::from_str::<Keys>(&json).ok())
        .map(|k| k.0)
        .unwrap_or_default()
}

/// Summary keys that are wall-clock measurements, not results: not in a sweep's table (a plan's
/// checks may still name them).
pub const WALL_CLOCK_KEYS: &[&str] = &[
    "wall_time_s",
    "realtime_factor",
    "realtime_setup",
    "loop_lateness_histogram_us",
    "cpu_steal_pct",
];

/// One fail-safe event (a fault that put the damper into short circuit).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FailsafeEvent {
    /// When the short circuit took effect, s of simulated time.
    pub t_s: f64,
    /// The fault's name.
    pub fault: String,
    /// Time from the fault's onset to short circuit on all phases, ms.
    pub latency_ms: f64,
}

/// Loop lateness statistics of a real-time run, µs.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize, PartialEq)]
pub struct Lateness {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// A fixed-memory latency histogram on `hdrhistogram`: integer µs, 4 significant digits, so 1 µs
/// bins up to 32.8 ms and bins never wider than 512 µs up to 10 s (a loop that fell behind, as a
/// stalled emulated guest does, still gets a true median); one bin for 10 s and beyond, whose
/// quantile is the maximum; the exact maximum kept apart (to the ns).
///
/// Recording is O(1) and never allocates: `Histogram::new_with_bounds` allocates every count up
/// front (about 1.4 MB) and auto-resize is off. It records as fast as a plain array of 1 µs
/// bins, within the noise: `cargo run --release -p host --example histogram_speed` times both on
/// the same seeded lateness mix (a loaded 2-core VM: 9–19 ns per record each, the ratio 0.89 to
/// 1.10 from build to build and run to run; p50/p99/max under 1 µs; the non-empty bins 0.2 to
/// 0.5 ms, once per run).
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    hist: hdrhistogram::Histogram<u64>,
    /// Samples of [`Self::RANGE_US`] or more.
    over: u64,
    max_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// The binned range, µs: 10 s.
    pub const RANGE_US: u64 = 10_000_000;
    /// Significant decimal digits: 4 keeps 1 µs bins to 2·10⁴ µs and beyond (to 32,768 µs).
    const SIGFIG: u8 = 4;

    /// Empty.
    pub fn new() -> Self {
        Self {
            hist: hdrhistogram::Histogram::new_with_bounds(1, Self::RANGE_US, Self::SIGFIG)
                .expect("constant bounds are valid"),
            over: 0,
            max_ns: 0,
        }
    }

    /// Adds one sample.
    #[inline]
    pub fn record(&mut self, d: std::time::Duration) {
        self.record_ns(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Adds one sample in µs (negative values count as 0).
    #[inline]
    pub fn record_us(&mut self, us: f64) {
        // A float-to-int cast saturates (and takes NaN to 0).
        self.record_ns((us.max(0.0) * 1e3) as u64);
    }

    #[inline]
    fn record_ns(&mut self, ns: u64) {
        self.max_ns = self.max_ns.max(ns);
        let us = ns / 1000;
        if us < Self::RANGE_US {
            // In the range allocated for, so it cannot fail.
            let _ = self.hist.record(us);
        } else {
            self.over += 1;
        }
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.hist.len() + self.over
    }

    fn max_us(&self) -> f64 {
        self.max_ns as f64 / 1e3
    }

    /// The centre of the bin holding the sample of rank ⌈q·count⌉ (at least the first), never
    /// beyond the largest sample; the maximum when that sample is 10 s or more.
    fn quantile(&self, q: f64) -> f64 {
        let target = ((self.count() as f64) * q).ceil().max(1.0) as u64;
        let binned = self.hist.len();
        if target > binned {
            return self.max_us();
        }
        // hdrhistogram takes a quantile of its own samples: half a rank below the target, so
        // that its ⌈q·n⌉ lands on the target whatever the rounding.
        let v = self
            .hist
            .value_at_quantile((target as f64 - 0.5) / binned as f64);
        let (lo, hi) = (
            self.hist.lowest_equivalent(v),
            self.hist.highest_equivalent(v),
        );
        ((lo + hi + 1) as f64 / 2.0).min(self.max_us())
    }

    /// The non-empty bins as (bin start µs, samples), in order: what a report draws (1 µs wide
    /// to 32.8 ms, then 2, 4, … 512 µs; the last from 10 s holds everything beyond). Called once
    /// at the end of a run (it allocates).
    pub fn nonzero_bins_us(&self) -> Vec<(f64, u64)> {
        let mut bins: Vec<(f64, u64)> = self
            .hist
            .iter_recorded()
            .map(|v| {
                let start = self.hist.lowest_equivalent(v.value_iterated_to());
                (start as f64, v.count_at_value())
            })
            .collect();
        if self.over > 0 {
            bins.push((Self::RANGE_US as f64, self.over));
        }
        bins
    }

    /// p50, p99 (bin centres) and the exact maximum, or None with no sample.
    pub fn summary(&self) -> Option<Lateness> {
        (self.count() > 0).then(|| Lateness {
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: self.max_us(),
        })
    }
}

/// Summary of a `recd sim` run. Keys not meaningful for a run are present with their neutral
/// value (0, an empty list, or null) so that scripts can rely on the schema; the default is that
/// neutral summary throughout.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct SimSummary {
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the loop, s.
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    pub realtime_factor: f64,
    /// ISO 8608 class letter (the run's class; a cycle may override it per segment).
    pub road_class: String,
    /// Constant speed, or the mean speed of a cycle run, km/h.
    pub speed_kmh: f64,
    /// Cycle name (`nedc` or the file name), or null.
    pub cycle: Option<String>,
    /// Damper (`hydraulic`, `passive:C`, `rec`).
    pub damper: String,
    /// Controller, or null for passive dampers.
    pub controller: Option<String>,
    /// Bus (`loopback`, an interface name), or null when no bus is involved.
    pub bus: Option<String>,
    /// Road seed.
    pub seed: u64,
    /// Distance driven, m.
    pub distance_m: f64,
    /// The physics metrics.
    #[serde(flatten)]
    pub ride: RideSummary,
    /// CAN frames sent by the host (the damper's protocol: the simulation clock is counted in
    /// `sim_clock_frames`).
    pub frames_sent: u64,
    /// CAN frames received by the host.
    pub frames_received: u64,
    /// E2E errors counted.
    pub e2e_errors: u64,
    /// Fail-safe events.
    pub failsafe_events: Vec<FailsafeEvent>,
    /// Ticks later than half a period (real-time runs).
    pub deadline_misses: u64,
    /// Real-time runs: the CPU time the hypervisor took from this machine over the run, % of
    /// all CPU time (`/proc/stat`'s steal), to tell a virtual machine's deadline misses from
    /// the loop's; null in lockstep or where it cannot be read.
    pub cpu_steal_pct: Option<f64>,
    /// Tick lateness (real-time runs), or null.
    pub loop_lateness_us: Option<Lateness>,
    /// Real-time runs: the tick lateness histogram as `[bin start µs, ticks]` for its non-empty
    /// bins (1 µs wide up to 32.8 ms, then at most 512 µs; one bin from 10 s on); empty otherwise.
    pub loop_lateness_histogram_us: Vec<(f64, u64)>,
    /// CAN bus load generated by the damper's protocol, % of 1 Mbit/s (what a real bus carries:
    /// without the simulation clock).
    pub bus_load_pct: f64,
    /// SIM_CLOCK frames sent (lockstep closed loop; 0 in real time and for passive dampers).
    pub sim_clock_frames: u64,
    /// The simulation clock's share of 1 Mbit/s, % (it exists only in simulation).
    pub sim_clock_load_pct: f64,
    /// rms error of the firmware's piston-velocity estimate at the sampling instants, m/s
    /// (closed-loop runs), or null.
    pub velocity_estimate_rms_error_mps: Option<f64>,
    /// Frames dropped on a full bus queue (closed-loop runs).
    pub dropped_frames: u64,
    /// Over SocketCAN: ticks whose LOAD_COMMAND did not arrive in time.
    pub missed_commands: u64,
    /// Over SocketCAN: per-tick round trip host → firmware → host, µs, or null.
    pub round_trip_us: Option<Lateness>,
    /// Real-time runs: what the process got from Linux (mlockall, SCHED_FIFO), with a warning
    /// where it was refused; empty otherwise.
    pub realtime_setup: Vec<String>,
    /// Log records dropped because the writer fell behind (0 without a log, and in lockstep,
    /// where the loop waits for the writer instead).
    pub log_dropped_records: u64,
    /// A vehicle log's measured body acceleration (`--body-accel-signal`) beside the
    /// simulated one, or null.
    pub measured_body_accel: Option<MeasuredBodyAccel>,
    /// What `--live` served (address, clients, messages), or null without it.
    pub live: Option<crate::live::LiveSummary>,
}

/// A measured body acceleration of a vehicle log against the run's (docs/vehicle-logs.md).
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct MeasuredBodyAccel {
    /// `MESSAGE.SIGNAL`.
    pub signal: String,
    /// Samples of it from the cycle's start on.
    pub samples: usize,
    /// The time compared, s: from its first sample to the run's end or its last sample.
    pub compared_s: f64,
    /// Its rms about its mean, m/s².
    pub rms_body_accel_mps2: f64,
    /// Its ISO 2631 (eq. 10) weighted rms, m/s²: to compare with
    /// `rms_weighted_body_accel_mps2`, the simulated one.
    pub rms_weighted_body_accel_mps2: f64,
    /// Simulated over measured weighted rms.
    pub simulated_to_measured: f64,
}

impl crate::render::Report for SimSummary {
    fn to_text(&self) -> String {
        let r = &self.ride;
        let mut out = String::new();
        let cycle = self.cycle.as_deref().unwrap_or("-");
        out.push_str(&format!(
            "road {}  speed {:.1} km/h  cycle {}  damper {}  seed {}\n",
            self.road_class, self.speed_kmh, cycle, self.damper, self.seed
        ));
        out.push_str(&format!(
            "simulated {:.1} s ({:.2} km) in {:.3} s wall: {:.0}x real time\n",
            self.sim_time_s,
            self.distance_m / 1000.0,
            self.wall_time_s,
            self.realtime_factor
        ));
        let rows: [(&str, f64, &str); 9] = [
            ("rms piston speed", r.rms_piston_speed_mps, "m/s"),
            (
                "rms weighted body accel (ISO 2631)",
                r.rms_weighted_body_accel_mps2,
                "m/s²",
            ),
            ("rms road holding", r.rms_road_holding, ""),
            ("max road holding", r.max_road_holding, ""),
            ("mean damper power", r.mean_damper_power_w, "W"),
            ("mean load power (harvested)", r.mean_load_power_w, "W"),
            ("mean coil loss", r.mean_coil_loss_w, "W"),
            ("mean iron loss", r.mean_iron_loss_w, "W"),
            ("harvested energy", r.harvested_energy_j, "J"),
        ];
        for (name, value, unit) in rows {
            out.push_str(&format!("  {name:<36} {value:>10.4} {unit}\n"));
        }
        if let Some(c) = &self.controller {
            out.push_str(&format!(
                "  controller {c} over {}: {} frames sent, {} received, {} E2E errors, bus load {:.1}% (+{:.1}% simulation clock)\n",
                self.bus.as_deref().unwrap_or("-"),
                self.frames_sent,
                self.frames_received,
                self.e2e_errors,
                self.bus_load_pct,
                self.sim_clock_load_pct
            ));
        }
        if let Some(m) = &self.measured_body_accel {
            out.push_str(&format!(
                "  measured {} over {:.1} s: rms weighted body accel {:.4} m/s² (simulated/measured {:.3})\n",
                m.signal, m.compared_s, m.rms_weighted_body_accel_mps2, m.simulated_to_measured
            ));
        }
        if let Some(e) = self.velocity_estimate_rms_error_mps {
            out.push_str(&format!("  velocity estimate rms error {e:.4} m/s\n"));
        }
        for ev in &self.failsafe_events {
            out.push_str(&format!(
                "  fail-safe at {:.3} s: {} (short circuit {:.1} ms after onset)\n",
                ev.t_s, ev.fault, ev.latency_ms
            ));
        }
        if r.max_road_holding > 1.0 {
            out.push_str("  note: |road holding| exceeded 1: the real tyre would leave the road there (the model's tyre is linear)\n");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles() {
        let mut h = LatencyHistogram::new();
        assert!(h.summary().is_none());
        for us in 1..=1000 {
            h.record_us(f64::from(us));
        }
        h.record_us(50_000.0);
        let s = h.summary().expect("samples");
        assert!((s.p50 - 500.5).abs() <= 1.0, "{s:?}");
        assert!((s.p99 - 990.5).abs() <= 2.0, "{s:?}");
        assert_eq!(s.max, 50_000.0);
        let bins = h.nonzero_bins_us();
        assert_eq!(bins.len(), 1001);
        assert_eq!(bins[0], (1.0, 1));
        assert_eq!(bins[1000], (50_000.0, 1));
        assert_eq!(bins.iter().map(|b| b.1).sum::<u64>(), h.count());
    }

    /// A loop that fell behind: lateness of 100–400 ms for most ticks gets its median and p99
    /// to the millisecond, not the maximum; beyond 10 s, the maximum.
    #[test]
    fn histogram_quantiles_of_a_loop_far_behind() {
        let mut h = LatencyHistogram::new();
        for k in 0..1000 {
            h.record_us(100_000.0 + 300.0 * f64::from(k));
        }
        h.record_us(25_000_000.0);
        let s = h.summary().expect("samples");
        // The 501st of 1001 samples is 250.0 ms.
        assert!((s.p50 - 250_000.0).abs() <= 1000.0, "{s:?}");
        assert!((s.p99 - 397_000.0).abs() <= 1500.0, "{s:?}");
        assert_eq!(s.max, 25_000_000.0);
        let mut far = LatencyHistogram::new();
        far.record_us(12_000_000.0);
        far.record_us(13_000_000.0);
        assert_eq!(far.summary().map(|s| s.p50), Some(13_000_000.0));
    }

    /// 1 µs bins beyond 20 ms (to 32.8 ms), the maximum to the ns, and no quantile above it.
    #[test]
    fn histogram_bins_and_maximum() {
        let mut h = LatencyHistogram::new();
        h.record(std::time::Duration::from_nanos(30_000_400));
        h.record_us(30_001.0);
        assert_eq!(h.nonzero_bins_us(), [(30_000.0, 1), (30_001.0, 1)]);
        let s = h.summary().expect("samples");
        assert_eq!((s.p50, s.max), (30_000.5, 30_001.0));
        let mut one = LatencyHistogram::new();
        one.record(std::time::Duration::from_nanos(27_300));
        let s = one.summary().expect("a sample");
        assert_eq!((s.p50, s.p99, s.max), (27.3, 27.3, 27.3));
    }
}
