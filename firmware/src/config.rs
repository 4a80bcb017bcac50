//! Firmware configuration. The damper constants come from the host's calibrated parameters (one
//! source of truth); the limits are the docs/contract.md §4.6 defaults, each configurable.

use crate::protocol::Corner;

/// Reduced-order REC damper constants the estimator and scheduler need (docs/contract.md §2.5).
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

/// The hydraulic reference force–velocity curve the comfort mode tracks (docs/contract.md §2.4).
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

/// Limits and timeouts (docs/contract.md §4.6 defaults).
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
    /// A complete configuration with the values of the FE stand-in table's header
    /// (models/tests/fixtures/rec-damper-stand-in-10hz.csv: K_e 180.67 V·s/m, R_i 16.667 Ω, c_iron
    /// 559.6 N·s/m, L 7.5 mH), docs/contract.md §2.4's
    /// reference curve and the default limits, for corner 0. For tests, benches and examples: a
    /// real firmware is configured from the host's calibration (`recd params`).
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

/// Length of a configuration image ([`Config::to_image`]), bytes.
pub const CONFIG_IMAGE_LEN: usize = 82;

impl Config {
    /// The configuration as a fixed little-endian image: what a board keeps in flash or EEPROM,
    /// and what the host hands the emulated Cortex-M4 (`firmware/cortex-m4`). Fields in
    /// declaration order: the damper constants and the reference curve (f32 each), the limits
    /// (f32, u32 and the one u8 as declared), then the corner (u8).
    pub fn to_image(&self) -> [u8; CONFIG_IMAGE_LEN] {
        let mut w = ImageWriter {
            buf: [0; CONFIG_IMAGE_LEN],
            at: 0,
        };
        let DamperConstants {
            k_e_vs_per_m,
            r_i_ohm,
            c_iron_ns_per_m,
            inductance_h,
        } = self.damper;
        let ReferenceCurve {
            c1_ns_per_m,
            blow_off_mps,
            c2_ns_per_m,
            c3_ns_per_m,
        } = self.reference;
        let Limits {
            voltage_limit_v,
            overvoltage_v,
            max_current_a,
            max_velocity_mps,
            overtemp_c,
            overtemp_warning_c,
            sensor_timeout_ms,
            host_timeout_ms,
            watchdog_ms,
            reset_quiet_ms,
            e2e_fault_threshold,
            skyhook_ns_per_m,
            status_period_ms,
        } = self.limits;
        for x in [
            k_e_vs_per_m,
            r_i_ohm,
            c_iron_ns_per_m,
            inductance_h,
            c1_ns_per_m,
            blow_off_mps,
            c2_ns_per_m,
            c3_ns_per_m,
            voltage_limit_v,
            overvoltage_v,
            max_current_a,
            max_velocity_mps,
            overtemp_c,
            overtemp_warning_c,
        ] {
            w.put(&x.to_le_bytes());
        }
        for x in [
            sensor_timeout_ms,
            host_timeout_ms,
            watchdog_ms,
            reset_quiet_ms,
        ] {
            w.put(&x.to_le_bytes());
        }
        w.put(&[e2e_fault_threshold]);
        w.put(&skyhook_ns_per_m.to_le_bytes());
        w.put(&status_period_ms.to_le_bytes());
        w.put(&[self.corner.raw()]);
        w.buf
    }

    /// Reads an image made by [`Config::to_image`]; `None` if it is not [`CONFIG_IMAGE_LEN`]
    /// bytes long or names no valid corner. The values are taken as they are: the host validated
    /// them when it made the image.
    pub fn from_image(image: &[u8]) -> Option<Self> {
        if image.len() != CONFIG_IMAGE_LEN {
            return None;
        }
        let mut r = ImageReader { buf: image, at: 0 };
        let damper = DamperConstants {
            k_e_vs_per_m: r.f32()?,
            r_i_ohm: r.f32()?,
            c_iron_ns_per_m: r.f32()?,
            inductance_h: r.f32()?,
        };
        let reference = ReferenceCurve {
            c1_ns_per_m: r.f32()?,
            blow_off_mps: r.f32()?,
            c2_ns_per_m: r.f32()?,
            c3_ns_per_m: r.f32()?,
        };
        let limits = Limits {
            voltage_limit_v: r.f32()?,
            overvoltage_v: r.f32()?,
            max_current_a: r.f32()?,
            max_velocity_mps: r.f32()?,
            overtemp_c: r.f32()?,
            overtemp_warning_c: r.f32()?,
            sensor_timeout_ms: r.u32()?,
            host_timeout_ms: r.u32()?,
            watchdog_ms: r.u32()?,
            reset_quiet_ms: r.u32()?,
            e2e_fault_threshold: r.u8()?,
            skyhook_ns_per_m: r.f32()?,
            status_period_ms: r.u32()?,
        };
        let corner = Corner::new(r.u8()?)?;
        Some(Self {
            damper,
            reference,
            limits,
            corner,
        })
    }
}

struct ImageWriter {
    buf: [u8; CONFIG_IMAGE_LEN],
    at: usize,
}

impl ImageWriter {
    fn put(&mut self, bytes: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.at..self.at + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
        self.at += bytes.len();
    }
}

struct ImageReader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl ImageReader<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let bytes = self.buf.get(self.at..self.at + N)?;
        self.at += N;
        bytes.try_into().ok()
    }

    fn f32(&mut self) -> Option<f32> {
        self.take().map(f32::from_le_bytes)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }

    fn u8(&mut self) -> Option<u8> {
        self.take::<1>().map(|[b]| b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_round_trips_and_rejects_bad_input() {
        let mut cfg = Config::example();
        cfg.limits.e2e_fault_threshold = 7;
        cfg.limits.status_period_ms = 20;
        cfg.corner = Corner::new(3).expect("corner");
        cfg.damper.inductance_h = 0.0;
        let image = cfg.to_image();
        assert_eq!(Config::from_image(&image), Some(cfg));
        // The layout is fixed: K_e first, the corner last.
        assert_eq!(image[..4], 180.67f32.to_le_bytes());
        assert_eq!(image[CONFIG_IMAGE_LEN - 1], 3);
        assert_eq!(Config::from_image(&image[..CONFIG_IMAGE_LEN - 1]), None);
        let mut bad_corner = image;
        bad_corner[CONFIG_IMAGE_LEN - 1] = 4;
        assert_eq!(Config::from_image(&bad_corner), None);
    }
}
