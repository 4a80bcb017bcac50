//! The plant: quarter car + damper (+ the REC damper's three phase currents), advanced by a
//! fixed-step integrator with no allocation.
//!
//! # Integrator and step
//! Classic RK4 with `substeps` equal sub-steps per tick; the road elevation is interpolated
//! linearly across the tick. The mechanical modes are slow (wheel hop 11.5 Hz; the largest
//! mechanical eigenvalue magnitude is about `c/m_us ≈ 100 s⁻¹` with `c = 4100 N·s/m`), so one
//! 1 ms step keeps `|λ·h| ≈ 0.1`, deep inside RK4's stability region (2.78) with a local error
//! near 1e-7: the hydraulic and linear dampers use **one sub-step per 1 ms tick**.
//!
//! The stiffest state is a REC phase current, `λ = −(R_i + R_L)/L`: −2200 s⁻¹ in short circuit
//! (τ = 0.45 ms) and faster as `R_L` grows. A phase current is integrated as a state only while
//! `|λ·h| ≤ 2` with **h = 0.5 ms (2 sub-steps)**, i.e. `R_i + R_L ≤ 2L/h = 30 Ω` with the
//! defaults: inside RK4's stability bound (2.78), and accurate because the current follows a
//! slowly varying EMF (the local error scales with the solution's smoothness, not with λ; the
//! transient part still decays, by RK4's 0.33 per step at λh = −1.1 against the exact 0.33).
//! Faster phases are quasi-static, `i = e/(R_i + R_L)` (singular perturbation): their lag is
//! under 0.25 ms, which changes the damping at 10 Hz by less than `(ω·τ)² < 0.03%`. An open phase
//! carries no current. When no phase is dynamic the force is an algebraic function of the
//! mechanical state and **one 1 ms step** suffices, as for the passive dampers. A test compares
//! this scheme with a 16-sub-step reference.
//! This keeps the step cost fixed and bounded whatever load the power stage applies.

use crate::damper::{DamperModel, RecParams};
use crate::quarter_car::QuarterCarParams;

/// Number of REC phases.
pub const PHASES: usize = 3;

const SQRT3_2: f64 = 0.866_025_403_784_438_6;

/// Per-phase load resistances applied by the power stage. `f64::INFINITY` is open circuit,
/// 0 is short circuit. Negative or NaN values are treated as short circuit (the safe state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseLoads {
    /// Load resistance per phase a, b, c, Ω.
    pub resistance_ohm: [f64; PHASES],
}

impl PhaseLoads {
    /// All phases shorted (maximum damping, the fail-safe state).
    pub const SHORT: Self = Self {
        resistance_ohm: [0.0; PHASES],
    };
    /// All phases open (only the back-iron damping remains).
    pub const OPEN: Self = Self {
        resistance_ohm: [f64::INFINITY; PHASES],
    };

    /// The same resistance on every phase.
    pub const fn uniform(resistance_ohm: f64) -> Self {
        Self {
            resistance_ohm: [resistance_ohm; PHASES],
        }
    }
}

/// The integrated state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantState {
    /// Body displacement from static equilibrium, m.
    pub sprung_position_m: f64,
    /// Body velocity, m/s.
    pub sprung_velocity_mps: f64,
    /// Wheel displacement from static equilibrium, m.
    pub unsprung_position_m: f64,
    /// Wheel velocity, m/s.
    pub unsprung_velocity_mps: f64,
    /// REC phase currents, A (positive in the direction the EMF drives them).
    pub current_a: [f64; PHASES],
}

/// Everything observable at one instant (the end of a step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantSample {
    /// Road elevation under the tyre, m.
    pub road_m: f64,
    /// The state.
    pub state: PlantState,
    /// Piston (relative) displacement `z_s − z_us`, m.
    pub piston_position_m: f64,
    /// Piston velocity `ż_s − ż_us`, m/s, positive in extension.
    pub piston_velocity_mps: f64,
    /// Body acceleration, m/s².
    pub body_accel_mps2: f64,
    /// Damper force opposing the piston velocity, N.
    pub damper_force_n: f64,
    /// Road-holding index η (eq. 11).
    pub road_holding: f64,
    /// Back-EMF per phase, V.
    pub emf_v: [f64; PHASES],
    /// Terminal voltage across the load per phase, V (equals the EMF in open circuit).
    pub terminal_voltage_v: [f64; PHASES],
    /// Phase current, A.
    pub current_a: [f64; PHASES],
    /// Power into the load resistors (harvested), W.
    pub load_power_w: f64,
    /// Power lost in the coil resistance, W.
    pub coil_loss_w: f64,
    /// Power lost in the back iron, W.
    pub iron_loss_w: f64,
    /// Mechanical power absorbed by the damper `F·v`, W.
    pub damper_power_w: f64,
}

