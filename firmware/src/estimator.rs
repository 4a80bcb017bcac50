//! Piston velocity from the electrical signals alone (docs/contract.md §4.1).
//!
//! EMF per phase `e_p = V_p + R_i·i_p + L·di_p/dt` (the derivative by a backward difference
//! between samples). With `e_p = K_e·v·sin(θ + 2πp/3)`, the Clarke transform gives
//! `(β, α) = K_e·v·(cos θ, sin θ)`, so `|v| = sqrt(Σe_p²/(1.5·K_e²))`.
//!
//! The sign: the vector turns at `dθ/dt = π·v/τ_p`, so its direction of rotation is the sign of
//! `v`. The vector itself flips by π when `v` changes sign, so we look at the *doubled* angle,
//! `(x² − y², 2xy) ∝ v²·(cos 2θ, sin 2θ)`, which turns continuously through a reversal; the sign
//! of its cross product with the doubled vector of the previous sample is the sign of `v`. When
//! the rotation is too small to resolve against the ADC quantisation (|2Δθ| below
//! [`MIN_ROTATION_RAD`], or an EMF below [`MIN_EMF_V`]) the previous sign is kept.

use crate::config::DamperConstants;

/// Smallest EMF magnitude at which a rotation is trusted, V.
pub const MIN_EMF_V: f32 = 0.5;
/// Smallest doubled-angle rotation between samples that decides the sign, rad.
pub const MIN_ROTATION_RAD: f32 = 2.0e-3;

/// Velocity estimator state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Estimator {
    prev_current_a: [f32; 3],
    prev_time_us: Option<u64>,
    prev_doubled: (f32, f32),
    sign: f32,
    velocity_mps: f32,
    emf_v: [f32; 3],
}

/// Samples further apart than this are not differentiated (µs).
const MAX_DIFF_GAP_US: u64 = 5_000;

impl Estimator {
    /// No history.
    pub const fn new() -> Self {
        Self {
            prev_current_a: [0.0; 3],
            prev_time_us: None,
            prev_doubled: (0.0, 0.0),
            sign: 1.0,
            velocity_mps: 0.0,
            emf_v: [0.0; 3],
        }
    }

    /// The last estimate, m/s.
    pub const fn velocity_mps(&self) -> f32 {
        self.velocity_mps
    }

    /// The last EMFs, V.
    pub const fn emf_v(&self) -> [f32; 3] {
        self.emf_v
    }

    /// Takes one synchronous voltage/current sample and returns the velocity estimate.
    pub fn update(
        &mut self,
        time_us: u64,
        volts: [f32; 3],
        amps: [f32; 3],
        damper: &DamperConstants,
    ) -> f32 {
        let dt_s = match self.prev_time_us {
            Some(t) if time_us > t && time_us - t <= MAX_DIFF_GAP_US => (time_us - t) as f32 * 1e-6,
            _ => 0.0,
        };
        let mut e = [0.0f32; 3];
        for p in 0..3 {
            let l_di = if dt_s > 0.0 {
                damper.inductance_h * (amps[p] - self.prev_current_a[p]) / dt_s
            } else {
                0.0
            };
            e[p] = volts[p] + damper.r_i_ohm * amps[p] + l_di;
        }
        self.prev_current_a = amps;
        self.prev_time_us = Some(time_us);
        self.emf_v = e;

        let sum_sq = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
        let k2 = 1.5 * damper.k_e_vs_per_m * damper.k_e_vs_per_m;
        let magnitude = if k2 > 0.0 {
            libm::sqrtf(sum_sq / k2)
        } else {
            0.0
        };

        // Clarke transform: (x, y) = (β, α) = K_e·v·(cos θ, sin θ).
        let alpha = (2.0 / 3.0) * (e[0] - 0.5 * (e[1] + e[2]));
        let beta = (e[1] - e[2]) * (1.0 / 1.732_050_8);
        let (x, y) = (beta, alpha);
        let doubled = (x * x - y * y, 2.0 * x * y);
        let norm_now = x * x + y * y;
        let (px, py) = self.prev_doubled;
        let norm_prev = libm::sqrtf(px * px + py * py);
        let cross = px * doubled.1 - py * doubled.0;
        let min_sq = MIN_EMF_V * MIN_EMF_V;
        if norm_now > min_sq
            && norm_prev > min_sq
            && libm::fabsf(cross) > MIN_ROTATION_RAD * norm_now * norm_prev
        {
            self.sign = if cross > 0.0 { 1.0 } else { -1.0 };
        }
        self.prev_doubled = doubled;
        self.velocity_mps = self.sign * magnitude;
        self.velocity_mps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const D: DamperConstants = DamperConstants {
        k_e_vs_per_m: 180.0,
        r_i_ohm: 16.0,
        c_iron_ns_per_m: 500.0,
        inductance_h: 0.0,
    };

    /// Open circuit (i = 0, V = e) with a sinusoidal piston motion: the estimate follows v(t).
    #[test]
    fn tracks_a_sinusoid_through_reversals() {
        let mut est = Estimator::new();
        let (amp_m, f_hz, pitch_m) = (0.01f32, 2.0f32, 0.018f32);
        let w = 2.0 * core::f32::consts::PI * f_hz;
        let mut worst = 0.0f32;
        for k in 0..2000u64 {
            let t = k as f32 * 1e-3;
            let z = amp_m * libm::sinf(w * t);
            let v = amp_m * w * libm::cosf(w * t);
            let theta = core::f32::consts::PI * z / pitch_m;
            let e = [0, 1, 2].map(|p| {
                D.k_e_vs_per_m
                    * v
                    * libm::sinf(theta + 2.0 * core::f32::consts::PI * p as f32 / 3.0)
            });
            let est_v = est.update(k * 1000, e, [0.0; 3], &D);
            // Away from the reversals the sign must be right and the magnitude exact.
            if libm::fabsf(v) > 0.02 && k > 2 {
                worst = worst.max(libm::fabsf(est_v - v) / libm::fabsf(v));
            }
        }
        assert!(worst < 1e-3, "worst relative error {worst}");
    }

    const L: DamperConstants = DamperConstants {
        k_e_vs_per_m: 180.0,
        r_i_ohm: 16.0,
        c_iron_ns_per_m: 500.0,
        inductance_h: 7.5e-3,
    };

    fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
        (0..3).all(|p| libm::fabsf(a[p] - b[p]) <= tol)
    }

