//! Distributions where a trace says little: how a run's time divides between R_L levels per
//! phase, and the histograms of the load power and the piston speed, counted tick by tick in
//! constant memory.
//!
//! A [`Histogram`] has [`BINS`] bins of one width, a power of two (so every edge is exact in
//! floating point); bin `k` holds the values in `[k·w, (k+1)·w)`. When a value falls outside,
//! the width doubles and neighbouring bins merge (bin `k` into `⌊k/2⌋`), as often as needed: the
//! counts stay exact, the range follows the data, the memory never grows. An [`Occupancy`]
//! counts each phase's ticks in fixed R_L classes (short, a 1–2–5 series of ohms, open).

/// Bins of a histogram.
pub const BINS: usize = 80;

/// A streamed histogram of `BINS` equal bins (see the module's text).
#[derive(Debug, Clone)]
pub struct Histogram {
    /// Bin width, a power of two.
    width: f64,
    /// Index of the first bin: `-BINS/2` for a signed quantity (bins around 0), 0 for one that
    /// is never negative.
    first: i64,
    counts: [u64; BINS],
    /// Values taken in (finite ones).
    total: u64,
    /// Values not binned (see [`Histogram::push`]).
    left_out: u64,
}

/// The largest width a histogram doubles to (2^200: beyond any `f32`).
const MAX_WIDTH_LOG2: i32 = 200;

impl Histogram {
    /// A histogram starting with bins `2^width_log2` wide; `signed`: bins on both sides of 0,
    /// else from 0 up.
    pub fn new(width_log2: i32, signed: bool) -> Self {
        Self {
            width: 2f64.powi(width_log2),
            first: if signed { -(BINS as i64) / 2 } else { 0 },
            counts: [0; BINS],
            total: 0,
            left_out: 0,
        }
    }

    /// The bin index of `v` at the current width.
    fn index(&self, v: f64) -> i64 {
        (v / self.width).floor() as i64
    }

    fn fits(&self, k: i64) -> bool {
        k >= self.first && k < self.first + BINS as i64
    }

    /// Merges neighbouring bins: the width doubles.
    fn widen(&mut self) {
        let mut merged = [0u64; BINS];
        for (i, c) in self.counts.iter().enumerate() {
            let k = (self.first + i as i64).div_euclid(2);
            // ⌊k/2⌋ of an index in range is in range (the first index is 0 or −BINS/2).
            if let Some(m) = usize::try_from(k - self.first)
                .ok()
                .and_then(|j| merged.get_mut(j))
            {
                *m += c;
            }
        }
        self.counts = merged;
        self.width *= 2.0;
    }

    /// Takes in one value: binned, or counted as left out (NaN or infinite, negative in a
    /// histogram from 0 up, or beyond the widest bins).
    pub fn push(&mut self, v: f64) {
        if !v.is_finite() || (v < 0.0 && self.first == 0) {
            self.left_out += 1;
            return;
        }
        let mut k = self.index(v);
        while !self.fits(k) && self.width < 2f64.powi(MAX_WIDTH_LOG2) {
            self.widen();
            k = self.index(v);
        }
        match usize::try_from(k - self.first)
            .ok()
            .and_then(|j| self.counts.get_mut(j))
        {
            Some(c) => {
                *c += 1;
                self.total += 1;
            }
            None => self.left_out += 1,
        }
    }

    /// Finite values counted.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Values left out (see [`Histogram::push`]).
    pub fn left_out(&self) -> u64 {
        self.left_out
    }

    /// The bin width.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Each bin as (its lower edge, its share of the values in %), from the lowest non-empty
    /// bin to the highest (every bin between, empty ones too); empty for no values.
    pub fn shares_percent(&self) -> Vec<(f64, f64)> {
        let (Some(lo), Some(hi)) = (
            self.counts.iter().position(|&c| c > 0),
            self.counts.iter().rposition(|&c| c > 0),
        ) else {
            return Vec::new();
        };
        let total = self.total as f64;
        (lo..=hi)
            .map(|i| {
                let edge = (self.first + i as i64) as f64 * self.width;
                (edge, 100.0 * self.counts[i] as f64 / total)
            })
            .collect()
    }
}

/// The R_L classes of an [`Occupancy`], by name: short circuit (0 Ω), then `[lower, upper)` Ω
/// of a 1–2–5 series, then every finite value from 500 Ω, then open (∞).
pub const RL_CLASSES: [&str; 12] = [
    "short",
    "<1",
    "1–2",
    "2–5",
    "5–10",
    "10–20",
    "20–50",
    "50–100",
    "100–200",
    "200–500",
    "≥500",
    "open",
];

/// The upper edges (Ω) of the classes between short and `≥500`.
const RL_UPPER_OHM: [f64; 9] = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0];