/// How one phase's current is computed during a step (see the module docs).
#[derive(Debug, Clone, Copy)]
pub(crate) enum PhaseMode {
    Open,
    QuasiStatic {
        conductance_s: f64,
    },
    Dynamic {
        resistance_ohm: f64,
        inv_inductance: f64,
    },
}

/// An electrical angle with its sine and cosine.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Angle {
    pub theta: f64,
    pub sin: f64,
    pub cos: f64,
}

/// Per-phase evaluation of the REC electrical model at one instant.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RecEval {
    pub angle: Angle,
    pub emf_v: [f64; PHASES],
    pub current_a: [f64; PHASES],
    pub di_dt: [f64; PHASES],
    pub force_n: f64,
}

impl RecParams {
    /// Current modes for a step of `h_s` with `loads` (NaN/negative → short circuit).
    pub(crate) fn phase_modes(&self, loads: &PhaseLoads, h_s: f64) -> [PhaseMode; PHASES] {
        let mut modes = [PhaseMode::Open; PHASES];
        for (mode, &load) in modes.iter_mut().zip(loads.resistance_ohm.iter()) {
            // `max` maps NaN to 0: an undefined load is a short circuit, the safe state.
            let total = self.r_i_ohm + load.max(0.0);
            *mode = if !total.is_finite() {
                PhaseMode::Open
            } else if self.inductance_h > 0.0 && 2.0 * self.inductance_h >= total * h_s {
                PhaseMode::Dynamic {
                    resistance_ohm: total,
                    inv_inductance: 1.0 / self.inductance_h,
                }
            } else if total > 0.0 {
                PhaseMode::QuasiStatic {
                    conductance_s: 1.0 / total,
                }
            } else {
                PhaseMode::Open
            };
        }
        modes
    }

    /// EMF shape factors `sin(θ + 2πp/3)`, `θ = π·z/τ_p`, and the angle they were taken at.
    ///
    /// With a nearby `reference` angle (|Δθ| < 0.3 rad; a sub-step moves θ by under 0.1 rad at
    /// 2 m/s) the sine and cosine come from the angle-addition formulas and a Taylor series of
    /// Δθ (truncation below 1e-13), so an RK4 sub-step needs one `sin_cos` instead of four.
    #[inline]
    pub(crate) fn shape(&self, piston_m: f64, reference: Option<&Angle>) -> ([f64; PHASES], Angle) {
        let theta = core::f64::consts::PI * piston_m / self.pole_pitch_m;
        let (s, c) = match reference {
            Some(r) if (theta - r.theta).abs() < 0.3 => {
                let d = theta - r.theta;
                let d2 = d * d;
                let sd = d
                    * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))));
                let cd = 1.0
                    - d2 / 2.0
                        * (1.0
                            - d2 / 12.0
                                * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0))));
                (r.sin * cd + r.cos * sd, r.cos * cd - r.sin * sd)
            }
            _ => theta.sin_cos(),
        };
        (
            [s, -0.5 * s + SQRT3_2 * c, -0.5 * s - SQRT3_2 * c],
            Angle {
                theta,
                sin: s,
                cos: c,
            },
        )
    }

    /// EMFs, currents, current derivatives and force at piston position/velocity, with the
    /// dynamic phases' currents taken from `state_current_a`.
    #[inline]
    pub(crate) fn evaluate(
        &self,
        piston_m: f64,
        velocity_mps: f64,
        state_current_a: &[f64; PHASES],
        modes: &[PhaseMode; PHASES],
        reference: Option<&Angle>,
    ) -> RecEval {
        let (shape, angle) = self.shape(piston_m, reference);
        let mut out = RecEval {
            angle,
            force_n: self.c_iron_ns_per_m * velocity_mps,
            ..RecEval::default()
        };
        for p in 0..PHASES {
            let k = self.k_e_vs_per_m * shape[p];
            let emf = k * velocity_mps;
            let current = match modes[p] {
                PhaseMode::Open => 0.0,
                PhaseMode::QuasiStatic { conductance_s } => emf * conductance_s,
                PhaseMode::Dynamic {
                    resistance_ohm,
                    inv_inductance,
                } => {
                    let i = state_current_a[p];
                    out.di_dt[p] = (emf - resistance_ohm * i) * inv_inductance;
                    i
                }
            };
            out.emf_v[p] = emf;
            out.current_a[p] = current;
            out.force_n += k * current;
        }
        out
    }

    /// Terminal voltages and power split for an evaluation with `loads`.
    /// Returns (terminal voltages, load power, coil loss, iron loss).
    pub(crate) fn powers(
        &self,
        eval: &RecEval,
        velocity_mps: f64,
        loads: &PhaseLoads,
    ) -> ([f64; PHASES], f64, f64, f64) {
        let mut terminal = [0.0; PHASES];
        let (mut load_w, mut coil_w) = (0.0, 0.0);
        for p in 0..PHASES {
            let load = loads.resistance_ohm[p].max(0.0);
            let i = eval.current_a[p];
            // An open phase carries no current and its terminals show the EMF.
            if load.is_finite() {
                terminal[p] = load * i;
                load_w += load * i * i;
            } else {
                terminal[p] = eval.emf_v[p];
            }
            coil_w += self.r_i_ohm * i * i;
        }
        (
            terminal,
            load_w,
            coil_w,
            self.c_iron_ns_per_m * velocity_mps * velocity_mps,
        )
    }
}

