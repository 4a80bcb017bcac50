//! `recd fe` at the coarse mesh level (what CI runs): the table it computes obeys the circuit
//! laws it must (the largest load power where the load matches the coils' resistance, the
//! short-circuit damping the sum of the iron's and the EMF's), the FE results are physically
//! consistent (three phases 120° apart from the winding's layout, no cogging from a slotless
//! stator, the iron's eddy power equal to the drag times the speed), its table is one
//! `recd calibrate` reads, and bad input exits 2 naming what is wrong.

use serde_json::Value;
use std::f64::consts::PI;
use std::path::Path;
use std::process::{Command, Output};

fn recd(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("recd runs")
}

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(name)
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("a scratch folder")
}

fn f(v: &Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("{path} in the summary"))
}

/// `Σ_p ⟨ψ_p'(z)²·v²⟩ / (R·⟨v²⟩)` over one cycle of the summary's sine test, each phase's
/// `ψ_p'` from its Fourier coefficients `(n, a_n, b_n)` of `ψ = Σ a_n cos(nπz/τ) + b_n sin(nπz/τ)`.
fn resistive_damping(v: &Value, r_ohm: f64) -> f64 {
    let pitch = f(v, "/layout/pitch_m");
    let amplitude = f(v, "/test_condition/amplitude_m");
    let phases: Vec<Vec<(f64, f64, f64)>> = (0..3)
        .map(|p| {
            v["phases"][p]["coefficients"]
                .as_array()
                .expect("coefficients")
                .iter()
                .map(|c| (f(c, "/0"), f(c, "/1"), f(c, "/2")))
                .collect()
        })
        .collect();
    let (mut power, mut v2) = (0.0, 0.0);
    let steps = 4000;
    for k in 0..steps {
        let th = 2.0 * PI * k as f64 / steps as f64;
        let (z, speed) = (amplitude * th.sin(), amplitude * th.cos());
        for c in &phases {
            let dpsi: f64 = c
                .iter()
                .map(|&(n, a, b)| {
                    let w = n * PI / pitch;
                    w * (b * (w * z).cos() - a * (w * z).sin())
                })
                .sum();
            power += (dpsi * speed).powi(2) / r_ohm;
        }
        v2 += speed * speed;
    }
    power / v2
}

