//! The text form of `recd fe`'s summary: the FE's constants beside the shipped table's (the
//! project's defaults, made by `recd fe --mesh medium`), the
//! calibration table, the reduced model's fit to it, and the wall time per problem.

use crate::run::FeReport;
use std::fmt::Write;

impl recd_engine::render::Report for FeReport {
    fn to_text(&self) -> String {
        let mut s = String::new();
        let l = &self.layout;
        let shipped = models::calibrate::shipped_rec_params();
        let _ = writeln!(
            s,
            "recd fe: mesh {}, gmsh {}, GetDP {} (commit {})",
            self.mesh.name(),
            self.tools.gmsh_version,
            self.tools.getdp_version,
            self.commit
        );
        let _ = writeln!(
            s,
            "geometry: {} module(s) in series, each: pitch {:.1} mm; {} magnets of {:.2} mm between iron poles of {:.2} mm, rings {:.1}–{:.2} mm;\n  {} coils per phase of {} turns, {} strands in hand ({:.2} mm build) against the back iron at {:.1} mm, tube to {:.1} mm; R_i {:.3} Ω",
            l.modules,
            l.pitch_m * 1e3,
            l.magnets,
            l.magnet_height_m * 1e3,
            l.pole_height_m * 1e3,
            l.ring_inner_m * 1e3,
            l.ring_outer_m * 1e3,
            l.coils_per_phase,
            l.turns_per_coil,
            l.strands_in_hand,
            (l.coil_outer_m - l.coil_inner_m) * 1e3,
            l.coil_outer_m * 1e3,
            l.outer_m * 1e3,
            l.phase_resistance_ohm
        );
        constants(&mut s, self, &shipped);
        fit(&mut s, self);
        for t in &self.timings {
            let _ = writeln!(s, "{}: {} solves, {:.1} s", t.problem, t.solves, t.wall_s);
        }
        let _ = writeln!(s, "wrote {}", self.files.join(", "));
        s
    }
}

/// The FE's constants beside the shipped table's calibration (its L: the FE's, by default).
fn constants(s: &mut String, r: &FeReport, shipped: &models::RecParams) {
    let h = &r.phases[0].harmonics_rel;
    let _ = writeln!(s, "                                   FE           shipped");
    let _ = writeln!(
        s,
        "K_e, peak per phase [V·s/m]   {:>10.2}  {:>10.2}",
        r.k_e_vs_per_m, shipped.k_e_vs_per_m
    );
    let _ = writeln!(
        s,
        "  EMF harmonics 3/5/7 [%]     {:.1} / {:.1} / {:.1} (phase A)",
        100.0 * h[0],
        100.0 * h[1],
        100.0 * h[2]
    );
    let ind = &r.inductance;
    let _ = writeln!(
        s,
        "L, per phase [mH]             {:>10.3}  {:>10.3}   (self {:.3}, mutual {:.3})",
        ind.phase_h * 1e3,
        shipped.inductance_h * 1e3,
        ind.self_h * 1e3,
        ind.mutual_h * 1e3
    );
    let sc = r.table.first().map_or(f64::NAN, |r| r.damping_ns_per_m);
    let oc = r.table.last().map_or(f64::NAN, |r| r.damping_ns_per_m);
    let _ = writeln!(
        s,
        "short-circuit damping [N·s/m] {sc:>10.1}  {:>10.1}",
        shipped.equivalent_damping_ns_per_m(0.0)
    );
    let _ = writeln!(
        s,
        "open-circuit damping [N·s/m]  {oc:>10.1}  {:>10.1}",
        shipped.c_iron_ns_per_m
    );
    let _ = writeln!(
        s,
        "load power peak               {:.2} W at R_L = {:.2} Ω (R_i {:.2} Ω)",
        r.peak_power_w, r.peak_power_load_ohm, r.layout.phase_resistance_ohm
    );
    let _ = writeln!(
        s,
        "cogging force, largest [N]    {:>10.3}",
        r.cogging_force_peak_n
    );
    let _ = writeln!(s, "iron eddy damping c_iron(v) (power route; force route):");
    for e in &r.iron {
        let _ = writeln!(
            s,
            "  {:>5.2} m/s  {:>8.1} N·s/m  ({:.1})",
            e.speed_mps, e.damping_ns_per_m, e.force_damping_ns_per_m
        );
    }
}

/// The calibration table and the reduced model's fit to it.
fn fit(s: &mut String, r: &FeReport) {
    let c = &r.calibration;
    let _ = writeln!(
            s,
            "the reduced model fitted to the FE table: K_e {:.2} V·s/m, c_iron {:.1} N·s/m, R_i {:.3} Ω, L {:.2} mH ({}); rms relative error {:.2e}, largest damping error {:.2}%",
            c.k_e_vs_per_m,
            c.c_iron_ns_per_m,
            c.r_i_ohm,
            c.inductance_h * 1e3,
            if c.inductance_resolved { "fitted" } else { "not resolved: default" },
            c.rms_rel_error,
            100.0 * c.max_damping_rel_error
        );
    let _ = writeln!(s, "  R_L [Ω]   c FE [N·s/m]  c fit    P FE [W]");
    for (r, p) in r.table.iter().zip(&c.points) {
        let _ = writeln!(
            s,
            "  {:>8.3}  {:>10.1}  {:>8.1}  {:>8.3}",
            r.load_resistance_ohm, r.damping_ns_per_m, p.fitted_damping_ns_per_m, r.load_power_w
        );
    }
}
