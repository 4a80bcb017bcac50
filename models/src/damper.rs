//! Damper force laws: the paper's hydraulic reference, a passive linear damper, and the
//! reduced-order 3-phase regenerative eddy-current (REC) damper.
//!
//! Sign convention (docs/contract.md §2): piston velocity `v = ż_s − ż_us`, positive in extension
//! (rebound); the damper force `F` returned here is the force that *opposes* `v` (positive when
//! resisting extension). It acts as `−F` on the body and `+F` on the wheel.

use serde::{Deserialize, Serialize};

/// The paper's hydraulic reference damper (Fig. 2), piecewise linear; values of
/// docs/contract.md §2.4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HydraulicParams {
    /// Rebound slope below the blow-off, `C1`, N·s/m. Not printed in the paper: 4100 is the value
    /// for which this quarter car reproduces the paper's rms piston speeds (docs/contract.md §2.4).
    pub c1_ns_per_m: f64,
    /// Blow-off velocity in rebound, m/s.
    pub blow_off_mps: f64,
    /// Rebound slope above the blow-off, `C2`, N·s/m.
    pub c2_ns_per_m: f64,
    /// Compression (bump) slope `C3 = 0.15·C1`, N·s/m.
    pub c3_ns_per_m: f64,
}

impl Default for HydraulicParams {
    fn default() -> Self {
        Self {
            c1_ns_per_m: 4100.0,
            blow_off_mps: 0.2,
            c2_ns_per_m: 1860.0,
            c3_ns_per_m: 615.0,
        }
    }
}

impl HydraulicParams {
    /// Damper force, N, at piston velocity `velocity_mps`.
    #[inline]
    pub fn force_n(&self, velocity_mps: f64) -> f64 {
        if velocity_mps >= 0.0 {
            if velocity_mps <= self.blow_off_mps {
                self.c1_ns_per_m * velocity_mps
            } else {
                self.c1_ns_per_m * self.blow_off_mps
                    + self.c2_ns_per_m * (velocity_mps - self.blow_off_mps)
            }
        } else {
            self.c3_ns_per_m * velocity_mps
        }
    }

    /// Secant damping `F(v)/v`, N·s/m (the comfort controller's target); `C1` at `v = 0`.
    #[inline]
    pub fn secant_damping_ns_per_m(&self, velocity_mps: f64) -> f64 {
        if velocity_mps == 0.0 {
            self.c1_ns_per_m
        } else {
            self.force_n(velocity_mps) / velocity_mps
        }
    }
}

/// Constants of the reduced-order REC damper (docs/contract.md §2.5).
///
/// Per phase `p`: back-EMF `e_p = K_e·v·sin(θ + 2πp/3)`, `θ = π·z/τ_p`; current
/// `L·di_p/dt = e_p − (R_i + R_L,p)·i_p`; force `F = Σ K_e·sin(θ + 2πp/3)·i_p + c_iron·v`.
///
/// Compression damping: the paper's text says `C3' = 6.7·C3`, which would exceed the
/// short-circuit damping `C1'`; we follow its Discussion instead (bump damping is 16% of rebound,
/// i.e. `c_iron = 0.16·C1'`), which is what the shipped FE stand-in table encodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecParams {
    /// Back-EMF constant, per-phase peak, V·s/m.
    pub k_e_vs_per_m: f64,
    /// Internal (coil) resistance per phase, Ω.
    pub r_i_ohm: f64,
    /// Back-iron eddy damping (uncontrollable, present even in open circuit), N·s/m.
    pub c_iron_ns_per_m: f64,
    /// Phase inductance, H.
    pub inductance_h: f64,
    /// Pole pitch `τ_p`, m (assumed 18 mm: the paper's 4.5 mm test amplitude is a quarter pitch).
    pub pole_pitch_m: f64,
}

/// Default inductance when the FE data do not resolve it, H (docs/contract.md §2.5): the phase
/// inductance `L_s − M` of the shipped FE model (`recd fe --mesh medium`, its
/// `inductance.csv`), which the shipped table, one frequency at which `ωL` changes the damping
/// by under 0.1%, does not resolve.
pub const DEFAULT_INDUCTANCE_H: f64 = 8.52e-3;
/// Default pole pitch, m (docs/contract.md §2.5).
pub const DEFAULT_POLE_PITCH_M: f64 = 0.018;

impl RecParams {
    /// Equivalent viscous damping with `L = 0` and the same load on every phase:
    /// `c(R_L) = c_iron + 1.5·K_e²/(R_i + R_L)` (exact: `Σ sin² = 3/2`). `R_L = ∞` is open circuit.
    pub fn equivalent_damping_ns_per_m(&self, load_ohm: f64) -> f64 {
        if load_ohm.is_infinite() {
            return self.c_iron_ns_per_m;
        }
        self.c_iron_ns_per_m + 1.5 * self.k_e_vs_per_m.powi(2) / (self.r_i_ohm + load_ohm)
    }

    /// The load resistance that realises a damping target with `L = 0`:
    /// `R_L = 1.5·K_e²/(c_target − c_iron) − R_i`, clamped to `[0, ∞]` (∞ = open circuit).
    pub fn load_for_damping_ohm(&self, target_ns_per_m: f64) -> f64 {
        let excess = target_ns_per_m - self.c_iron_ns_per_m;
        if excess <= 0.0 {
            return f64::INFINITY;
        }
        (1.5 * self.k_e_vs_per_m.powi(2) / excess - self.r_i_ohm).max(0.0)
    }

    /// Electrical time constant with load `load_ohm`, s.
    pub fn time_constant_s(&self, load_ohm: f64) -> f64 {
        self.inductance_h / (self.r_i_ohm + load_ohm)
    }
}

/// Which damper the plant carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DamperModel {
    /// The hydraulic reference damper.
    Hydraulic(HydraulicParams),
    /// A passive linear damper `F = c·v`.
    Linear {
        /// Damping coefficient, N·s/m.
        damping_ns_per_m: f64,
    },
    /// The 3-phase REC damper, loaded by the power stage's per-phase resistances.
    Rec(RecParams),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hydraulic_breakpoints() {
        let h = HydraulicParams::default();
        assert!((h.force_n(0.2) - 820.0).abs() < 1e-9);
        assert!((h.force_n(0.3) - (820.0 + 186.0)).abs() < 1e-9);
        assert!((h.force_n(-0.1) + 61.5).abs() < 1e-9);
        assert_eq!(h.secant_damping_ns_per_m(0.0), 4100.0);
    }

    #[test]
    fn load_for_damping_inverts_equivalent_damping() {
        let p = RecParams {
            k_e_vs_per_m: 180.67,
            r_i_ohm: 16.667,
            c_iron_ns_per_m: 559.6,
            inductance_h: 0.0,
            pole_pitch_m: 0.018,
        };
        // docs/contract.md §2.5: c(21 Ω) ≈ 1859 N·s/m, short circuit ≈ 3497 N·s/m.
        assert!((p.equivalent_damping_ns_per_m(21.0) - 1859.0).abs() < 2.0);
        assert!((p.equivalent_damping_ns_per_m(0.0) - 3497.0).abs() < 2.0);
        assert!((p.load_for_damping_ohm(1859.2) - 21.0).abs() < 0.05);
        assert_eq!(p.load_for_damping_ohm(100.0), f64::INFINITY);
        assert_eq!(p.load_for_damping_ohm(1e6), 0.0);
    }
}