    /// With currents that ramp linearly the backward difference is exact, so the EMF is
    /// `V + R_i·i + L·di/dt` to rounding: each of the three terms is checked.
    #[test]
    fn emf_adds_the_resistive_and_inductive_drops() {
        let mut est = Estimator::new();
        let slope_a_per_s = [200.0f32, -100.0, -100.0];
        let volts = [50.0f32, -20.0, -30.0];
        let amps = |t_s: f32| [0, 1, 2].map(|p| 1.0 + slope_a_per_s[p] * t_s);
        // First sample: no history, so no inductive drop.
        est.update(10_000, volts, amps(0.0), &L);
        let first = [0, 1, 2].map(|p| volts[p] + 16.0 * amps(0.0)[p]);
        assert!(close(est.emf_v(), first, 1e-4), "{:?}", est.emf_v());
        // 1 ms later: L·di/dt = 7.5e-3 · slope.
        est.update(11_000, volts, amps(1e-3), &L);
        let want = [0, 1, 2].map(|p| volts[p] + 16.0 * amps(1e-3)[p] + 7.5e-3 * slope_a_per_s[p]);
        assert!(
            close(est.emf_v(), want, 1e-3),
            "{:?} vs {want:?}",
            est.emf_v()
        );
        // 2 ms later: the difference is divided by the real gap.
        est.update(13_000, volts, amps(3e-3), &L);
        let want = [0, 1, 2].map(|p| volts[p] + 16.0 * amps(3e-3)[p] + 7.5e-3 * slope_a_per_s[p]);
        assert!(
            close(est.emf_v(), want, 1e-3),
            "{:?} vs {want:?}",
            est.emf_v()
        );
    }

    /// Samples 5 ms apart are still differentiated; further apart, or not later, they are not
    /// (a gap in the data is no current step).
    #[test]
    fn gaps_and_repeated_times_are_not_differentiated() {
        let volts = [10.0f32, 0.0, -10.0];
        let step = [[0.0f32; 3], [2.0, -1.0, -1.0]];
        let resistive = [0, 1, 2].map(|p| volts[p] + 16.0 * step[1][p]);
        for (gap_us, differentiated) in [(5_000u64, true), (5_001, false), (0, false)] {
            let mut est = Estimator::new();
            est.update(100_000, volts, step[0], &L);
            est.update(100_000 + gap_us, volts, step[1], &L);
            let want = if differentiated {
                let dt_s = gap_us as f32 * 1e-6;
                [0, 1, 2].map(|p| resistive[p] + 7.5e-3 * step[1][p] / dt_s)
            } else {
                resistive
            };
            assert!(
                close(est.emf_v(), want, 1e-3),
                "gap {gap_us}: {:?}",
                est.emf_v()
            );
        }
        // Time going back: no derivative either.
        let mut est = Estimator::new();
        est.update(100_000, volts, step[0], &L);
        est.update(99_000, volts, step[1], &L);
        assert!(close(est.emf_v(), resistive, 1e-3));
    }

