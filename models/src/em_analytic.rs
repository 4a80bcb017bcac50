//! Closed-form and semi-analytic references for the FE problems, independent of the FE code:
//! the field and mutual inductance of coaxial circular loops (complete elliptic integrals, by
//! the arithmetic–geometric mean), the axially magnetised ring as two current sheets, Wheeler's
//! formula for a multilayer coil, and the quasi-static eddy damping of a magnet moving in a
//! conducting tube. Used by `recd-fe`'s tests to check the FE, and by `recd fe`'s report beside it.

use std::f64::consts::PI;

/// The permeability of vacuum, H/m.
pub const MU0: f64 = 4e-7 * PI;

/// The complete elliptic integrals `(K(m), E(m))` of parameter `m = k²`, `0 ≤ m < 1`, by the
/// arithmetic–geometric mean (Abramowitz & Stegun 17.6).
pub fn ellipke(m: f64) -> (f64, f64) {
    let (mut a, mut b) = (1.0, (1.0 - m).sqrt());
    let mut sum = m / 2.0;
    let mut pow = 0.5;
    for _ in 0..40 {
        if (a - b).abs() <= 1e-16 * a {
            break;
        }
        let c = (a - b) / 2.0;
        let (a1, b1) = ((a + b) / 2.0, (a * b).sqrt());
        pow *= 2.0;
        sum += pow * c * c;
        a = a1;
        b = b1;
    }
    let k = PI / (2.0 * a);
    (k, k * (1.0 - sum))
}

/// The mutual inductance of two coaxial circular filaments of radii `a`, `b` at axial distance
/// `d` (Maxwell's formula).
pub fn loop_mutual_inductance_h(a_m: f64, b_m: f64, d_m: f64) -> f64 {
    let m = 4.0 * a_m * b_m / ((a_m + b_m).powi(2) + d_m * d_m);
    let k = m.sqrt();
    let (kk, ee) = ellipke(m);
    MU0 * (a_m * b_m).sqrt() * ((2.0 / k - k) * kk - 2.0 / k * ee)
}

/// The field `(B_r, B_z)` at `(r, z)` of a circular filament of radius `a` at height 0 carrying
/// `current` (right-handed about +z).
pub fn loop_field_t(a_m: f64, current_a: f64, r_m: f64, z_m: f64) -> (f64, f64) {
    let q = (a_m + r_m).powi(2) + z_m * z_m;
    let m = 4.0 * a_m * r_m / q;
    let (kk, ee) = ellipke(m);
    let p = (a_m - r_m).powi(2) + z_m * z_m;
    let c = MU0 * current_a / (2.0 * PI * q.sqrt());
    let bz = c * (kk + (a_m * a_m - r_m * r_m - z_m * z_m) / p * ee);
    let br = if r_m > 0.0 {
        c * z_m / r_m * (-kk + (a_m * a_m + r_m * r_m + z_m * z_m) / p * ee)
    } else {
        0.0
    };
    (br, bz)
}

/// Gauss–Legendre nodes and weights on [-1, 1] (Newton on the Legendre polynomial).
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// ∫ f over [a, b] by `pieces` Gauss–Legendre panels of `n` points.
pub fn integrate(a: f64, b: f64, pieces: usize, n: usize, mut f: impl FnMut(f64) -> f64) -> f64 {
    let gl = gauss_legendre(n);
    let h = (b - a) / pieces as f64;
    let mut sum = 0.0;
    for p in 0..pieces {
        let mid = a + (p as f64 + 0.5) * h;
        for &(x, w) in &gl {
            sum += w * h / 2.0 * f(mid + x * h / 2.0);
        }
    }
    sum
}

/// An axially magnetised ring magnet: `r0..r1` × `z0..z1`, remanence along +z (negative: down).
/// In air it is two current sheets of `B_r/μ0` per metre of height: `+φ` on its outer surface,
/// `−φ` on its inner one (none on a full cylinder, `r0 = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingMagnet {
    /// Inner radius.
    pub r0_m: f64,
    /// Outer radius.
    pub r1_m: f64,
    /// Lower end.
    pub z0_m: f64,
    /// Upper end.
    pub z1_m: f64,
    /// Remanence along +z.
    pub remanence_t: f64,
}

impl RingMagnet {
    fn sheets(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let k = self.remanence_t / MU0;
        [(self.r1_m, k), (self.r0_m, -k)]
            .into_iter()
            .filter(|&(r, _)| r > 0.0)
    }

    /// The flux through a coaxial circle of radius `r` at height `z` (Wb).
    pub fn flux_through_circle_wb(&self, r_m: f64, z_m: f64) -> f64 {
        self.sheets()
            .map(|(rs, k)| {
                k * integrate(self.z0_m, self.z1_m, 8, 12, |zs| {
                    loop_mutual_inductance_h(rs, r_m, z_m - zs)
                })
            })
            .sum()
    }

    /// The field `(B_r, B_z)` at `(r, z)` outside the magnet.
    pub fn field_t(&self, r_m: f64, z_m: f64) -> (f64, f64) {
        let mut b = (0.0, 0.0);
        for (rs, k) in self.sheets() {
            let br = integrate(self.z0_m, self.z1_m, 8, 12, |zs| {
                loop_field_t(rs, k, r_m, z_m - zs).0
            });
            let bz = integrate(self.z0_m, self.z1_m, 8, 12, |zs| {
                loop_field_t(rs, k, r_m, z_m - zs).1
            });
            b.0 += br;
            b.1 += bz;
        }
        b
    }
}

