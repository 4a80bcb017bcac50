//! `recd fe`: writes the damper's FE problems, runs gmsh and GetDP on them, and writes the
//! tables (flux linkage, inductance, iron damping, the calibration table, the open-circuit EMF)
//! and a summary into the output folder; the calibration table is then fitted by the same
//! reduced model `recd calibrate` fits, and its residuals reported.

use crate::damper::{Geometry, Layout, MeshLevel};
use crate::error::FeError;
use crate::problems::{self, EddyPoint, EmfHarmonics, FluxPoint, Inductance};
use crate::solver::Tools;
use crate::table::{self, FeDamper, TableRow};
use models::calibrate::{calibrate, CalibrationReport, FeTable, TestCondition};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// What `recd fe` is asked for (its options under their flags' names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeSpec {
    /// The output folder (created; the scratch folders of the solves go in `work/` inside it).
    pub out: PathBuf,
    /// The mesh level.
    pub mesh: MeshLevel,
    /// A geometry file instead of the shipped one.
    pub geometry: Option<PathBuf>,
    /// Piston positions over the electrical period (problem 1).
    pub positions: usize,
    /// Parallel solves (default: the machine's cores).
    pub jobs: Option<usize>,
    /// The sine test's frequency.
    pub frequency_hz: f64,
    /// The sine test's amplitude (default: a quarter pitch).
    pub amplitude_mm: Option<f64>,
    /// No progress lines on stderr.
    pub quiet: bool,
}

impl FeSpec {
    /// The command line's defaults, writing into `out`.
    pub fn new(out: PathBuf) -> Self {
        FeSpec {
            out,
            mesh: MeshLevel::Coarse,
            geometry: None,
            positions: 12,
            jobs: None,
            frequency_hz: 10.0,
            amplitude_mm: None,
            quiet: false,
        }
    }
}

impl FeSpec {
    /// The values in their ranges (what clap checks for the command line, for a library's
    /// caller).
    pub fn check(&self) -> Result<(), FeError> {
        if self.positions < 8 || self.positions > 360 {
            return Err(FeError::BadValue {
                option: "positions",
                why: format!(
                    "{}: at least 8 (the 3rd harmonic) and at most 360",
                    self.positions
                ),
            });
        }
        if !(self.frequency_hz > 0.0 && self.frequency_hz <= 1000.0) {
            return Err(FeError::BadValue {
                option: "frequency_hz",
                why: format!("{}: above 0 and at most 1000 Hz", self.frequency_hz),
            });
        }
        if let Some(a) = self.amplitude_mm.filter(|a| !(*a > 0.0 && *a <= 100.0)) {
            return Err(FeError::BadValue {
                option: "amplitude_mm",
                why: format!("{a}: above 0 and at most 100 mm"),
            });
        }
        Ok(())
    }
}

/// The speeds of the iron's eddy-current problem (m/s): the damper's range, and beyond it to
/// show where the skin effect turns the damping down.
pub const IRON_SPEEDS_MPS: [f64; 7] = [0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 6.4];

/// Wall time of one problem.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    /// The problem.
    pub problem: &'static str,
    /// Its solves.
    pub solves: usize,
    /// Wall time.
    pub wall_s: f64,
}

/// What `recd fe` found (the summary, `fe-summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeReport {
    /// The mesh level.
    pub mesh: MeshLevel,
    /// The commit recd was built from.
    pub commit: &'static str,
    /// The solvers.
    pub tools: Tools,
    /// The dimensions the geometry implies.
    pub layout: Layout,
    /// EMF constant, fundamental, per-phase peak, the mean over the three phases (V·s/m).
    pub k_e_vs_per_m: f64,
    /// Each phase's Fourier analysis.
    pub phases: [EmfHarmonics; 3],
    /// Largest |cogging force| over the positions (N).
    pub cogging_force_peak_n: f64,
    /// Problem 1's points.
    pub flux: Vec<FluxPoint>,
    /// Problem 2.
    pub inductance: Inductance,
    /// Problem 3.
    pub iron: Vec<EddyPoint>,
    /// Problem 4: the calibration table.
    pub table: Vec<TableRow>,
    /// The load of the largest load power (a golden-section search on the time-domain model).
    pub peak_power_load_ohm: f64,
    /// That power.
    pub peak_power_w: f64,
    /// The reduced model `recd calibrate` fits, fitted to the table.
    pub calibration: CalibrationReport,
    /// The test condition of the table.
    pub test_condition: TestCondition,
    /// Wall time per problem.
    pub timings: Vec<Timing>,
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
}

