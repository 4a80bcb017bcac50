//! The GetDP problem file of a [`Model`]: 2D axisymmetric magnetostatics in the vector
//! potential (`a` perpendicular to the (r, z) plane, Jacobian `VolAxiSqu`), nonlinear iron by
//! Newton–Raphson on ν(B²), magnets as remanence, coils as imposed ampere-turns, and for
//! conductors that move along z (invariant in z, so the problem is static in the frame of the
//! magnets) the motional term `σ v × B`. What it prints, one number per line: each coil's flux
//! linkage, the axial force on what lies inside the force band, the eddy-current power.

use crate::gmsh::{region_tag, AIR_TAG, AXIS_TAG, FORCE_BAND_TAG, OUTER_TAG};
use crate::model::{Material, Model};
use std::fmt::Write;

/// What drives one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    /// Whether the magnets are magnetised (false: their remanence is 0, as in an inductance
    /// problem without them).
    pub magnets: bool,
    /// The current in each coil (A, per turn), by coil index; missing coils carry none.
    pub coil_currents_a: Vec<f64>,
    /// The axial velocity of the moving regions relative to the frame (m/s).
    pub velocity_mps: f64,
}

impl Drive {
    /// The magnets alone: no current, nothing moving.
    pub fn magnets() -> Self {
        Drive {
            magnets: true,
            coil_currents_a: Vec::new(),
            velocity_mps: 0.0,
        }
    }
}

/// The file names the problem prints to (in its working folder).
pub const FLUX_FILE: &str = "flux_linkage.txt";
/// The axial force.
pub const FORCE_FILE: &str = "force.txt";
/// The eddy-current power.
pub const POWER_FILE: &str = "eddy_power.txt";
/// The nonlinear iterations (one line each).
pub const ITER_FILE: &str = "iterations.txt";

fn group(names: &[String]) -> String {
    format!("Region[{{{}}}]", names.join(", "))
}