type Vector = [f64; 7];

/// Quarter car + damper.
#[derive(Debug, Clone)]
pub struct Plant {
    qc: QuarterCarParams,
    damper: DamperModel,
    state: PlantState,
    substeps: u32,
    last_substep_s: f64,
    inv_sprung_mass: f64,
    inv_unsprung_mass: f64,
}

impl Plant {
    /// A plant at rest at static equilibrium. `substeps` per tick: see the module docs
    /// ([`Plant::default_substeps`]). Zero is taken as one.
    pub fn new(qc: QuarterCarParams, damper: DamperModel, substeps: u32) -> Self {
        Self {
            qc,
            damper,
            state: PlantState::default(),
            substeps: substeps.max(1),
            last_substep_s: 1e-3 / f64::from(substeps.max(1)),
            inv_sprung_mass: 1.0 / qc.sprung_mass_kg,
            inv_unsprung_mass: 1.0 / qc.unsprung_mass_kg,
        }
    }

    /// The sub-step count the module docs justify for a damper model.
    pub fn default_substeps(damper: &DamperModel) -> u32 {
        match damper {
            DamperModel::Rec(_) => 2,
            _ => 1,
        }
    }

    /// The current state.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// The damper model.
    pub fn damper(&self) -> &DamperModel {
        &self.damper
    }

    /// The quarter-car constants.
    pub fn quarter_car(&self) -> &QuarterCarParams {
        &self.qc
    }

