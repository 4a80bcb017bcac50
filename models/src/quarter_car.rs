//! The 2-DoF quarter car of paper eq. 6–7 with the parameters of its Table 1.
//!
//! Displacements are measured from the static equilibrium (gravity is balanced by the static
//! spring deflections and does not appear in the dynamics). Tyre damping is neglected, as in the
//! paper. The tyre is a linear spring that can also pull (no lift-off): the road-holding index
//! `η` tells when that assumption fails (`|η| > 1` means the real tyre would leave the road).

use serde::{Deserialize, Serialize};

/// Quarter-car constants (paper Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuarterCarParams {
    /// Sprung (body) mass `m_s`, kg.
    pub sprung_mass_kg: f64,
    /// Unsprung (wheel) mass `m_us`, kg.
    pub unsprung_mass_kg: f64,
    /// Suspension spring stiffness `k_s`, N/m.
    pub spring_stiffness_n_per_m: f64,
    /// Tyre vertical stiffness `k_t`, N/m.
    pub tyre_stiffness_n_per_m: f64,
    /// Gravitational acceleration, m/s² (for the road-holding index).
    pub gravity_mps2: f64,
}

impl Default for QuarterCarParams {
    fn default() -> Self {
        Self {
            sprung_mass_kg: 333.54,
            unsprung_mass_kg: 41.46,
            spring_stiffness_n_per_m: 21_600.0,
            tyre_stiffness_n_per_m: 194_400.0,
            gravity_mps2: 9.81,
        }
    }
}

impl QuarterCarParams {
    /// Static wheel load `(m_s + m_us)·g`, N: the denominator of the road-holding index (eq. 11).
    pub fn static_wheel_load_n(&self) -> f64 {
        (self.sprung_mass_kg + self.unsprung_mass_kg) * self.gravity_mps2
    }

    /// Road-holding index `η = k_t·(z_us − z_r)/((m_s + m_us)·g)` (paper eq. 11).
    pub fn road_holding(&self, unsprung_position_m: f64, road_m: f64) -> f64 {
        self.tyre_stiffness_n_per_m * (unsprung_position_m - road_m) / self.static_wheel_load_n()
    }

    /// Undamped natural frequencies (body, wheel hop), Hz, from the 2×2 eigenproblem.
    pub fn natural_frequencies_hz(&self) -> (f64, f64) {
        let (ms, mu) = (self.sprung_mass_kg, self.unsprung_mass_kg);
        let (ks, kt) = (self.spring_stiffness_n_per_m, self.tyre_stiffness_n_per_m);
        // det(K − ω²M) = 0 with K = [[ks, −ks], [−ks, ks + kt]], M = diag(ms, mu).
        let a = ms * mu;
        let b = -(ks * mu + (ks + kt) * ms);
        let c = ks * kt;
        let disc = (b * b - 4.0 * a * c).sqrt();
        let w1 = ((-b - disc) / (2.0 * a)).sqrt();
        let w2 = ((-b + disc) / (2.0 * a)).sqrt();
        let two_pi = 2.0 * core::f64::consts::PI;
        (w1 / two_pi, w2 / two_pi)
    }

    /// Body transmissibility `|z_s/z_r|` at `f_hz` with linear damping `damping_ns_per_m` (the
    /// paper's Fig. 15): the 2-DoF quarter car's
    /// `H(s) = k_t·(c·s + k_s) / ((m_s s² + c s + k_s)(m_u s² + c s + k_s + k_t) − (c s + k_s)²)`
    /// at `s = jω`.
    pub fn body_transmissibility(&self, damping_ns_per_m: f64, f_hz: f64) -> f64 {
        let w = 2.0 * core::f64::consts::PI * f_hz;
        let c = damping_ns_per_m;
        let (ms, mu) = (self.sprung_mass_kg, self.unsprung_mass_kg);
        let (ks, kt) = (self.spring_stiffness_n_per_m, self.tyre_stiffness_n_per_m);
        // Complex numbers as (re, im).
        let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        let coupling = (ks, c * w);
        let body = (ks - ms * w * w, c * w);
        let wheel = (ks + kt - mu * w * w, c * w);
        let (p, c2) = (mul(body, wheel), mul(coupling, coupling));
        let den = (p.0 - c2.0, p.1 - c2.1);
        let num = (kt * coupling.0, kt * coupling.1);
        num.0.hypot(num.1) / den.0.hypot(den.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_match_spec_derivation() {
        // docs/contract.md §2.1: body ≈ 1.21 Hz, wheel hop ≈ 11.5 Hz.
        let (body, wheel) = QuarterCarParams::default().natural_frequencies_hz();
        assert!((body - 1.21).abs() < 0.01, "{body}");
        assert!((wheel - 11.5).abs() < 0.1, "{wheel}");
    }

    /// Three limits of the transmissibility that need no code to work out: the body follows a
    /// slow road (|H| → 1); undamped, it is unbounded at the body mode; with the damper locked
    /// (c → ∞) the car is one mass `m_s + m_u` on the tyre, `|H| = k_t/|k_t − (m_s + m_u)ω²|`.
    #[test]
    fn transmissibility_limits() {
        let q = QuarterCarParams::default();
        assert!((q.body_transmissibility(1500.0, 1e-4) - 1.0).abs() < 1e-6);
        let (body_hz, _) = q.natural_frequencies_hz();
        assert!(q.body_transmissibility(0.0, body_hz) > 1e6);
        let w = 2.0 * core::f64::consts::PI * 3.0;
        let locked = q.tyre_stiffness_n_per_m
            / (q.tyre_stiffness_n_per_m - (q.sprung_mass_kg + q.unsprung_mass_kg) * w * w).abs();
        let h = q.body_transmissibility(1e12, 3.0);
        assert!((h / locked - 1.0).abs() < 1e-6, "{h} vs {locked}");
    }

    #[test]
    fn road_holding_is_one_at_full_static_load() {
        let qc = QuarterCarParams::default();
        let deflection = qc.static_wheel_load_n() / qc.tyre_stiffness_n_per_m;
        assert!((qc.road_holding(deflection, 0.0) - 1.0).abs() < 1e-12);
    }
}
