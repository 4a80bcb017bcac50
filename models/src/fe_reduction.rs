//! From the FE results (computed by `recd-fe`: gmsh + GetDP) to what the paper draws in
//! Fig. 10b, `recd fe`'s problem 4: the reduced-order three-phase damper on FE data. The piston moves
//! sinusoidally (10 Hz, a quarter pitch); each phase's EMF is `dψ_p/dz · v` from the FE flux
//! linkage (its Fourier series: the harmonics included); the three phase circuits are
//! `L·di/dt = e − (R_i + R_L)·i` with the FE inductance matrix (mutual coupling included), each
//! phase loaded by its own `R_L`, integrated by the trapezoidal rule; the force is
//! `Σ dψ_p/dz · i_p + c_iron(|v|)·v` with the FE iron damping at the instantaneous speed
//! (quasi-static in speed: the eddy-current field is taken as settled at each speed, which the
//! 10 Hz oscillation's skin depth permits; docs/fe.md). The cogging force is conservative and
//! does no work over a cycle, so it is left out. Per load: the cycle-equivalent damping
//! `∫F·v dt / ∫v² dt` and the mean load power, over the third cycle (the first two settle the
//! currents).

use serde::Serialize;
use std::f64::consts::PI;

/// A load at or above this is open circuit: no current flows.
pub const OPEN_CIRCUIT_OHM: f64 = 1e6;

/// The loads of the table: those of the paper's Fig. 10b axis and the shipped stand-in.
pub const LOADS_OHM: [f64; 12] = [
    0.0, 2.0, 5.0, 10.0, 16.667, 21.0, 33.0, 50.0, 100.0, 300.0, 1000.0, 1e9,
];

/// The Fourier analysis of one phase's flux linkage over an electrical period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EmfHarmonics {
    /// The EMF constant's fundamental, peak: (π/τ_p)·|Ψ₁| (V·s/m).
    pub k_e_vs_per_m: f64,
    /// The EMF constant's harmonics 3, 5, 7 relative to the fundamental (n·|Ψ_n|/|Ψ₁|).
    pub harmonics_rel: [f64; 3],
    /// The phase of the fundamental (rad) at z = 0.
    pub phase_rad: f64,
    /// Complex Fourier coefficients (cos, sin) of ψ for n = 1, 3, 5, 7, … up to the samples'
    /// Nyquist order: ψ(z) = ψ₀ + Σ a_n cos(nπz/τ_p) + b_n sin(nπz/τ_p).
    pub coefficients: Vec<(usize, f64, f64)>,
    /// The mean flux linkage ψ₀.
    pub mean_wb: f64,
}

/// Fourier analysis of `samples` (uniform over `[-τ_p, τ_p)`).
pub fn harmonics(pitch_m: f64, samples: &[(f64, f64)]) -> EmfHarmonics {
    let n = samples.len() as f64;
    let mean = samples.iter().map(|s| s.1).sum::<f64>() / n;
    let coef = |order: usize| {
        let w = order as f64 * PI / pitch_m;
        let a = 2.0 / n * samples.iter().map(|&(x, y)| y * (w * x).cos()).sum::<f64>();
        let b = 2.0 / n * samples.iter().map(|&(x, y)| y * (w * x).sin()).sum::<f64>();
        (order, a, b)
    };
    let coefficients: Vec<(usize, f64, f64)> = (1..=samples.len().saturating_sub(1) / 2)
        .step_by(2)
        .map(coef)
        .collect();
    let mag = |k: usize| {
        let (_, a, b) = coef(k);
        a.hypot(b)
    };
    let m1 = mag(1);
    let (_, a1, b1) = coef(1);
    EmfHarmonics {
        k_e_vs_per_m: PI / pitch_m * m1,
        harmonics_rel: [3, 5, 7].map(|k| {
            if m1 > 0.0 {
                k as f64 * mag(k) / m1
            } else {
                0.0
            }
        }),
        phase_rad: a1.atan2(b1),
        coefficients,
        mean_wb: mean,
    }
}

/// The reduced FE results the time-domain model runs on.
#[derive(Debug, Clone, PartialEq)]
pub struct FeDamper {
    /// The Fourier series of each phase's flux linkage.
    pub phases: [EmfHarmonics; 3],
    /// The pitch.
    pub pitch_m: f64,
    /// The inductance matrix.
    pub inductance_h: [[f64; 3]; 3],
    /// The phase resistance.
    pub r_i_ohm: f64,
    /// c_iron against speed, rising speed.
    pub iron: Vec<(f64, f64)>,
}