    /// Replaces the state (tests, replays).
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
    }

    /// Derivative of the state vector and the damper force.
    #[inline]
    fn derivative(
        &self,
        x: &Vector,
        road_m: f64,
        modes: &[PhaseMode; PHASES],
        reference: &mut Option<Angle>,
    ) -> (Vector, f64) {
        let v = x[1] - x[3];
        let mut dx = [0.0; 7];
        let force = match &self.damper {
            DamperModel::Hydraulic(h) => h.force_n(v),
            DamperModel::Linear { damping_ns_per_m } => damping_ns_per_m * v,
            DamperModel::Rec(rec) => {
                let e = rec.evaluate(
                    x[0] - x[2],
                    v,
                    &[x[4], x[5], x[6]],
                    modes,
                    reference.as_ref(),
                );
                if reference.is_none() {
                    *reference = Some(e.angle);
                }
                dx[4..7].copy_from_slice(&e.di_dt);
                e.force_n
            }
        };
        let spring = self.qc.spring_stiffness_n_per_m * (x[0] - x[2]);
        let tyre = self.qc.tyre_stiffness_n_per_m * (x[2] - road_m);
        dx[0] = x[1];
        dx[1] = (-spring - force) * self.inv_sprung_mass;
        dx[2] = x[3];
        dx[3] = (spring + force - tyre) * self.inv_unsprung_mass;
        (dx, force)
    }

    /// Advances the plant by `dt_s` with the road moving linearly from `road_start_m` to
    /// `road_end_m` and the loads held constant, and returns the sample at the end of the step.
    pub fn step(
        &mut self,
        dt_s: f64,
        road_start_m: f64,
        road_end_m: f64,
        loads: &PhaseLoads,
    ) -> PlantSample {
        let mut n = self.substeps;
        let modes = match &self.damper {
            DamperModel::Rec(rec) => rec.phase_modes(loads, dt_s / f64::from(n)),
            _ => [PhaseMode::Open; PHASES],
        };
        // No current state to integrate: the force is algebraic, one step is enough.
        if !modes.iter().any(|m| matches!(m, PhaseMode::Dynamic { .. })) {
            n = 1;
        }
        let h = dt_s / f64::from(n);
        self.last_substep_s = dt_s / f64::from(self.substeps);
        let s = &self.state;
        let mut x: Vector = [
            s.sprung_position_m,
            s.sprung_velocity_mps,
            s.unsprung_position_m,
            s.unsprung_velocity_mps,
            s.current_a[0],
            s.current_a[1],
            s.current_a[2],
        ];
        let slope = (road_end_m - road_start_m) / dt_s;
        for k in 0..n {
            let t0 = h * f64::from(k);
            let r0 = road_start_m + slope * t0;
            let r_mid = r0 + slope * 0.5 * h;
            let r1 = r0 + slope * h;
            // The first stage's angle is exact and serves the other three as reference.
            let mut reference = None;
            let (k1, _) = self.derivative(&x, r0, &modes, &mut reference);
            let (k2, _) = self.derivative(&axpy(&x, 0.5 * h, &k1), r_mid, &modes, &mut reference);
            let (k3, _) = self.derivative(&axpy(&x, 0.5 * h, &k2), r_mid, &modes, &mut reference);
            let (k4, _) = self.derivative(&axpy(&x, h, &k3), r1, &modes, &mut reference);
            for i in 0..7 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
        }
        self.state = PlantState {
            sprung_position_m: x[0],
            sprung_velocity_mps: x[1],
            unsprung_position_m: x[2],
            unsprung_velocity_mps: x[3],
            current_a: [x[4], x[5], x[6]],
        };
        let sample = self.observe(road_end_m, loads, &modes);
        // Quasi-static and open phases: the stored current is the algebraic one, so a phase that
        // becomes dynamic next tick starts from the current actually flowing (inductor current is
        // continuous).
        self.state.current_a = sample.current_a;
        sample
    }

    /// Advances the quarter car by `dt_s` with a damper force given from outside (a HIL bench:
    /// the real damper's measured force), held constant over the step (zero-order hold, as a
    /// sampled measurement is), instead of the damper model. RK4 on the four mechanical states;
    /// the phase currents are left alone. The sample carries that force; its electrical fields
    /// are zero (the real damper's are on the bench).
    pub fn step_with_force(
        &mut self,
        dt_s: f64,
        road_start_m: f64,
        road_end_m: f64,
        force_n: f64,
    ) -> PlantSample {
        let (ks, kt) = (
            self.qc.spring_stiffness_n_per_m,
            self.qc.tyre_stiffness_n_per_m,
        );
        let slope = (road_end_m - road_start_m) / dt_s;
        let d = |x: &[f64; 4], road: f64| {
            let spring = ks * (x[0] - x[2]);
            let tyre = kt * (x[2] - road);
            [
                x[1],
                (-spring - force_n) * self.inv_sprung_mass,
                x[3],
                (spring + force_n - tyre) * self.inv_unsprung_mass,
            ]
        };
        let add = |x: &[f64; 4], a: f64, y: &[f64; 4]| {
            [
                x[0] + a * y[0],
                x[1] + a * y[1],
                x[2] + a * y[2],
                x[3] + a * y[3],
            ]
        };
        let s = &self.state;
        let x = [
            s.sprung_position_m,
            s.sprung_velocity_mps,
            s.unsprung_position_m,
            s.unsprung_velocity_mps,
        ];
        let h = dt_s;
        let r_mid = road_start_m + slope * 0.5 * h;
        let k1 = d(&x, road_start_m);
        let k2 = d(&add(&x, 0.5 * h, &k1), r_mid);
        let k3 = d(&add(&x, 0.5 * h, &k2), r_mid);
        let k4 = d(&add(&x, h, &k3), road_end_m);
        let mut y = x;
        for i in 0..4 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        self.state.sprung_position_m = y[0];
        self.state.sprung_velocity_mps = y[1];
        self.state.unsprung_position_m = y[2];
        self.state.unsprung_velocity_mps = y[3];
        let piston_m = y[0] - y[2];
        let v = y[1] - y[3];
        PlantSample {
            road_m: road_end_m,
            state: self.state,
            piston_position_m: piston_m,
            piston_velocity_mps: v,
            body_accel_mps2: (-ks * piston_m - force_n) * self.inv_sprung_mass,
            damper_force_n: force_n,
            road_holding: self.qc.road_holding(y[2], road_end_m),
            damper_power_w: force_n * v,
            ..PlantSample::default()
        }
    }

    /// The sample at the current state with loads `loads` (no time advance).
    pub fn sample(&self, road_m: f64, loads: &PhaseLoads) -> PlantSample {
        let modes = match &self.damper {
            DamperModel::Rec(rec) => rec.phase_modes(loads, self.last_substep_s),
            _ => [PhaseMode::Open; PHASES],
        };
        self.observe(road_m, loads, &modes)
    }

    fn observe(&self, road_m: f64, loads: &PhaseLoads, modes: &[PhaseMode; PHASES]) -> PlantSample {
        let s = &self.state;
        let piston_m = s.sprung_position_m - s.unsprung_position_m;
        let v = s.sprung_velocity_mps - s.unsprung_velocity_mps;
        let mut sample = PlantSample {
            road_m,
            state: *s,
            piston_position_m: piston_m,
            piston_velocity_mps: v,
            road_holding: self.qc.road_holding(s.unsprung_position_m, road_m),
            ..PlantSample::default()
        };
        let force = match &self.damper {
            DamperModel::Hydraulic(h) => h.force_n(v),
            DamperModel::Linear { damping_ns_per_m } => damping_ns_per_m * v,
            DamperModel::Rec(rec) => {
                let e = rec.evaluate(piston_m, v, &s.current_a, modes, None);
                let (terminal, load_w, coil_w, iron_w) = rec.powers(&e, v, loads);
                sample.emf_v = e.emf_v;
                sample.current_a = e.current_a;
                sample.terminal_voltage_v = terminal;
                sample.load_power_w = load_w;
                sample.coil_loss_w = coil_w;
                sample.iron_loss_w = iron_w;
                sample.state.current_a = e.current_a;
                e.force_n
            }
        };
        let spring = self.qc.spring_stiffness_n_per_m * piston_m;
        sample.damper_force_n = force;
        sample.damper_power_w = force * v;
        sample.body_accel_mps2 = (-spring - force) * self.inv_sprung_mass;
        sample
    }
}