struct Counter<'a> {
    done: Mutex<usize>,
    total: usize,
    quiet: bool,
    problem: &'a str,
}

impl Counter<'_> {
    fn tick(&self) {
        if let Ok(mut d) = self.done.lock() {
            *d += 1;
            if !self.quiet {
                eprintln!("recd fe: {} solve {}/{}", self.problem, *d, self.total);
            }
        }
    }
}

fn timed<T>(
    timings: &mut Vec<Timing>,
    problem: &'static str,
    solves: usize,
    f: impl FnOnce() -> Result<T, FeError>,
) -> Result<T, FeError> {
    let t = Instant::now();
    let out = f()?;
    timings.push(Timing {
        problem,
        solves,
        wall_s: t.elapsed().as_secs_f64(),
    });
    Ok(out)
}

/// Runs the four problems and writes their tables; returns the summary.
pub fn run(spec: &FeSpec) -> Result<FeReport, FeError> {
    spec.check()?;
    let (geometry, layout) = load_geometry(spec)?;
    run_geometry(spec, &geometry, layout)
}

/// [`run`] on a geometry already read and checked (a sweep case's: its base file with the
/// case's keys set); `spec.geometry` is not read.
pub fn run_with(spec: &FeSpec, geometry: &Geometry) -> Result<FeReport, FeError> {
    spec.check()?;
    let layout = geometry.layout().map_err(|message| FeError::Geometry {
        path: "the sweep case's geometry".into(),
        message,
    })?;
    run_geometry(spec, geometry, layout)
}

fn run_geometry(spec: &FeSpec, geometry: &Geometry, layout: Layout) -> Result<FeReport, FeError> {
    let tools = Tools::find()?;
    let work = spec.out.join("work");
    std::fs::create_dir_all(&work).map_err(|e| FeError::io(&work, e))?;
    let jobs = spec
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let level = spec.mesh;
    let setup = problems::Setup {
        tools: &tools,
        geometry,
        layout: &layout,
        level,
        jobs,
        work: &work,
    };
    let (flux, inductance, iron, mut timings) = solve_problems(setup, spec.positions, spec.quiet)?;
    let phases = [0, 1, 2].map(|p| {
        let samples: Vec<(f64, f64)> = flux
            .iter()
            .map(|f| (f.position_m, f.phase_flux_wb[p]))
            .collect();
        problems::harmonics(layout.pitch_m, &samples)
    });
    let iron_points: Vec<(f64, f64)> = iron
        .iter()
        .map(|e| (e.speed_mps, e.damping_ns_per_m))
        .collect();
    let d = FeDamper::new(
        phases.clone(),
        layout.pitch_m,
        inductance.matrix_h,
        layout.phase_resistance_ohm,
        &iron_points,
    );
    let cond = TestCondition {
        frequency_hz: spec.frequency_hz,
        amplitude_m: spec.amplitude_mm.map_or(layout.pitch_m / 4.0, |a| a * 1e-3),
    };
    let t = Instant::now();
    let rows = table::table(&d, cond.frequency_hz, cond.amplitude_m);
    let (peak_power_load_ohm, peak_power_w) = peak_power(&d, cond);
    timings.push(Timing {
        problem: "time-domain table",
        solves: 0,
        wall_s: t.elapsed().as_secs_f64(),
    });
    let csv = table::csv(&header(&tools, level, &layout, cond), &rows);
    let parsed = FeTable::parse(&csv).map_err(|e| FeError::Table(e.to_string()))?;
    let calibration = calibrate(&parsed, cond).map_err(|e| FeError::Table(e.to_string()))?;
    let mut report = FeReport {
        mesh: level,
        commit: env!("RECD_FE_COMMIT"),
        k_e_vs_per_m: phases.iter().map(|p| p.k_e_vs_per_m).sum::<f64>() / 3.0,
        cogging_force_peak_n: flux.iter().map(|f| f.force_n.abs()).fold(0.0, f64::max),
        tools,
        layout,
        phases,
        flux,
        inductance,
        iron,
        table: rows,
        peak_power_load_ohm,
        peak_power_w,
        calibration,
        test_condition: cond,
        timings,
        files: Vec::new(),
    };
    report.files = write_tables(&spec.out, &report, &d, &csv)?;
    Ok(report)
}