/// The class of a load resistance (an index into [`RL_CLASSES`]); `None` for a negative or
/// NaN one.
pub fn rl_class(ohm: f64) -> Option<usize> {
    if ohm == 0.0 {
        return Some(0);
    }
    if ohm.is_nan() || ohm < 0.0 {
        return None;
    }
    if ohm == f64::INFINITY {
        return Some(RL_CLASSES.len() - 1);
    }
    Some(1 + RL_UPPER_OHM.iter().take_while(|&&u| ohm >= u).count())
}

/// Ticks per R_L class, per phase.
#[derive(Debug, Clone, Default)]
pub struct Occupancy {
    counts: [[u64; RL_CLASSES.len()]; 3],
    /// Negative or NaN values per phase, not counted in a class.
    left_out: [u64; 3],
}

impl Occupancy {
    /// Takes in one tick's R_L of phases a, b, c (as logged: ∞ for an open phase).
    pub fn push(&mut self, ohm: [f64; 3]) {
        for (phase, r) in ohm.into_iter().enumerate() {
            match rl_class(r) {
                Some(k) => self.counts[phase][k] += 1,
                None => self.left_out[phase] += 1,
            }
        }
    }

    /// Values left out, all phases.
    pub fn left_out(&self) -> u64 {
        self.left_out.iter().sum()
    }

    /// Each phase's share of its counted ticks in each class, %: `[phase][class]`; all zero
    /// for a phase without ticks.
    pub fn shares_percent(&self) -> [[f64; RL_CLASSES.len()]; 3] {
        self.counts.map(|c| {
            let total: u64 = c.iter().sum();
            c.map(|n| {
                if total == 0 {
                    0.0
                } else {
                    100.0 * n as f64 / total as f64
                }
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values that widen the bins many times are counted where a histogram at the final width
    /// counts them, each exactly once; the shares sum to 100 %.
    #[test]
    fn widening_keeps_every_count_in_its_bin() {
        let mut h = Histogram::new(-10, true);
        let values: Vec<f64> = (0..10_000)
            .map(|k| {
                let x = f64::from(k);
                (x * 0.731).sin() * (1.0 + x / 2000.0)
            })
            .collect();
        for v in &values {
            h.push(*v);
        }
        h.push(f64::NAN);
        assert_eq!((h.total(), h.left_out()), (10_000, 1));
        let w = h.width();
        assert!(w > 0.1 && w < 0.5, "{w}");
        let bins = h.shares_percent();
        for (edge, share) in &bins {
            let n = values
                .iter()
                .filter(|v| **v >= *edge && **v < edge + w)
                .count();
            assert!((share - 100.0 * n as f64 / 1e4).abs() < 1e-9, "{edge}");
        }
        let sum: f64 = bins.iter().map(|b| b.1).sum();
        assert!((sum - 100.0).abs() < 1e-9, "{sum}");
        assert!(bins.len() <= BINS);
    }

    /// A histogram from 0 up leaves negative values out; an empty one has no bins.
    #[test]
    fn a_histogram_from_zero_leaves_negatives_out() {
        let mut h = Histogram::new(-7, false);
        assert!(h.shares_percent().is_empty());
        for v in [0.0, 0.0, 3.0, -1.0, f64::INFINITY, 1e30] {
            h.push(v);
        }
        assert_eq!((h.total(), h.left_out()), (4, 2));
        let bins = h.shares_percent();
        assert_eq!(bins[0], (0.0, 75.0));
        assert_eq!(bins.last().map(|b| b.1), Some(25.0));
    }

    /// R_L classes: the edges belong to the class above; an open phase is its own class.
    #[test]
    fn load_resistances_fall_in_their_classes() {
        let name = |r: f64| rl_class(r).map(|k| RL_CLASSES[k]);
        assert_eq!(name(0.0), Some("short"));
        assert_eq!(name(0.5), Some("<1"));
        assert_eq!(name(1.0), Some("1–2"));
        assert_eq!(name(16.667), Some("10–20"));
        assert_eq!(name(500.0), Some("≥500"));
        assert_eq!(name(1e9), Some("≥500"));
        assert_eq!(name(f64::INFINITY), Some("open"));
        assert_eq!((name(-1.0), name(f64::NAN)), (None, None));
        let mut o = Occupancy::default();
        o.push([0.0, 16.667, f64::INFINITY]);
        o.push([0.0, 3.0, f64::NAN]);
        let s = o.shares_percent();
        assert_eq!(s[0][0], 100.0);
        assert_eq!((s[1][5], s[1][3]), (50.0, 50.0));
        assert_eq!((s[2][11], o.left_out()), (100.0, 1));
    }
}
