//! An axisymmetric FE model as the solvers see it: rectangles in the (r, z) half plane, each a
//! region of one material, inside a box of air. The damper (`damper.rs`) and the analytic test
//! cases build one; `gmsh.rs` meshes it, `getdp.rs` writes the problems on it.

use crate::materials::BhCurve;

/// What a rectangle is made of.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    /// Air, or any non-magnetic non-conductor (the piston rod, the coil bobbin).
    Air,
    /// A permanent magnet magnetised along z: remanence (signed, + is +z) and recoil
    /// permeability.
    Magnet {
        /// Remanent flux density along +z (negative for a magnet pointing down).
        remanence_t: f64,
        /// Relative recoil permeability.
        recoil_mu_r: f64,
    },
    /// Soft iron with a nonlinear B–H curve, and the conductivity its eddy currents see.
    Iron {
        /// The initial magnetisation curve.
        curve: BhCurve,
        /// Electrical conductivity.
        conductivity_s_per_m: f64,
    },
    /// A linear non-magnetic conductor (an analytic test's copper tube).
    Conductor {
        /// Electrical conductivity.
        conductivity_s_per_m: f64,
    },
    /// One coil: stranded (no eddy currents), `turns` turns in series over its cross-section.
    Coil {
        /// Which coil (0-based, in the order of [`Model::coils`]).
        index: usize,
        /// Number of turns.
        turns: f64,
    },
}

/// One region: `r0 ≤ r ≤ r1`, `z0 ≤ z ≤ z1` (metres), of one material.
#[derive(Debug, Clone, PartialEq)]
pub struct Rect {
    /// Inner radius.
    pub r0_m: f64,
    /// Outer radius.
    pub r1_m: f64,
    /// Lower end.
    pub z0_m: f64,
    /// Upper end.
    pub z1_m: f64,
    /// What it is made of.
    pub material: Material,
    /// Whether it moves relative to the frame the problem is solved in (the stator tubes in the
    /// piston's frame: the eddy-current problem's `σ v × B` term applies to it).
    pub moving: bool,
}

impl Rect {
    /// A fixed region.
    pub fn new(r0_m: f64, r1_m: f64, z0_m: f64, z1_m: f64, material: Material) -> Self {
        Rect {
            r0_m,
            r1_m,
            z0_m,
            z1_m,
            material,
            moving: false,
        }
    }

    /// Its area in the (r, z) plane.
    pub fn area_m2(&self) -> f64 {
        (self.r1_m - self.r0_m) * (self.z1_m - self.z0_m)
    }

    fn overlaps(&self, o: &Rect) -> bool {
        let eps = 1e-12;
        self.r0_m < o.r1_m - eps
            && o.r0_m < self.r1_m - eps
            && self.z0_m < o.z1_m - eps
            && o.z0_m < self.z1_m - eps
    }
}

/// Element sizes: `near_m` inside the refined box (the machine), growing to `far_m` at the
/// boundary of the air box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshSizes {
    /// Element size in the refined box.
    pub near_m: f64,
    /// Element size far from it.
    pub far_m: f64,
    /// The refined box: `r ≤ r_m`, `|z| ≤ z_m` (around the machine).
    pub refine_r_m: f64,
    /// Half height of the refined box.
    pub refine_z_m: f64,
    /// Distance over which the size grows from near to far.
    pub grading_m: f64,
}

/// A whole model: the regions, the air box `0 ≤ r ≤ box_r`, `|z| ≤ box_z` around them (the
/// vector potential is 0 on its outer sides and on the axis), an optional radius in the air gap
/// where the axial force is integrated (Maxwell stress on a cylinder through the gap), and the
/// mesh sizes.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The regions (not overlapping).
    pub rects: Vec<Rect>,
    /// Outer radius of the air box.
    pub box_r_m: f64,
    /// Half height of the air box.
    pub box_z_m: f64,
    /// The band of air in the gap where the axial force on everything inside it is integrated
    /// (Arkkio's form of the Maxwell stress: the stress averaged over the band's radii), as
    /// `(inner, outer)` radius; it runs the box's whole height, through air only.
    pub force_band_m: Option<(f64, f64)>,
    /// Element sizes.
    pub mesh: MeshSizes,
}

/// A model that cannot be meshed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A region with a side of zero or negative length, or outside the box.
    #[error("region {index} ({r0_mm:.3}–{r1_mm:.3} mm × {z0_mm:.3}–{z1_mm:.3} mm) is empty or outside the air box")]
    BadRegion {
        /// Its index.
        index: usize,
        /// Inner radius.
        r0_mm: f64,
        /// Outer radius.
        r1_mm: f64,
        /// Lower end.
        z0_mm: f64,
        /// Upper end.
        z1_mm: f64,
    },
    /// Two regions overlap.
    #[error("regions {0} and {1} overlap")]
    Overlap(usize, usize),
    /// The coils are not numbered 0, 1, … in order.
    #[error("coil {0} is out of order (coils must be numbered 0, 1, … as they appear)")]
    CoilOrder(usize),
    /// The force band crosses a region.
    #[error("the force band at r = {0:.3}–{1:.3} mm crosses region {2}")]
    ForceBand(f64, f64, usize),
}

impl Model {
    /// Checks the regions: each inside the box and not empty, none overlapping, the coils in
    /// order, the force band clear of every region.
    pub fn check(&self) -> Result<(), ModelError> {
        let mut next_coil = 0;
        for (i, r) in self.rects.iter().enumerate() {
            let inside = r.r0_m >= 0.0
                && r.r1_m > r.r0_m
                && r.z1_m > r.z0_m
                && r.r1_m < self.box_r_m
                && r.z0_m >= -self.box_z_m
                && r.z1_m <= self.box_z_m;
            let finite = [r.r0_m, r.r1_m, r.z0_m, r.z1_m]
                .iter()
                .all(|v| v.is_finite());
            if !inside || !finite {
                return Err(ModelError::BadRegion {
                    index: i,
                    r0_mm: r.r0_m * 1e3,
                    r1_mm: r.r1_m * 1e3,
                    z0_mm: r.z0_m * 1e3,
                    z1_mm: r.z1_m * 1e3,
                });
            }
            if let Material::Coil { index, .. } = r.material {
                if index != next_coil {
                    return Err(ModelError::CoilOrder(index));
                }
                next_coil += 1;
            }
            if let Some(j) = self.rects[..i].iter().position(|o| o.overlaps(r)) {
                return Err(ModelError::Overlap(j, i));
            }
            if let Some((ra, rb)) = self.force_band_m {
                if r.r0_m < rb && ra < r.r1_m || !(0.0 < ra && ra < rb && rb < self.box_r_m) {
                    return Err(ModelError::ForceBand(ra * 1e3, rb * 1e3, i));
                }
            }
        }
        Ok(())
    }

    /// The coils, in index order: (rect index, turns).
    pub fn coils(&self) -> Vec<(usize, f64)> {
        self.rects
            .iter()
            .enumerate()
            .filter_map(|(i, r)| match r.material {
                Material::Coil { turns, .. } => Some((i, turns)),
                _ => None,
            })
            .collect()
    }
}