/// The flux linkage of a coil of `turns` uniformly over `r0..r1` × `z0..z1` with magnets in air.
pub fn coil_flux_linkage_wb(magnets: &[RingMagnet], coil: [f64; 4], turns: f64) -> f64 {
    let [r0, r1, z0, z1] = coil;
    let area = (r1 - r0) * (z1 - z0);
    let per_area = integrate(r0, r1, 2, 6, |r| {
        integrate(z0, z1, 2, 6, |z| {
            magnets.iter().map(|m| m.flux_through_circle_wb(r, z)).sum()
        })
    });
    turns * per_area / area
}

/// The self-inductance of a coil of `turns` over `r0..r1` × height `h` (rectangular cross
/// section), by `n × n` filaments (the mutual inductances of Maxwell's formula; each filament's
/// own inductance that of a circle of its cross-section's geometric mean distance 0.2235·(dr+dz)).
pub fn coil_self_inductance_h(r0_m: f64, r1_m: f64, h_m: f64, turns: f64, n: usize) -> f64 {
    let (dr, dz) = ((r1_m - r0_m) / n as f64, h_m / n as f64);
    let gmd = 0.2235 * (dr + dz);
    let pts: Vec<(f64, f64)> = (0..n * n)
        .map(|k| {
            (
                r0_m + ((k / n) as f64 + 0.5) * dr,
                ((k % n) as f64 + 0.5) * dz,
            )
        })
        .collect();
    let mut sum = 0.0;
    for (i, &(ra, za)) in pts.iter().enumerate() {
        for (j, &(rb, zb)) in pts.iter().enumerate() {
            sum += if i == j {
                MU0 * ra * ((8.0 * ra / gmd).ln() - 2.0)
            } else {
                loop_mutual_inductance_h(ra, rb, za - zb)
            };
        }
    }
    sum * (turns / (n * n) as f64).powi(2)
}

/// Wheeler's formula for a multilayer air-core coil (Proc. IRE 16, 1928): mean radius `a`,
/// length `b`, winding depth `c`: `L = 0.8·a²N²/(6a + 9b + 10c)` µH with lengths in inches;
/// within about 1% when the three terms of the denominator are of a size.
pub fn wheeler_inductance_h(mean_radius_m: f64, length_m: f64, depth_m: f64, turns: f64) -> f64 {
    let inch = 0.0254;
    let (a, b, c) = (mean_radius_m / inch, length_m / inch, depth_m / inch);
    0.8 * a * a * turns * turns / (6.0 * a + 9.0 * b + 10.0 * c) * 1e-6
}

/// The damping coefficient of a magnet moving slowly along the axis of a conducting tube
/// (`r0..r1`, conductivity σ): the field is the magnet's own, the induced current density is
/// `σ v B_r` (azimuthal) and the drag `F = v · σ ∫ B_r² dV` (the "magnet falling in a tube"
/// problem, quasi-static limit). The tube runs `±z_extent` about the magnet's centre.
pub fn tube_eddy_damping_ns_per_m(
    magnet: &RingMagnet,
    tube: [f64; 2],
    sigma_s_per_m: f64,
    z_extent_m: f64,
) -> f64 {
    let zc = (magnet.z0_m + magnet.z1_m) / 2.0;
    let [r0, r1] = tube;
    let integral = integrate(r0, r1, 2, 8, |r| {
        2.0 * PI
            * r
            * integrate(zc - z_extent_m, zc + z_extent_m, 40, 8, |z| {
                magnet.field_t(r, z).0.powi(2)
            })
    });
    sigma_s_per_m * integral
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elliptic_integrals_match_tables() {
        // A&S Table 17.1 / 17.5: K(0.5) = 1.8540747, E(0.5) = 1.3506439.
        let (k, e) = ellipke(0.5);
        assert!((k - 1.854_074_677).abs() < 1e-8 && (e - 1.350_643_881).abs() < 1e-8);
        let (k0, e0) = ellipke(0.0);
        assert!((k0 - PI / 2.0).abs() < 1e-12 && (e0 - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_loops_field_on_its_axis_is_the_textbook_one() {
        // B_z(0, z) = µ0 I a² / (2 (a² + z²)^{3/2}).
        let (a, i) = (0.03, 2.0);
        for z in [0.0, 0.01, 0.05] {
            let (_, bz) = loop_field_t(a, i, 1e-7, z);
            let want = MU0 * i * a * a / (2.0 * (a * a + z * z).powf(1.5));
            assert!((bz / want - 1.0).abs() < 1e-5, "z {z}: {bz} vs {want}");
        }
    }

    #[test]
    fn distant_loops_couple_as_dipoles() {
        // M → µ0 π a² b² / (2 d³) far apart.
        let (a, b, d) = (0.01, 0.02, 1.0);
        let want = MU0 * PI * a * a * b * b / (2.0 * d * d * d);
        assert!((loop_mutual_inductance_h(a, b, d) / want - 1.0).abs() < 1e-3);
    }

    #[test]
    fn the_filament_sum_agrees_with_wheeler_where_wheeler_is_good() {
        // 6a = 9b = 10c: Wheeler's formula is within about 1%.
        let (a, b, c) = (0.0225, 0.015, 0.0135);
        let l = coil_self_inductance_h(a - c / 2.0, a + c / 2.0, b, 100.0, 20);
        let w = wheeler_inductance_h(a, b, c, 100.0);
        assert!((l / w - 1.0).abs() < 0.015, "{l} vs {w}");
    }
}
