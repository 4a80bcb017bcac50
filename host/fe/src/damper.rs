//! The REC damper as an FE model: the geometry file (`data/rec-damper.toml`, every value with
//! its source) and the layout it implies, as a [`Model`] at a given piston position.
//!
//! Layout (paper section 2, Fig. 1), from the axis out: a non-magnetic rod; the piston, a stack
//! of axially magnetised NdFeB rings (alternating) between Armco iron poles, a pole at each end;
//! the air gap; the three-phase coils, each a third of a pitch high, against the back iron; the
//! Armco back iron; the SAE 4340 outer tube. The electrical period is two pitches (the magnets
//! alternate), so three coils per pitch are 60° apart; connected A, −C, B, −A, C, −B they make
//! three phases 120° apart. The tubes run the air box's whole height: the stator is invariant
//! along z, so in the piston's frame the eddy-current problem is static.

use crate::error::FeError;
use crate::materials::BhCurve;
use crate::model::{Material, MeshSizes, Model, Rect};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::Path;

/// The shipped geometry file.
pub const SHIPPED_GEOMETRY: &str = include_str!("../data/rec-damper.toml");

/// The piston's section of the geometry file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Piston {
    /// Piston length (the denominator of ζ).
    pub length_mm: f64,
    /// Pitch / piston length.
    pub zeta: f64,
    /// Iron-pole height / pitch.
    pub pole_ratio: f64,
    /// Inner radius of the rings (the rod's radius).
    pub inner_radius_mm: f64,
    /// Radial clearance piston–coils.
    pub air_gap_mm: f64,
    /// Magnet remanence.
    pub remanence_t: f64,
    /// Magnet recoil permeability.
    pub recoil_mu_r: f64,
    /// The iron poles' B–H curve.
    pub pole_material: String,
    /// Modules in the damper: this piston and its stator, repeated along the axis with
    /// non-magnetic spacers between them, each phase's coils of all modules in series.
    pub modules: u32,
}

/// The stator's section of the geometry file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stator {
    /// Outer radius of the outer tube.
    pub outer_radius_mm: f64,
    /// Outer tube wall.
    pub tube_thickness_mm: f64,
    /// The outer tube's B–H curve.
    pub tube_material: String,
    /// Back-iron wall.
    pub back_iron_thickness_mm: f64,
    /// The back iron's B–H curve.
    pub back_iron_material: String,
    /// Coils per phase beyond the piston's pitches.
    pub extra_pitches: u32,
    /// Copper wire diameter.
    pub wire_diameter_mm: f64,
    /// Copper area / winding area.
    pub packing_factor: f64,
    /// Wires wound together in parallel ("in hand"): each turn is this many strands, so at the
    /// same phase resistance the coil has this many times the turns (and the square of it in
    /// copper area).
    pub strands_in_hand: u32,
    /// Phase resistance the winding is designed for.
    pub phase_resistance_ohm: f64,
    /// Copper resistivity.
    pub copper_resistivity_ohm_m: f64,
}

/// Conductivities of the soft magnetic materials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conductivity {
    /// Armco.
    pub armco_s_per_m: f64,
    /// SAE 4340.
    pub sae4340_s_per_m: f64,
}

/// The geometry file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// The moving part.
    pub piston: Piston,
    /// The fixed part.
    pub stator: Stator,
    /// Conductivities.
    pub conductivity: Conductivity,
}

/// How fine the mesh is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshLevel {
    /// For CI: 0.8 mm elements in the machine.
    Coarse,
    /// 0.4 mm.
    Medium,
    /// 0.2 mm, for results.
    Fine,
}

impl MeshLevel {
    /// Element size in the machine.
    pub fn near_m(self) -> f64 {
        match self {
            MeshLevel::Coarse => 0.8e-3,
            MeshLevel::Medium => 0.4e-3,
            MeshLevel::Fine => 0.2e-3,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            MeshLevel::Coarse => "coarse",
            MeshLevel::Medium => "medium",
            MeshLevel::Fine => "fine",
        }
    }
}

