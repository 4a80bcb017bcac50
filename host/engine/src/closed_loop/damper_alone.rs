//! The REC damper on its own as the closed loop's plant: no quarter car, the piston moved by
//! inputs that another program sets between ticks (an FMU's importer: its vehicle model owns the
//! masses and the road). The stage and the firmware around it are the closed loop's, unchanged.
//!
//! **Inputs over a tick.** The importer's inputs are held over its communication step (FMI's
//! zero-order hold). Over each 1 ms tick the piston moves at the held velocity from the held
//! position, `z(t) = z₀ + v·(t − t₀)`, so that the electrical angle the EMF depends on advances
//! with the velocity inside the tick, as on a rig; the tick's sample reports `z₀ + v·dt` and `v`.
//! The body velocity is passed to the host node (HOST_CONTROL, skyhook's one input) as the
//! quarter car's would be.
//!
//! **Bad inputs.** A non-finite input is not integrated: the tick holds the piston where it was,
//! at rest. That the sensors read nonsense is the caller's to say to the firmware: the FMU
//! injects a saturated sensor ([`super::ClosedLoop::inject`]), so the firmware fails safe to
//! short circuit as on a bench whose sensors fail.

use super::LoopPlant;
use models::rig::KinematicRig;
use models::{PhaseLoads, PlantSample, RecParams};

/// The inputs an importer holds over a tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StrokeInput {
    /// Piston (relative) position, m, positive in extension.
    pub piston_position_m: f64,
    /// Piston (relative) velocity, m/s, positive in extension.
    pub piston_velocity_mps: f64,
    /// Vehicle body vertical velocity, m/s (skyhook's input; 0 for a damper in a fixed frame).
    pub body_velocity_mps: f64,
}

impl StrokeInput {
    /// Whether every input is a finite number.
    pub fn is_finite(&self) -> bool {
        self.piston_position_m.is_finite()
            && self.piston_velocity_mps.is_finite()
            && self.body_velocity_mps.is_finite()
    }
}

/// The REC damper moved by [`StrokeInput`]s, for `total_ticks` ticks of `tick_s`.
#[derive(Debug, Clone)]
pub struct DamperAlone {
    rig: KinematicRig,
    input: StrokeInput,
    tick_s: f64,
    tick: u64,
    total_ticks: u64,
    last: PlantSample,
}

impl DamperAlone {
    /// RK4 sub-steps per tick: as the quarter car's REC damper
    /// ([`models::Plant::default_substeps`]).
    pub const SUBSTEPS: u32 = 2;

    /// A damper at rest with no current flowing, ticking `tick_s` for `total_ticks` ticks
    /// (`u64::MAX`: until the importer stops).
    pub fn new(rec: RecParams, tick_s: f64, total_ticks: u64) -> Self {
        Self {
            rig: KinematicRig::new(rec, Self::SUBSTEPS),
            input: StrokeInput::default(),
            tick_s,
            tick: 0,
            total_ticks,
            last: PlantSample::default(),
        }
    }

    /// Sets the inputs held from the next tick on.
    pub fn set_input(&mut self, input: StrokeInput) {
        self.input = input;
        // The host node reads the body velocity from the sample the tick starts from.
        self.last.state.sprung_velocity_mps = input.body_velocity_mps;
    }

    /// The inputs held now.
    pub fn input(&self) -> StrokeInput {
        self.input
    }

    /// Ticks done so far.
    pub fn ticks_done(&self) -> u64 {
        self.tick
    }
}

impl LoopPlant for DamperAlone {
    fn finished(&self) -> bool {
        self.tick >= self.total_ticks
    }

    fn last_sample(&self) -> &PlantSample {
        &self.last
    }

    fn tick(&mut self, loads: &PhaseLoads) -> &PlantSample {
        let t0 = self.tick as f64 * self.tick_s;
        let input = self.input;
        let (z0, v) = if input.is_finite() {
            (input.piston_position_m, input.piston_velocity_mps)
        } else {
            (self.last.piston_position_m, 0.0)
        };
        let s = self
            .rig
            .step(t0, self.tick_s, |t| (z0 + v * (t - t0), v), loads);
        // The rig reports the velocity it integrated with, `v`.
        self.last = s.plant_sample();
        self.last.state.sprung_velocity_mps = input.body_velocity_mps;
        self.last.state.current_a = s.current_a;
        self.tick += 1;
        &self.last
    }