#[test]
fn the_coarse_fe_run_obeys_the_circuit_and_field_laws() {
    hil_tests::tools::require_for("fe");
    let dir = scratch("fe-coarse");
    let out = recd(&["fe", "--out", "fe", "--json"], dir.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "recd fe: {stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    let on_disk: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("fe/fe-summary.json")).expect("summary file"),
    )
    .expect("JSON");
    assert_eq!(
        on_disk["k_e_vs_per_m"], v["k_e_vs_per_m"],
        "the file is the printed summary"
    );
    let r_i = f(&v, "/layout/phase_resistance_ohm");
    let k_e = f(&v, "/k_e_vs_per_m");
    let table = v["table"].as_array().expect("table");
    let short = f(&table[0], "/damping_ns_per_m");
    let open = f(&table[table.len() - 1], "/damping_ns_per_m");
    println!("R_i {r_i:.3} Ω, K_e {k_e:.2} V·s/m, short circuit {short:.1}, open circuit {open:.1} N·s/m");

    // Maximum power transfer: the load power peaks where the load equals the source's
    // resistance (the reactance ωL is under 1% of R_i at 10 Hz).
    let peak = f(&v, "/peak_power_load_ohm");
    println!("load power peak at {peak:.3} Ω");
    assert!(
        (peak / r_i - 1.0).abs() < 0.05,
        "peak at {peak} Ω, R_i {r_i} Ω"
    );

    // Short circuit: the iron's damping (what is left in open circuit) plus the three phases'
    // 1.5·K_e²/R_i for a sinusoidal EMF. The FE's EMF has harmonics, and the piston travels only
    // a quarter pitch, so the exact electrical part is the energy balance of three resistive
    // circuits, Σ_p ⟨ψ_p'(z)²·v²⟩ / (R_i·⟨v²⟩) over the sine, worked out here from the Fourier
    // series the FE reports (ωL is under 2% of R_i even for the 7th harmonic).
    let fundamental = open + 1.5 * k_e * k_e / r_i;
    let want = open + resistive_damping(&v, r_i);
    println!("short circuit: sinusoidal EMF {fundamental:.1}, with harmonics {want:.1} N·s/m");
    assert!(
        (short / want - 1.0).abs() < 0.01,
        "short circuit {short} vs {want}"
    );
    assert!((short / fundamental - 1.0).abs() < 0.06);

    // The winding A, −C, B over a pitch (60° apart, the middle one reversed): three phases
    // 120° apart.
    let ph: Vec<f64> = (0..3)
        .map(|p| f(&v, &format!("/phases/{p}/phase_rad")))
        .collect();
    for (a, b) in [(0, 1), (1, 2), (2, 0)] {
        let d = (ph[b] - ph[a]).rem_euclid(2.0 * PI);
        let off = (d - 2.0 * PI / 3.0).abs().min((d - 4.0 * PI / 3.0).abs());
        assert!(
            off < 2f64.to_radians(),
            "phases {a}, {b}: {:.1}°",
            d.to_degrees()
        );
    }

    // A slotless stator with uniform tubes: no cogging force, against a damping force of
    // hundreds of newtons at the test's speed.
    let cogging = f(&v, "/cogging_force_peak_n");
    let v_peak = 2.0 * PI * 10.0 * f(&v, "/test_condition/amplitude_m");
    assert!(cogging < 0.01 * short * v_peak, "cogging {cogging} N");

    // Energy: the eddy-current power in the tubes is the drag on the piston times its speed.
    let slow = &v["iron"][0];
    let (by_power, by_force) = (
        f(slow, "/damping_ns_per_m"),
        f(slow, "/force_damping_ns_per_m"),
    );
    println!(
        "iron at {} m/s: {by_power:.1} (power) vs {by_force:.1} N·s/m (force)",
        f(slow, "/speed_mps")
    );
    assert!((by_power / by_force - 1.0).abs() < 0.03);

    // The table is one `recd calibrate` reads, and the reduced model fits it.
    let cal = recd(
        &["calibrate", "fe/rec-damper-fe-10hz.csv", "--json"],
        dir.path(),
    );
    assert!(
        cal.status.success(),
        "{}",
        String::from_utf8_lossy(&cal.stderr)
    );
    let c: Value = serde_json::from_slice(&cal.stdout).expect("JSON");
    assert!(f(&c, "/rms_rel_error") < 0.01, "{c}");
    for name in [
        "flux_linkage.csv",
        "inductance.csv",
        "iron_damping.csv",
        "open_circuit_emf.csv",
    ] {
        let text = std::fs::read_to_string(dir.path().join("fe").join(name)).expect(name);
        assert!(text.lines().count() > 3, "{name}");
    }
}

#[test]
fn bad_input_exits_2_naming_it() {
    let dir = scratch("fe-bad");
    let geometry = |name: &str, from: &str, to: &str| {
        let text = recd_fe::damper::SHIPPED_GEOMETRY.replace(from, to);
        assert_ne!(text, recd_fe::damper::SHIPPED_GEOMETRY, "{from}");
        std::fs::write(dir.path().join(name), text).expect("write");
    };
    geometry("typo.toml", "air_gap_mm", "air_gap");
    geometry(
        "no-room.toml",
        "inner_radius_mm = 8.0",
        "inner_radius_mm = 34.0",
    );
    geometry("negative.toml", "zeta = 0.18", "zeta = -0.18");
    geometry(
        "material.toml",
        "tube_material = \"sae4340\"",
        "tube_material = \"unobtainium\"",
    );
    geometry(
        "huge.toml",
        "outer_radius_mm = 40.6",
        "outer_radius_mm = 40600.0",
    );
    geometry("sliver.toml", "pole_ratio = 0.27", "pole_ratio = 0.01");
    for (file, says) in [
        ("typo.toml", "air_gap"),
        ("no-room.toml", "no room for the piston"),
        ("negative.toml", "piston.zeta"),
        ("material.toml", "unobtainium"),
        ("huge.toml", "stator.outer_radius_mm"),
        ("sliver.toml", "iron pole"),
    ] {
        let out = recd(&["fe", "--out", "o", "--geometry", file], dir.path());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(file) && err.contains(says), "{file}: {err}");
    }
    let out = recd(&["fe", "--out", "o", "--positions", "4"], dir.path());
    assert_eq!(out.status.code(), Some(2));
    // Without the solvers on the PATH: the package to install, before anything is written.
    let out = Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(["fe", "--out", "o2"])
        .current_dir(dir.path())
        .env("PATH", dir.path())
        .output()
        .expect("recd runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("gmsh") && err.contains("cargo xtask setup"),
        "{err}"
    );
    assert!(!dir.path().join("o2").exists(), "nothing written");
}

