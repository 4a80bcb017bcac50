//! Long time series as a person reads them: the minimum and the maximum of each series over
//! each run of ticks that falls on one column of the chart (a min/max envelope), so a spike of
//! one tick in a 600 s run is drawn, switching is not aliased into a pattern it does not have,
//! and memory stays bounded whatever the log's length.
//!
//! Ticks stream in; each bucket covers `stride` ticks and holds, per series, the lowest and the
//! highest value with their times. When 2 × [`MAX_BUCKETS`] buckets are held, neighbours are
//! merged and the stride doubles. At the end the buckets are merged again to at most
//! [`MAX_BUCKETS`], and each gives its two points in time order.

/// Buckets drawn per series (a chart is about this many pixel columns wide): at most twice as
/// many points.
pub const MAX_BUCKETS: usize = 750;

/// The lowest and highest value of one series over a bucket, with their times.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Extremes {
    lo: (f64, f64),
    hi: (f64, f64),
}

impl Extremes {
    fn of(t: f64, v: f64) -> Self {
        Self {
            lo: (t, v),
            hi: (t, v),
        }
    }

    /// Takes in a later value (a NaN is no extreme).
    fn take(&mut self, t: f64, v: f64) {
        if v < self.lo.1 || self.lo.1.is_nan() {
            self.lo = (t, v);
        }
        if v > self.hi.1 || self.hi.1.is_nan() {
            self.hi = (t, v);
        }
    }

    fn merge(&mut self, later: &Self) {
        self.take(later.lo.0, later.lo.1);
        self.take(later.hi.0, later.hi.1);
    }

    /// The bucket's points in time order (one if both extremes are the same sample).
    fn points(&self, out: &mut Vec<(f64, f64)>) {
        let (a, b) = if self.lo.0 <= self.hi.0 {
            (self.lo, self.hi)
        } else {
            (self.hi, self.lo)
        };
        out.push(a);
        if b != a {
            out.push(b);
        }
    }
}

/// The min/max envelope of `N` series sampled together.
#[derive(Debug)]
pub struct Envelope<const N: usize> {
    buckets: Vec<[Extremes; N]>,
    /// Ticks per bucket.
    stride: usize,
    /// Ticks in the last bucket.
    in_last: usize,
    seen: usize,
}

impl<const N: usize> Default for Envelope<N> {
    fn default() -> Self {
        Self {
            buckets: Vec::new(),
            stride: 1,
            in_last: 0,
            seen: 0,
        }
    }
}

/// Merges each run of `k` neighbouring buckets into one.
fn merge_runs<const N: usize>(buckets: &mut Vec<[Extremes; N]>, k: usize) {
    if k <= 1 {
        return;
    }
    let merged = buckets
        .chunks(k)
        .map(|run| {
            let mut m = run[0];
            for b in &run[1..] {
                for (x, y) in m.iter_mut().zip(b) {
                    x.merge(y);
                }
            }
            m
        })
        .collect();
    *buckets = merged;
}

impl<const N: usize> Envelope<N> {
    /// Adds one tick: its time and the series' values.
    pub fn push(&mut self, t: f64, values: [f64; N]) {
        self.seen += 1;
        match self.buckets.last_mut() {
            Some(last) if self.in_last < self.stride => {
                for (x, v) in last.iter_mut().zip(values) {
                    x.take(t, v);
                }
                self.in_last += 1;
                return;
            }
            _ => {}
        }
        if self.buckets.len() == 2 * MAX_BUCKETS {
            merge_runs(&mut self.buckets, 2);
            // Pairs of full buckets: every bucket is full at the new stride.
            self.stride *= 2;
        }
        self.buckets.push(values.map(|v| Extremes::of(t, v)));
        self.in_last = 1;
    }

    /// Ticks taken in.
    pub fn ticks(&self) -> usize {
        self.seen
    }

    /// Each series' envelope (at most 2 × [`MAX_BUCKETS`] points, in time order), and the ticks
    /// per bucket.
    pub fn finish(mut self) -> ([Vec<(f64, f64)>; N], usize) {
        let k = self.buckets.len().div_ceil(MAX_BUCKETS).max(1);
        merge_runs(&mut self.buckets, k);
        let mut out: [Vec<(f64, f64)>; N] =
            std::array::from_fn(|_| Vec::with_capacity(2 * self.buckets.len()));
        for b in &self.buckets {
            for (series, x) in out.iter_mut().zip(b) {
                x.points(series);
            }
        }
        (out, self.stride * k)
    }
}

/// The ticks around a series' largest magnitude at full resolution: the `half` ticks before it,
/// it, and the `half` after (fewer at the log's ends), all series alike; a bounded ring of the
/// last `2 × half + 1` ticks, copied out only when a peak has stood for `half` ticks (so at most
/// once per `half` ticks however the series runs).
#[derive(Debug)]
pub struct PeakWindow<const N: usize> {
    half: usize,
    /// Which series' magnitude picks the peak.
    key: usize,
    ring: std::collections::VecDeque<(f64, [f64; N])>,
    /// The largest magnitude so far, and ticks since it (`None` once its window is copied).
    peak: f64,
    since_peak: Option<usize>,
    window: Vec<(f64, [f64; N])>,
}

