//! A 160-tick cycle of valid inbound frames (sensor counters wrap every 16 ticks, HOST_CONTROL
//! every 10 ticks wraps every 160), so a loop over it runs the Active path forever.
#![allow(dead_code)]

use firmware::protocol::*;
use firmware::{Config, Corner, DamperConstants, Limits, ReferenceCurve};

pub const CYCLE: usize = 160;

pub fn config() -> Config {
    Config {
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
        corner: Corner::default(),
    }
}

/// Frames of tick k of the cycle (2 or 3).
pub fn cycle() -> Vec<Vec<Frame>> {
    let c = Corner::default();
    (0..CYCLE)
        .map(|k| {
            let t = k as f32 * 1e-3;
            // A 4 Hz, 12 mm piston motion on a 1-ohm load: rebound and compression both.
            let z = 0.012 * (2.0 * std::f32::consts::PI * 4.0 * t).sin();
            let v = 0.012
                * 2.0
                * std::f32::consts::PI
                * 4.0
                * (2.0 * std::f32::consts::PI * 4.0 * t).cos();
            let theta = std::f32::consts::PI * z / 0.018;
            let e: [f32; 3] = [0, 1, 2]
                .map(|p| 180.67 * v * (theta + 2.0 * std::f32::consts::PI * p as f32 / 3.0).sin());
            let i = e.map(|e| e / 17.667);
            let mut frames = vec![
                encode(
                    &Message::PhaseVoltage(PhaseVoltage::from_volts(i.map(|i| i * 1.0))),
                    c,
                    (k % 16) as u8,
                ),
                encode(
                    &Message::PhaseCurrent(PhaseCurrent::from_amps(i)),
                    c,
                    (k % 16) as u8,
                ),
            ];
            if k % 10 == 0 {
                let h = HostControl {
                    mode: WireMode::Comfort,
                    blend_weight: 0,
                    body_velocity_mmps: 0,
                    enable: true,
                    fault_reset: false,
                };
                frames.push(encode(&Message::HostControl(h), c, ((k / 10) % 16) as u8));
            }
            frames
        })
        .collect()
}