/// The shipped table's short-circuit damping (its `0` ohm row), made by `recd fe --mesh medium`
/// at an earlier commit.
fn shipped_short_circuit() -> f64 {
    include_str!("../../models/data/rec-damper-fe-10hz.csv")
        .lines()
        .find_map(|l| l.strip_prefix("0,"))
        .and_then(|rest| rest.split(',').next())
        .and_then(|c| c.parse().ok())
        .expect("the shipped table's short-circuit row")
}

#[test]
fn an_fe_sweep_over_the_pole_ratio_runs_recd_fe_per_case() {
    hil_tests::tools::require_for("fe");
    let dir = scratch("fe-sweep");
    std::fs::write(
        dir.path().join("poles.toml"),
        "[sweep]\ncase = \"fe\"\n[fixed]\nmesh = \"coarse\"\npositions = 8\n[axes]\n\"piston.pole_ratio\" = [0.21, 0.27]\n",
    )
    .expect("sweep file");
    let out = recd(
        &[
            "sweep",
            "poles.toml",
            "--out",
            "sw",
            "--jobs",
            "2",
            "--json",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "recd sweep: {stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    assert_eq!(
        (v["cases"].as_u64(), v["failed"].as_u64()),
        (Some(2), Some(0))
    );
    let table = std::fs::read_to_string(dir.path().join("sw/results.csv")).expect("table");
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let cell = |row: &[&str], name: &str| -> f64 {
        let i = header.iter().position(|h| *h == name).expect(name);
        row[i]
            .parse()
            .unwrap_or_else(|_| panic!("{name}: `{}`", row[i]))
    };
    assert_eq!(rows.len(), 2);
    let (low, base) = (&rows[0], &rows[1]);
    assert_eq!(cell(low, "pole_ratio"), 0.21);
    assert_eq!(cell(base, "pole_ratio"), 0.27);
    let (c_low, c_base) = (
        cell(low, "short_circuit_damping_ns_per_m"),
        cell(base, "short_circuit_damping_ns_per_m"),
    );
    println!("short circuit: {c_low:.1} N·s/m at pole ratio 0.21, {c_base:.1} at 0.27");
    // The paper: the damping rises with the pole ratio up to its maximum at 0.27.
    assert!(c_low < c_base, "{c_low} vs {c_base}");
    // The case with no key changed is the shipped damper: its short circuit is the shipped
    // table's (a medium-mesh run: coarse to medium moved it 0.3%).
    let shipped = shipped_short_circuit();
    assert!(
        (c_base / shipped - 1.0).abs() < 0.02,
        "{c_base} vs the shipped {shipped}"
    );
    // The pole ratio moves the poles, not the winding.
    assert_eq!(cell(low, "turns_per_coil"), cell(base, "turns_per_coil"));
    // Each case keeps its `recd fe` tables, and no scratch.
    for row in &rows {
        let case = dir
            .path()
            .join("sw/fe")
            .join(row[header.iter().position(|h| *h == "case_id").expect("id")]);
        let calibration = std::fs::read_to_string(case.join("rec-damper-fe-10hz.csv"))
            .expect("the case's calibration table");
        assert!(calibration.contains("--mesh coarse"), "{calibration}");
        assert!(case.join("fe-summary.json").is_file());
        assert!(!case.join("work").exists(), "the scratch is removed");
    }
}
