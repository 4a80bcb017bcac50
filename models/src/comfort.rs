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
}
