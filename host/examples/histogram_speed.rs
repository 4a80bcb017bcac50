//! Benchmark: recording a real-time loop's tick lateness into `LatencyHistogram` (on
//! `hdrhistogram`) against a plain fixed-bin array histogram, side by side in one run, and what
//! the end-of-run queries cost (p50/p99/max, and the non-empty bins the summary carries).
//! Issue 11's rule: the library is used unless its record is more than 10% slower than the
//! fixed-bin one.
//!
//!     cargo run --release -p host --example histogram_speed [SAMPLES] [ROUNDS]
//!
//! The samples (default 1,000,000, about 17 minutes of a 1 kHz loop) are drawn once from a
//! fixed seed, before any timing: 89.9% 0–50 µs, 10% 100–1000 µs, 0.1% 5–200 ms (a stalled
//! loop). Each round records all of them into each histogram, in an order that rotates from
//! round to round; medians of ROUNDS (default 31) rounds are reported, and the median of each
//! round's ratio. The allocator counts every allocation made while recording (none is allowed
//! on the 1 kHz path).
//!
//! "fixed bins" is an array of 1 µs bins to 20 ms and 1 ms bins to 10 s, an f64 exact maximum,
//! recorded from `Duration::as_secs_f64`. "LatencyHistogram" is recd's: hdrhistogram with 4
//! significant digits over 1 µs–10 s, preallocated, plus the exact maximum and a count beyond
//! 10 s. "hdr raw" is the bare `Histogram::saturating_record` of integer µs.

use hdrhistogram::Histogram;
use recd_engine::summary::{LatencyHistogram, Lateness};
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};
use std::alloc::System;
use std::hint::black_box;
use std::time::{Duration, Instant};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// splitmix64: a fixed, seeded sequence without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi) ns.
    fn ns(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo)
    }
}

fn samples(n: usize) -> Vec<Duration> {
    let mut rng = Rng(0x005e_ed11);
    (0..n)
        .map(|_| {
            let ns = match rng.next() % 1000 {
                0 => rng.ns(5_000_000, 200_000_000),
                1..=100 => rng.ns(100_000, 1_000_000),
                _ => rng.ns(0, 50_000),
            };
            Duration::from_nanos(ns)
        })
        .collect()
}

/// The fixed-bin histogram: 1 µs bins to 20 ms, 1 ms bins to 10 s, one beyond.
struct FixedBins {
    bins: Vec<u64>,
    count: u64,
    max_us: f64,
}

impl FixedBins {
    const BINS: usize = 20_000;
    const COARSE_BINS: usize = 9_980;
    const COARSE_US: usize = 1000;

    fn new() -> Self {
        Self {
            bins: vec![0; Self::BINS + Self::COARSE_BINS + 1],
            count: 0,
            max_us: 0.0,
        }
    }

    #[inline]
    fn record(&mut self, d: Duration) {
        let us = (d.as_secs_f64() * 1e6).max(0.0);
        let fine = us as usize;
        let bin = if fine < Self::BINS {
            fine
        } else {
            (Self::BINS + (fine - Self::BINS) / Self::COARSE_US).min(self.bins.len() - 1)
        };
        self.bins[bin] += 1;
        self.count += 1;
        if us > self.max_us {
            self.max_us = us;
        }
    }

    fn start(i: usize) -> usize {
        if i < Self::BINS {
            i
        } else {
            Self::BINS + (i - Self::BINS) * Self::COARSE_US
        }
    }

    fn quantile(&self, q: f64) -> f64 {
        let target = ((self.count as f64) * q).ceil().max(1.0) as u64;
        let mut seen = 0;
        let last = self.bins.len() - 1;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= target {
                return if i == last {
                    self.max_us
                } else if i < Self::BINS {
                    i as f64 + 0.5
                } else {
                    (Self::start(i) as f64 + 0.5 * Self::COARSE_US as f64).min(self.max_us)
                };
            }
        }
        self.max_us
    }

    fn summary(&self) -> Lateness {
        Lateness {
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: self.max_us,
        }
    }

    fn nonzero_bins_us(&self) -> Vec<(f64, u64)> {
        self.bins
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(i, n)| (Self::start(i) as f64, *n))
            .collect()
    }
}