impl std::str::FromStr for MeshLevel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "coarse" => Ok(MeshLevel::Coarse),
            "medium" => Ok(MeshLevel::Medium),
            "fine" => Ok(MeshLevel::Fine),
            _ => Err(format!("unknown mesh level `{s}` (coarse, medium or fine)")),
        }
    }
}

/// One of the three phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Phase {
    /// Phase A.
    A,
    /// Phase B.
    B,
    /// Phase C.
    C,
}

/// Phase index 0, 1, 2.
impl Phase {
    /// The phases in order.
    pub const ALL: [Phase; 3] = [Phase::A, Phase::B, Phase::C];
    /// 0, 1, 2.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// What the geometry implies: every derived dimension (metres) and the winding.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Layout {
    /// Pitch τ_p = ζ·length.
    pub pitch_m: f64,
    /// Iron-pole height.
    pub pole_height_m: f64,
    /// Magnet height.
    pub magnet_height_m: f64,
    /// Number of magnets (poles: one more).
    pub magnets: usize,
    /// Height of the magnet/pole stack.
    pub stack_m: f64,
    /// Inner radius of the rings.
    pub ring_inner_m: f64,
    /// Outer radius of the rings.
    pub ring_outer_m: f64,
    /// Inner radius of the coils.
    pub coil_inner_m: f64,
    /// Outer radius of the coils (the back iron's inner radius).
    pub coil_outer_m: f64,
    /// Outer radius of the back iron (the tube's inner radius).
    pub back_iron_outer_m: f64,
    /// Outer radius of the tube.
    pub outer_m: f64,
    /// Coil height (pitch / 3).
    pub coil_height_m: f64,
    /// Coils per phase.
    pub coils_per_phase: usize,
    /// Turns per coil.
    pub turns_per_coil: u32,
    /// Strands in hand per turn.
    pub strands_in_hand: u32,
    /// Modules in series.
    pub modules: usize,
    /// The phase resistance of that winding at 20 °C, all modules in series.
    pub phase_resistance_ohm: f64,
    /// Each coil's phase and winding sense (+1 or −1), bottom to top.
    pub coils: Vec<(Phase, f64)>,
}

/// The winding that realises the phase resistance: turns per coil (whole), the radial build they
/// need at the packing factor, and the resistance they give. The phase's coils are in series,
/// each turn `k` strands in parallel: `R = n_coils·N·2π·r_mean·ρ/(k·A_wire)`, the mean radius
/// depending on the build (a few passes); the build holds `N·k` wires. `share`: the part of the
/// phase resistance one module's coils take.
fn winding(
    s: &Stator,
    share: f64,
    coil_outer: f64,
    coil_height: f64,
    coils_per_phase: usize,
) -> (f64, f64, f64) {
    let mm = 1e-3;
    let wire_area = PI / 4.0 * (s.wire_diameter_mm * mm).powi(2);
    let strands = s.strands_in_hand as f64;
    let ohm_per_turn = |build: f64| {
        2.0 * PI * (coil_outer - build / 2.0) * s.copper_resistivity_ohm_m / (strands * wire_area)
    };
    let (mut build, mut turns) = (0.0, 1.0);
    for _ in 0..5 {
        turns = (share * s.phase_resistance_ohm / (coils_per_phase as f64 * ohm_per_turn(build)))
            .round()
            .max(1.0);
        build = turns * strands * wire_area / (s.packing_factor * coil_height);
    }
    (
        turns,
        build,
        coils_per_phase as f64 * turns * ohm_per_turn(build),
    )
}

fn positive(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("`{name}` must be a positive number, got {v}"))
    }
}

impl Geometry {
    /// The shipped geometry.
    pub fn shipped() -> Geometry {
        // The shipped file is part of the build and checked by a test.
        toml::from_str(SHIPPED_GEOMETRY).unwrap_or_else(|e| panic!("data/rec-damper.toml: {e}"))
    }