/// The `.pro` text of `model` driven by `drive`. `nl_tol` is the Newton loop's relative residual.
pub fn pro(model: &Model, drive: &Drive, nl_tol: f64, nl_iter_max: usize) -> String {
    let mut s = String::new();
    let mut linear = vec![AIR_TAG.to_string()];
    if model.force_band_m.is_some() {
        linear.push(FORCE_BAND_TAG.to_string());
    }
    let (mut magnets, mut iron, mut coils, mut moving, mut all) =
        (vec![], vec![], vec![], vec![], linear.clone());
    let mut functions = String::new();
    let mut curves: Vec<&crate::materials::BhCurve> = Vec::new();
    for (i, r) in model.rects.iter().enumerate() {
        let tag = region_tag(i);
        all.push(tag.to_string());
        let sigma = match &r.material {
            Material::Air => {
                linear.push(tag.to_string());
                0.0
            }
            Material::Magnet {
                remanence_t,
                recoil_mu_r,
            } => {
                linear.push(tag.to_string());
                magnets.push(tag.to_string());
                let br = if drive.magnets { *remanence_t } else { 0.0 };
                let _ = writeln!(functions, "  nu[Region[{tag}]] = 1/(mu0*{recoil_mu_r:e});");
                let _ = writeln!(functions, "  br[Region[{tag}]] = Vector[0, {br:e}, 0];");
                0.0
            }
            Material::Iron {
                curve,
                conductivity_s_per_m,
            } => {
                iron.push(tag.to_string());
                if !curves.iter().any(|c| c.name == curve.name) {
                    curves.push(curve);
                }
                let n = curve.name;
                let _ = writeln!(functions, "  nu[Region[{tag}]] = {n}_nu[$1];");
                let _ = writeln!(functions, "  dhdb[Region[{tag}]] = {n}_dhdb[$1];");
                *conductivity_s_per_m
            }
            Material::Conductor {
                conductivity_s_per_m,
            } => {
                linear.push(tag.to_string());
                *conductivity_s_per_m
            }
            Material::Coil { index, turns } => {
                linear.push(tag.to_string());
                coils.push(tag.to_string());
                let i_a = drive.coil_currents_a.get(*index).copied().unwrap_or(0.0);
                let _ = writeln!(
                    functions,
                    "  tpa[Region[{tag}]] = {:e};",
                    turns / r.area_m2()
                );
                // The plane's third axis is e_r × e_z = −e_φ: a current right-handed about +z is −z.
                let _ = writeln!(
                    functions,
                    "  js0[Region[{tag}]] = Vector[0, 0, {:e}];",
                    -turns * i_a / r.area_m2()
                );
                0.0
            }
        };
        if r.moving && sigma > 0.0 {
            moving.push(tag.to_string());
            let _ = writeln!(functions, "  sigma[Region[{tag}]] = {sigma:e};");
        }
    }
    let _ = writeln!(s, "// written by recd fe");
    let _ = writeln!(s, "Group {{");
    let _ = writeln!(s, "  Vol = {};", group(&all));
    let _ = writeln!(s, "  Lin = {};", group(&linear));
    let _ = writeln!(s, "  NL = {};", group(&iron));
    let _ = writeln!(s, "  Mag = {};", group(&magnets));
    let _ = writeln!(s, "  Coils = {};", group(&coils));
    let _ = writeln!(s, "  Moving = {};", group(&moving));
    let _ = writeln!(s, "  Band = Region[{{{FORCE_BAND_TAG}}}];");
    let _ = writeln!(s, "  Dirichlet = Region[{{{AXIS_TAG}, {OUTER_TAG}}}];");
    let _ = writeln!(s, "}}");
    let _ = writeln!(s, "Function {{");
    let _ = writeln!(s, "  mu0 = 4e-7*Pi;");
    let _ = writeln!(s, "  nu[Region[{{{}}}]] = 1/mu0;", {
        let mut air = vec![AIR_TAG.to_string(), FORCE_BAND_TAG.to_string()];
        for (i, r) in model.rects.iter().enumerate() {
            if matches!(
                r.material,
                Material::Air | Material::Conductor { .. } | Material::Coil { .. }
            ) {
                air.push(region_tag(i).to_string());
            }
        }
        air.join(", ")
    });
    for c in &curves {
        let n = c.name;
        let list: Vec<String> = c
            .nu_of_b2()
            .iter()
            .map(|(b2, nu)| format!("{b2:e}, {nu:e}"))
            .collect();
        let _ = writeln!(s, "  {n}_nu_b2() = {{{}}};", list.join(", "));
        let _ = writeln!(
            s,
            "  {n}_nu[] = InterpolationLinear[SquNorm[$1]]{{{n}_nu_b2()}};"
        );
        let _ = writeln!(
            s,
            "  {n}_dnudb2[] = dInterpolationLinear[SquNorm[$1]]{{{n}_nu_b2()}};"
        );
        let _ = writeln!(
            s,
            "  {n}_dhdb[] = TensorDiag[1,1,1] * {n}_nu[$1#1] + 2 * {n}_dnudb2[#1] * SquDyadicProduct[#1];"
        );
    }
    s.push_str(&functions);
    let _ = writeln!(s, "  vel[] = Vector[0, {:e}, 0];", drive.velocity_mps);
    let _ = writeln!(s, "}}");
    s.push_str(BODY_HEAD);
    let _ = writeln!(s, "Formulation {{ {{ Name MS; Type FemEquation;");
    let _ = writeln!(
        s,
        "  Quantity {{ {{ Name a; Type Local; NameOfSpace Ha; }} }}"
    );
    let _ = writeln!(s, "  Equation {{");
    let term = |s: &mut String, t: &str, region: &str| {
        let _ = writeln!(
            s,
            "    Galerkin {{ [ {t} ]; In {region}; Jacobian Jac; Integration Gi; }}"
        );
    };
    term(&mut s, "nu[] * Dof{d a}, {d a}", "Lin");
    if !iron.is_empty() {
        term(&mut s, "nu[{d a}] * {d a}, {d a}", "NL");
        term(&mut s, "dhdb[{d a}] * Dof{d a}, {d a}", "NL");
        term(&mut s, "-dhdb[{d a}] * {d a}, {d a}", "NL");
    }
    if !magnets.is_empty() {
        term(&mut s, "-nu[] * br[], {d a}", "Mag");
    }
    if !coils.is_empty() {
        term(&mut s, "-js0[], {a}", "Coils");
    }
    if !moving.is_empty() && drive.velocity_mps != 0.0 {
        term(&mut s, "-sigma[] * (vel[] /\\ Dof{d a}), {a}", "Moving");
    }
    let _ = writeln!(s, "  }} }} }}");
    let nonlinear = !iron.is_empty();
    let _ = writeln!(
        s,
        "Resolution {{ {{ Name R; System {{ {{ Name S; NameOfFormulation MS; }} }}"
    );
    let _ = writeln!(s, "  Operation {{");
    let _ = writeln!(s, "    InitSolution[S]; Generate[S]; Solve[S];");
    if nonlinear {
        let _ = writeln!(
            s,
            "    Generate[S]; GetResidual[S, $res0]; Evaluate[$res = $res0, $iter = 0];"
        );
        let _ = writeln!(
            s,
            "    Print[{{$iter, $res / $res0}}, Format \"%g %e\", File > \"{ITER_FILE}\"];"
        );
        let _ = writeln!(
            s,
            "    While[$res0 > 0 && $res / $res0 > {nl_tol:e} && $iter < {nl_iter_max}] {{"
        );
        let _ = writeln!(
            s,
            "      Solve[S]; Generate[S]; GetResidual[S, $res]; Evaluate[$iter = $iter + 1];"
        );
        let _ = writeln!(
            s,
            "      Print[{{$iter, $res / $res0}}, Format \"%g %e\", File > \"{ITER_FILE}\"];"
        );
        let _ = writeln!(s, "    }}");
    }
    let _ = writeln!(s, "    SaveSolution[S];");
    let _ = writeln!(s, "  }} }} }}");
    let _ = writeln!(
        s,
        "PostProcessing {{ {{ Name P; NameOfFormulation MS; Quantity {{"
    );
    let _ = writeln!(
        s,
        "  {{ Name az; Value {{ Local {{ [ CompZ[{{a}}] ]; In Vol; Jacobian Jac; }} }} }}"
    );
    if !coils.is_empty() {
        s.push_str(POST_PSI);
    }
    if model.force_band_m.is_some() {
        s.push_str(POST_FORCE);
    }
    if !moving.is_empty() {
        s.push_str(POST_POWER);
    }
    let _ = writeln!(s, "}} }} }}");
    let _ = writeln!(
        s,
        "PostOperation {{ {{ Name O; NameOfPostProcessing P; Operation {{"
    );
    for c in &coils {
        let _ = writeln!(
            s,
            "  Print[ psi[Region[{c}]], OnGlobal, Format Table, File > \"{FLUX_FILE}\" ];"
        );
    }
    if model.force_band_m.is_some() {
        let (ra, rb) = model.force_band_m.unwrap_or_default();
        let _ = writeln!(
            s,
            "  Print[ band_stress[Band], OnGlobal, Format Table, File \"{FORCE_FILE}\" ]; // ÷ {:e} m",
            rb - ra
        );
    }
    if !moving.is_empty() {
        let _ = writeln!(
            s,
            "  Print[ eddy_power[Moving], OnGlobal, Format Table, File \"{POWER_FILE}\" ];"
        );
    }
    let _ = writeln!(s, "}} }} }}");
    s
}

