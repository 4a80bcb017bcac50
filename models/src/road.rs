//! ISO 8608 road profiles (paper eq. 8–9).
//!
//! The paper filters unit white noise with `H(s) = 2π·sqrt(G_r·v_c)/(s + 2π·f0)`, `f0 = v_c/λ0`,
//! `λ0 = 100 m`. Read as docs/contract.md §2.2 fixes it, the one-sided temporal PSD of the
//! elevation is `G(f) = n0²·Gd(n0)·v_c/(f² + f0²)`, ISO 8608's `Gd(n0)·(n/n0)⁻²` above `f0`.
//!
//! **Choice made here:** that temporal process at constant speed is exactly the *spatial*
//! Ornstein–Uhlenbeck process `dz/dx = −(2π/λ0)·z + noise` sampled at `x = v_c·t`. We therefore
//! generate the road as a function of travelled distance, with the exact discretisation
//! `z ← φ·z + σ·sqrt(1 − φ²)·N(0,1)`, `φ = exp(−2π·Δx/λ0)`, `σ² = π·n0²·Gd·λ0/2`. This is exact for any
//! step (no integration error), correct for variable speed (a drive cycle simply advances the
//! distance by `v(t)·Δt`; at standstill the road does not change), and its variance does not depend
//! on speed, as the paper's filter implies.

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// ISO 8608 road class, A (very good) to H (very poor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RoadClass {
    /// Gd(n0) = 16e-6 m³.
    A,
    /// Gd(n0) = 64e-6 m³.
    B,
    /// Gd(n0) = 256e-6 m³.
    C,
    /// Gd(n0) = 1024e-6 m³.
    D,
    /// Gd(n0) = 4096e-6 m³.
    E,
    /// Gd(n0) = 16384e-6 m³.
    F,
    /// Gd(n0) = 65536e-6 m³.
    G,
    /// Gd(n0) = 262144e-6 m³.
    H,
}

impl RoadClass {
    /// All classes, A to H.
    pub const ALL: [RoadClass; 8] = [
        RoadClass::A,
        RoadClass::B,
        RoadClass::C,
        RoadClass::D,
        RoadClass::E,
        RoadClass::F,
        RoadClass::G,
        RoadClass::H,
    ];

    /// Geometric-mean displacement PSD at `n0 = 0.1 cycle/m`, in m³ (ISO 8608 Table).
    pub fn gd_m3(self) -> f64 {
        let index = self as i32;
        16e-6 * 4f64.powi(index)
    }

    /// Parses "A".."H" (case-insensitive).
    pub fn parse(text: &str) -> Option<Self> {
        let t = text.trim();
        if t.len() != 1 {
            return None;
        }
        let c = t.as_bytes()[0].to_ascii_uppercase();
        Self::ALL.get(c.wrapping_sub(b'A') as usize).copied()
    }

    /// The class letter.
    pub fn letter(self) -> char {
        (b'A' + self as u8) as char
    }
}

impl core::fmt::Display for RoadClass {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}", self.letter())
    }
}

/// Constants of the road model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadParams {
    /// Reference spatial frequency of ISO 8608, cycle/m.
    pub n0_cycles_per_m: f64,
    /// Cut-off wavelength of eq. 9, m (the paper: 100 m).
    pub lambda0_m: f64,
}

impl Default for RoadParams {
    fn default() -> Self {
        Self {
            n0_cycles_per_m: 0.1,
            lambda0_m: 100.0,
        }
    }
}

impl RoadParams {
    /// Stationary standard deviation of the elevation, m: `sqrt(π·n0²·Gd·λ0/2)`.
    pub fn sigma_m(&self, class: RoadClass) -> f64 {
        (core::f64::consts::PI * self.n0_cycles_per_m.powi(2) * class.gd_m3() * self.lambda0_m
            / 2.0)
            .sqrt()
    }

    /// Mean power the suspension dissipates at constant speed, W: `π²·k_t·n0²·Gd·v_c`
    /// (the white road-velocity limit, exact for `f0` well below the body mode).
    pub fn mean_dissipated_power_w(
        &self,
        class: RoadClass,
        speed_mps: f64,
        tyre_stiffness_n_per_m: f64,
    ) -> f64 {
        core::f64::consts::PI.powi(2)
            * tyre_stiffness_n_per_m
            * self.n0_cycles_per_m.powi(2)
            * class.gd_m3()
            * speed_mps
    }
}

/// Seeded, deterministic road elevation generator (distance-domain OU process).
#[derive(Debug, Clone)]
pub struct RoadGenerator {
    params: RoadParams,
    rng: Rng,
    elevation_m: f64,
    distance_m: f64,
}

impl RoadGenerator {
    /// A road starting at elevation 0 (the car's static equilibrium) at distance 0.
    pub fn new(params: RoadParams, seed: u64) -> Self {
        Self {
            params,
            rng: Rng::new(seed),
            elevation_m: 0.0,
            distance_m: 0.0,
        }
    }

