//! ISO 2631 comfort weighting as the paper gives it (eq. 10):
//! `H(s) = (80.03·s² + 989·s + 0.02108)/(s³ + 78.92·s² + 2412·s + 5614)`.
//!
//! Realised in controllable canonical form and integrated with RK4 once per tick, the input
//! (body acceleration) linearly interpolated across the tick. The filter's fastest pole pair has
//! `|s| ≈ 50 rad/s`, so `|λ·h| ≈ 0.05` at 1 ms: the gain error at 20 Hz is far below 0.1%.

/// Numerator coefficients `[b0, b1, b2]` of eq. 10.
pub const NUMERATOR: [f64; 3] = [0.02108, 989.0, 80.03];
/// Denominator coefficients `[a0, a1, a2]` of eq. 10 (monic cubic).
pub const DENOMINATOR: [f64; 3] = [5614.0, 2412.0, 78.92];

/// The eq. 10 filter with its state.
#[derive(Debug, Clone, Default)]
pub struct ComfortFilter {
    x: [f64; 3],
    last_input: f64,
}

impl ComfortFilter {
    /// A filter at rest.
    pub fn new() -> Self {
        Self::default()
    }

    #[inline]
    fn derivative(x: &[f64; 3], u: f64) -> [f64; 3] {
        let [a0, a1, a2] = DENOMINATOR;
        [x[1], x[2], u - a0 * x[0] - a1 * x[1] - a2 * x[2]]
    }

    /// The filter in its steady state for a constant input `input` (a measured signal started
    /// on its first value, so its offset, e.g. an accelerometer's 1 g, starts no transient).
    pub fn at_rest_with(input: f64) -> Self {
        Self {
            x: [input / DENOMINATOR[0], 0.0, 0.0],
            last_input: input,
        }
    }

    /// Current output (weighted acceleration), m/s².
    #[inline]
    pub fn output(&self) -> f64 {
        let [b0, b1, b2] = NUMERATOR;
        b0 * self.x[0] + b1 * self.x[1] + b2 * self.x[2]
    }

    /// Advances by `dt_s` with the input moving linearly from the previous input to `input`,
    /// and returns the new output.
    #[inline]
    pub fn step(&mut self, dt_s: f64, input: f64) -> f64 {
        let u0 = self.last_input;
        let u1 = input;
        let um = 0.5 * (u0 + u1);
        let h = dt_s;
        let x = self.x;
        let add = |a: &[f64; 3], k: f64, b: &[f64; 3]| {
            [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]]
        };
        let k1 = Self::derivative(&x, u0);
        let k2 = Self::derivative(&add(&x, 0.5 * h, &k1), um);
        let k3 = Self::derivative(&add(&x, 0.5 * h, &k2), um);
        let k4 = Self::derivative(&add(&x, h, &k3), u1);
        for i in 0..3 {
            self.x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        self.last_input = input;
        self.output()
    }
}

/// The statistics of a measured acceleration series (see [`series_rms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesRms {
    /// rms about the series' mean, m/s².
    pub rms_mps2: f64,
    /// rms of the eq. 10 weighted series, m/s².
    pub weighted_rms_mps2: f64,
    /// The time compared, s: from the first sample to `end_s` or the last sample.
    pub span_s: f64,
}