impl FeDamper {
    /// From the FE problems' results: each phase's flux-linkage series, the pitch, the
    /// inductance matrix, the phase resistance and c_iron at each speed solved, `(speed m/s,
    /// N·s/m)` in any order.
    pub fn new(
        phases: [EmfHarmonics; 3],
        pitch_m: f64,
        inductance_h: [[f64; 3]; 3],
        r_i_ohm: f64,
        iron: &[(f64, f64)],
    ) -> Self {
        let mut iron = iron.to_vec();
        iron.sort_by(|a, b| a.0.total_cmp(&b.0));
        FeDamper {
            phases,
            pitch_m,
            inductance_h,
            r_i_ohm,
            iron,
        }
    }

    /// dψ_p/dz at `z` (V·s/m): the phase's EMF per unit speed.
    pub fn emf_constant(&self, phase: usize, z_m: f64) -> f64 {
        let k = PI / self.pitch_m;
        self.phases[phase]
            .coefficients
            .iter()
            .map(|&(n, a, b)| {
                let w = n as f64 * k;
                w * (b * (w * z_m).cos() - a * (w * z_m).sin())
            })
            .sum()
    }

    /// c_iron at speed `v` (linear between the FE speeds, held beyond them).
    pub fn iron_damping(&self, speed_mps: f64) -> f64 {
        let s = speed_mps.abs();
        let (Some(first), Some(last)) = (self.iron.first(), self.iron.last()) else {
            return 0.0;
        };
        if s <= first.0 {
            return first.1;
        }
        if s >= last.0 {
            return last.1;
        }
        let i = self.iron.partition_point(|p| p.0 <= s);
        let (a, b) = (self.iron[i - 1], self.iron[i]);
        a.1 + (b.1 - a.1) * (s - a.0) / (b.0 - a.0)
    }
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableRow {
    /// The load on each phase.
    pub load_resistance_ohm: f64,
    /// Cycle-equivalent damping.
    pub damping_ns_per_m: f64,
    /// Mean power into the three loads.
    pub load_power_w: f64,
}

fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(m);
    let mut x = [0.0; 3];
    for c in 0..3 {
        let mut mc = m;
        for r in 0..3 {
            mc[r][c] = b[r];
        }
        x[c] = det(mc) / d;
    }
    x
}

/// Steps per cycle of the time-domain model.
pub const STEPS_PER_CYCLE: usize = 20_000;

/// One load: the third cycle of the sine test at `frequency_hz`, amplitude `amplitude_m`.
pub fn row(d: &FeDamper, load_ohm: f64, frequency_hz: f64, amplitude_m: f64) -> TableRow {
    let w = 2.0 * PI * frequency_hz;
    let h = 1.0 / (frequency_hz * STEPS_PER_CYCLE as f64);
    let open = load_ohm >= OPEN_CIRCUIT_OHM;
    let r = d.r_i_ohm + load_ohm;
    let l = d.inductance_h;
    // Trapezoidal rule: (L/h + R/2)·i' = (L/h − R/2)·i + (e + e')/2.
    let mut lhs = [[0.0; 3]; 3];
    let mut rhs = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            lhs[i][j] = l[i][j] / h;
            rhs[i][j] = l[i][j] / h;
        }
        lhs[i][i] += r / 2.0;
        rhs[i][i] -= r / 2.0;
    }
    let emf = |t: f64| {
        let (z, v) = (amplitude_m * (w * t).sin(), amplitude_m * w * (w * t).cos());
        ([0, 1, 2].map(|p| d.emf_constant(p, z)), v)
    };
    let mut i = [0.0; 3];
    let (mut work, mut v2, mut energy) = (0.0, 0.0, 0.0);
    let (k0, e0) = emf(0.0);
    let mut e_prev = k0.map(|k| k * e0);
    for n in 0..3 * STEPS_PER_CYCLE {
        let t1 = (n + 1) as f64 * h;
        let (k1, v1) = emf(t1);
        let e1 = k1.map(|k| k * v1);
        let i1 = if open {
            [0.0; 3]
        } else {
            let mut b = [0.0; 3];
            for p in 0..3 {
                b[p] = (0..3).map(|q| rhs[p][q] * i[q]).sum::<f64>() + (e_prev[p] + e1[p]) / 2.0;
            }
            solve3(lhs, b)
        };
        if n >= 2 * STEPS_PER_CYCLE {
            // The step's end point (the rectangle rule on a periodic integrand is spectrally
            // accurate).
            let force = (0..3).map(|p| k1[p] * i1[p]).sum::<f64>() + d.iron_damping(v1) * v1;
            work += force * v1 * h;
            v2 += v1 * v1 * h;
            if !open {
                energy += load_ohm * i1.iter().map(|x| x * x).sum::<f64>() * h;
            }
        }
        i = i1;
        e_prev = e1;
    }
    TableRow {
        load_resistance_ohm: load_ohm,
        damping_ns_per_m: work / v2,
        load_power_w: energy * frequency_hz,
    }
}

