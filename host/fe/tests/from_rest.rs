//! A moving solve's fallback, Newton from the field at rest (`Drive::from_rest`), reaches the
//! field Newton from the linear field reaches where both converge: the shipped damper at the
//! coarse level, at a speed where the iron's skin depth is already under the tube's thickness.

use recd_fe::damper::{Geometry, MeshLevel};
use recd_fe::getdp::{Drive, REST_MARK};
use recd_fe::solver::{self, Tools};

#[test]
fn newton_from_rest_reaches_the_same_eddy_field() {
    hil_tests::tools::require_for("fe");
    let tools = Tools::find().expect("gmsh and getdp");
    let g = Geometry::shipped();
    let layout = g.layout().expect("layout");
    let model = g.model(&layout, 0.0, MeshLevel::Coarse, true);
    let dir = tempfile::Builder::new()
        .prefix("fe-from-rest")
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("a scratch folder");
    let msh = solver::mesh(&tools, &model, dir.path()).expect("mesh");
    let solve = |from_rest: bool, name: &str| {
        let drive = Drive {
            magnets: true,
            coil_currents_a: Vec::new(),
            velocity_mps: -0.4,
            from_rest,
        };
        let sub = dir.path().join(name);
        std::fs::create_dir_all(&sub).expect("dir");
        let sol = solver::solve_on(&tools, &model, &drive, &sub, &msh).expect(name);
        let log = std::fs::read_to_string(sub.join("getdp.log")).expect("log");
        (sol, log)
    };
    let (direct, direct_log) = solve(false, "direct");
    let (rest, rest_log) = solve(true, "from-rest");
    let (p_direct, p_rest) = (
        direct.eddy_power_w.expect("power"),
        rest.eddy_power_w.expect("power"),
    );
    println!(
        "eddy power at 0.4 m/s: {p_direct:.5} W ({} iterations), from rest {p_rest:.5} W ({} iterations)",
        direct.iterations, rest.iterations
    );
    assert!(!direct.from_rest && rest.from_rest);
    assert!(!direct_log.contains(REST_MARK));
    // The loop at rest ran to convergence before the motion was switched on.
    assert!(
        rest_log.lines().filter(|l| l.contains(REST_MARK)).count() > 2,
        "{rest_log}"
    );
    // Both stop at a relative residual of 1e-5: the same field to well under 0.1%.
    assert!(
        (p_rest / p_direct - 1.0).abs() < 1e-3,
        "{p_rest} vs {p_direct}"
    );
    let (f_direct, f_rest) = (direct.force_n.expect("force"), rest.force_n.expect("force"));
    assert!(
        (f_rest - f_direct).abs() < 1e-3 * f_direct.abs().max(1.0),
        "{f_rest} vs {f_direct}"
    );
}
