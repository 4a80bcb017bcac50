//! Firmware configuration. The damper constants come from the host's calibrated parameters (one
//! source of truth); the limits are the SPEC §4 defaults, each configurable.

use crate::protocol::Corner;

/// Reduced-order REC damper constants the estimator and scheduler need (SPEC §2.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DamperConstants {
    /// Back-EMF constant, per-phase peak, V·s/m.
    pub k_e_vs_per_m: f32,
    /// Coil resistance per phase, Ω.
    pub r_i_ohm: f32,
    /// Back-iron damping, N·s/m.
    pub c_iron_ns_per_m: f32,
    /// Phase inductance, H.
    pub inductance_h: f32,
}

impl DamperConstants {
    /// Short-circuit damping `c_iron + 1.5·K_e²/R_i`, N·s/m.
    pub fn short_circuit_damping_ns_per_m(&self) -> f32 {
        self.c_iron_ns_per_m + 1.5 * self.k_e_vs_per_m * self.k_e_vs_per_m / self.r_i_ohm
    }
}

/// The hydraulic reference force–velocity curve the comfort mode tracks (SPEC §2.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceCurve {
    /// Rebound slope below the blow-off, N·s/m.
    pub c1_ns_per_m: f32,
    /// Blow-off velocity, m/s.
    pub blow_off_mps: f32,
    /// Rebound slope above the blow-off, N·s/m.
    pub c2_ns_per_m: f32,
    /// Compression slope, N·s/m.
    pub c3_ns_per_m: f32,
}

impl ReferenceCurve {
    /// Secant damping `F(v)/v` of the reference curve, N·s/m (`C1` at 0).
    pub fn secant_ns_per_m(&self, velocity_mps: f32) -> f32 {
        if velocity_mps > self.blow_off_mps {
            (self.c1_ns_per_m * self.blow_off_mps
                + self.c2_ns_per_m * (velocity_mps - self.blow_off_mps))
                / velocity_mps
        } else if velocity_mps >= 0.0 {
            self.c1_ns_per_m
        } else {
            self.c3_ns_per_m
        }
    }
}

/// Limits and timeouts (SPEC §4 defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct Limits {
    /// Terminal voltage the scheduler keeps below by lowering R_L, V.
    pub voltage_limit_v: f32,
    /// Terminal voltage above which the overvoltage fault trips, V.
    pub overvoltage_v: f32,
    /// Phase current above which a measurement is implausible, A.
    pub max_current_a: f32,
    /// Estimated piston speed above which a measurement is implausible, m/s.
    pub max_velocity_mps: f32,
    /// Coil temperature fault, °C.
    pub overtemp_c: f32,
    /// Coil temperature warning, °C.
    pub overtemp_warning_c: f32,
    /// Sensor timeout: no valid PHASE_VOLTAGE + PHASE_CURRENT for longer than this, ms.
    pub sensor_timeout_ms: u32,
    /// Host timeout: no valid HOST_CONTROL for longer than this, ms.
    pub host_timeout_ms: u32,
    /// Watchdog: the step loop not run for longer than this, ms.
    pub watchdog_ms: u32,
    /// Fault reset needs this long without any fault condition, ms.
    pub reset_quiet_ms: u32,
    /// E2E error count at which an identifier faults.
    pub e2e_fault_threshold: u8,
    /// Skyhook damping coefficient, N·s/m.
    pub skyhook_ns_per_m: f32,
    /// FW_STATUS period, ms.
    pub status_period_ms: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            voltage_limit_v: 300.0,
            overvoltage_v: 400.0,
            max_current_a: 30.0,
            max_velocity_mps: 5.0,
            overtemp_c: 180.0,
            overtemp_warning_c: 150.0,
            sensor_timeout_ms: 5,
            host_timeout_ms: 100,
            watchdog_ms: 5,
            reset_quiet_ms: 500,
            e2e_fault_threshold: 5,
            skyhook_ns_per_m: 2500.0,
            status_period_ms: 10,
        }
    }
}

/// Everything the firmware core is configured with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Damper constants.
    pub damper: DamperConstants,
    /// Comfort reference curve.
    pub reference: ReferenceCurve,
    /// Limits and timeouts.
    pub limits: Limits,
    /// This firmware's corner.
    pub corner: Corner,
}

impl Config {
    /// A complete configuration with the values of the shipped FE stand-in table's header
    /// (K_e 180.67 V·s/m, R_i 16.667 Ω, c_iron 559.6 N·s/m, L 7.5 mH), SPEC §2.4's reference
    /// curve and the default limits, for corner 0. For tests, benches and examples: a real
    /// firmware is configured from the host's calibration (`recd params`).
    pub fn example() -> Self {
        Self {
            damper: DamperConstants {
                k_e_vs_per_m: 180.67,
                r_i_ohm: 16.667,
                c_iron_ns_per_m: 559.6,
                inductance_h: 7.5e-3,
            },
            reference: ReferenceCurve {
                c1_ns_per_m: 4100.0,
                blow_off_mps: 0.2,
                c2_ns_per_m: 1860.0,
                c3_ns_per_m: 615.0,
            },
            limits: Limits::default(),
            corner: Corner::new(0).unwrap_or_default(),
        }
    }
}
