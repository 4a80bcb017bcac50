//! The REC damper alone on a kinematic test rig: the piston follows a prescribed motion and the
//! phase currents are integrated (the FE "damping vs load" test of paper Fig. 10b, and later the
//! simulated bench rig). Same electrical model and sub-stepping rules as [`crate::plant`].

use crate::damper::RecParams;
use crate::plant::{PhaseLoads, PlantSample, PHASES};

/// One instant of a rig run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RigSample {
    /// Piston position, m.
    pub piston_position_m: f64,
    /// Piston velocity, m/s.
    pub piston_velocity_mps: f64,
    /// Damper force opposing the velocity, N.
    pub force_n: f64,
    /// Phase EMFs, V.
    pub emf_v: [f64; PHASES],
    /// Phase currents, A.
    pub current_a: [f64; PHASES],
    /// Terminal voltages, V.
    pub terminal_voltage_v: [f64; PHASES],
    /// Power into the loads, W.
    pub load_power_w: f64,
    /// Coil loss, W.
    pub coil_loss_w: f64,
    /// Back-iron loss, W.
    pub iron_loss_w: f64,
}

impl RigSample {
    /// The sample as the quarter car's plant reports one (what a power stage senses): the
    /// damper's quantities, the mechanical power `F·v`, and the quarter car's own (body, wheel,
    /// road) at zero, as there is none.
    pub fn plant_sample(&self) -> PlantSample {
        PlantSample {
            piston_position_m: self.piston_position_m,
            piston_velocity_mps: self.piston_velocity_mps,
            damper_force_n: self.force_n,
            emf_v: self.emf_v,
            terminal_voltage_v: self.terminal_voltage_v,
            current_a: self.current_a,
            load_power_w: self.load_power_w,
            coil_loss_w: self.coil_loss_w,
            iron_loss_w: self.iron_loss_w,
            damper_power_w: self.force_n * self.piston_velocity_mps,
            ..PlantSample::default()
        }
    }
}

/// A REC damper driven by a prescribed piston motion.
#[derive(Debug, Clone)]
pub struct KinematicRig {
    rec: RecParams,
    current_a: [f64; PHASES],
    substeps: u32,
}

impl KinematicRig {
    /// A rig with no current flowing, `substeps` RK4 sub-steps per step (≥ 1).
    pub fn new(rec: RecParams, substeps: u32) -> Self {
        Self {
            rec,
            current_a: [0.0; PHASES],
            substeps: substeps.max(1),
        }
    }

    /// Advances from `t0_s` by `dt_s` along `motion(t) -> (position_m, velocity_mps)`.
    pub fn step(
        &mut self,
        t0_s: f64,
        dt_s: f64,
        motion: impl Fn(f64) -> (f64, f64),
        loads: &PhaseLoads,
    ) -> RigSample {
        let h = dt_s / f64::from(self.substeps);
        let modes = self.rec.phase_modes(loads, h);
        let mut i = self.current_a;
        for k in 0..self.substeps {
            let t = t0_s + h * f64::from(k);
            let d = |t: f64, i: &[f64; PHASES]| {
                let (z, v) = motion(t);
                self.rec.evaluate(z, v, i, &modes, None).di_dt
            };
            let add = |a: &[f64; PHASES], s: f64, b: &[f64; PHASES]| {
                [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
            };
            let k1 = d(t, &i);
            let k2 = d(t + 0.5 * h, &add(&i, 0.5 * h, &k1));
            let k3 = d(t + 0.5 * h, &add(&i, 0.5 * h, &k2));
            let k4 = d(t + h, &add(&i, h, &k3));
            for p in 0..PHASES {
                i[p] += h / 6.0 * (k1[p] + 2.0 * (k2[p] + k3[p]) + k4[p]);
            }
        }
        let (z, v) = motion(t0_s + dt_s);
        let e = self.rec.evaluate(z, v, &i, &modes, None);
        self.current_a = e.current_a;
        let (terminal, load_w, coil_w, iron_w) = self.rec.powers(&e, v, loads);
        RigSample {
            piston_position_m: z,
            piston_velocity_mps: v,
            force_n: e.force_n,
            emf_v: e.emf_v,
            current_a: e.current_a,
            terminal_voltage_v: terminal,
            load_power_w: load_w,
            coil_loss_w: coil_w,
            iron_loss_w: iron_w,
        }
    }
}

/// Result of a sinusoidal rig test over whole periods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineTestResult {
    /// Cycle-equivalent damping `∮F·dz/(π·ω·X²)`, N·s/m.
    pub equivalent_damping_ns_per_m: f64,
    /// Mean load power, W.
    pub mean_load_power_w: f64,
    /// Mean coil loss, W.
    pub mean_coil_loss_w: f64,
    /// Mean iron loss, W.
    pub mean_iron_loss_w: f64,
}