#[inline]
fn axpy(x: &Vector, a: f64, y: &Vector) -> Vector {
    let mut out = *x;
    for i in 0..7 {
        out[i] += a * y[i];
    }
    out
}

#[cfg(test)]
mod tests {

    /// With no damper force and a level road the quarter car is conservative: its energy after
    /// 20 s of free vibration (20,000 RK4 steps) equals the initial energy within 1e-4 (RK4's
    /// own dissipation is about (hω)⁶/144 per step: 2e-5 at the 11.5 Hz wheel hop).
    #[test]
    fn step_with_force_conserves_energy_without_damping() {
        let qc = QuarterCarParams::default();
        let mut p = Plant::new(
            qc,
            DamperModel::Linear {
                damping_ns_per_m: 0.0,
            },
            1,
        );
        p.set_state(PlantState {
            sprung_position_m: 0.02,
            unsprung_position_m: -0.01,
            ..PlantState::default()
        });
        let energy = |s: &PlantState| {
            0.5 * qc.sprung_mass_kg * s.sprung_velocity_mps.powi(2)
                + 0.5 * qc.unsprung_mass_kg * s.unsprung_velocity_mps.powi(2)
                + 0.5
                    * qc.spring_stiffness_n_per_m
                    * (s.sprung_position_m - s.unsprung_position_m).powi(2)
                + 0.5 * qc.tyre_stiffness_n_per_m * s.unsprung_position_m.powi(2)
        };
        let e0 = energy(p.state());
        for _ in 0..20_000 {
            p.step_with_force(1e-3, 0.0, 0.0, 0.0);
        }
        let e1 = energy(p.state());
        assert!(((e1 - e0) / e0).abs() < 1e-4, "{e0} -> {e1}");
        // A constant force shifts the equilibrium by F/k_s (piston) and 0 at the tyre: the mean
        // piston position over whole periods approaches −F/k_s.
        let mut q = Plant::new(
            qc,
            DamperModel::Linear {
                damping_ns_per_m: 0.0,
            },
            1,
        );
        let f = 216.0;
        let mut sum = 0.0;
        let n = 200_000;
        for _ in 0..n {
            sum += q.step_with_force(1e-3, 0.0, 0.0, f).piston_position_m;
        }
        let mean = sum / f64::from(n);
        let expect = -f / qc.spring_stiffness_n_per_m;
        assert!(
            ((mean - expect) / expect).abs() < 0.01,
            "{mean} vs {expect}"
        );
    }