/// A measured acceleration (time-ordered `(s, m/s²)` samples) as the plant sees a signal:
/// linearly interpolated to steps of `dt_s` from its first sample to `end_s` (or its last
/// sample), and weighted by eq. 10 from rest at its first value; `None` for fewer than two
/// samples or a span shorter than one step.
pub fn series_rms(samples: &[(f64, f64)], dt_s: f64, end_s: f64) -> Option<SeriesRms> {
    let (&(t_first, v_first), &(t_last, _)) = (samples.first()?, samples.last()?);
    let t_end = end_s.min(t_last);
    let steps = ((t_end - t_first) / dt_s).floor();
    if samples.len() < 2 || !steps.is_finite() || steps < 1.0 {
        return None;
    }
    let mut filter = ComfortFilter::at_rest_with(v_first);
    let (mut sum, mut sum_sq, mut sum_w) = (0.0, 0.0, 0.0);
    let mut k = 0;
    let n = steps as u64;
    for i in 1..=n {
        let t = t_first + i as f64 * dt_s;
        while k + 2 < samples.len() && samples[k + 1].0 <= t {
            k += 1;
        }
        let ((ta, va), (tb, vb)) = (samples[k], samples[k + 1]);
        let frac = if tb > ta {
            ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let v = va + frac * (vb - va);
        let w = filter.step(dt_s, v);
        sum += v;
        sum_sq += v * v;
        sum_w += w * w;
    }
    let count = n as f64;
    let mean = sum / count;
    Some(SeriesRms {
        rms_mps2: (sum_sq / count - mean * mean).max(0.0).sqrt(),
        weighted_rms_mps2: (sum_w / count).sqrt(),
        span_s: count * dt_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    /// |H(j·2πf)| evaluated directly from eq. 10's coefficients as printed in the paper.
    fn eq10_gain(f_hz: f64) -> f64 {
        let s = Complex::new(0.0, 2.0 * core::f64::consts::PI * f_hz);
        let num = s * s * 80.03 + s * 989.0 + 0.02108;
        let den = s * s * s + s * s * 78.92 + s * 2412.0 + 5614.0;
        (num / den).norm()
    }

    #[test]
    fn steady_state_gain_matches_eq10() {
        let dt = 1e-3;
        for f in [1.0, 5.0, 20.0] {
            let mut filter = ComfortFilter::new();
            let w = 2.0 * core::f64::consts::PI * f;
            // 20 s settles the slowest pole (≈ −2.6 s⁻¹) to e^-50; then measure 10 s of whole periods.
            let settle = 20_000;
            let measure = 10_000;
            let (mut sum_yy, mut n) = (0.0, 0);
            for k in 1..=(settle + measure) {
                let y = filter.step(dt, (w * k as f64 * dt).sin());
                if k > settle {
                    sum_yy += y * y;
                    n += 1;
                }
            }
            let gain = (2.0 * sum_yy / n as f64).sqrt();
            let expected = eq10_gain(f);
            assert!(
                (gain / expected - 1.0).abs() < 0.005,
                "{f} Hz: gain {gain} vs {expected}"
            );
        }
    }

    /// A 2 Hz sine of 1 m/s² on a 9.81 m/s² offset, sampled at 200 Hz: rms about the mean
    /// 1/√2, weighted rms |H(j·2π·2)|/√2 (eq. 10 evaluated directly), within the settling of
    /// the slowest pole over 60 s and the interpolation between samples (0.1%).
    #[test]
    fn a_measured_sine_has_the_rms_and_weighting_of_eq10() {
        let w = 2.0 * core::f64::consts::PI * 2.0;
        let samples: Vec<(f64, f64)> = (0..=12_000)
            .map(|k| {
                let t = k as f64 / 200.0;
                (t, 9.81 + (w * t).sin())
            })
            .collect();
        let r = series_rms(&samples, 1e-3, 1e9).expect("a series");
        assert!((r.span_s - 60.0).abs() < 1e-6, "{r:?}");
        let half = core::f64::consts::FRAC_1_SQRT_2;
        assert!((r.rms_mps2 / half - 1.0).abs() < 1e-3, "{r:?}");
        let expected = eq10_gain(2.0) * half;
        assert!(
            (r.weighted_rms_mps2 / expected - 1.0).abs() < 1e-3,
            "{r:?} vs {expected}"
        );
        assert_eq!(series_rms(&samples[..1], 1e-3, 1e9), None);
        assert_eq!(series_rms(&samples, 1e-3, 0.0), None);
    }
}
