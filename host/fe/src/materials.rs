//! Soft magnetic materials: initial magnetisation (B–H) curves, as the solver interpolates
//! them (reluctivity ν against B², extended to saturation along `μ0·H + J_s`).
//!
//! The paper (section 3, Fig. 10a) uses Armco pure iron for the iron poles and the back iron and
//! SAE 4340 steel for the outer tube, and names only Armco's datasheet figures (2.1 T saturation,
//! 120 A/m coercivity, ref. \[30\]); it tabulates neither curve. The curves here are representative
//! initial magnetisation curves of the two material classes, documented choices (not measured
//! data): annealed pure iron (maximum relative permeability about 7000, knee near 1.4 T,
//! saturation polarisation 2.1 T as the paper states); quenched-and-tempered low-alloy steel
//! (maximum relative permeability about 700, saturation polarisation 1.9 T). The paper's hysteresis
//! loops (Jiles–Atherton) are not modelled: the FE problems are magnetostatic on the initial
//! curve, the case the paper draws dashed in Fig. 10b.

use serde::Serialize;

/// Vacuum permeability (H/m).
pub const MU0: f64 = models::em_analytic::MU0;

/// A monotonic B–H curve: `(H [A/m], B [T])` from `(0, 0)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BhCurve {
    /// Its name in the problem files (an identifier).
    pub name: &'static str,
    /// The points, H rising, B rising.
    pub points: &'static [(f64, f64)],
    /// Saturation polarisation J_s (T): beyond the last point B = J_s + μ0·H.
    pub saturation_t: f64,
}

/// Armco pure iron, annealed (iron poles, back iron).
pub const ARMCO: BhCurve = BhCurve {
    name: "armco",
    points: &[
        (0.0, 0.0),
        (20.0, 0.10),
        (40.0, 0.35),
        (60.0, 0.65),
        (80.0, 0.90),
        (100.0, 1.05),
        (150.0, 1.22),
        (200.0, 1.32),
        (300.0, 1.42),
        (500.0, 1.52),
        (1_000.0, 1.62),
        (2_000.0, 1.72),
        (5_000.0, 1.84),
        (10_000.0, 1.93),
        (20_000.0, 2.01),
        (50_000.0, 2.10),
        (100_000.0, 2.17),
    ],
    saturation_t: 2.1,
};

/// SAE 4340 steel, quenched and tempered (outer tube).
pub const SAE_4340: BhCurve = BhCurve {
    name: "sae4340",
    points: &[
        (0.0, 0.0),
        (200.0, 0.10),
        (500.0, 0.35),
        (1_000.0, 0.75),
        (1_500.0, 1.00),
        (2_000.0, 1.15),
        (3_000.0, 1.30),
        (5_000.0, 1.43),
        (10_000.0, 1.57),
        (20_000.0, 1.68),
        (50_000.0, 1.82),
        (100_000.0, 1.93),
    ],
    saturation_t: 1.9,
};

impl BhCurve {
    /// The curve by its name in the geometry file.
    pub fn by_name(name: &str) -> Option<BhCurve> {
        [ARMCO, SAE_4340].into_iter().find(|c| c.name == name)
    }

    /// The points `(B², ν)` GetDP interpolates, the first point's ν taken from the second (the
    /// initial slope), extended beyond the table along `B = J_s + μ0·H` up to 20 T.
    pub fn nu_of_b2(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(self.points.len() + 8);
        for &(h, b) in &self.points[1..] {
            out.push((b * b, h / b));
        }
        out.insert(0, (0.0, out[0].1));
        let (h_last, b_last) = self.points[self.points.len() - 1];
        // Continue from the last point with slope μ0 (the polarisation stays at its value
        // there, which approaches J_s).
        for b in [2.5, 3.0, 4.0, 6.0, 10.0, 20.0] {
            if b > b_last {
                let h = h_last + (b - b_last) / MU0;
                out.push((b * b, h / b));
            }
        }
        out
    }

    /// The relative permeability B/(μ0·H) at the point of the table where it is largest.
    pub fn max_relative_permeability(&self) -> f64 {
        self.points[1..]
            .iter()
            .map(|&(h, b)| b / (MU0 * h))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_rise_and_approach_their_saturation() {
        for c in [ARMCO, SAE_4340] {
            for w in c.points.windows(2) {
                assert!(
                    w[1].0 > w[0].0 && w[1].1 > w[0].1,
                    "{} not monotonic",
                    c.name
                );
            }
            let (h, b) = c.points[c.points.len() - 1];
            let j = b - MU0 * h;
            assert!((j - c.saturation_t).abs() < 0.1, "{}: J = {j}", c.name);
            // ν(B²) is what GetDP interpolates: it must exist at every B and be positive.
            assert!(c.nu_of_b2().iter().all(|&(_, nu)| nu > 0.0));
        }
        // The classes: pure iron is about ten times as permeable as the alloy steel.
        let armco = ARMCO.max_relative_permeability();
        let steel = SAE_4340.max_relative_permeability();
        assert!((5_000.0..12_000.0).contains(&armco), "{armco}");
        assert!((400.0..1_200.0).contains(&steel), "{steel}");
    }
}
