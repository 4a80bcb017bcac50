//! The R_L scheduler (docs/contract.md §4.1): a damping target per mode, realised per phase by
//! `R_L = 1.5·K_e²/(c_target − c_iron) − R_i`, clamped to [0, open], then lowered per phase where
//! the terminal voltage would exceed the voltage limit.
//!
//! Blend: with `u = R_i/(R_i + R_L) ∈ [0, 1]`, the load power is `P/P_max = 4u(1 − u)` and the
//! damping `c = c_iron + (c_sc − c_iron)·u`, so `J(u) = w·4u(1−u) − (1−w)·((c − c_t)/c_t)²` is a
//! concave quadratic: its maximum is found in closed form, with no iteration.

use crate::config::Config;
use crate::protocol::LoadResistance;

/// What the scheduler is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Track the hydraulic reference curve.
    Comfort,
    /// Maximum power transfer, `R_L = R_i`.
    Harvest,
    /// Blend of comfort (w = 0) and harvest (w = 1).
    Blend {
        /// Weight 0–1.
        weight: f32,
    },
    /// Skyhook on the body velocity.
    Skyhook {
        /// Body velocity, m/s.
        body_velocity_mps: f32,
    },
}

/// `R_L` for a damping target (L = 0), clamped: `+∞` (open) at or below `c_iron`.
pub fn load_for_damping_ohm(cfg: &Config, target_ns_per_m: f32) -> f32 {
    let d = &cfg.damper;
    let excess = target_ns_per_m - d.c_iron_ns_per_m;
    if excess.is_nan() || excess <= 0.0 {
        return f32::INFINITY;
    }
    let r = 1.5 * d.k_e_vs_per_m * d.k_e_vs_per_m / excess - d.r_i_ohm;
    if r > 0.0 {
        r
    } else {
        0.0
    }
}