fn hdr() -> Histogram<u64> {
    Histogram::new_with_bounds(1, LatencyHistogram::RANGE_US, 4).expect("bounds")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// ns per sample of `record` over all samples, and the allocations it made.
fn timed<H>(h: &mut H, xs: &[Duration], record: impl Fn(&mut H, Duration)) -> (f64, u64) {
    let region = Region::new(GLOBAL);
    let t = Instant::now();
    for &d in xs {
        record(black_box(&mut *h), black_box(d));
    }
    let ns = t.elapsed().as_nanos() as f64 / xs.len() as f64;
    let stats = region.change();
    (ns, (stats.allocations + stats.reallocations) as u64)
}

/// µs per call of `f`, over `reps` calls.
fn per_call_us<T>(reps: u32, mut f: impl FnMut() -> T) -> f64 {
    let t = Instant::now();
    for _ in 0..reps {
        black_box(f());
    }
    t.elapsed().as_secs_f64() * 1e6 / f64::from(reps)
}

const VARIANTS: [&str; 3] = ["fixed bins", "LatencyHistogram (hdr)", "hdr raw record"];

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(1_000_000, |a| a.parse().expect("SAMPLES"));
    let rounds: usize = args.next().map_or(31, |a| a.parse().expect("ROUNDS"));
    let xs = samples(n);
    let mut record_ns = [Vec::new(), Vec::new(), Vec::new()];
    let mut allocs = [0u64; 3];
    // Each histogram is allocated once and recorded into round after round (as on the loop):
    // a fresh allocation per round would time its first-touch page faults too.
    let (mut fixed, mut ours, mut raw) = (FixedBins::new(), LatencyHistogram::new(), hdr());
    // Round 0 warms the caches and the pages, and is not counted.
    for round in 0..=rounds {
        for k in 0..3 {
            let v = (round + k) % 3;
            let (ns, a) = match v {
                0 => timed(&mut fixed, &xs, |h, d| h.record(d)),
                1 => timed(&mut ours, &xs, |h, d| h.record(d)),
                _ => timed(&mut raw, &xs, |h, d| {
                    h.saturating_record(d.as_micros() as u64);
                }),
            };
            if round > 0 {
                record_ns[v].push(ns);
                allocs[v] += a;
            }
        }
    }
    let med: Vec<f64> = record_ns.iter().map(|v| median(v.clone())).collect();
    println!("{n} samples, {rounds} rounds interleaved; median ns per record (min..max):");
    for (v, name) in VARIANTS.iter().enumerate() {
        let lo = record_ns[v].iter().copied().fold(f64::INFINITY, f64::min);
        let hi = record_ns[v].iter().copied().fold(0.0, f64::max);
        println!(
            "  {name:<24} {:>6.2} ns  ({lo:.2}..{hi:.2})  allocations while recording: {}",
            med[v], allocs[v]
        );
    }
    // Each round's own ratio too: a slow stretch of the machine (other builds) slows both sides
    // of it alike.
    let paired = |v: usize| {
        median(
            record_ns[v]
                .iter()
                .zip(&record_ns[0])
                .map(|(x, o)| x / o)
                .collect(),
        )
    };
    println!(
        "  ratio to fixed bins: LatencyHistogram {:.3} (median of rounds' ratios {:.3}), hdr raw {:.3} ({:.3})",
        med[1] / med[0],
        paired(1),
        med[2] / med[0],
        paired(2)
    );

    // End-of-run queries (once per run, off the 1 kHz path).
    let mut q = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..rounds {
        q[0].push(per_call_us(20, || fixed.summary()));
        q[1].push(per_call_us(20, || ours.summary()));
        q[2].push(per_call_us(20, || fixed.nonzero_bins_us()));
        q[3].push(per_call_us(20, || ours.nonzero_bins_us()));
    }
    let q: Vec<f64> = q.into_iter().map(median).collect();
    println!("queries, median µs per call (fixed bins, LatencyHistogram):");
    println!("  p50/p99/max     {:>8.1} µs  {:>8.1} µs", q[0], q[1]);
    println!("  non-empty bins  {:>8.1} µs  {:>8.1} µs", q[2], q[3]);

    // The same answers: the bins below 20 ms (1 µs wide in both) alike but for samples on a µs
    // edge, which the f64 µs of the fixed bins puts one bin low (493,000 ns as 492.99… µs), and
    // so the quantiles.
    let (a, b) = (fixed.summary(), ours.summary().expect("samples"));
    println!(
        "answers: fixed bins p50 {:.1} p99 {:.1} max {:.1} µs; LatencyHistogram p50 {:.1} p99 {:.1} max {:.1} µs",
        a.p50, a.p99, a.max, b.p50, b.p99, b.max
    );
    let edge = xs
        .iter()
        .filter(|d| (d.as_secs_f64() * 1e6) as u128 != d.as_micros())
        .count() as u64
        * (rounds as u64 + 1);
    let fine = |h: &[(f64, u64)]| -> std::collections::BTreeMap<u64, u64> {
        h.iter()
            .filter(|b| b.0 < 20_000.0)
            .map(|&(s, n)| (s as u64, n))
            .collect()
    };
    let (fa, fb) = (
        fine(&fixed.nonzero_bins_us()),
        fine(&ours.nonzero_bins_us()),
    );
    let keys: std::collections::BTreeSet<u64> = fa.keys().chain(fb.keys()).copied().collect();
    let moved: u64 = keys
        .iter()
        .map(|k| fa.get(k).unwrap_or(&0).abs_diff(*fb.get(k).unwrap_or(&0)))
        .sum();
    assert!(
        moved <= 2 * edge,
        "{moved} samples in other bins, {edge} on an edge"
    );
    assert_eq!((a.p50, a.p99), (b.p50, b.p99));
    assert!((a.max - b.max).abs() < 1e-6, "{a:?} {b:?}");
    println!(
        "  bins below 20 ms alike but for {} samples recorded on a µs edge; p50 and p99 identical",
        edge
    );
}