/// The geometry asked for (the shipped one by default) and its layout.
fn load_geometry(spec: &FeSpec) -> Result<(Geometry, Layout), FeError> {
    let geometry = match &spec.geometry {
        Some(p) => Geometry::read(p)?,
        None => Geometry::shipped(),
    };
    let layout = geometry.layout().map_err(|message| FeError::Geometry {
        path: "data/rec-damper.toml".into(),
        message,
    })?;
    Ok((geometry, layout))
}

type Solved = (Vec<FluxPoint>, Inductance, Vec<EddyPoint>, Vec<Timing>);

/// Problems 1–3, each timed.
fn solve_problems(
    setup: problems::Setup<'_>,
    positions: usize,
    quiet: bool,
) -> Result<Solved, FeError> {
    let mut timings = Vec::new();
    let counter = |problem, total| Counter {
        done: Mutex::new(0),
        total,
        quiet,
        problem,
    };
    let c1 = counter("flux linkage", positions);
    let mut flux = timed(
        &mut timings,
        "flux linkage over position",
        positions,
        || problems::flux_sweep(setup, positions, &|| c1.tick()),
    )?;
    let c2 = counter("inductance", 4);
    let mut inductance = timed(&mut timings, "inductance matrix", 4, || {
        problems::inductance(setup, 0.5, &|| c2.tick())
    })?;
    let n = IRON_SPEEDS_MPS.len() + 1;
    let c3 = counter("iron eddy currents", n);
    let mut iron = timed(&mut timings, "iron eddy currents over speed", n, || {
        problems::eddy_sweep(setup, &IRON_SPEEDS_MPS, &|| c3.tick())
    })?;
    problems::in_series(setup.layout.modules, &mut flux, &mut inductance, &mut iron);
    Ok((flux, inductance, iron, timings))
}

/// The load of the largest load power: golden-section search on the time-domain model.
fn peak_power(d: &FeDamper, cond: TestCondition) -> (f64, f64) {
    let p = |r: f64| table::row(d, r, cond.frequency_hz, cond.amplitude_m).load_power_w;
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (0.1 * d.r_i_ohm, 10.0 * d.r_i_ohm);
    for _ in 0..40 {
        let (x1, x2) = (b - g * (b - a), a + g * (b - a));
        if p(x1) < p(x2) {
            a = x1;
        } else {
            b = x2;
        }
    }
    let r = (a + b) / 2.0;
    (r, p(r))
}

fn header(tools: &Tools, level: MeshLevel, layout: &Layout, cond: TestCondition) -> Vec<String> {
    vec![
        "REC damper FE results: damping and load power vs per-phase load resistance (paper Fig. 10b),".into(),
        format!(
            "sinusoidal piston motion {} Hz, {:.3} mm amplitude, all three phases loaded alike.",
            cond.frequency_hz,
            cond.amplitude_m * 1e3
        ),
        format!(
            "Made by `recd fe --mesh {}` at commit {}: gmsh {} meshes, GetDP {} solves (axisymmetric,",
            level.name(),
            env!("RECD_FE_COMMIT"),
            tools.gmsh_version,
            tools.getdp_version
        ),
        "nonlinear iron); flux linkage over position, inductance matrix and iron eddy damping over speed".into(),
        "from FE, reduced by the time-domain three-phase circuit model of models/src/fe_reduction.rs.".into(),
        format!(
            "Geometry host/fe/data/rec-damper.toml: pitch {:.1} mm, {} magnets, {} module(s) of {} coils of {} turns ({} in hand) per phase, R_i {:.3} ohm.",
            layout.pitch_m * 1e3,
            layout.magnets,
            layout.modules,
            layout.coils_per_phase,
            layout.turns_per_coil,
            layout.strands_in_hand,
            layout.phase_resistance_ohm
        ),
        "The 1e9 ohm row is open circuit.".into(),
    ]
}

