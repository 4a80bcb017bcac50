//! All tunable constants in one TOML document (`recd params` prints the defaults; `--params`
//! reads a file with any subset of them). The REC constants default to the calibration of the
//! shipped FE table, so nothing is typed twice.

use crate::calibrate::shipped_rec_params;
use crate::damper::{HydraulicParams, RecParams};
use crate::quarter_car::QuarterCarParams;
use crate::road::RoadParams;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;
use thiserror::Error;

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Control tick (plant step and frame period), s.
    pub tick_s: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self { tick_s: 1e-3 }
    }
}

/// Every parameter of the models.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Quarter car (Table 1).
    pub quarter_car: QuarterCarParams,
    /// Road model.
    pub road: RoadParams,
    /// Hydraulic reference damper.
    pub hydraulic: HydraulicParams,
    /// REC damper.
    pub rec: RecParams,
    /// Simulation.
    pub sim: SimParams,
}

impl Default for RecParams {
    /// The calibration of the shipped FE table (computed once per process).
    fn default() -> Self {
        static SHIPPED: OnceLock<RecParams> = OnceLock::new();
        *SHIPPED.get_or_init(shipped_rec_params)
    }
}

/// A parameter file that cannot be used.
#[derive(Debug, Error)]
pub enum ParamsError {
    /// Not valid TOML, or unknown keys / wrong types.
    #[error("{0}")]
    Syntax(String),
    /// A value out of its physical range.
    #[error("`{key}` = {value}: {why}")]
    OutOfRange {
        /// Dotted key.
        key: &'static str,
        /// The value.
        value: f64,
        /// The constraint.
        why: &'static str,
    },
}

impl Params {
    /// Parses and validates a TOML parameter document; absent keys keep their defaults.
    pub fn from_toml(text: &str) -> Result<Self, ParamsError> {
        let p: Params = toml::from_str(text).map_err(|e| ParamsError::Syntax(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// The TOML form (what `recd params` prints).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every value against its physical range.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive: [(&'static str, f64); 13] = [
            (
                "quarter_car.sprung_mass_kg",
                self.quarter_car.sprung_mass_kg,
            ),
            (
                "quarter_car.unsprung_mass_kg",
                self.quarter_car.unsprung_mass_kg,
            ),
            (
                "quarter_car.spring_stiffness_n_per_m",
                self.quarter_car.spring_stiffness_n_per_m,
            ),
            (
                "quarter_car.tyre_stiffness_n_per_m",
                self.quarter_car.tyre_stiffness_n_per_m,
            ),
            ("quarter_car.gravity_mps2", self.quarter_car.gravity_mps2),
            ("road.n0_cycles_per_m", self.road.n0_cycles_per_m),
            ("road.lambda0_m", self.road.lambda0_m),
            ("hydraulic.blow_off_mps", self.hydraulic.blow_off_mps),
            ("rec.k_e_vs_per_m", self.rec.k_e_vs_per_m),
            ("rec.r_i_ohm", self.rec.r_i_ohm),
            ("rec.pole_pitch_m", self.rec.pole_pitch_m),
            ("sim.tick_s", self.sim.tick_s),
            ("hydraulic.c1_ns_per_m", self.hydraulic.c1_ns_per_m),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::OutOfRange {
                    key,
                    value,
                    why: "must be a positive number",
                });
            }
        }
        let non_negative: [(&'static str, f64); 4] = [
            ("hydraulic.c2_ns_per_m", self.hydraulic.c2_ns_per_m),
            ("hydraulic.c3_ns_per_m", self.hydraulic.c3_ns_per_m),
            ("rec.c_iron_ns_per_m", self.rec.c_iron_ns_per_m),
            ("rec.inductance_h", self.rec.inductance_h),
        ];
        for (key, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError::OutOfRange {
                    key,
                    value,
                    why: "must be a number ≥ 0",
                });
            }
        }
        if self.sim.tick_s > 0.01 {
            return Err(ParamsError::OutOfRange {
                key: "sim.tick_s",
                value: self.sim.tick_s,
                why: "must be at most 0.01 s (the integrator's step is justified for 1 ms)",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let p = Params::default();
        let back = Params::from_toml(&p.to_toml()).expect("round trip");
        assert_eq!(p, back);
    }

    #[test]
    fn partial_files_keep_defaults_and_bad_values_are_named() {
        let p = Params::from_toml("[rec]\nr_i_ohm = 10.0\n").expect("partial");
        assert_eq!(p.rec.r_i_ohm, 10.0);
        assert_eq!(p.rec.k_e_vs_per_m, Params::default().rec.k_e_vs_per_m);
        let e = Params::from_toml("[quarter_car]\nsprung_mass_kg = -1.0\n").expect_err("negative");
        assert!(e.to_string().contains("quarter_car.sprung_mass_kg"), "{e}");
        let e = Params::from_toml("[rec]\nke = 1.0\n").expect_err("unknown key");
        assert!(e.to_string().contains("ke"), "{e}");
    }

    #[test]
    fn default_rec_is_the_spec_calibration() {
        let r = RecParams::default();
        // docs/contract.md §2.5: the shipped FE table's calibration. R_i = 16.667 Ω (paper) to
        // the winding's whole turns, τ_p = 18 mm, L from the FE.
        assert!((r.r_i_ohm / 16.667 - 1.0).abs() < 0.01);
        assert_eq!(r.inductance_h, crate::damper::DEFAULT_INDUCTANCE_H);
        assert_eq!(r.pole_pitch_m, 0.018);
        // Short circuit near C1' = 0.853·C1 ≈ 3497 N·s/m (paper), the iron a fifth of it.
        let short = r.equivalent_damping_ns_per_m(0.0);
        assert!((short / (0.853 * 4100.0) - 1.0).abs() < 0.1, "{short}");
        assert!((0.1..0.3).contains(&(r.c_iron_ns_per_m / short)));
    }
}