    use super::*;

    /// The production scheme (2 sub-steps, quasi-static fast phases) against a 16-sub-step
    /// reference on the same road: rms piston speed, load power and coil loss within 0.5%.
    #[test]
    fn rec_sub_stepping_converges() {
        use crate::road::{RoadClass, RoadGenerator, RoadParams};
        let rec = crate::Params::default().rec;
        for loads in [
            PhaseLoads::SHORT,
            PhaseLoads::uniform(5.0),
            PhaseLoads::uniform(16.0),
        ] {
            let run = |substeps: u32| {
                let mut plant =
                    Plant::new(QuarterCarParams::default(), DamperModel::Rec(rec), substeps);
                let mut road = RoadGenerator::new(RoadParams::default(), 5);
                let (mut v2, mut load, mut coil) = (0.0, 0.0, 0.0);
                let n = 60_000;
                for _ in 0..n {
                    let r0 = road.elevation_m();
                    let r1 = road.advance(100.0 / 3.6 * 1e-3, RoadClass::C);
                    let s = plant.step(1e-3, r0, r1, &loads);
                    v2 += s.piston_velocity_mps.powi(2);
                    load += s.load_power_w;
                    coil += s.coil_loss_w;
                }
                ((v2 / n as f64).sqrt(), load / n as f64, coil / n as f64)
            };
            let (a, b) = (run(2), run(16));
            assert!((a.0 / b.0 - 1.0).abs() < 0.005, "{loads:?}: {a:?} vs {b:?}");
            assert!((a.2 / b.2 - 1.0).abs() < 0.005, "{loads:?}: {a:?} vs {b:?}");
            if b.1 > 0.0 {
                assert!((a.1 / b.1 - 1.0).abs() < 0.005, "{loads:?}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn shape_with_reference_matches_exact_trig() {
        let rec = RecParams {
            k_e_vs_per_m: 180.0,
            r_i_ohm: 16.0,
            c_iron_ns_per_m: 500.0,
            inductance_h: 7.5e-3,
            pole_pitch_m: 0.018,
        };
        let (_, reference) = rec.shape(0.0031, None);
        for dz in [-0.0017, -1e-4, 0.0, 2e-5, 0.0017] {
            let (fast, _) = rec.shape(0.0031 + dz, Some(&reference));
            let theta = core::f64::consts::PI * (0.0031 + dz) / 0.018;
            for (p, f) in fast.iter().enumerate() {
                let exact = (theta + 2.0 * core::f64::consts::PI * p as f64 / 3.0).sin();
                assert!(
                    (f - exact).abs() < 1e-12,
                    "dz {dz} phase {p}: {f} vs {exact}"
                );
            }
        }
    }
}
