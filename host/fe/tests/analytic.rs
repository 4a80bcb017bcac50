//! The FE (gmsh + GetDP, through this crate's model and problem files) against analytic
//! solutions of the three kinds of problem the damper's FE solves: the flux linkage of a coil
//! beside magnets (an ironless tubular array against the current-sheet solution), a coil's
//! self-inductance (against Wheeler's formula and the filament sum), and the eddy-current drag
//! of a magnet moving slowly in a conducting tube (against the quasi-static integral).

use recd_fe::analytic::{self, RingMagnet};
use recd_fe::getdp::Drive;
use recd_fe::model::{Material, MeshSizes, Model, Rect};
use recd_fe::solver::{self, Tools};

fn tools() -> Tools {
    hil_tests::tools::require_for("fe");
    Tools::find().expect("gmsh and getdp")
}

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(name)
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("a scratch folder")
}

fn model(rects: Vec<Rect>, near_m: f64, refine: (f64, f64)) -> Model {
    Model {
        rects,
        box_r_m: 0.3,
        box_z_m: 0.3,
        force_band_m: None,
        mesh: MeshSizes {
            near_m,
            far_m: 0.03,
            refine_r_m: refine.0,
            refine_z_m: refine.1,
            grading_m: 0.15,
        },
    }
}

#[test]
fn a_coils_self_inductance_is_wheelers() {
    // Mean radius a, length b, depth c with 6a = 9b = 10c, where Wheeler is within about 1%.
    let (a, b, c, turns) = (0.0225, 0.015, 0.0135, 100.0);
    let coil = Rect::new(
        a - c / 2.0,
        a + c / 2.0,
        -b / 2.0,
        b / 2.0,
        Material::Coil { index: 0, turns },
    );
    let m = model(vec![coil], 0.5e-3, (0.04, 0.02));
    let dir = scratch("fe-coil");
    let drive = Drive {
        magnets: false,
        coil_currents_a: vec![1.0],
        velocity_mps: 0.0,
        from_rest: false,
    };
    let sol = solver::solve(&tools(), &m, &drive, dir.path()).expect("solve");
    let fe = sol.flux_linkage_wb[0];
    let wheeler = analytic::wheeler_inductance_h(a, b, c, turns);
    let filaments = analytic::coil_self_inductance_h(a - c / 2.0, a + c / 2.0, b, turns, 20);
    println!(
        "L: FE {fe:.6e} H ({} nodes), Wheeler {wheeler:.6e} H, filaments {filaments:.6e} H",
        sol.nodes
    );
    assert!(
        (fe / wheeler - 1.0).abs() < 0.03,
        "FE {fe} vs Wheeler {wheeler}"
    );
    assert!(
        (fe / filaments - 1.0).abs() < 0.01,
        "FE {fe} vs filaments {filaments}"
    );
}

#[test]
fn an_ironless_magnet_arrays_flux_linkage_is_the_current_sheets() {
    // Three alternating ring magnets with gaps (the iron poles as air), a thin coil outside.
    let (r0, r1, h, gap, br) = (0.008, 0.030, 0.013, 0.005, 1.2);
    let magnets: Vec<RingMagnet> = (0..3)
        .map(|k| {
            let z0 = -1.5 * h - gap + k as f64 * (h + gap);
            RingMagnet {
                r0_m: r0,
                r1_m: r1,
                z0_m: z0,
                z1_m: z0 + h,
                remanence_t: if k % 2 == 0 { br } else { -br },
            }
        })
        .collect();
    let coil_at = |z: f64| [0.032, 0.034, z, z + 0.006];
    let zs = [-0.03, -0.021, -0.012, -0.003, 0.006, 0.015];
    let mut rects: Vec<Rect> = magnets
        .iter()
        .map(|m| {
            Rect::new(
                m.r0_m,
                m.r1_m,
                m.z0_m,
                m.z1_m,
                Material::Magnet {
                    remanence_t: m.remanence_t,
                    recoil_mu_r: 1.0,
                },
            )
        })
        .collect();
    for (i, &z) in zs.iter().enumerate() {
        let [a, b, c, d] = coil_at(z);
        rects.push(Rect::new(
            a,
            b,
            c,
            d,
            Material::Coil {
                index: i,
                turns: 50.0,
            },
        ));
    }
    let m = model(rects, 0.5e-3, (0.045, 0.05));
    let dir = scratch("fe-array");
    let sol = solver::solve(&tools(), &m, &Drive::magnets(), dir.path()).expect("solve");
    let peak = zs
        .iter()
        .map(|&z| analytic::coil_flux_linkage_wb(&magnets, coil_at(z), 50.0).abs())
        .fold(0.0, f64::max);
    for (i, &z) in zs.iter().enumerate() {
        let want = analytic::coil_flux_linkage_wb(&magnets, coil_at(z), 50.0);
        let fe = sol.flux_linkage_wb[i];
        println!(
            "coil at z = {:+.1} mm: FE {fe:+.6e} Wb, analytic {want:+.6e} Wb",
            z * 1e3
        );
        // Within 3% of the largest (a coil near a zero crossing is judged on the same scale).
        assert!((fe - want).abs() < 0.03 * peak, "z {z}: FE {fe} vs {want}");
    }
}

#[test]
fn a_magnet_moving_slowly_in_a_tube_is_braked_as_the_quasi_static_integral_says() {
    // A cylindrical magnet in a copper tube; magnetic Reynolds number µ0·σ·v·L ≈ 1e-4.
    let magnet = RingMagnet {
        r0_m: 0.0,
        r1_m: 0.01,
        z0_m: -0.005,
        z1_m: 0.005,
        remanence_t: 1.2,
    };
    let (t0, t1, sigma) = (0.012, 0.015, 5.8e7);
    let mut tube = Rect::new(
        t0,
        t1,
        -0.3,
        0.3,
        Material::Conductor {
            conductivity_s_per_m: sigma,
        },
    );
    tube.moving = true;
    // A full cylinder: the axis is its inner side.
    let rects = vec![
        Rect::new(
            0.0,
            0.01,
            -0.005,
            0.005,
            Material::Magnet {
                remanence_t: 1.2,
                recoil_mu_r: 1.0,
            },
        ),
        tube,
    ];
    let m = model(rects, 0.4e-3, (0.03, 0.04));
    let dir = scratch("fe-tube");
    let v = 1e-3;
    let drive = Drive {
        magnets: true,
        coil_currents_a: vec![],
        velocity_mps: v,
        from_rest: false,
    };
    let sol = solver::solve(&tools(), &m, &drive, dir.path()).expect("solve");
    let fe = sol.eddy_power_w.expect("eddy power") / (v * v);
    let want = analytic::tube_eddy_damping_ns_per_m(&magnet, [t0, t1], sigma, 0.3);
    println!(
        "tube damping: FE {fe:.4} N·s/m ({} nodes), quasi-static {want:.4} N·s/m",
        sol.nodes
    );
    assert!((fe / want - 1.0).abs() < 0.05, "FE {fe} vs {want}");
}