/// Drives `z = X·sin(ωt)` for `settle_periods` then measures `measure_periods`, at `steps_per_period`
/// rig steps per period (each with the plant's REC sub-stepping).
pub fn sine_test(
    rec: RecParams,
    loads: &PhaseLoads,
    frequency_hz: f64,
    amplitude_m: f64,
    settle_periods: u32,
    measure_periods: u32,
    steps_per_period: u32,
) -> SineTestResult {
    let omega = 2.0 * core::f64::consts::PI * frequency_hz;
    let motion = |t: f64| {
        (
            amplitude_m * (omega * t).sin(),
            amplitude_m * omega * (omega * t).cos(),
        )
    };
    let dt = 1.0 / (frequency_hz * f64::from(steps_per_period));
    let mut rig = KinematicRig::new(rec, 4);
    let total = (settle_periods + measure_periods) * steps_per_period;
    let start = settle_periods * steps_per_period;
    let (mut work, mut load, mut coil, mut iron, mut n) = (0.0, 0.0, 0.0, 0.0, 0u32);
    for k in 0..total {
        let s = rig.step(f64::from(k) * dt, dt, motion, loads);
        if k >= start {
            // Samples at the end of each step: a rectangle rule over whole periods, exact for
            // trigonometric polynomials of degree below the step count.
            work += s.force_n * s.piston_velocity_mps * dt;
            load += s.load_power_w;
            coil += s.coil_loss_w;
            iron += s.iron_loss_w;
            n += 1;
        }
    }
    let t = f64::from(measure_periods) / frequency_hz;
    let n = f64::from(n);
    SineTestResult {
        equivalent_damping_ns_per_m: (work / t) / (0.5 * (omega * amplitude_m).powi(2)),
        mean_load_power_w: load / n,
        mean_coil_loss_w: coil / n,
        mean_iron_loss_w: iron / n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(inductance_h: f64) -> RecParams {
        RecParams {
            k_e_vs_per_m: 180.67,
            r_i_ohm: 16.667,
            c_iron_ns_per_m: 559.6,
            inductance_h,
            pole_pitch_m: 0.018,
        }
    }

    /// docs/contract.md §2.5: with L = 0 the equivalent damping is `c_iron + 1.5·K_e²/(R_i + R_L)`.
    #[test]
    fn equivalent_damping_with_zero_inductance() {
        let p = rec(0.0);
        for load in [0.0, 5.0, 16.667, 21.0, 100.0, 1000.0] {
            let r = sine_test(p, &PhaseLoads::uniform(load), 10.0, 0.0045, 1, 4, 400);
            let expected = 559.6 + 1.5 * 180.67f64.powi(2) / (16.667 + load);
            let rel = r.equivalent_damping_ns_per_m / expected - 1.0;
            assert!(
                rel.abs() < 0.005,
                "R_L {load}: {} vs {expected}",
                r.equivalent_damping_ns_per_m
            );
        }
        let open = sine_test(p, &PhaseLoads::OPEN, 10.0, 0.0045, 1, 4, 400);
        assert!((open.equivalent_damping_ns_per_m / 559.6 - 1.0).abs() < 0.005);
    }

    /// Maximum power transfer: the load power peaks at `R_L = R_i` (±5%), inductance included.
    #[test]
    fn load_power_peaks_at_internal_resistance() {
        let p = rec(7.5e-3);
        let mut best = (0.0, 0.0);
        let mut r = 8.0;
        while r <= 30.0 {
            let res = sine_test(p, &PhaseLoads::uniform(r), 10.0, 0.0045, 2, 2, 400);
            if res.mean_load_power_w > best.1 {
                best = (r, res.mean_load_power_w);
            }
            r += 0.25;
        }
        assert!((best.0 / 16.667 - 1.0).abs() < 0.05, "peak at {} Ω", best.0);
        // And the peak power agrees with ½·V²·1.5·K_e²/(4·R_i) (V = ωX): 29.35 W.
        let v = 2.0 * core::f64::consts::PI * 10.0 * 0.0045;
        let expected = 0.5 * v * v * 1.5 * 180.67f64.powi(2) / (4.0 * 16.667);
        assert!(
            (best.1 / expected - 1.0).abs() < 0.01,
            "{} vs {expected}",
            best.1
        );
    }

    /// Energy balance: F·v = load + coil + iron (+ d/dt of ½Li², zero over whole periods).
    #[test]
    fn power_balance_with_inductance() {
        let p = rec(7.5e-3);
        let omega = 2.0 * core::f64::consts::PI * 10.0;
        for load in [0.0, 5.0, 12.0] {
            let r = sine_test(p, &PhaseLoads::uniform(load), 10.0, 0.0045, 2, 4, 400);
            let mech = r.equivalent_damping_ns_per_m * 0.5 * (omega * 0.0045f64).powi(2);
            let elec = r.mean_load_power_w + r.mean_coil_loss_w + r.mean_iron_loss_w;
            assert!(
                (mech / elec - 1.0).abs() < 0.005,
                "R_L {load}: {mech} vs {elec}"
            );
        }
    }
}

#[cfg(test)]
mod fe_table_tests {
    use super::*;

    /// The FE stand-in the project shipped before `recd fe` computed its table: made by this
    /// very model from the paper's ratios (its header says how), kept as a fixture.
    const STAND_IN: &str = include_str!("../tests/fixtures/rec-damper-stand-in-10hz.csv");

    /// The time-domain model with the table header's generating values reproduces every row of
    /// the stand-in (to its printed precision, plus 0.02%).
    #[test]
    fn rig_reproduces_the_stand_in_table() {
        let p = RecParams {
            k_e_vs_per_m: 180.67,
            r_i_ohm: 16.667,
            c_iron_ns_per_m: 559.6,
            inductance_h: 7.5e-3,
            pole_pitch_m: 0.018,
        };
        let rows = STAND_IN
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("load"))
            .map(|l| {
                let v: Vec<f64> = l
                    .split(',')
                    .map(|c| c.trim().parse().expect("number"))
                    .collect();
                (v[0], v[1], v[2])
            });
        for (r, c, w) in rows {
            let res = sine_test(p, &PhaseLoads::uniform(r), 10.0, 0.0045, 2, 3, 1000);
            assert!(
                (res.equivalent_damping_ns_per_m - c).abs() <= 0.05 + 2e-4 * c,
                "R {r}: {res:?} vs {c}"
            );
            assert!(
                (res.mean_load_power_w - w).abs() <= 0.0005 + 2e-4 * w,
                "R {r}: {res:?} vs {w}"
            );
        }
    }
}
