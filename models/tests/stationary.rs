//! Whole-run physics checked against independent numbers: the exact stationary solution of the
//! linear system (road filter + quarter car + comfort filter) from the Lyapunov equation, and the
//! mean dissipated power `π²·k_t·n0²·Gd·v_c`.

use models::comfort::{DENOMINATOR, NUMERATOR};
use models::{DamperModel, Params, PhaseLoads, RoadClass, SimConfig, Simulation, SpeedProfile};
use nalgebra::{DMatrix, DVector};

/// Exact stationary standard deviations for a linear damper `c`:
/// (piston speed, weighted body acceleration, road holding, mean damper power).
fn lyapunov(params: &Params, c: f64, class: RoadClass, speed_kmh: f64) -> (f64, f64, f64, f64) {
    let qc = params.quarter_car;
    let (ms, mu, ks, kt) = (
        qc.sprung_mass_kg,
        qc.unsprung_mass_kg,
        qc.spring_stiffness_n_per_m,
        qc.tyre_stiffness_n_per_m,
    );
    let v = speed_kmh / 3.6;
    let f0 = v / params.road.lambda0_m;
    let a = 2.0 * std::f64::consts::PI * f0;
    // Driving noise intensity from the ISO 8608 one-sided PSD G(f) = n0²·Gd·v/(f² + f0²):
    // for dz = −a·z·dt + dW with E[dW²] = q·dt, G(f) = 2q/(4π²(f² + f0²)), so q = 2π²·n0²·Gd·v.
    let n0 = params.road.n0_cycles_per_m;
    let q = 2.0 * std::f64::consts::PI.powi(2) * n0 * n0 * class.gd_m3() * v;
    // State: [z_r, z_s, v_s, z_us, v_us, f1, f2, f3].
    let n = 8;
    let mut am = DMatrix::<f64>::zeros(n, n);
    am[(0, 0)] = -a;
    am[(1, 2)] = 1.0;
    // body acceleration row
    let accel = [0.0, -ks / ms, -c / ms, ks / ms, c / ms, 0.0, 0.0, 0.0];
    for j in 0..n {
        am[(2, j)] = accel[j];
    }
    am[(3, 4)] = 1.0;
    am[(4, 0)] = kt / mu;
    am[(4, 1)] = ks / mu;
    am[(4, 2)] = c / mu;
    am[(4, 3)] = -(ks + kt) / mu;
    am[(4, 4)] = -c / mu;
    // comfort filter (controllable canonical form) driven by the body acceleration
    let [a0, a1, a2] = DENOMINATOR;
    am[(5, 6)] = 1.0;
    am[(6, 7)] = 1.0;
    am[(7, 5)] = -a0;
    am[(7, 6)] = -a1;
    am[(7, 7)] = -a2;
    for j in 0..n {
        am[(7, j)] += accel[j];
    }
    let mut qm = DMatrix::<f64>::zeros(n, n);
    qm[(0, 0)] = q;
    // A·P + P·Aᵀ + Q = 0  ⇔  (I⊗A + A⊗I)·vec(P) = −vec(Q)
    let eye = DMatrix::<f64>::identity(n, n);
    let big = eye.kronecker(&am) + am.kronecker(&eye);
    let rhs = -DVector::from_column_slice(qm.as_slice());
    let p_vec = big.lu().solve(&rhs).expect("Lyapunov system is regular");
    let p = DMatrix::from_column_slice(n, n, p_vec.as_slice());
    let var = |row: [f64; 8]| {
        let r = DVector::from_row_slice(&row);
        (r.transpose() * &p * &r)[(0, 0)]
    };
    let [b0, b1, b2] = NUMERATOR;
    let piston = var([0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
    let weighted = var([0.0, 0.0, 0.0, 0.0, 0.0, b0, b1, b2]);
    let w = kt / qc.static_wheel_load_n();
    let holding = var([-w, 0.0, 0.0, w, 0.0, 0.0, 0.0, 0.0]);
    (piston.sqrt(), weighted.sqrt(), holding.sqrt(), c * piston)
}

fn run(
    damper: DamperModel,
    class: RoadClass,
    speed_kmh: f64,
    duration_s: f64,
    seed: u64,
    loads: PhaseLoads,
) -> models::metrics::RideSummary {
    let mut sim = Simulation::new(SimConfig {
        params: Params::default(),
        road_class: class,
        speed: SpeedProfile::Constant { speed_kmh },
        duration_s,
        seed,
        damper,
    });
    while !sim.finished() {
        sim.tick(&loads);
    }
    sim.summary()
}

fn assert_close(what: &str, got: f64, expected: f64, tol: f64) {
    let rel = got / expected - 1.0;
    eprintln!("{what}: {got:.5} vs {expected:.5} ({:+.2}%)", 100.0 * rel);
    assert!(
        rel.abs() < tol,
        "{what}: {got} vs exact {expected} ({:+.2}%)",
        100.0 * rel
    );
}

/// The run's rms piston speed, weighted body acceleration and road holding each within 3% of
/// the exact values.
fn assert_ride(tag: &str, s: &models::metrics::RideSummary, exact: (f64, f64, f64)) {
    let (piston, weighted, holding) = exact;
    assert_close(
        &format!("{tag} piston speed"),
        s.rms_piston_speed_mps,
        piston,
        0.03,
    );
    assert_close(
        &format!("{tag} weighted accel"),
        s.rms_weighted_body_accel_mps2,
        weighted,
        0.03,
    );
    assert_close(
        &format!("{tag} road holding"),
        s.rms_road_holding,
        holding,
        0.03,
    );
}

/// rms piston speed, rms weighted body acceleration and rms road holding of a passive linear
/// damper within 3% of the exact stationary solution, for two dampers and two road/speed cases.
#[test]
fn linear_damper_matches_lyapunov_solution() {
    let params = Params::default();
    let cases = [
        (1500.0, RoadClass::B, 100.0, 1),
        (1500.0, RoadClass::C, 35.0, 2),
        (3000.0, RoadClass::B, 100.0, 3),
        (3000.0, RoadClass::C, 35.0, 4),
    ];
    for (c, class, speed, seed) in cases {
        let (piston, weighted, holding, _) = lyapunov(&params, c, class, speed);
        let s = run(
            DamperModel::Linear {
                damping_ns_per_m: c,
            },
            class,
            speed,
            4000.0,
            seed,
            PhaseLoads::SHORT,
        );
        assert_ride(
            &format!("c={c} class {class} {speed} km/h"),
            &s,
            (piston, weighted, holding),
        );
    }
}

/// Mean dissipated power within 3% of `π²·k_t·n0²·Gd·v_c` for every damper kind.
#[test]
fn mean_dissipated_power_matches_the_road_input() {
    let params = Params::default();
    let class = RoadClass::C;
    let speed_kmh = 35.0;
    let expected = std::f64::consts::PI.powi(2)
        * params.quarter_car.tyre_stiffness_n_per_m
        * params.road.n0_cycles_per_m.powi(2)
        * class.gd_m3()
        * speed_kmh
        / 3.6;
    // docs/contract.md §2.2: 47.7 W for class C at 35 km/h.
    assert!((expected - 47.7).abs() < 0.1, "{expected}");
    let dampers = [
        (
            "hydraulic",
            DamperModel::Hydraulic(params.hydraulic),
            PhaseLoads::SHORT,
        ),
        (
            "linear 2000",
            DamperModel::Linear {
                damping_ns_per_m: 2000.0,
            },
            PhaseLoads::SHORT,
        ),
        ("REC short", DamperModel::Rec(params.rec), PhaseLoads::SHORT),
        (
            "REC R_L = R_i",
            DamperModel::Rec(params.rec),
            PhaseLoads::uniform(params.rec.r_i_ohm),
        ),
        ("REC open", DamperModel::Rec(params.rec), PhaseLoads::OPEN),
    ];
    for (i, (name, damper, loads)) in dampers.into_iter().enumerate() {
        let s = run(damper, class, speed_kmh, 3600.0, 100 + i as u64, loads);
        assert_close(
            &format!("{name} mean damper power"),
            s.mean_damper_power_w,
            expected,
            0.03,
        );
        if let DamperModel::Rec(_) = damper {
            // Energy balance of the REC damper: F·v = load + coil + iron (+ ½L·d(i²)/dt, zero mean).
            let split = s.mean_load_power_w + s.mean_coil_loss_w + s.mean_iron_loss_w;
            assert_close(
                &format!("{name} power split"),
                split,
                s.mean_damper_power_w,
                0.01,
            );
        }
    }
}

/// The hydraulic reference damper is stable on every class at 1–130 km/h, and keeps rms road
/// holding below 1 on classes B and C up to 100 km/h (paper Fig. 11).
#[test]
fn hydraulic_is_stable_everywhere_and_holds_the_road_on_b_and_c() {
    let params = Params::default();
    for class in RoadClass::ALL {
        for speed in [1.0, 10.0, 35.0, 70.0, 100.0, 130.0] {
            let s = run(
                DamperModel::Hydraulic(params.hydraulic),
                class,
                speed,
                60.0,
                7,
                PhaseLoads::SHORT,
            );
            for (name, x) in [
                ("piston", s.rms_piston_speed_mps),
                ("accel", s.rms_weighted_body_accel_mps2),
                ("holding", s.max_road_holding),
                ("power", s.mean_damper_power_w),
            ] {
                assert!(x.is_finite(), "class {class} at {speed} km/h: {name} = {x}");
            }
            // A stable integration dissipates what the road puts in; an unstable one does not.
            // Over 60 s the statistics scatter, so the bound is loose (a factor of 2) and only
            // above 10 km/h, where 60 s covers many road correlation lengths.
            if speed >= 10.0 {
                let input = params.road.mean_dissipated_power_w(
                    class,
                    speed / 3.6,
                    params.quarter_car.tyre_stiffness_n_per_m,
                );
                let ratio = s.mean_damper_power_w / input;
                assert!(
                    (0.5..2.0).contains(&ratio),
                    "class {class} at {speed} km/h: power ratio {ratio}"
                );
            }
            if matches!(class, RoadClass::B | RoadClass::C) && speed <= 100.0 {
                assert!(
                    s.rms_road_holding < 1.0,
                    "class {class} at {speed} km/h: rms η {}",
                    s.rms_road_holding
                );
            }
        }
    }
}

/// The HIL quarter car (`Simulation::tick_with_force`): fed the force of a linear damper
/// measured one tick late, as a bench delivers it (RIG_FEEDBACK of the last rig tick), the ride
/// stays within 3% of the exact stationary solution for that damper. The one-tick delay is the
/// only difference from the model-in-the-loop run.
#[test]
fn hil_quarter_car_with_a_sampled_linear_force_matches_lyapunov() {
    let params = Params::default();
    for (c, class, speed, seed) in [
        (1500.0, RoadClass::C, 35.0, 5),
        (3000.0, RoadClass::B, 100.0, 6),
    ] {
        let (piston, weighted, holding, _) = lyapunov(&params, c, class, speed);
        let mut sim = Simulation::new(SimConfig {
            params,
            road_class: class,
            speed: SpeedProfile::Constant { speed_kmh: speed },
            duration_s: 4000.0,
            seed,
            // Not used by tick_with_force.
            damper: DamperModel::Linear {
                damping_ns_per_m: 0.0,
            },
        });
        let mut measured_n = 0.0;
        while !sim.finished() {
            let v = sim.tick_with_force(measured_n).piston_velocity_mps;
            measured_n = c * v;
        }
        let s = sim.summary();
        assert_ride(
            &format!("HIL c={c} class {class} {speed} km/h"),
            &s,
            (piston, weighted, holding),
        );
    }
}