    /// A geometry from a parsed TOML table (a sweep's base file with its keys set), checked as
    /// [`Geometry::read`] checks a file; the error names the key.
    pub fn from_table(table: toml::Table) -> Result<Geometry, String> {
        let g: Geometry = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())?;
        g.layout()?;
        Ok(g)
    }

    /// Reads and checks a geometry file.
    pub fn read(path: &Path) -> Result<Geometry, FeError> {
        let bad = |message: String| FeError::Geometry {
            path: path.to_path_buf(),
            message,
        };
        let text = recd_engine::files::read_text(path)?;
        let g: Geometry = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        g.layout().map_err(bad)?;
        Ok(g)
    }

    fn curve(name: &str, key: &str) -> Result<BhCurve, String> {
        BhCurve::by_name(name)
            .ok_or_else(|| format!("`{key}`: unknown material `{name}` (armco or sae4340)"))
    }

    fn conductivity_of(&self, name: &str) -> f64 {
        match name {
            "sae4340" => self.conductivity.sae4340_s_per_m,
            _ => self.conductivity.armco_s_per_m,
        }
    }

    /// Every value in its range, every material known (naming the key).
    fn check_values(&self) -> Result<(), String> {
        let (p, s) = (&self.piston, &self.stator);
        for (k, v) in [
            ("piston.length_mm", p.length_mm),
            ("piston.zeta", p.zeta),
            ("piston.pole_ratio", p.pole_ratio),
            ("piston.inner_radius_mm", p.inner_radius_mm),
            ("piston.air_gap_mm", p.air_gap_mm),
            ("piston.recoil_mu_r", p.recoil_mu_r),
            ("stator.outer_radius_mm", s.outer_radius_mm),
            ("stator.tube_thickness_mm", s.tube_thickness_mm),
            ("stator.back_iron_thickness_mm", s.back_iron_thickness_mm),
            ("stator.wire_diameter_mm", s.wire_diameter_mm),
            ("stator.packing_factor", s.packing_factor),
            ("stator.phase_resistance_ohm", s.phase_resistance_ohm),
            (
                "stator.copper_resistivity_ohm_m",
                s.copper_resistivity_ohm_m,
            ),
            (
                "conductivity.armco_s_per_m",
                self.conductivity.armco_s_per_m,
            ),
            (
                "conductivity.sae4340_s_per_m",
                self.conductivity.sae4340_s_per_m,
            ),
        ] {
            positive(k, v)?;
        }
        // A damper, not a building: lengths bound the mesh (and the solver's memory).
        for (k, v, max) in [
            ("piston.length_mm", p.length_mm, 1000.0),
            ("stator.outer_radius_mm", s.outer_radius_mm, 250.0),
            ("stator.wire_diameter_mm", s.wire_diameter_mm, 5.0),
            ("piston.air_gap_mm", p.air_gap_mm, 20.0),
            ("piston.recoil_mu_r", p.recoil_mu_r, 10.0),
        ] {
            if v > max {
                return Err(format!("`{k}` = {v} is above {max}"));
            }
        }
        if !(1..=8).contains(&p.modules) {
            return Err(format!(
                "`piston.modules` must be 1 to 8, got {}",
                p.modules
            ));
        }
        if !(1..=64).contains(&s.strands_in_hand) {
            return Err(format!(
                "`stator.strands_in_hand` must be 1 to 64, got {}",
                s.strands_in_hand
            ));
        }
        if s.wire_diameter_mm < 0.05 {
            return Err("`stator.wire_diameter_mm` must be at least 0.05 mm".into());
        }
        if !(p.remanence_t.is_finite() && p.remanence_t.abs() <= 2.0) {
            return Err(format!(
                "`piston.remanence_t` must be within ±2 T, got {}",
                p.remanence_t
            ));
        }
        if !(p.zeta < 1.0 && p.pole_ratio < 1.0 && s.packing_factor <= 0.907) {
            return Err("`piston.zeta` and `piston.pole_ratio` must be below 1, `stator.packing_factor` at most 0.907 (hexagonal packing)".into());
        }
        Self::curve(&p.pole_material, "piston.pole_material")?;
        Self::curve(&s.tube_material, "stator.tube_material")?;
        Self::curve(&s.back_iron_material, "stator.back_iron_material")?;
        Ok(())
    }

    /// The derived layout, or what is wrong with the file (naming the key).
    pub fn layout(&self) -> Result<Layout, String> {
        self.check_values()?;
        let (p, s) = (&self.piston, &self.stator);
        let mm = 1e-3;
        let pitch = p.zeta * p.length_mm * mm;
        let pole = p.pole_ratio * pitch;
        let magnets = (((p.length_mm * mm - pole) / pitch).floor() as usize).max(1);
        if magnets > 40 {
            return Err(format!(
                "{magnets} magnets: `piston.zeta` too small for an FE model"
            ));
        }
        // Features the mesh must resolve: at least 0.5 mm (the fine level's element is 0.2 mm).
        for (what, v) in [
            ("iron pole", pole),
            ("magnet", pitch - pole),
            ("coil", pitch / 3.0),
            ("back iron", s.back_iron_thickness_mm * mm),
            ("outer tube", s.tube_thickness_mm * mm),
        ] {
            if v < 0.5e-3 {
                return Err(format!(
                    "the {what} would be {:.3} mm: at least 0.5 mm, for the mesh (`piston.zeta`, `piston.pole_ratio` or the thicknesses)",
                    v / mm
                ));
            }
        }
        let outer = s.outer_radius_mm * mm;
        let back_iron_outer = outer - s.tube_thickness_mm * mm;
        let coil_outer = back_iron_outer - s.back_iron_thickness_mm * mm;
        let coil_height = pitch / 3.0;
        let coils_per_phase = magnets + s.extra_pitches as usize;
        let modules = p.modules as f64;
        let (turns, build, module_resistance_ohm) =
            winding(s, 1.0 / modules, coil_outer, coil_height, coils_per_phase);
        let coil_inner = coil_outer - build;
        let ring_outer = coil_inner - p.air_gap_mm * mm;
        let ring_inner = p.inner_radius_mm * mm;
        if ring_outer <= ring_inner + 1e-3 {
            return Err(format!(
                "the rings would be {:.2} mm thick: the stator leaves no room for the piston",
                (ring_outer - ring_inner) / mm
            ));
        }
        const PATTERN: [(Phase, f64); 6] = [
            (Phase::A, 1.0),
            (Phase::C, -1.0),
            (Phase::B, 1.0),
            (Phase::A, -1.0),
            (Phase::C, 1.0),
            (Phase::B, -1.0),
        ];
        let coils = (0..3 * coils_per_phase).map(|k| PATTERN[k % 6]).collect();
        Ok(Layout {
            pitch_m: pitch,
            pole_height_m: pole,
            magnet_height_m: pitch - pole,
            magnets,
            stack_m: magnets as f64 * pitch + pole,
            ring_inner_m: ring_inner,
            ring_outer_m: ring_outer,
            coil_inner_m: coil_inner,
            coil_outer_m: coil_outer,
            back_iron_outer_m: back_iron_outer,
            outer_m: outer,
            coil_height_m: coil_height,
            coils_per_phase,
            turns_per_coil: turns as u32,
            strands_in_hand: s.strands_in_hand,
            modules: p.modules as usize,
            phase_resistance_ohm: modules * module_resistance_ohm,
            coils,
        })
    }

    /// The piston's rectangles, bottom to top: pole, magnet, pole, …, pole, the magnets
    /// alternating.
    fn piston_rects(&self, l: &Layout, position_m: f64) -> Vec<Rect> {
        let p = &self.piston;
        let pole_curve = Self::curve(&p.pole_material, "").unwrap_or(crate::materials::ARMCO);
        let mut rects = Vec::new();
        // The stack, bottom to top: pole, magnet, pole, …, pole.
        let mut z = position_m - l.stack_m / 2.0;
        for k in 0..=l.magnets {
            rects.push(Rect::new(
                l.ring_inner_m,
                l.ring_outer_m,
                z,
                z + l.pole_height_m,
                Material::Iron {
                    curve: pole_curve.clone(),
                    conductivity_s_per_m: self.conductivity_of(&p.pole_material),
                },
            ));
            z += l.pole_height_m;
            if k < l.magnets {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                rects.push(Rect::new(
                    l.ring_inner_m,
                    l.ring_outer_m,
                    z,
                    z + l.magnet_height_m,
                    Material::Magnet {
                        remanence_t: sign * p.remanence_t,
                        recoil_mu_r: p.recoil_mu_r,
                    },
                ));
                z += l.magnet_height_m;
            }
        }
        rects
    }

    /// The FE model with the piston displaced by `position_m` from centre, meshed at `level`;
    /// `moving_stator`: the tubes are the moving conductors (the eddy-current problem).
    pub fn model(
        &self,
        layout: &Layout,
        position_m: f64,
        level: MeshLevel,
        moving_stator: bool,
    ) -> Model {
        let (p, s) = (&self.piston, &self.stator);
        let l = layout;
        let mut rects = self.piston_rects(l, position_m);
        let coil_stack = l.coils.len() as f64 * l.coil_height_m;
        for k in 0..l.coils.len() {
            let z0 = -coil_stack / 2.0 + k as f64 * l.coil_height_m;
            rects.push(Rect::new(
                l.coil_inner_m,
                l.coil_outer_m,
                z0,
                z0 + l.coil_height_m,
                Material::Coil {
                    index: k,
                    turns: l.turns_per_coil as f64,
                },
            ));
        }
        let box_r = 3.0 * l.outer_m;
        let box_z = coil_stack.max(l.stack_m + 2.0 * position_m.abs()) / 2.0 + 3.0 * l.outer_m;
        for (r0, r1, name) in [
            (l.coil_outer_m, l.back_iron_outer_m, &s.back_iron_material),
            (l.back_iron_outer_m, l.outer_m, &s.tube_material),
        ] {
            let mut tube = Rect::new(
                r0,
                r1,
                -box_z,
                box_z,
                Material::Iron {
                    curve: Self::curve(name, "").unwrap_or(crate::materials::ARMCO),
                    conductivity_s_per_m: self.conductivity_of(name),
                },
            );
            tube.moving = moving_stator;
            rects.push(tube);
        }
        let g = p.air_gap_mm * 1e-3;
        Model {
            rects,
            box_r_m: box_r,
            box_z_m: box_z,
            force_band_m: Some((l.ring_outer_m + 0.25 * g, l.ring_outer_m + 0.75 * g)),
            mesh: MeshSizes {
                near_m: level.near_m(),
                far_m: 10.0 * level.near_m().max(1e-3),
                refine_r_m: l.outer_m + 2e-3,
                refine_z_m: coil_stack.max(l.stack_m) / 2.0 + l.pitch_m,
                grading_m: 2.0 * l.outer_m,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_geometry_is_the_papers() {
        let g = Geometry::shipped();
        let l = g.layout().expect("layout");
        // ζ = 0.18 of 100 mm: an 18 mm pitch, the paper's 4.5 mm amplitude a quarter of it.
        assert!((l.pitch_m - 0.018).abs() < 1e-12);
        assert!((l.pole_height_m / l.pitch_m - 0.27).abs() < 1e-12);
        assert!((l.coil_height_m - 0.006).abs() < 1e-12);
        // 81.2 mm outside, a 1.6 mm tube.
        assert!((2.0 * l.outer_m - 0.0812).abs() < 1e-12);
        // The winding realises R_i = 16.667 Ω to within one turn per coil.
        let per_turn = l.phase_resistance_ohm / (l.turns_per_coil as f64);
        assert!(
            (l.phase_resistance_ohm - 16.667).abs() <= per_turn / 2.0 + 1e-9,
            "{l:?}"
        );
        let m = g.model(&l, 0.004, MeshLevel::Coarse, false);
        m.check().expect("a valid model");
        assert_eq!(m.coils().len(), 3 * l.coils_per_phase);
    }
}