/// The table over [`LOADS_OHM`].
pub fn table(d: &FeDamper, frequency_hz: f64, amplitude_m: f64) -> Vec<TableRow> {
    LOADS_OHM
        .iter()
        .map(|&r| row(d, r, frequency_hz, amplitude_m))
        .collect()
}

/// The open-circuit EMF of the three phases over one cycle of the sine test, `samples` points:
/// `(t, [e_a, e_b, e_c])` (paper Fig. 9).
pub fn open_circuit_emf(
    d: &FeDamper,
    frequency_hz: f64,
    amplitude_m: f64,
    samples: usize,
) -> Vec<(f64, [f64; 3])> {
    let w = 2.0 * PI * frequency_hz;
    (0..samples)
        .map(|k| {
            let t = k as f64 / (samples as f64 * frequency_hz);
            let (z, v) = (amplitude_m * (w * t).sin(), amplitude_m * w * (w * t).cos());
            (t, [0, 1, 2].map(|p| d.emf_constant(p, z) * v))
        })
        .collect()
}

/// The table as `recd calibrate` reads it, under a header of `#` lines.
pub fn csv(header: &[String], rows: &[TableRow]) -> String {
    let mut s = String::new();
    for h in header {
        s.push_str("# ");
        s.push_str(h);
        s.push('\n');
    }
    s.push_str("load_resistance_ohm,damping_ns_per_m,load_power_w\n");
    for r in rows {
        s.push_str(&format!(
            "{},{:.1},{:.3}\n",
            r.load_resistance_ohm, r.damping_ns_per_m, r.load_power_w
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sinusoidal three-phase damper of known constants, written as FE results.
    fn ideal(k_e: f64, r_i: f64, l_h: f64, c_iron: f64) -> FeDamper {
        let pitch = 0.018;
        let phase = |p: usize| {
            let samples: Vec<(f64, f64)> = (0..36)
                .map(|k| {
                    let z = -pitch + 2.0 * pitch * k as f64 / 36.0;
                    let th = PI * z / pitch - 2.0 * PI * p as f64 / 3.0;
                    (z, -k_e * pitch / PI * th.cos())
                })
                .collect();
            harmonics(pitch, &samples)
        };
        FeDamper {
            phases: [phase(0), phase(1), phase(2)],
            pitch_m: pitch,
            inductance_h: [[l_h, 0.0, 0.0], [0.0, l_h, 0.0], [0.0, 0.0, l_h]],
            r_i_ohm: r_i,
            iron: vec![(0.1, c_iron), (1.0, c_iron)],
        }
    }

    #[test]
    fn a_sinusoidal_damper_gives_the_frequency_domain_formulas() {
        // docs/contract.md §2.6: c = c_iron + 1.5·K_e²·R/Z², P = ½·V²·1.5·K_e²·R_L/Z². The
        // EMF's distortion by the quarter-pitch travel changes both by under 1% (checked against
        // models::calibrate's own statement of 0.03% for its model).
        let (k_e, r_i, l, c_iron) = (50.0, 16.667, 1.5e-3, 400.0);
        let d = ideal(k_e, r_i, l, c_iron);
        let (f, a) = (10.0, 0.0045);
        let w = 2.0 * PI * f;
        for load in [0.0, 16.667, 100.0] {
            let got = row(&d, load, f, a);
            let r = r_i + load;
            let z2 = r * r + (w * l).powi(2);
            let c = c_iron + 1.5 * k_e * k_e * r / z2;
            let p = 0.5 * (a * w).powi(2) * 1.5 * k_e * k_e * load / z2;
            assert!(
                (got.damping_ns_per_m / c - 1.0).abs() < 0.01,
                "{load}: {got:?} vs {c}"
            );
            if load > 0.0 {
                assert!(
                    (got.load_power_w / p - 1.0).abs() < 0.01,
                    "{load}: {got:?} vs {p}"
                );
            }
        }
        let open = row(&d, 1e9, f, a);
        assert!((open.damping_ns_per_m - c_iron).abs() < 1e-6 && open.load_power_w == 0.0);
    }
}