    /// Open-circuit EMFs of piston speed `v` at electrical angle `theta`.
    fn emf(v: f32, theta: f32) -> [f32; 3] {
        [0, 1, 2].map(|p| {
            D.k_e_vs_per_m * v * libm::sinf(theta + 2.0 * core::f32::consts::PI * p as f32 / 3.0)
        })
    }

    /// Drives the estimator with `n` samples of speed `v`, the first at angle `theta0`, each next
    /// turned by `step_rad`; returns the last estimate.
    fn drive(est: &mut Estimator, t0_us: u64, n: u64, v: f32, theta0: f32, step_rad: f32) -> f32 {
        let mut out = 0.0;
        for k in 0..n {
            let theta = theta0 + step_rad * k as f32;
            out = est.update(t0_us + 1000 * k, emf(v, theta), [0.0; 3], &D);
        }
        out
    }

    /// An estimator that has seen compression at 0.3 m/s (negative rotation) up to angle `theta`.
    fn compressing_until(theta: f32) -> Estimator {
        let mut est = Estimator::new();
        let out = drive(&mut est, 0, 10, -0.3, theta + 9.0 * 0.05, -0.05);
        assert!(out < 0.0, "{out}");
        est
    }

    /// Angles all round the electrical period (the Clarke transform must give a vector that
    /// turns evenly: any distortion slows it somewhere).
    fn angles() -> impl Iterator<Item = f32> {
        (0..126).map(|k| k as f32 * 0.05)
    }

    /// A reversal whose doubled-angle step is 1.5 times `MIN_ROTATION_RAD` flips the sign at the
    /// first sample, at every angle, for a large EMF and for one just above `MIN_EMF_V`; an EMF
    /// below `MIN_EMF_V` keeps it.
    #[test]
    fn a_resolved_rotation_flips_the_sign_at_every_angle() {
        let step = 1.5 * MIN_ROTATION_RAD / 2.0;
        for emf_peak_v in [54.0f32, 0.8] {
            let v = emf_peak_v / D.k_e_vs_per_m;
            for theta in angles() {
                let mut est = compressing_until(theta);
                let out = drive(&mut est, 10_000, 1, v, theta + step, step);
                assert!(out > 0.0, "|e| {emf_peak_v} V at {theta} rad: {out}");
                assert!((out - v).abs() < 1e-3 * v + 1e-6, "{out} vs {v}");
            }
        }
        for theta in angles() {
            let v = 0.4 / D.k_e_vs_per_m;
            let mut est = compressing_until(theta);
            let out = drive(&mut est, 10_000, 5, v, theta + 0.05, 0.05);
            assert!(out < 0.0, "|e| 0.4 V at {theta} rad: {out}");
        }
    }

    /// A doubled-angle step of 0.7 times `MIN_ROTATION_RAD` keeps the sign, at every angle.
    #[test]
    fn an_unresolved_rotation_keeps_the_sign_at_every_angle() {
        let step = 0.7 * MIN_ROTATION_RAD / 2.0;
        let v = 0.3;
        for theta in angles() {
            let mut est = compressing_until(theta);
            let out = drive(&mut est, 10_000, 5, v, theta + step, step);
            assert!(out < 0.0, "at {theta} rad: {out}");
            assert!((out + v).abs() < 1e-3, "{out}");
        }
    }

    /// A damper with no back-EMF constant gives speed 0, not a NaN or an infinity.
    #[test]
    fn zero_back_emf_constant_gives_zero_speed() {
        let d = DamperConstants {
            k_e_vs_per_m: 0.0,
            ..D
        };
        let mut est = Estimator::new();
        est.update(0, [1.0, 2.0, -3.0], [0.0; 3], &d);
        assert_eq!(est.update(1000, [1.0, 2.0, -3.0], [0.0; 3], &d), 0.0);
        assert_eq!(est.velocity_mps(), 0.0);
    }
}