impl<const N: usize> PeakWindow<N> {
    /// A window of `half` ticks each side of series `key`'s largest magnitude.
    pub fn new(half: usize, key: usize) -> Self {
        Self {
            half,
            key,
            ring: std::collections::VecDeque::with_capacity(2 * half + 1),
            peak: f64::NEG_INFINITY,
            since_peak: None,
            window: Vec::new(),
        }
    }

    /// Adds one tick.
    pub fn push(&mut self, t: f64, values: [f64; N]) {
        if self.ring.len() == 2 * self.half + 1 {
            self.ring.pop_front();
        }
        self.ring.push_back((t, values));
        let a = values.get(self.key).map_or(f64::NAN, |v| v.abs());
        if a > self.peak {
            self.peak = a;
            self.since_peak = Some(0);
        } else if let Some(n) = self.since_peak.as_mut() {
            *n += 1;
        }
        if self.since_peak == Some(self.half) {
            self.copy_out();
        }
    }

    /// Copies the ring from `half` ticks before the pending peak on.
    fn copy_out(&mut self) {
        if let Some(n) = self.since_peak.take() {
            let from = self.ring.len().saturating_sub(n + 1 + self.half);
            self.window.clear();
            self.window.extend(self.ring.iter().skip(from).copied());
        }
    }

    /// The window (time order), and the peak's magnitude; empty for no ticks.
    pub fn finish(mut self) -> (Vec<(f64, [f64; N])>, f64) {
        self.copy_out();
        (self.window, self.peak)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 600 s at 1 kHz with one tick of 5 at 123.456 s and a switching square wave: the spike and
    /// both levels of the switching are drawn (every 400th tick would miss the spike and draw
    /// the square wave as whatever its phase against 400 gives), within 2 × 750 points.
    #[test]
    fn a_one_tick_spike_and_fast_switching_are_drawn() {
        let mut e = Envelope::<2>::default();
        for k in 0..600_000u32 {
            let t = f64::from(k) * 1e-3;
            let spike = if k == 123_456 { 5.0 } else { (t * 0.1).sin() };
            // 0/8 Ω switching every 3 ticks: a period that every 400th tick aliases.
            let r = if (k / 3) % 2 == 0 { 0.0 } else { 8.0 };
            e.push(t, [spike, r]);
        }
        assert_eq!(e.ticks(), 600_000);
        let ([a, r], step) = e.finish();
        assert!(a.len() <= 2 * MAX_BUCKETS && r.len() <= 2 * MAX_BUCKETS);
        assert!(step * MAX_BUCKETS >= 600_000, "{step}");
        assert!(a.contains(&(123.456, 5.0)), "the spike is drawn");
        assert!(a.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        let (lo, hi) = r
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.1), h.max(p.1)));
        assert_eq!((lo, hi), (0.0, 8.0));
        // Every bucket holds both levels: the band is drawn as a band.
        assert_eq!(r.len(), 2 * (600_000usize.div_ceil(step)), "{}", r.len());
        // The slow sine's envelope follows it: its extremes are the sine's.
        let max = a
            .iter()
            .filter(|p| p.1 < 4.0)
            .map(|p| p.1)
            .fold(f64::MIN, f64::max);
        assert!((max - 1.0).abs() < 1e-6, "{max}");
    }

    /// A short series is drawn point for point.
    #[test]
    fn a_short_series_is_kept_whole() {
        let mut e = Envelope::<1>::default();
        for k in 0..100 {
            e.push(f64::from(k), [f64::from(k * k)]);
        }
        let ([s], step) = e.finish();
        assert_eq!(step, 1);
        assert_eq!(s.len(), 100);
        assert_eq!(s[99], (99.0, 9801.0));
    }

    /// The window holds the ticks within `half` of the largest magnitude, at full resolution,
    /// wherever it falls: in the middle, a larger one after a smaller, in the last ticks.
    #[test]
    fn the_peak_window_is_the_ticks_around_the_largest_magnitude() {
        let run = |peaks: &[(u32, f64)], n: u32| {
            let mut w = PeakWindow::<2>::new(1000, 0);
            for k in 0..n {
                let v = peaks.iter().find(|p| p.0 == k).map_or(0.1, |p| p.1);
                w.push(f64::from(k) * 1e-3, [v, f64::from(k)]);
            }
            w.finish()
        };
        let (w, peak) = run(&[(300_000, -4.0)], 600_000);
        assert_eq!(peak, 4.0);
        assert_eq!(w.len(), 2001);
        assert_eq!((w[0].1[1], w[2000].1[1]), (299_000.0, 301_000.0));
        assert!(
            w.windows(2).all(|p| p[1].1[1] == p[0].1[1] + 1.0),
            "every tick"
        );
        let (w, peak) = run(&[(1000, 2.0), (1500, 3.0), (9000, 2.5)], 20_000);
        assert_eq!((peak, w[0].1[1], w.len()), (3.0, 500.0, 2001));
        let (w, _) = run(&[(19_999, 7.0)], 20_000);
        assert_eq!((w[0].1[1], w.len()), (18_999.0, 1001));
        let (w, _) = run(&[(10, 7.0)], 20_000);
        assert_eq!((w[0].1[1], w.len()), (0.0, 1011));
        assert_eq!(PeakWindow::<1>::new(10, 0).finish().0, Vec::new());
    }
}
