//! FE cases (`[sweep] case = "fe"`): each case is one `recd fe` run on the geometry file with
//! the case's keys set, and its row holds the FE results a design curve is drawn from (paper
//! Fig. 7a: the short-circuit damping against ζ and against the iron-pole height / pitch).
//!
//! ```toml
//! [sweep]
//! case = "fe"
//! geometry = "my-damper.toml"   # optional: the shipped geometry by default; relative to this file
//! [fixed]
//! mesh = "coarse"               # `recd fe`'s options: mesh, positions
//! [axes]
//! "piston.zeta" = [0.12, 0.15, 0.18, 0.21, 0.24]   # geometry keys, section.key
//! ```
//!
//! Choices:
//! - **Threads**: a case solves one FE problem at a time; the sweep runs `--jobs` cases at once,
//!   so a sweep on N cores keeps N solves busy as `recd fe --jobs N` does.
//! - **Files**: each case writes `recd fe`'s tables into `fe/<case id>/` under the sweep's
//!   output folder (the calibration table, flux linkage, inductance, iron damping, the EMF and
//!   `fe-summary.json`); a case that ran keeps no scratch (`work/`, the meshes and solver
//!   files: tens of MB a case), a failed one keeps it for inspection, as `recd fe` does.
//! - **No seeds, no replicates**: an FE solve is deterministic, so `seed` and `replicates` are
//!   refused, and the table has no `replicate` and `seed` columns.
//! - **The row**: the geometry's own ζ and pole ratio (`zeta`, `pole_ratio`, whatever the axes
//!   are called), the layout they imply (pitch, magnets, turns per coil), then the FE results.
//!   Like a `recd sim` row it leaves the wall time out: a row is a function of the sweep file,
//!   the recd build and the solvers (whose versions each case's `fe-summary.json` names).

use super::axes::{At, Setting};
use crate::error::CampaignError;
use recd_fe::damper::{Geometry, MeshLevel};
use recd_fe::run::{FeReport, FeSpec};
use std::collections::BTreeMap;
use std::path::Path;

/// The `recd fe` options an FE sweep may set.
pub const FE_OPTIONS: &[&str] = &["mesh", "positions"];

/// `recd fe` options an FE sweep refuses, and why.
pub(super) const FE_REFUSED: &[(&str, &str)] = &[
    (
        "out",
        "each case writes into fe/<case id>/ in the sweep's --out folder",
    ),
    ("jobs", "the sweep's --jobs runs that many cases at once"),
    (
        "geometry",
        "set the base geometry file as `geometry` in [sweep]",
    ),
    ("json", "a sweep writes its table"),
];

/// The result columns of an FE case's row.
pub const FE_COLUMNS: &[&str] = &[
    "zeta",
    "pole_ratio",
    "pitch_mm",
    "magnets",
    "turns_per_coil",
    "k_e_vs_per_m",
    "phase_inductance_h",
    "cogging_force_peak_n",
    "iron_damping_ns_per_m",
    "short_circuit_damping_ns_per_m",
    "open_circuit_damping_ns_per_m",
    "peak_power_load_ohm",
    "peak_power_w",
    "calibration_rms_residual",
];

/// One FE case: the `recd fe` run (its `out` set when it runs) on its geometry.
#[derive(Debug, Clone)]
pub struct FeCase {
    /// Mesh level and positions; `out` is the case's folder once it runs.
    pub spec: FeSpec,
    /// The base geometry with the case's keys set, checked.
    pub geometry: Geometry,
}

/// A case's `recd fe` run from its settings (the geometry keys set into the base table, the
/// options into the spec); a value the geometry or `recd fe` refuses is named with its line.
pub(super) fn build(
    at: &At<'_>,
    settings: &BTreeMap<&str, &Setting>,
    base: &toml::Table,
    index: usize,
) -> Result<FeCase, CampaignError> {
    let mut geometry = base.clone();
    let mut spec = FeSpec::new(std::path::PathBuf::new());
    spec.quiet = true;
    spec.jobs = Some(1);
    for (key, s) in settings {
        let bad = |why: String| at.err(s.line, key, format!("case {index}: {why}"));
        match key.split_once('.') {
            Some((section, field)) => {
                if let Some(t) = geometry
                    .get_mut(section)
                    .and_then(toml::Value::as_table_mut)
                {
                    t.insert(field.to_string(), s.value.clone());
                }
            }
            None if *key == "mesh" => {
                spec.mesh = s
                    .value
                    .clone()
                    .try_into::<MeshLevel>()
                    .map_err(|_| bad(format!("`{}`: coarse, medium or fine", s.cell)))?;
            }
            None => {
                spec.positions = s
                    .value
                    .as_integer()
                    .and_then(|p| usize::try_from(p).ok())
                    .ok_or_else(|| bad(format!("`{}` is not a whole number", s.cell)))?;
            }
        }
    }
    spec.check().map_err(|e| {
        let key = if settings.contains_key("positions") {
            "positions"
        } else {
            ""
        };
        let line = settings.get(key).map_or(1, |s| s.line);
        at.err(line, key, format!("case {index}: {e}"))
    })?;
    let geometry = Geometry::from_table(geometry).map_err(|why| {
        // The geometry's error names its key; the earliest geometry key the case sets is where
        // the sweep file says it.
        let (key, line) = settings
            .iter()
            .filter(|(k, _)| k.contains('.'))
            .map(|(k, s)| (k.to_string(), s.line))
            .min_by_key(|(_, l)| *l)
            .unwrap_or_default();
        at.err(line, &key, format!("case {index}: the geometry: {why}"))
    })?;
    Ok(FeCase { spec, geometry })
}