    /// Current elevation, m.
    pub fn elevation_m(&self) -> f64 {
        self.elevation_m
    }

    /// Distance travelled so far, m.
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }

    /// Advances the road by `distance_m` (≥ 0) on a road of `class` and returns the new elevation.
    /// A zero (or negative, treated as zero) distance leaves the road unchanged and draws nothing.
    pub fn advance(&mut self, distance_m: f64, class: RoadClass) -> f64 {
        if distance_m > 0.0 {
            let phi = (-2.0 * core::f64::consts::PI * distance_m / self.params.lambda0_m).exp();
            let sigma = self.params.sigma_m(class);
            let noise = self.rng.normal();
            self.elevation_m = phi * self.elevation_m + sigma * (1.0 - phi * phi).sqrt() * noise;
            self.distance_m += distance_m;
        }
        self.elevation_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_table_matches_iso_8608() {
        let expected = [
            16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0,
        ];
        for (class, gd) in RoadClass::ALL.iter().zip(expected) {
            assert!((class.gd_m3() - gd * 1e-6).abs() < 1e-15);
        }
        assert_eq!(RoadClass::parse("c"), Some(RoadClass::C));
        assert_eq!(RoadClass::parse("I"), None);
        assert_eq!(RoadClass::parse(""), None);
    }

    #[test]
    fn sigma_matches_spec_values() {
        let p = RoadParams::default();
        // docs/contract.md §2.2: 10.03 mm (B), 20.05 mm (C).
        assert!((p.sigma_m(RoadClass::B) * 1e3 - 10.03).abs() < 0.01);
        assert!((p.sigma_m(RoadClass::C) * 1e3 - 20.05).abs() < 0.01);
    }

    /// σ(z_r) of a long generated road against `sqrt(π·n0²·Gd·λ0/2)`, classes B and C.
    #[test]
    fn generated_sigma_within_3_percent() {
        let params = RoadParams::default();
        let dt_s = 1e-3;
        for (class, speed_kmh, seed) in [(RoadClass::B, 100.0, 11), (RoadClass::C, 60.0, 12)] {
            let mut road = RoadGenerator::new(params, seed);
            let step_m = speed_kmh / 3.6 * dt_s;
            // 200 km of road: 2000 correlation lengths of λ0/2π.
            let n = (200_000.0 / step_m) as usize;
            let mut sum2 = 0.0;
            for _ in 0..n {
                let z = road.advance(step_m, class);
                sum2 += z * z;
            }
            let sigma = (sum2 / n as f64).sqrt();
            let expected = (core::f64::consts::PI * 0.01 * class.gd_m3() * 100.0 / 2.0).sqrt();
            let rel = (sigma - expected).abs() / expected;
            assert!(
                rel < 0.03,
                "class {class}: sigma {sigma} vs {expected} ({rel})"
            );
        }
    }

    /// The one-sided temporal PSD at a frequency well above f0 follows `n0²·Gd·v/f²`: checked
    /// through the variance of increments, `E[(z(t+τ) − z(t))²] ≈ 2π²·n0²·Gd·v·τ` for τ ≪ 1/f0.
    #[test]
    fn increments_follow_the_iso_slope() {
        let params = RoadParams::default();
        let class = RoadClass::C;
        let speed_mps = 20.0;
        let dt_s = 1e-3;
        let mut road = RoadGenerator::new(params, 3);
        let mut prev = road.elevation_m();
        let mut sum2 = 0.0;
        let n = 2_000_000;
        for _ in 0..n {
            let z = road.advance(speed_mps * dt_s, class);
            sum2 += (z - prev).powi(2);
            prev = z;
        }
        let measured = sum2 / n as f64;
        let expected =
            2.0 * core::f64::consts::PI.powi(2) * 0.01 * class.gd_m3() * speed_mps * dt_s;
        assert!(
            (measured / expected - 1.0).abs() < 0.01,
            "{measured} vs {expected}"
        );
    }

    #[test]
    fn seeds_reproduce_bit_for_bit_and_differ() {
        let run = |seed| {
            let mut road = RoadGenerator::new(RoadParams::default(), seed);
            (0..1000)
                .map(|i| road.advance(0.01 * (i % 7) as f64, RoadClass::C).to_bits())
                .collect::<Vec<u64>>()
        };
        assert_eq!(run(42), run(42));
        assert_ne!(run(42), run(43));
    }

    #[test]
    fn standstill_keeps_the_road() {
        let mut road = RoadGenerator::new(RoadParams::default(), 1);
        let z = road.advance(1.0, RoadClass::C);
        assert_eq!(road.advance(0.0, RoadClass::C), z);
        assert_eq!(road.distance_m(), 1.0);
    }
}
