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
    /// Newton from the field at rest: the nonlinear loop runs first without the motional term,
    /// then again with it from that field (a continuation in speed; what a moving solve falls
    /// back on where Newton from the linear field does not converge).
    pub from_rest: bool,
}

impl Drive {
    /// The magnets alone: no current, nothing moving.
    pub fn magnets() -> Self {
        Drive {
            magnets: true,
            coil_currents_a: Vec::new(),
            velocity_mps: 0.0,
            from_rest: false,
        }
    }
}

/// The file names the problem prints to (in its working folder).
pub const FLUX_FILE: &str = "flux_linkage.txt";
/// The axial force.
pub const FORCE_FILE: &str = "force.txt";
/// The eddy-current power.
pub const POWER_FILE: &str = "eddy_power.txt";
/// What starts the line GetDP prints for each Newton iteration (its number, the relative
/// residual).
pub const ITER_MARK: &str = "recd-newton";
/// The same for the loop at rest of a [`Drive::from_rest`] solve (not the solve's convergence:
/// the moving loop after it is).
pub const REST_MARK: &str = "recd-rest";

fn group(names: &[String]) -> String {
    format!("Region[{{{}}}]", names.join(", "))
}

/// The regions of a model by their role in the problem, and the per-region functions.
#[derive(Default)]
struct Regions<'a> {
    all: Vec<String>,
    linear: Vec<String>,
    iron: Vec<String>,
    magnets: Vec<String>,
    coils: Vec<String>,
    moving: Vec<String>,
    curves: Vec<&'a crate::materials::BhCurve>,
    functions: String,
}

impl<'a> Regions<'a> {
    fn of(model: &'a Model, drive: &Drive) -> Self {
        let mut g = Regions::default();
        g.linear.push(AIR_TAG.to_string());
        if model.force_band_m.is_some() {
            g.linear.push(FORCE_BAND_TAG.to_string());
        }
        g.all = g.linear.clone();
        for (i, r) in model.rects.iter().enumerate() {
            let tag = region_tag(i);
            g.all.push(tag.to_string());
            let sigma = g.add(tag, r, drive);
            if r.moving && sigma > 0.0 {
                g.moving.push(tag.to_string());
                let _ = writeln!(g.functions, "  sigma[Region[{tag}]] = {sigma:e};");
            }
        }
        g
    }

    /// Files region `tag` by its material; returns its conductivity.
    fn add(&mut self, tag: usize, r: &'a crate::model::Rect, drive: &Drive) -> f64 {
        let f = &mut self.functions;
        match &r.material {
            Material::Air => {
                self.linear.push(tag.to_string());
                let _ = writeln!(f, "  nu[Region[{tag}]] = 1/mu0;");
                0.0
            }
            Material::Magnet {
                remanence_t,
                recoil_mu_r,
            } => {
                self.linear.push(tag.to_string());
                self.magnets.push(tag.to_string());
                let br = if drive.magnets { *remanence_t } else { 0.0 };
                let _ = writeln!(f, "  nu[Region[{tag}]] = 1/(mu0*{recoil_mu_r:e});");
                let _ = writeln!(f, "  br[Region[{tag}]] = Vector[0, {br:e}, 0];");
                0.0
            }
            Material::Iron {
                curve,
                conductivity_s_per_m,
            } => {
                self.iron.push(tag.to_string());
                if !self.curves.iter().any(|c| c.name == curve.name) {
                    self.curves.push(curve);
                }
                let n = curve.name;
                let _ = writeln!(f, "  nu[Region[{tag}]] = {n}_nu[$1];");
                let _ = writeln!(f, "  dhdb[Region[{tag}]] = {n}_dhdb[$1];");
                *conductivity_s_per_m
            }
            Material::Conductor {
                conductivity_s_per_m,
            } => {
                self.linear.push(tag.to_string());
                let _ = writeln!(f, "  nu[Region[{tag}]] = 1/mu0;");
                *conductivity_s_per_m
            }
            Material::Coil { index, turns } => {
                self.linear.push(tag.to_string());
                self.coils.push(tag.to_string());
                let i_a = drive.coil_currents_a.get(*index).copied().unwrap_or(0.0);
                let _ = writeln!(f, "  nu[Region[{tag}]] = 1/mu0;");
                let _ = writeln!(f, "  tpa[Region[{tag}]] = {:e};", turns / r.area_m2());
                // The plane's third axis is e_r × e_z = −e_φ: a current right-handed about +z
                // is −z.
                let _ = writeln!(
                    f,
                    "  js0[Region[{tag}]] = Vector[0, 0, {:e}];",
                    -turns * i_a / r.area_m2()
                );
                0.0
            }
        }
    }
}

