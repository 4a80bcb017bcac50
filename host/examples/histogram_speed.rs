//! Benchmark: recording a real-time loop's tick lateness into recd's own `LatencyHistogram`
//! against `hdrhistogram`, side by side in one run, and what the end-of-run queries cost
//! (p50/p99/max, and the non-empty bins the summary carries). Issue 11's rule: the library
//! replaces the own histogram unless its record is more than 10% slower.
//!
//!     cargo run --release -p host --example histogram_speed [SAMPLES] [ROUNDS]
//!
//! The samples (default 1,000,000, about 17 minutes of a 1 kHz loop) are drawn once from a
//! fixed seed, before any timing: 89.9% 0–50 µs, 10% 100–1000 µs, 0.1% 5–200 ms (a stalled
//! loop). Each round records all of them into each kind of histogram, in an order that
//! rotates from round to round; medians of ROUNDS (default 31) rounds are reported. The
//! allocator counts every allocation made while recording (none is allowed on the 1 kHz path).
//!
//! The hdrhistogram is set up to answer as the own one does: integer µs from 1 µs to 10 s with
//! 4 significant digits (1 µs bins up to 32.8 ms, never wider than 512 µs below 10 s), its
//! counts allocated once by `new_with_bounds` (auto-resize is off, so `record` never
//! allocates). "hdr wrapped" is what `LatencyHistogram` would do around it: the exact maximum
//! kept (in ns) and samples of 10 s or more counted apart; "hdr raw" is the bare `record`.

use hdrhistogram::Histogram;
use host::summary::LatencyHistogram;
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};
use std::alloc::System;
use std::hint::black_box;
use std::time::{Duration, Instant};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// 10 s in µs: the own histogram's range.
const RANGE_US: u64 = 10_000_000;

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
    let mut rng = Rng(0x5eed_11);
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

/// What `LatencyHistogram` would hold around an hdrhistogram: integer arithmetic throughout
/// (an f64 µs path into `record`, `(d.as_secs_f64() * 1e6) as u64`, measured about twice as
/// slow here: the float-to-u64 conversion).
struct Wrapped {
    hist: Histogram<u64>,
    over: u64,
    max_ns: u64,
}

impl Wrapped {
    fn new() -> Self {
        Self {
            hist: hdr(),
            over: 0,
            max_ns: 0,
        }
    }

    #[inline]
    fn record(&mut self, d: Duration) {
        let ns = d.as_nanos() as u64;
        self.max_ns = self.max_ns.max(ns);
        let us = ns / 1000;
        if us < RANGE_US {
            // In range by construction: cannot fail.
            let _ = self.hist.record(us);
        } else {
            self.over += 1;
        }
    }
}

fn hdr() -> Histogram<u64> {
    Histogram::new_with_bounds(1, RANGE_US, 4).expect("bounds")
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

fn hdr_quantiles(h: &Histogram<u64>) -> (u64, u64, u64) {
    let mut q = h.value_at_quantiles([0.5, 0.99]);
    let p50 = q.next().unwrap_or(0);
    let p99 = q.next().unwrap_or(0);
    (p50, p99, h.max())
}

fn hdr_bins(h: &Histogram<u64>) -> Vec<(f64, u64)> {
    h.iter_recorded()
        .map(|v| {
            (
                h.lowest_equivalent(v.value_iterated_to()) as f64,
                v.count_at_value(),
            )
        })
        .collect()
}

const VARIANTS: [&str; 3] = ["own LatencyHistogram", "hdr wrapped", "hdr raw"];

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
    let (mut own, mut wrapped, mut raw) = (LatencyHistogram::new(), Wrapped::new(), hdr());
    // Round 0 warms the caches and the pages, and is not counted.
    for round in 0..=rounds {
        for k in 0..3 {
            let v = (round + k) % 3;
            let (ns, a) = match v {
                0 => timed(&mut own, &xs, |h, d| h.record(d)),
                1 => timed(&mut wrapped, &xs, |h, d| h.record(d)),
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
            "  {name:<22} {:>6.2} ns  ({lo:.2}..{hi:.2})  allocations while recording: {}",
            med[v], allocs[v]
        );
    }
    // Each round's own ratio, so that a slow stretch of the machine (other builds) slows both
    // sides of a ratio alike.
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
        "  ratio to own: hdr wrapped {:.3} (median of rounds' ratios {:.3}), hdr raw {:.3} ({:.3})",
        med[1] / med[0],
        paired(1),
        med[2] / med[0],
        paired(2)
    );

    // End-of-run queries (once per run, off the 1 kHz path), on the last round's histograms.
    let mut q = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..rounds {
        q[0].push(per_call_us(20, || own.summary()));
        q[1].push(per_call_us(20, || hdr_quantiles(&wrapped.hist)));
        q[2].push(per_call_us(20, || own.nonzero_bins_us()));
        q[3].push(per_call_us(20, || hdr_bins(&wrapped.hist)));
    }
    let q: Vec<f64> = q.into_iter().map(median).collect();
    println!("queries, median µs per call:");
    println!(
        "  p50/p99/max:   own {:>8.1} µs   hdr {:>8.1} µs",
        q[0], q[1]
    );
    println!(
        "  non-empty bins: own {:>8.1} µs   hdr {:>8.1} µs",
        q[2], q[3]
    );

    // The two give the same answers: bins identical below 20 ms, quantiles within a bin.
    let s = own.summary().expect("samples");
    let (p50, p99, max) = hdr_quantiles(&wrapped.hist);
    println!(
        "answers: own p50 {:.1} p99 {:.1} max {:.1} µs; hdr p50 {p50} p99 {p99} max {max} (exact {:.1}) µs",
        s.p50,
        s.p99,
        s.max,
        wrapped.max_ns as f64 / 1e3
    );
    let fine = |b: &[(f64, u64)]| -> Vec<(f64, u64)> {
        b.iter().copied().filter(|b| b.0 < 20_000.0).collect()
    };
    assert_eq!(fine(&own.nonzero_bins_us()), fine(&hdr_bins(&wrapped.hist)));
    assert!((s.p50 - p50 as f64).abs() <= 1.0 && (s.p99 - p99 as f64).abs() <= 1.0);
    assert_eq!(wrapped.over, 0);
    println!("  bins below 20 ms identical; p50 and p99 within 1 µs");
}
