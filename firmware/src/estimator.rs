//! Piston velocity from the electrical signals alone (SPEC §4).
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
}