const BODY_HEAD: &str = r#"Constraint { { Name A0; Case { { Region Dirichlet; Value 0; } } } }
Jacobian { { Name Jac; Case { { Region All; Jacobian VolAxiSqu; } } } }
Integration { { Name Gi; Case { { Type Gauss; Case {
  { GeoElement Triangle; NumberOfPoints 4; } { GeoElement Quadrangle; NumberOfPoints 4; }
  { GeoElement Line; NumberOfPoints 4; } } } } } }
FunctionSpace { { Name Ha; Type Form1P;
  BasisFunction { { Name se; NameOfCoef ae; Function BF_PerpendicularEdge; Support Vol; Entity NodesOf[All]; } }
  Constraint { { NameOfCoef ae; EntityType NodesOf; NameOfConstraint A0; } } } }
"#;

// `VolAxiSqu` integrates with the factor r (per radian): the 2π is written out. The flux linkage
// of a coil (right-handed about +z) is its turns per area times ∫ 2π r a_φ over its
// cross-section, a_φ = −CompZ[a]; the band's integral of
// B_r·B_z/μ0 times 2π r, divided by the band's width (in the caller), is Arkkio's axial force; the
// eddy-current power is ∫ σ |v × B|² over the moving conductors.
const POST_PSI: &str = "  { Name psi; Value { Integral { [ -2*Pi * tpa[] * CompZ[{a}] ]; In Coils; Jacobian Jac; Integration Gi; } } }\n";
const POST_FORCE: &str = "  { Name band_stress; Value { Integral { [ 2*Pi * CompX[{d a}] * CompY[{d a}] / mu0 ]; In Band; Jacobian Jac; Integration Gi; } } }\n";
const POST_POWER: &str = "  { Name eddy_power; Value { Integral { [ 2*Pi * sigma[] * SquNorm[vel[] /\\ {d a}] ]; In Moving; Jacobian Jac; Integration Gi; } } }\n";

/// Reads a table GetDP printed with `Format Table` for a global quantity: the last number of
/// each non-empty line.
pub fn read_values(text: &str) -> Option<Vec<f64>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().last()?.parse::<f64>().ok())
        .collect()
}