/// The blend optimum `u*` for comfort target `c_t` and weight `w`.
fn blend_u(cfg: &Config, c_target: f32, weight: f32) -> f32 {
    let w = weight.clamp(0.0, 1.0);
    let d = &cfg.damper;
    let dc = d.short_circuit_damping_ns_per_m() - d.c_iron_ns_per_m;
    let a = (d.c_iron_ns_per_m - c_target) / c_target;
    let b = dc / c_target;
    let num = 4.0 * w - 2.0 * (1.0 - w) * a * b;
    let den = 8.0 * w + 2.0 * (1.0 - w) * b * b;
    if den > 0.0 {
        (num / den).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// The per-phase loads for `mode` at estimated velocity `velocity_mps` with phase EMFs `emf_v`.
pub fn schedule(
    cfg: &Config,
    mode: Mode,
    velocity_mps: f32,
    emf_v: &[f32; 3],
) -> [LoadResistance; 3] {
    let d = &cfg.damper;
    let comfort_target = || cfg.reference.secant_ns_per_m(velocity_mps);
    let ohm = match mode {
        Mode::Comfort => load_for_damping_ohm(cfg, comfort_target()),
        Mode::Harvest => d.r_i_ohm,
        Mode::Blend { weight } => {
            let u = blend_u(cfg, comfort_target(), weight);
            if u > 0.0 {
                d.r_i_ohm / u - d.r_i_ohm
            } else {
                f32::INFINITY
            }
        }
        Mode::Skyhook { body_velocity_mps } => {
            let force = cfg.limits.skyhook_ns_per_m * body_velocity_mps;
            // A passive device can only resist: where the skyhook force would push, open.
            if force * velocity_mps > 0.0 {
                load_for_damping_ohm(cfg, force / velocity_mps)
            } else {
                f32::INFINITY
            }
        }
    };
    let mut out = [LoadResistance::from_ohm(ohm); 3];
    let v_lim = cfg.limits.voltage_limit_v;
    for (load, e) in out.iter_mut().zip(emf_v) {
        // Terminal voltage R_L·|e|/(R_i + R_L) ≤ V_lim  ⇔  R_L ≤ V_lim·R_i/(|e| − V_lim).
        let e = libm::fabsf(*e);
        if e > v_lim {
            let r_max = v_lim * d.r_i_ohm / (e - v_lim);
            if load.ohm() > r_max {
                *load = LoadResistance::from_ohm(r_max);
                // Rounding up could overshoot the limit by a hundredth of an ohm: round down.
                if load.ohm() > r_max {
                    *load = LoadResistance::from_raw(load.raw().saturating_sub(1));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> Config {
        Config::example()
    }

    fn damping(c: &Config, r: f32) -> f32 {
        c.damper.c_iron_ns_per_m + 1.5 * c.damper.k_e_vs_per_m.powi(2) / (c.damper.r_i_ohm + r)
    }

    #[test]
    fn comfort_realises_the_reference_where_reachable() {
        let c = cfg();
        let quiet = [0.0; 3];
        // Below the blow-off C1 = 4100 exceeds the short-circuit damping: short.
        assert_eq!(
            schedule(&c, Mode::Comfort, 0.1, &quiet),
            [LoadResistance::SHORT; 3]
        );
        // At 0.5 m/s the secant is (820 + 1860·0.3)/0.5 = 2756 N·s/m.
        let r = schedule(&c, Mode::Comfort, 0.5, &quiet)[0].ohm();
        assert!((damping(&c, r) / 2756.0 - 1.0).abs() < 1e-3, "{r}");
        // Compression 615 N·s/m needs 874 Ω, beyond the 655.34 Ω the wire can carry.
        assert_eq!(
            schedule(&c, Mode::Comfort, -0.3, &quiet)[0],
            LoadResistance::MAX_FINITE
        );
    }

    #[test]
    fn harvest_is_matched_load() {
        let r = schedule(&cfg(), Mode::Harvest, 0.3, &[0.0; 3]);
        assert_eq!(r, [LoadResistance::from_ohm(16.667); 3]);
    }

    #[test]
    fn blend_endpoints_and_monotonic_power() {
        let c = cfg();
        for v in [0.05f32, 0.3, 0.8, -0.4] {
            let comfort = schedule(&c, Mode::Comfort, v, &[0.0; 3])[0];
            let w0 = schedule(&c, Mode::Blend { weight: 0.0 }, v, &[0.0; 3])[0];
            assert!(
                (w0.raw() as i32 - comfort.raw() as i32).abs() <= 1,
                "v {v}: {w0:?} vs {comfort:?}"
            );
            let w1 = schedule(&c, Mode::Blend { weight: 1.0 }, v, &[0.0; 3])[0];
            assert_eq!(w1, LoadResistance::from_ohm(16.667));
            // Power fraction 4u(1−u) rises with w.
            let mut last = -1.0;
            for k in 0..=10 {
                let r = schedule(
                    &c,
                    Mode::Blend {
                        weight: k as f32 / 10.0,
                    },
                    v,
                    &[0.0; 3],
                )[0]
                .ohm();
                let u = if r.is_infinite() {
                    0.0
                } else {
                    16.667 / (16.667 + r)
                };
                let p = 4.0 * u * (1.0 - u);
                assert!(
                    p >= last - 1e-4,
                    "v {v} w {}: {p} < {last}",
                    k as f32 / 10.0
                );
                last = p;
            }
        }
    }

    #[test]
    fn voltage_limit_lowers_the_load() {
        let c = cfg();
        // Open-circuit compression at 2.5 m/s: EMF amplitude 450 V.
        let emf = [450.0, -225.0, -225.0];
        let r = schedule(&c, Mode::Comfort, -2.5, &emf);
        let v_term = |r: f32, e: f32| r * e / (16.667 + r);
        assert!(v_term(r[0].ohm(), 450.0) <= 300.0, "{:?}", r[0]);
        assert!(v_term(r[0].ohm(), 450.0) > 299.0);
        assert_eq!(r[1], LoadResistance::MAX_FINITE);
    }

    #[test]
    fn targets_at_or_below_the_iron_damping_are_open_circuit() {
        let c = cfg();
        assert_eq!(load_for_damping_ohm(&c, 300.0), f32::INFINITY);
        assert_eq!(load_for_damping_ohm(&c, 559.6), f32::INFINITY);
        assert_eq!(load_for_damping_ohm(&c, f32::NAN), f32::INFINITY);
        assert_eq!(load_for_damping_ohm(&c, 1e6), 0.0);
    }

    /// Whatever the EMF above the limit, the commanded load keeps the terminal voltage at or
    /// below it (the 0.01 Ω rounding included).
    #[test]
    fn voltage_limit_holds_after_rounding() {
        let c = cfg();
        for k in 0..3000 {
            let e = 300.5 + 0.1 * k as f32;
            let r = schedule(&c, Mode::Harvest, 2.0, &[e, 0.0, 0.0])[0].ohm();
            let v = r * e / (16.667 + r);
            assert!(v <= 300.0 + 1e-3, "EMF {e} V: R_L {r} Ω gives {v} V");
            let r_open = schedule(&c, Mode::Comfort, -3.0, &[e, 0.0, 0.0])[0].ohm();
            assert!(
                r_open * e / (16.667 + r_open) <= 300.0 + 1e-3,
                "EMF {e} V: R_L {r_open} Ω"
            );
        }
    }

    #[test]
    fn skyhook_only_resists() {
        let c = cfg();
        // Body moving up (+) while extending (+): resist with c_sky·ż_s/v = 2500·0.2/0.4 = 1250.
        let r = schedule(
            &c,
            Mode::Skyhook {
                body_velocity_mps: 0.2,
            },
            0.4,
            &[0.0; 3],
        )[0]
        .ohm();
        assert!((damping(&c, r) / 1250.0 - 1.0).abs() < 1e-3);
        // Body moving down while compressing: the same resistance, 2500·(−0.2)/(−0.4).
        let r = schedule(
            &c,
            Mode::Skyhook {
                body_velocity_mps: -0.2,
            },
            -0.4,
            &[0.0; 3],
        )[0]
        .ohm();
        assert!((damping(&c, r) / 1250.0 - 1.0).abs() < 1e-3);
        let r = schedule(
            &c,
            Mode::Skyhook {
                body_velocity_mps: -0.2,
            },
            0.4,
            &[0.0; 3],
        )[0];
        assert_eq!(r, LoadResistance::OPEN);
    }
}
