//! The gmsh geometry file of a [`Model`]: each rectangle a surface, fragmented with the air box
//! (OpenCASCADE kernel), physical groups by region, a size field that refines the machine and
//! grades out to the box. Meshed as MSH 2.2, the only format Debian's GetDP (built without gmsh)
//! reads.

use crate::model::Model;
use std::fmt::Write;

/// The physical surface of region `i` of [`Model::rects`].
pub fn region_tag(i: usize) -> usize {
    1000 + i
}
/// The physical surface of the air (the box minus the regions).
pub const AIR_TAG: usize = 1;
/// The physical curve of the axis (r = 0).
pub const AXIS_TAG: usize = 10;
/// The physical curve of the box's outer sides.
pub const OUTER_TAG: usize = 11;
/// The physical surface of the force band (air).
pub const FORCE_BAND_TAG: usize = 2;

/// The `.geo` text of `model` (checked by [`Model::check`] first).
pub fn geo(model: &Model) -> String {
    let mut s = String::new();
    // OpenCASCADE pads bounding boxes by its tolerance: the boxes searched are 1 µm wider.
    let eps = 1e-6;
    let _ = writeln!(
        s,
        "// written by recd fe: an axisymmetric model, x = r, y = z (metres)"
    );
    let _ = writeln!(s, "SetFactory(\"OpenCASCADE\");");
    let _ = writeln!(s, "Geometry.Tolerance = 1e-10;");
    for (i, r) in model.rects.iter().enumerate() {
        let _ = writeln!(
            s,
            "Rectangle({}) = {{{:e}, {:e}, 0, {:e}, {:e}}};",
            i + 1,
            r.r0_m,
            r.z0_m,
            r.r1_m - r.r0_m,
            r.z1_m - r.z0_m
        );
    }
    let n = model.rects.len();
    let (br, bz) = (model.box_r_m, model.box_z_m);
    let _ = writeln!(
        s,
        "Rectangle({}) = {{0, {:e}, 0, {:e}, {:e}}};",
        n + 1,
        -bz,
        br,
        2.0 * bz
    );
    if let Some((ra, rb)) = model.force_band_m {
        let _ = writeln!(
            s,
            "Rectangle({}) = {{{ra:e}, {:e}, 0, {:e}, {:e}}};",
            n + 2,
            -bz,
            rb - ra,
            2.0 * bz
        );
    }
    let _ = writeln!(s, "BooleanFragments{{ Surface{{:}}; Delete; }}{{}}");
    let _ = writeln!(s, "all() = Surface{{:}};");
    let _ = writeln!(s, "air() = all();");
    for (i, r) in model.rects.iter().enumerate() {
        let _ = writeln!(
            s,
            "s{i}() = Surface In BoundingBox{{{:e}, {:e}, -1, {:e}, {:e}, 1}};",
            r.r0_m - eps,
            r.z0_m - eps,
            r.r1_m + eps,
            r.z1_m + eps
        );
        let _ = writeln!(s, "Physical Surface({}) = s{i}();", region_tag(i));
        let _ = writeln!(s, "air() -= s{i}();");
    }
    boundaries(&mut s, model, eps);
    mesh_sizes(&mut s, &model.mesh);
    s
}

/// The axis, the box's outer sides, and the force band (taken out of the air).
fn boundaries(s: &mut String, model: &Model, eps: f64) {
    let bz = model.box_z_m;
    let _ = writeln!(
        s,
        "axis() = Curve In BoundingBox{{{:e}, {:e}, -1, {eps:e}, {:e}, 1}};",
        -eps,
        -bz - eps,
        bz + eps
    );
    let _ = writeln!(s, "outer() = CombinedBoundary{{ Surface{{:}}; }};");
    let _ = writeln!(s, "outer() -= axis();");
    let _ = writeln!(s, "Physical Curve({AXIS_TAG}) = axis();");
    let _ = writeln!(s, "Physical Curve({OUTER_TAG}) = outer();");
    if let Some((ra, rb)) = model.force_band_m {
        let _ = writeln!(
            s,
            "band() = Surface In BoundingBox{{{:e}, {:e}, -1, {:e}, {:e}, 1}};",
            ra - eps,
            -bz - eps,
            rb + eps,
            bz + eps
        );
        let _ = writeln!(s, "Physical Surface({FORCE_BAND_TAG}) = band();");
        let _ = writeln!(s, "air() -= band();");
    }
    let _ = writeln!(s, "Physical Surface({AIR_TAG}) = air();");
}

/// The size field: `near` inside the refined box, growing to `far` over the grading distance.
fn mesh_sizes(s: &mut String, m: &crate::model::MeshSizes) {
    let _ = writeln!(s, "Field[1] = Box;");
    let _ = writeln!(s, "Field[1].VIn = {:e};", m.near_m);
    let _ = writeln!(s, "Field[1].VOut = {:e};", m.far_m);
    let _ = writeln!(s, "Field[1].XMin = 0; Field[1].XMax = {:e};", m.refine_r_m);
    let _ = writeln!(
        s,
        "Field[1].YMin = {:e}; Field[1].YMax = {:e};",
        -m.refine_z_m, m.refine_z_m
    );
    let _ = writeln!(s, "Field[1].Thickness = {:e};", m.grading_m);
    let _ = writeln!(s, "Background Field = 1;");
    let _ = writeln!(s, "Mesh.MeshSizeExtendFromBoundary = 0;");
    let _ = writeln!(s, "Mesh.MeshSizeFromPoints = 0;");
    let _ = writeln!(s, "Mesh.MeshSizeFromCurvature = 0;");
    let _ = writeln!(s, "Mesh.Algorithm = 6;");
}
