//! The honest host (and stage) that the fail-safe property tests (`tests/prop.rs`) and the fuzz
//! target `fuzz/fuzz_targets/node_sequence.rs` (which includes this file by path) interleave
//! with hostile frames: a tick's frames in the order a host sends them, each with its alive
//! counter, the stage's phase EMFs those of the calibrated damper at a piston speed. It uses
//! nothing but the `firmware` crate.

use firmware::protocol::{
    encode, HostControl, Message, PhaseCurrent, PhaseVoltage, SimClock, WireMode,
};
use firmware::{Corner, Frame};

/// The host's time (ticks sent) and its alive counters, one per message.
#[derive(Debug, Default)]
pub struct HonestHost {
    /// Ticks sent: the next tick's time is `k` ms.
    pub k: u64,
    cv: u8,
    ci: u8,
    ch: u8,
    cc: u8,
}

/// The counter's value now; it moves on by one (mod 16).
fn next(c: &mut u8) -> u8 {
    let v = *c;
    *c = (*c + 1) & 15;
    v
}

impl HonestHost {
    /// Tick `k`'s frames on `corner`: HOST_CONTROL (every 10th tick, and with a fault reset
    /// when `reset`), the stage's PHASE_VOLTAGE and PHASE_CURRENT at `v_mps` when `sample`,
    /// the SIM_CLOCK when `clock`.
    pub fn tick(
        &mut self,
        corner: Corner,
        v_mps: f32,
        reset: bool,
        sample: bool,
        clock: bool,
    ) -> Vec<Frame> {
        let mut out = Vec::new();
        if reset || self.k.is_multiple_of(10) {
            let m = Message::HostControl(HostControl {
                mode: WireMode::Comfort,
                enable: true,
                fault_reset: reset,
                ..HostControl::default()
            });
            out.push(encode(&m, corner, next(&mut self.ch)));
        }
        if sample {
            // Three phases 120° apart at the pole pitch of 18 mm, K_e = 180.67 V·s/m.
            let theta = self.k as f32 * 1e-3 * core::f32::consts::PI * v_mps / 0.018;
            let e = [0, 1, 2].map(|p| {
                180.67 * v_mps * (theta + 2.0 * core::f32::consts::PI * p as f32 / 3.0).sin()
            });
            let v = Message::PhaseVoltage(PhaseVoltage::from_volts(e));
            out.push(encode(&v, corner, next(&mut self.cv)));
            let i = Message::PhaseCurrent(PhaseCurrent::default());
            out.push(encode(&i, corner, next(&mut self.ci)));
        }
        if clock {
            let m = Message::SimClock(SimClock {
                time_us: self.k * 1000,
                end: false,
            });
            out.push(encode(&m, corner, next(&mut self.cc)));
        }
        self.k += 1;
        out
    }
}