    fn tick_s(&self) -> f64 {
        self.tick_s
    }

    fn time_s(&self) -> f64 {
        self.tick as f64 * self.tick_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::{ClosedLoop, ClosedLoopConfig, Controller};
    use crate::devices::inject::{FaultKind, Injection};

    /// The paper's thermal test stroke, 4.5 mm at 15 Hz, through the whole loop (stage,
    /// frames, firmware) on the damper alone; returns the energy-equivalent damping
    /// `∫F·v dt / ∫v² dt` over the 15 whole periods after the first 3.
    fn sine_damping_ns_per_m(injections: Vec<Injection>) -> f64 {
        let mut cfg =
            ClosedLoopConfig::loopback(models::RoadClass::C, 35.0, 1.2, 1, Controller::Comfort);
        cfg.injections = injections;
        let plant = DamperAlone::new(cfg.params.models.rec, 1e-3, 1200);
        let mut lp = ClosedLoop::with_plant(cfg, plant).expect("loop");
        let (a_m, w) = (4.5e-3, 2.0 * std::f64::consts::PI * 15.0);
        let (mut fv, mut vv) = (0.0, 0.0);
        for k in 0..1200u32 {
            let t = f64::from(k) * 1e-3;
            lp.plant_mut().set_input(StrokeInput {
                piston_position_m: a_m * (w * t).sin(),
                piston_velocity_mps: a_m * w * (w * t).cos(),
                body_velocity_mps: 0.0,
            });
            assert!(lp.tick().expect("tick"));
            let s = lp.plant().last_sample();
            if k >= 200 {
                fv += s.damper_force_n * s.piston_velocity_mps;
                vv += s.piston_velocity_mps * s.piston_velocity_mps;
            }
        }
        assert!(!lp.tick().expect("the end"), "1200 ticks, then finished");
        eprintln!("damping {} N·s/m", fv / vv);
        fv / vv
    }

    /// The short-circuit damping of a sine at `w` rad/s: `c_iron + 1.5·K_e²·R_i/(R_i² + (ωL)²)`
    /// (docs/contract.md §2.6's frequency-domain form) with the default (FE) parameters.
    fn short_circuit_ns_per_m(w: f64) -> f64 {
        let p = models::RecParams::default();
        let x = w * p.inductance_h;
        p.c_iron_ns_per_m + 1.5 * p.k_e_vs_per_m.powi(2) * p.r_i_ohm / (p.r_i_ohm.powi(2) + x * x)
    }

    /// With the firmware silent from the start, the stage shorts the phases after its 5 ms
    /// command timeout: the damping is the short-circuit damping at 15 Hz (about 3780 N·s/m for
    /// the FE damper, 0.92·C1 where the paper's is C1' = 0.853·C1; plans/bench-acceptance.toml).
    #[test]
    fn a_silent_firmware_leaves_the_short_circuit_damping() {
        let silent = Injection {
            kind: FaultKind::FirmwareSilent,
            at_s: 0.0,
        };
        let c = sine_damping_ns_per_m(vec![silent]);
        let want = short_circuit_ns_per_m(2.0 * std::f64::consts::PI * 15.0);
        assert!((c / want - 1.0).abs() < 0.01, "{c} vs {want} N·s/m");
    }

    /// Under the comfort controller the firmware raises R_L above short circuit: the damping
    /// is well below the short circuit's and above the open circuit's (0).
    #[test]
    fn the_firmware_schedules_a_softer_damper_than_short_circuit() {
        let c = sine_damping_ns_per_m(Vec::new());
        let short = short_circuit_ns_per_m(2.0 * std::f64::consts::PI * 15.0);
        assert!(c > 100.0 && c < 0.9 * short, "{c} N·s/m");
    }
}