fn write_tables(
    out: &Path,
    r: &FeReport,
    d: &FeDamper,
    table_csv: &str,
) -> Result<Vec<String>, FeError> {
    let mut files = Vec::new();
    let mut put = |name: &str, text: String| -> Result<(), FeError> {
        recd_engine::files::write_atomically(&out.join(name), text.as_bytes())?;
        files.push(name.to_string());
        Ok(())
    };
    let mut flux = String::from("position_mm,psi_a_wb,psi_b_wb,psi_c_wb,force_n\n");
    for f in &r.flux {
        let [a, b, c] = f.phase_flux_wb;
        flux.push_str(&format!(
            "{:.4},{a:.6e},{b:.6e},{c:.6e},{:.4}\n",
            f.position_m * 1e3,
            f.force_n
        ));
    }
    put("flux_linkage.csv", flux)?;
    let mut l = String::from("phase,l_a_h,l_b_h,l_c_h\n");
    for (name, row) in ["a", "b", "c"].iter().zip(r.inductance.matrix_h) {
        l.push_str(&format!(
            "{name},{:.6e},{:.6e},{:.6e}\n",
            row[0], row[1], row[2]
        ));
    }
    put("inductance.csv", l)?;
    let mut iron = String::from("speed_mps,damping_ns_per_m,force_damping_ns_per_m\n");
    for e in &r.iron {
        iron.push_str(&format!(
            "{},{:.3},{:.3}\n",
            e.speed_mps, e.damping_ns_per_m, e.force_damping_ns_per_m
        ));
    }
    put("iron_damping.csv", iron)?;
    put("rec-damper-fe-10hz.csv", table_csv.to_string())?;
    let mut emf = String::from("time_s,e_a_v,e_b_v,e_c_v\n");
    for (t, e) in table::open_circuit_emf(
        d,
        r.test_condition.frequency_hz,
        r.test_condition.amplitude_m,
        200,
    ) {
        emf.push_str(&format!("{t:.6},{:.4},{:.4},{:.4}\n", e[0], e[1], e[2]));
    }
    put("open_circuit_emf.csv", emf)?;
    put("rec-params.toml", rec_params_toml(r))?;
    files.push("fe-summary.json".into());
    let json = serde_json::to_string_pretty(&FeReportFiles {
        report: r,
        files: &files,
    })
    .unwrap_or_default();
    recd_engine::files::write_atomically(&out.join("fe-summary.json"), json.as_bytes())?;
    Ok(files)
}

#[derive(Serialize)]
struct RecSection {
    rec: models::RecParams,
}

/// The `[rec]` parameters for `recd sim --params`: K_e, R_i and c_iron as the reduced model fits
/// the table (what `recd calibrate` would write), the inductance from the FE (a 10 Hz table
/// does not resolve it: ωL is under 1% of R_i).
fn rec_params_toml(r: &FeReport) -> String {
    let c = &r.calibration;
    let rec = models::RecParams {
        k_e_vs_per_m: c.k_e_vs_per_m,
        r_i_ohm: c.r_i_ohm,
        c_iron_ns_per_m: c.c_iron_ns_per_m,
        inductance_h: r.inductance.phase_h,
        pole_pitch_m: r.layout.pitch_m,
    };
    format!(
        "# REC damper parameters from `recd fe --mesh {}` (commit {}): K_e, R_i, c_iron fitted to\n# its table (rms relative error {:.2e}), L = L_s - M from its inductance matrix.\n{}",
        r.mesh.name(),
        r.commit,
        c.rms_rel_error,
        toml::to_string(&RecSection { rec }).unwrap_or_default()
    )
}

#[derive(Serialize)]
struct FeReportFiles<'a> {
    #[serde(flatten)]
    report: &'a FeReport,
    #[serde(rename = "files_written")]
    files: &'a [String],
}