/// The `.pro` text of `model` driven by `drive`. `nl_tol` is the Newton loop's relative residual.
pub fn pro(model: &Model, drive: &Drive, nl_tol: f64, nl_iter_max: usize) -> String {
    let g = Regions::of(model, drive);
    let mut s = String::new();
    let _ = writeln!(s, "// written by recd fe");
    let _ = writeln!(s, "Group {{");
    for (name, list) in [
        ("Vol", &g.all),
        ("Lin", &g.linear),
        ("NL", &g.iron),
        ("Mag", &g.magnets),
        ("Coils", &g.coils),
        ("Moving", &g.moving),
    ] {
        let _ = writeln!(s, "  {name} = {};", group(list));
    }
    let _ = writeln!(s, "  Band = Region[{{{FORCE_BAND_TAG}}}];");
    let _ = writeln!(s, "  Dirichlet = Region[{{{AXIS_TAG}, {OUTER_TAG}}}];");
    let _ = writeln!(s, "}}");
    functions(&mut s, &g, drive);
    s.push_str(BODY_HEAD);
    formulation(&mut s, &g, drive);
    resolution(
        &mut s,
        !g.iron.is_empty(),
        from_rest(&g, drive),
        (nl_tol, nl_iter_max),
    );
    post(&mut s, &g, model);
    s
}

fn functions(s: &mut String, g: &Regions<'_>, drive: &Drive) {
    let _ = writeln!(s, "Function {{");
    let _ = writeln!(s, "  mu0 = 4e-7*Pi;");
    let _ = writeln!(s, "  nu[Region[{{{AIR_TAG}, {FORCE_BAND_TAG}}}]] = 1/mu0;");
    for c in &g.curves {
        let n = c.name;
        let list: Vec<String> = c
            .nu_of_b2()
            .iter()
            .map(|(b2, nu)| format!("{b2:e}, {nu:e}"))
            .collect();
        let _ = writeln!(s, "  {n}_nu_b2() = {{{}}};", list.join(", "));
        let _ = writeln!(
            s,
            "  {n}_nu[] = InterpolationAkima[SquNorm[$1]]{{{n}_nu_b2()}};"
        );
        let _ = writeln!(
            s,
            "  {n}_dnudb2[] = dInterpolationAkima[SquNorm[$1]]{{{n}_nu_b2()}};"
        );
        let _ = writeln!(
            s,
            "  {n}_dhdb[] = TensorDiag[1,1,1] * {n}_nu[$1#1] + 2 * {n}_dnudb2[#1] * SquDyadicProduct[#1];"
        );
    }
    s.push_str(&g.functions);
    let _ = writeln!(s, "  vel[] = Vector[0, {:e}, 0];", drive.velocity_mps);
    let _ = writeln!(s, "}}");
}

fn formulation(s: &mut String, g: &Regions<'_>, drive: &Drive) {
    let _ = writeln!(s, "Formulation {{ {{ Name MS; Type FemEquation;");
    let _ = writeln!(
        s,
        "  Quantity {{ {{ Name a; Type Local; NameOfSpace Ha; }} }}"
    );
    let _ = writeln!(s, "  Equation {{");
    let mut term = |t: &str, region: &str| {
        let _ = writeln!(
            s,
            "    Galerkin {{ [ {t} ]; In {region}; Jacobian Jac; Integration Gi; }}"
        );
    };
    term("nu[] * Dof{d a}, {d a}", "Lin");
    if !g.iron.is_empty() {
        // Newton–Raphson: the residual with ν(B) and the Jacobian dH/dB.
        term("nu[{d a}] * {d a}, {d a}", "NL");
        term("dhdb[{d a}] * Dof{d a}, {d a}", "NL");
        term("-dhdb[{d a}] * {d a}, {d a}", "NL");
    }
    if !g.magnets.is_empty() {
        term("-nu[] * br[], {d a}", "Mag");
    }
    if !g.coils.is_empty() {
        term("-js0[], {a}", "Coils");
    }
    if !g.moving.is_empty() && drive.velocity_mps != 0.0 {
        if from_rest(g, drive) {
            // $vfac: 0 for the loop at rest, 1 once the motion is on.
            term("-sigma[] * $vfac * (vel[] /\\ Dof{d a}), {a}", "Moving");
        } else {
            term("-sigma[] * (vel[] /\\ Dof{d a}), {a}", "Moving");
        }
    }
    let _ = writeln!(s, "  }} }} }}");
}