/// Runs one case into `dir` (created); its scratch folder goes once the case has run.
pub fn run(case: &FeCase, dir: &Path) -> Result<FeReport, String> {
    let spec = FeSpec {
        out: dir.to_path_buf(),
        ..case.spec.clone()
    };
    let report = recd_fe::run::run_with(&spec, &case.geometry).map_err(|e| e.to_string())?;
    let work = dir.join("work");
    std::fs::remove_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    Ok(report)
}

/// A case's result cells, in [`FE_COLUMNS`]' order.
pub fn cells(case: &FeCase, r: &FeReport) -> Vec<String> {
    let load = |pick: fn(&[recd_fe::table::TableRow]) -> Option<&recd_fe::table::TableRow>| {
        pick(&r.table).map_or_else(String::new, |row| row.damping_ns_per_m.to_string())
    };
    let iron = r
        .iron
        .iter()
        .min_by(|a, b| a.speed_mps.total_cmp(&b.speed_mps))
        .map_or_else(String::new, |e| e.damping_ns_per_m.to_string());
    vec![
        case.geometry.piston.zeta.to_string(),
        case.geometry.piston.pole_ratio.to_string(),
        (r.layout.pitch_m * 1e3).to_string(),
        r.layout.magnets.to_string(),
        r.layout.turns_per_coil.to_string(),
        r.k_e_vs_per_m.to_string(),
        r.inductance.phase_h.to_string(),
        r.cogging_force_peak_n.to_string(),
        iron,
        load(|t| t.iter().find(|row| row.load_resistance_ohm == 0.0)),
        load(|t| {
            t.iter()
                .find(|row| row.load_resistance_ohm >= recd_fe::table::OPEN_CIRCUIT_OHM)
        }),
        r.peak_power_load_ohm.to_string(),
        r.peak_power_w.to_string(),
        r.calibration.rms_rel_error.to_string(),
    ]
}

#[cfg(test)]
mod tests {
    use super::super::file::tests::{error, sweep};
    use super::super::file::{load, Case, CaseKind, CasePlan};
    use super::*;

    fn fe(c: &Case) -> &FeCase {
        match &c.plan {
            CasePlan::Fe(f) => f,
            CasePlan::Sim(_) => panic!("case {} is a sim case", c.index),
        }
    }

    #[test]
    fn an_fe_sweep_sets_geometry_keys_and_fe_options() {
        let text = "[sweep]\ncase = \"fe\"\n[fixed]\nmesh = \"medium\"\npositions = 8\n[axes]\n\"piston.zeta\" = [0.15, 0.21]\n\"stator.strands_in_hand\" = [2, 4]\n";
        let s = sweep(text);
        assert_eq!(s.kind, CaseKind::Fe);
        assert_eq!(s.cases.len(), 4);
        let shipped = recd_fe::damper::Geometry::shipped();
        let got: Vec<(f64, u32)> = s
            .cases
            .iter()
            .map(|c| {
                let f = fe(c);
                assert_eq!(f.spec.mesh, recd_fe::damper::MeshLevel::Medium);
                assert_eq!(f.spec.positions, 8);
                assert_eq!(f.spec.jobs, Some(1), "one solve at a time per case");
                // Every key the case does not set is the shipped file's.
                assert_eq!(f.geometry.piston.pole_ratio, shipped.piston.pole_ratio);
                assert_eq!(
                    f.geometry.stator,
                    recd_fe::damper::Stator {
                        strands_in_hand: f.geometry.stator.strands_in_hand,
                        ..shipped.stator.clone()
                    }
                );
                (f.geometry.piston.zeta, f.geometry.stator.strands_in_hand)
            })
            .collect();
        assert_eq!(got, [(0.15, 2), (0.15, 4), (0.21, 2), (0.21, 4)]);
        // An FE table has no road: no replicate and no seed columns; its results are FE's.
        let h = super::super::table::header(&s);
        assert_eq!(
            &h[..4],
            ["case", "case_id", "piston.zeta", "stator.strands_in_hand"]
        );
        assert!(!h.iter().any(|c| c == "seed" || c == "replicate"), "{h:?}");
        for c in ["zeta", "short_circuit_damping_ns_per_m", "k_e_vs_per_m"] {
            assert!(h.iter().any(|x| x == c), "{c} in {h:?}");
        }
        // The same settings as a sim sweep's would be another sweep.
        let sim = sweep("[axes]\n\"rec.r_i_ohm\" = [12.0, 16.0]\n");
        assert_ne!(sim.hash, s.hash);
        assert_eq!(sim.kind, CaseKind::Sim);
    }

