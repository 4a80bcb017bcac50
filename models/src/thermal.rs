//! First-order coil thermal model for the power stage's temperature report.
//!
//! `C·dT/dt = P_coil − (T − T_amb)/R_th`, integrated exactly per step with the power held.
//! **Assumed values** (the paper's CFD result is a temperature history, not a network): thermal
//! resistance 1.5 K/W coil to ambient, time constant 600 s, ambient 25 °C. They only set how fast
//! the reported temperature drifts; the over-temperature fault is tested by injection.

use serde::{Deserialize, Serialize};

/// Thermal constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalParams {
    /// Ambient temperature, °C.
    pub ambient_c: f64,
    /// Coil-to-ambient thermal resistance, K/W.
    pub resistance_k_per_w: f64,
    /// Thermal time constant, s.
    pub time_constant_s: f64,
}

impl Default for ThermalParams {
    fn default() -> Self {
        Self {
            ambient_c: 25.0,
            resistance_k_per_w: 1.5,
            time_constant_s: 600.0,
        }
    }
}

/// The coil temperature state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoilThermal {
    params: ThermalParams,
    temperature_c: f64,
}

impl CoilThermal {
    /// At ambient temperature.
    pub fn new(params: ThermalParams) -> Self {
        Self {
            params,
            temperature_c: params.ambient_c,
        }
    }

    /// Current temperature, °C.
    pub fn temperature_c(&self) -> f64 {
        self.temperature_c
    }

    /// Advances by `dt_s` with coil loss `coil_loss_w`; returns the new temperature.
    pub fn step(&mut self, dt_s: f64, coil_loss_w: f64) -> f64 {
        let p = &self.params;
        let steady = p.ambient_c + coil_loss_w * p.resistance_k_per_w;
        let a = (-dt_s / p.time_constant_s).exp();
        self.temperature_c = steady + (self.temperature_c - steady) * a;
        self.temperature_c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_steady_state_with_its_time_constant() {
        let mut c = CoilThermal::new(ThermalParams::default());
        // One time constant: 1 − e⁻¹ of the way to 25 + 20·1.5 = 55 °C.
        for _ in 0..600_000 {
            c.step(1e-3, 20.0);
        }
        let expected = 55.0 - 30.0 * (-1.0f64).exp();
        assert!(
            (c.temperature_c() - expected).abs() < 1e-6,
            "{}",
            c.temperature_c()
        );
    }
}