/// The Newton loop: from the solution in hand, until the residual relative to the one after
/// its first solve is under `nl_tol`, or `nl_iter_max` iterations; each iteration printed
/// after `mark`.
fn newton_loop(s: &mut String, mark: &str, (nl_tol, nl_iter_max): (f64, usize)) {
    let report = format!("Print[{{$iter, $res / $res0}}, Format \"{mark} %g %e\"];");
    let _ = writeln!(
        s,
        "    Generate[S]; GetResidual[S, $res0]; Evaluate[$res = $res0, $iter = 0];"
    );
    let _ = writeln!(s, "    {report}");
    let _ = writeln!(
        s,
        "    While[$res0 > 0 && $res / $res0 > {nl_tol:e} && $iter < {nl_iter_max}] {{"
    );
    let _ = writeln!(
        s,
        "      Solve[S]; Generate[S]; GetResidual[S, $res]; Evaluate[$iter = $iter + 1];"
    );
    let _ = writeln!(s, "      {report}");
    let _ = writeln!(s, "    }}");
}

/// Whether the solve runs its Newton loop at rest first: asked for, and a nonlinear problem with
/// something moving (otherwise it is the plain solve).
fn from_rest(g: &Regions<'_>, drive: &Drive) -> bool {
    drive.from_rest && !g.iron.is_empty() && !g.moving.is_empty() && drive.velocity_mps != 0.0
}

fn resolution(s: &mut String, nonlinear: bool, from_rest: bool, newton: (f64, usize)) {
    let _ = writeln!(
        s,
        "Resolution {{ {{ Name R; System {{ {{ Name S; NameOfFormulation MS; }} }}"
    );
    let _ = writeln!(s, "  Operation {{");
    if from_rest {
        let _ = writeln!(s, "    Evaluate[$vfac = 0];");
    }
    let _ = writeln!(s, "    InitSolution[S]; Generate[S]; Solve[S];");
    if nonlinear && from_rest {
        newton_loop(s, REST_MARK, newton);
        let _ = writeln!(s, "    Evaluate[$vfac = 1]; Generate[S]; Solve[S];");
    }
    if nonlinear {
        newton_loop(s, ITER_MARK, newton);
    }
    let _ = writeln!(s, "    SaveSolution[S];");
    let _ = writeln!(s, "  }} }} }}");
}

fn post(s: &mut String, g: &Regions<'_>, model: &Model) {
    let _ = writeln!(
        s,
        "PostProcessing {{ {{ Name P; NameOfFormulation MS; Quantity {{"
    );
    let _ = writeln!(
        s,
        "  {{ Name az; Value {{ Local {{ [ CompZ[{{a}}] ]; In Vol; Jacobian Jac; }} }} }}"
    );
    if !g.coils.is_empty() {
        s.push_str(POST_PSI);
    }
    if model.force_band_m.is_some() {
        s.push_str(POST_FORCE);
    }
    if !g.moving.is_empty() {
        s.push_str(POST_POWER);
    }
    let _ = writeln!(s, "}} }} }}");
    let _ = writeln!(
        s,
        "PostOperation {{ {{ Name O; NameOfPostProcessing P; Operation {{"
    );
    for c in &g.coils {
        let _ = writeln!(
            s,
            "  Print[ psi[Region[{c}]], OnGlobal, Format Table, File > \"{FLUX_FILE}\" ];"
        );
    }
    if model.force_band_m.is_some() {
        let _ = writeln!(
            s,
            "  Print[ band_stress[Band], OnGlobal, Format Table, File \"{FORCE_FILE}\" ];"
        );
    }
    if !g.moving.is_empty() {
        let _ = writeln!(
            s,
            "  Print[ eddy_power[Moving], OnGlobal, Format Table, File \"{POWER_FILE}\" ];"
        );
    }
    let _ = writeln!(s, "}} }} }}");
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