    #[test]
    fn an_fe_sweep_refuses_what_fe_does_not_take() {
        let fe = "[sweep]\ncase = \"fe\"\n";
        let cases: &[(String, usize, &str, &str)] = &[
            (
                format!("{fe}[axes]\n\"rec.r_i_ohm\" = [1.0]\n"),
                4,
                "rec.r_i_ohm",
                "not a key of the geometry file",
            ),
            (
                format!("{fe}[axes]\nduration = [1.0]\n"),
                4,
                "duration",
                "neither a `recd fe` option",
            ),
            (
                format!("{fe}[axes]\njobs = [2]\n"),
                4,
                "jobs",
                "--jobs runs that many cases",
            ),
            (
                format!("{fe}[axes]\nmesh = [\"huge\"]\n"),
                4,
                "mesh",
                "coarse, medium or fine",
            ),
            (
                format!("{fe}[axes]\npositions = [4]\n"),
                4,
                "positions",
                "at least 8",
            ),
            (
                format!("{fe}[axes]\n\"piston.zeta\" = [\"wide\"]\n"),
                4,
                "piston.zeta",
                "string",
            ),
            (
                format!("{fe}[axes]\n\"piston.zeta\" = [-0.1]\n"),
                4,
                "piston.zeta",
                "the geometry",
            ),
            (
                format!("{fe}replicates = 2\n[axes]\nmesh = [\"coarse\"]\n"),
                3,
                "replicates",
                "deterministic",
            ),
            (
                format!("{fe}params = \"p.toml\"\n[axes]\nmesh = [\"coarse\"]\n"),
                3,
                "params",
                "geometry",
            ),
            (
                "[sweep]\ncase = \"cfd\"\n[axes]\nroad = [\"B\"]\n".into(),
                2,
                "case",
                "sim (the default) or fe",
            ),
            (
                "[sweep]\ngeometry = \"g.toml\"\n[axes]\nroad = [\"B\"]\n".into(),
                2,
                "geometry",
                "case = \"fe\"",
            ),
        ];
        for (text, line, key, why) in cases {
            let (l, k, w) = error(text);
            assert_eq!((l, k.as_str()), (*line, *key), "{text}: {w}");
            assert!(w.contains(why), "{text}: {w}");
        }
    }

    #[test]
    fn the_shipped_design_curve_sweep_holds_fig_7a() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../cluster/sweeps/fe-fig7a.toml"
        ));
        let s = load(path, super::super::DEFAULT_MAX_CASES).expect("the shipped FE sweep");
        assert_eq!(s.kind, CaseKind::Fe);
        let ratios: Vec<(f64, f64)> = s
            .cases
            .iter()
            .map(|c| {
                let g = &fe(c).geometry.piston;
                (g.zeta, g.pole_ratio)
            })
            .collect();
        // The ζ curve at the paper's pole ratio, through the paper's optimum on both sides.
        let zetas: Vec<f64> = ratios.iter().filter(|r| r.1 == 0.27).map(|r| r.0).collect();
        assert!(
            zetas.contains(&0.18)
                && zetas.iter().any(|&z| z < 0.18)
                && zetas.iter().any(|&z| z > 0.18),
            "{zetas:?}"
        );
        // The pole-ratio curve at the paper's ζ, across the paper's range 0.21–0.29.
        let poles: Vec<f64> = ratios.iter().filter(|r| r.0 == 0.18).map(|r| r.1).collect();
        assert!(
            poles.iter().any(|&p| p < 0.21) && poles.iter().any(|&p| p > 0.29),
            "{poles:?}"
        );
        assert!(poles.contains(&0.27), "{poles:?}");
        assert_eq!(
            zetas.len() + poles.len(),
            s.cases.len() + 1,
            "the shipped design is in both"
        );
    }
}
