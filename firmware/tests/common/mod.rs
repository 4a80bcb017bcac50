//! A bench for the firmware core: a simulated stage and host that produce valid frames.
#![allow(dead_code)]

pub mod honest_host;
pub mod invariants;

use firmware::protocol::*;
use firmware::{Config, Corner, Firmware};

pub fn config() -> Config {
    Config::example()
}

pub struct Bench {
    pub fw: Firmware,
    pub now_us: u64,
    cv: u8,
    ci: u8,
    ch: u8,
    cs: u8,
    corner: Corner,
}

impl Bench {
    pub fn new() -> Self {
        let cfg = config();
        Self {
            fw: Firmware::new(cfg),
            now_us: 0,
            cv: 0,
            ci: 0,
            ch: 0,
            cs: 0,
            corner: cfg.corner,
        }
    }

    /// Open-circuit-like sample of a piston moving at `v` m/s at electrical angle `theta`.
    pub fn sensors(&mut self, v_mps: f32, theta: f32) -> [Frame; 2] {
        let k = 180.67;
        let e = [0, 1, 2]
            .map(|p| k * v_mps * (theta + 2.0 * core::f32::consts::PI * p as f32 / 3.0).sin());
        self.sensors_raw(
            PhaseVoltage::from_volts(e),
            PhaseCurrent::from_amps([0.0; 3]),
        )
    }

    pub fn sensors_raw(&mut self, v: PhaseVoltage, i: PhaseCurrent) -> [Frame; 2] {
        let fv = encode(&Message::PhaseVoltage(v), self.corner, self.cv);
        let fi = encode(&Message::PhaseCurrent(i), self.corner, self.ci);
        self.cv = (self.cv + 1) & 15;
        self.ci = (self.ci + 1) & 15;
        [fv, fi]
    }

    pub fn host(&mut self, mode: WireMode, enable: bool, fault_reset: bool) -> Frame {
        let f = encode(
            &Message::HostControl(HostControl {
                mode,
                blend_weight: 0,
                body_velocity_mmps: 0,
                enable,
                fault_reset,
            }),
            self.corner,
            self.ch,
        );
        self.ch = (self.ch + 1) & 15;
        f
    }

    pub fn stage(&mut self, temp_c: f32) -> Frame {
        let f = encode(
            &Message::StageStatus(StageStatus {
                coil_temp_decidegc: (temp_c * 10.0) as i16,
                dc_link_decivolt: 480,
                hardware_short: false,
            }),
            self.corner,
            self.cs,
        );
        self.cs = (self.cs + 1) & 15;
        f
    }

    /// Steps at the current time with `frames`, then advances 1 ms; returns the LOAD_COMMAND.
    pub fn step(&mut self, frames: &[Frame]) -> LoadCommand {
        let out = self.fw.step(self.now_us, frames);
        self.now_us += 1000;
        load_command(&out)
    }

    /// A nominal tick: sensors at `v`, HOST_CONTROL comfort+enable every 10 ms.
    pub fn nominal(&mut self, v_mps: f32) -> LoadCommand {
        // θ advances at π·v/τ_p (τ_p = 18 mm), as on the real damper.
        let theta = (self.now_us as f32) * 1e-6 * core::f32::consts::PI * v_mps / 0.018;
        let [a, b] = self.sensors(v_mps, theta);
        if self.now_us.is_multiple_of(10_000) {
            let h = self.host(WireMode::Comfort, true, false);
            self.step(&[a, b, h])
        } else {
            self.step(&[a, b])
        }
    }
}

pub fn load_command(out: &[Frame]) -> LoadCommand {
    let f = out
        .iter()
        .find(|f| Kind::from_id(f.id, Corner::default()) == Some(Kind::LoadCommand))
        .expect("every tick sends LOAD_COMMAND");
    match decode(f, Corner::default())
        .expect("own frame decodes")
        .message
    {
        Message::LoadCommand(c) => c,
        other => panic!("not a load command: {other:?}"),
    }
}
