//! The paper's figures, reproduced from this code's models, each with the paper's stated values
//! beside it and its data as a CSV (long format: `series,X,Y`).
//!
//! - Figs. 2, 7b, 8b: force–velocity of the hydraulic reference (its law) and of the REC damper
//!   at short circuit, 21 Ω and open circuit: the calibrated model on the kinematic rig, one
//!   10 Hz sine period reaching ±1 m/s (the inductance's lag is the loops' width).
//! - Fig. 9: the three phase EMFs (open circuit) for a 10 Hz saw-tooth (triangle) piston motion
//!   of ±9 mm (half a pole pitch).
//! - Fig. 10b: damping normalised by the short-circuit damping, and the cycle-averaged load
//!   power, against R_L at 10 Hz and 4.5 mm: the model's sine test (lines) and the FE table's
//!   rows (points).
//! - Figs. 11, 12: rms ISO 2631 weighted body acceleration, rms road holding and rms piston
//!   speed against speed (1–130 km/h) on ISO B and C, hydraulic reference and REC damper under
//!   the comfort controller: a sweep of `recd sim` cases run here (60 s each, 2 road seeds), or
//!   the table of a `recd sweep` folder given to the report (`cluster/sweeps/paper-fig11-12.toml`:
//!   3 seeds, and the harvest controller too).
//! - Fig. 15: the body's transfer function |z_s/z_r|(f) of the Table 1 quarter car for a range
//!   of linear damping (analytic).

use crate::error::CampaignError;
use crate::sweep;
use models::rig::{sine_test, KinematicRig};
use models::PhaseLoads;
use recd_engine::error::HostError;
use recd_engine::params::RunParams;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A line through the points.
    Line,
    /// Markers only.
    Points,
    /// Bars from 0 up to each point, each as wide as the spacing of the points (a histogram:
    /// the points are its bins' lower edges, evenly spaced).
    Bars,
}

/// One series of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend and CSV name.
    pub name: String,
    /// (x, y).
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
}

/// One chart.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Its title.
    pub title: String,
    /// X axis label (with unit).
    pub x_label: String,
    /// Y axis label (with unit).
    pub y_label: String,
    /// Logarithmic X axis.
    pub log_x: bool,
    /// Names of the Y values 0, 1, 2, … (a chart of states: the axis shows the names, not
    /// numbers); empty for a numeric axis.
    pub y_names: &'static [&'static str],
    /// The data.
    pub series: Vec<Series>,
}

/// One figure: charts, the paper's values, and the file name of its CSV.
#[derive(Debug, Clone)]
pub struct Figure {
    /// `fig10b` etc.: the CSV's name.
    pub id: String,
    /// Heading.
    pub title: String,
    /// What the paper states, beside it.
    pub paper: String,
    /// The charts.
    pub charts: Vec<Chart>,
}

impl Figure {
    /// The figure's data: `chart,series,x,y` rows.
    pub fn csv(&self) -> String {
        let mut out = String::from("chart,series,x,y\n");
        for c in &self.charts {
            let chart = format!("{} [{} vs {}]", c.title, c.y_label, c.x_label);
            for s in &c.series {
                for (x, y) in &s.points {
                    out.push_str(&format!(
                        "\"{}\",\"{}\",{x},{y}\n",
                        chart.replace('"', "'"),
                        s.name
                    ));
                }
            }
        }
        out
    }
}

pub(super) fn line(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points,
        style: Style::Line,
    }
}

/// One period of `z = X sin(2π f t)` on the rig at fixed loads, after one settling period:
/// (velocity, force) every 1/400 period.
fn rig_loop(
    rec: models::RecParams,
    loads: &PhaseLoads,
    f_hz: f64,
    amplitude_m: f64,
) -> Vec<(f64, f64)> {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let motion = |t: f64| (amplitude_m * (w * t).sin(), amplitude_m * w * (w * t).cos());
    let n = 400;
    let dt = 1.0 / (f_hz * f64::from(n));
    let mut rig = KinematicRig::new(rec, 4);
    (0..2 * n)
        .map(|k| rig.step(f64::from(k) * dt, dt, motion, loads))
        .skip(n as usize)
        .map(|s| (s.piston_velocity_mps, s.force_n))
        .collect()
}

/// Figs. 2, 7b, 8b.
pub fn force_velocity(p: &RunParams) -> Figure {
    let h = p.models.hydraulic;
    let rec = p.models.rec;
    let hydraulic = (-100..=100)
        .map(|k| {
            let v = f64::from(k) / 100.0;
            (v, h.force_n(v))
        })
        .collect();
    let amplitude = 1.0 / (2.0 * std::f64::consts::PI * 10.0);
    let at = |ohm: f64| PhaseLoads {
        resistance_ohm: [ohm; 3],
    };
    let c = |ohm: f64| rec.equivalent_damping_ns_per_m(ohm);
    Figure {
        id: "fig02-07b-08b-force-velocity".into(),
        title: "Figs. 2, 7b, 8b: force–velocity, hydraulic reference and REC damper".into(),
        paper: format!(
            "Paper: hydraulic rebound C1 up to the 0.2 m/s blow-off, then C2 = 1860 N·s/m; bump C3 = 0.15·C1; \
             REC short-circuit damping C1' = 0.853·C1 = 3497 N·s/m, open circuit (back iron) 16% of it, \
             and C2' near R_L = 21 Ω. This model: C1 = {:.0}, C2 = {:.0}, C3 = {:.0} N·s/m; REC short circuit {:.0}, \
             21 Ω {:.0}, open {:.0} N·s/m (L = 0 slopes; the loops are the 10 Hz lag of L = {} mH).",
            h.c1_ns_per_m,
            h.c2_ns_per_m,
            h.c3_ns_per_m,
            c(0.0),
            c(21.0),
            c(f64::INFINITY),
            rec.inductance_h * 1e3
        ),
        charts: vec![Chart {
            title: "Force against piston velocity".into(),
            x_label: "piston velocity (m/s)".into(),
            y_label: "damper force (N)".into(),
            log_x: false,
            y_names: &[],
            series: vec![
                line("hydraulic reference", hydraulic),
                line("REC short circuit", rig_loop(rec, &PhaseLoads::SHORT, 10.0, amplitude)),
                line("REC 21 Ω", rig_loop(rec, &at(21.0), 10.0, amplitude)),
                line("REC open circuit", rig_loop(rec, &PhaseLoads::OPEN, 10.0, amplitude)),
            ],
        }],
    }
}

/// Fig. 9.
pub fn phase_voltages(p: &RunParams) -> Figure {
    let rec = p.models.rec;
    let (f, a) = (10.0, rec.pole_pitch_m / 2.0);
    // Triangle position: velocity ±4·a·f.
    let motion = move |t: f64| {
        let ph = (t * f).rem_euclid(1.0);
        let v = 4.0 * a * f;
        if ph < 0.5 {
            (-a + 4.0 * a * ph, v)
        } else {
            (a - 4.0 * a * (ph - 0.5), -v)
        }
    };
    let dt = 1e-4;
    let mut rig = KinematicRig::new(rec, 1);
    let samples: Vec<(f64, [f64; 3])> = (0..2000)
        .map(|k| {
            let s = rig.step(f64::from(k) * dt, dt, motion, &PhaseLoads::OPEN);
            (f64::from(k + 1) * dt, s.terminal_voltage_v)
        })
        .collect();
    let phase = |i: usize, name: &str| {
        line(
            name,
            samples.iter().map(|(t, v)| (*t * 1e3, v[i])).collect(),
        )
    };
    Figure {
        id: "fig09-phase-voltages".into(),
        title: "Fig. 9: phase voltages for a 10 Hz saw-tooth piston motion".into(),
        paper: format!(
            "Paper: three phase voltages 120° (electrical) apart, their shape following the position within a pole pitch, \
             reversing with the motion. This model (open circuit, ±{:.0} mm at 10 Hz, |v| = {:.2} m/s): peak K_e·|v| = {:.1} V.",
            a * 1e3,
            4.0 * a * f,
            rec.k_e_vs_per_m * 4.0 * a * f
        ),
        charts: vec![Chart {
            title: "Open-circuit phase voltages".into(),
            x_label: "time (ms)".into(),
            y_label: "phase voltage (V)".into(),
            log_x: false,
            y_names: &[],
            series: vec![phase(0, "phase a"), phase(1, "phase b"), phase(2, "phase c")],
        }],
    }
}

/// The shipped FE table's calibration (the default parameters are its result).
fn fe_calibration() -> Result<models::calibrate::CalibrationReport, CampaignError> {
    let fe_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/data/rec-damper-fe-10hz.csv"
    );
    let fe_text = include_str!("../../../../models/data/rec-damper-fe-10hz.csv");
    let table =
        models::calibrate::FeTable::parse(fe_text).map_err(|source| HostError::Calibration {
            path: fe_path.into(),
            source,
        })?;
    Ok(
        models::calibrate::calibrate(&table, models::calibrate::TestCondition::default()).map_err(
            |source| HostError::Calibration {
                path: fe_path.into(),
                source,
            },
        )?,
    )
}

/// (x, y) points.
type Points = Vec<(f64, f64)>;

/// The FE rows within the model's sweep, as (R_L, damping / short-circuit damping) and
/// (R_L, load power).
fn fe_points(report: &models::calibrate::CalibrationReport, short: f64) -> (Points, Points) {
    let fe_short = report
        .points
        .iter()
        .find(|pt| pt.load_resistance_ohm == 0.0)
        .map_or(short, |pt| pt.measured_damping_ns_per_m);
    // The FE rows within the model's sweep (an open-circuit row's R_L is far off the axis).
    let shown = |r: f64| r.is_finite() && r <= 100.0;
    let fe_damping = report
        .points
        .iter()
        .filter(|pt| shown(pt.load_resistance_ohm))
        .map(|pt| {
            (
                pt.load_resistance_ohm,
                pt.measured_damping_ns_per_m / fe_short,
            )
        })
        .collect();
    let fe_power = report
        .points
        .iter()
        .filter(|pt| shown(pt.load_resistance_ohm))
        .filter_map(|pt| {
            pt.measured_load_power_w
                .map(|w| (pt.load_resistance_ohm, w))
        })
        .collect();
    (fe_damping, fe_power)
}

/// Fig. 10b, with the FE table's rows.
pub fn damping_and_power(p: &RunParams) -> Result<Figure, CampaignError> {
    let rec = p.models.rec;
    let report = fe_calibration()?;
    let short =
        sine_test(rec, &PhaseLoads::SHORT, 10.0, 0.0045, 2, 2, 400).equivalent_damping_ns_per_m;
    let (mut damping, mut absolute, mut power) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=200 {
        let r = f64::from(k) * 0.5;
        let loads = PhaseLoads {
            resistance_ohm: [r; 3],
        };
        let t = sine_test(rec, &loads, 10.0, 0.0045, 2, 2, 400);
        damping.push((r, t.equivalent_damping_ns_per_m / short));
        absolute.push((r, t.equivalent_damping_ns_per_m));
        power.push((r, t.mean_load_power_w));
    }
    let (fe_damping, fe_power) = fe_points(&report, short);
    let points = |name: &str, pts| Series {
        name: name.into(),
        points: pts,
        style: Style::Points,
    };
    Ok(Figure {
        id: "fig10b-damping-power-vs-load".into(),
        title: "Fig. 10b: normalised damping and load power against R_L (10 Hz, 4.5 mm)".into(),
        paper: format!(
            "Paper: the load power peaks where R_L = R_i = 16.667 Ω; damping falls from C1' at short circuit \
             towards the back-iron 16%. This model: R_i = {:.3} Ω, short-circuit damping {short:.0} N·s/m \
             (c_iron + 1.5·K_e²/R_i = {:.0}); calibration rms residual {:.2}% over {} FE rows.",
            rec.r_i_ohm,
            rec.equivalent_damping_ns_per_m(0.0),
            100.0 * report.rms_rel_error,
            report.points.len()
        ),
        charts: vec![
            Chart {
                title: "Damping / short-circuit damping".into(),
                x_label: "load resistance R_L (Ω)".into(),
                y_label: "normalised damping".into(),
                log_x: false,
                y_names: &[],
                series: vec![line("model", damping), points("FE table", fe_damping)],
            },
            Chart {
                title: "Cycle-equivalent damping".into(),
                x_label: "load resistance R_L (Ω)".into(),
                y_label: "damping (N·s/m)".into(),
                log_x: false,
                y_names: &[],
                series: vec![line("model", absolute)],
            },
            Chart {
                title: "Cycle-averaged load power".into(),
                x_label: "load resistance R_L (Ω)".into(),
                y_label: "load power (W)".into(),
                log_x: false,
                y_names: &[],
                series: vec![line("model", power), points("FE table", fe_power)],
            },
        ],
    })
}

/// The sweep behind Figs. 11 and 12: (setup, road, speed) → mean of (body accel, road holding,
/// piston speed) over the seeds.
pub type Ride = std::collections::BTreeMap<(String, String, i64), (f64, f64, f64)>;

const SPEEDS: [i64; 15] = [
    1, 10, 20, 30, 35, 40, 50, 60, 70, 80, 90, 100, 110, 120, 130,
];

/// Runs the sweep of Figs. 11–12 on all cores.
pub fn ride_sweep() -> Result<Ride, CampaignError> {
    let text = format!(
        "[sweep]\nname = \"report\"\nreplicates = 2\n[fixed]\nduration = 60\n[axes]\nroad = [\"B\", \"C\"]\nspeed = {SPEEDS:?}\nsetup = [{{ label = \"hydraulic reference\", damper = \"hydraulic\" }}, {{ label = \"REC comfort\", damper = \"rec\", controller = \"comfort\" }}]\n"
    );
    let sweep = sweep::file::parse(
        std::path::Path::new("report-sweep.toml"),
        &text,
        sweep::DEFAULT_MAX_CASES,
    )?;
    let stop = std::sync::atomic::AtomicBool::new(false);
    let cases: Vec<&sweep::file::Case> = sweep.cases.iter().collect();
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let outcomes = sweep::run_cases(&cases, jobs, &stop, true);
    // (body accel, road holding, piston speed, count) summed per key.
    type Sums = std::collections::BTreeMap<(String, String, i64), (f64, f64, f64, f64)>;
    let mut sums: Sums = Default::default();
    for (case, outcome) in cases.iter().zip(outcomes) {
        let result = outcome.map_err(CampaignError::FigureRun)?;
        let (Some(plan), Some(s)) = (case.sim(), result.sim()) else {
            continue;
        };
        let setup = if matches!(plan.config.damper, models::DamperModel::Hydraulic(_)) {
            "hydraulic reference"
        } else {
            "REC comfort"
        };
        let key = (
            setup.to_string(),
            plan.config.road_class.letter().to_string(),
            match plan.config.speed {
                models::SpeedProfile::Constant { speed_kmh } => speed_kmh as i64,
                models::SpeedProfile::Cycle(_) => 0,
            },
        );
        let e = sums.entry(key).or_default();
        e.0 += s.ride.rms_weighted_body_accel_mps2;
        e.1 += s.ride.rms_road_holding;
        e.2 += s.ride.rms_piston_speed_mps;
        e.3 += 1.0;
    }
    Ok(sums
        .into_iter()
        .map(|(k, (a, r, v, n))| (k, (a / n, r / n, v / n)))
        .collect())
}

fn ride_series(ride: &Ride, pick: impl Fn(&(f64, f64, f64)) -> f64) -> Vec<Series> {
    let mut out = Vec::new();
    let setups: std::collections::BTreeSet<&String> = ride.keys().map(|(s, _, _)| s).collect();
    let roads: std::collections::BTreeSet<&String> = ride.keys().map(|(_, r, _)| r).collect();
    for setup in setups {
        for road in &roads {
            let pts = ride
                .iter()
                .filter(|((s, r, _), _)| s == setup && r == *road)
                .map(|((_, _, v), m)| (*v as f64, pick(m)))
                .collect();
            out.push(line(&format!("{setup}, ISO {road}"), pts));
        }
    }
    out
}

/// Fig. 11.
pub fn comfort_and_road_holding(ride: &Ride, source: &str) -> Figure {
    Figure {
        id: "fig11-comfort-road-holding".into(),
        title: "Fig. 11: comfort and road holding against speed, ISO B and C".into(),
        paper: "Paper: the REC damper under the comfort controller matches the hydraulic reference's comfort \
                and road holding within a few per cent at every speed; road holding stays below 1 (the tyre \
                stays on the road) on B and C up to 100 km/h."
            .to_string()
            + " Here: "
            + source
            + ".",
        charts: vec![
            Chart {
                title: "rms weighted body acceleration (ISO 2631)".into(),
                x_label: "speed (km/h)".into(),
                y_label: "rms weighted acceleration (m/s²)".into(),
                log_x: false,
                y_names: &[],
                series: ride_series(ride, |m| m.0),
            },
            Chart {
                title: "rms road holding".into(),
                x_label: "speed (km/h)".into(),
                y_label: "rms road-holding index".into(),
                log_x: false,
                y_names: &[],
                series: ride_series(ride, |m| m.1),
            },
        ],
    }
}

/// Fig. 12, with the paper's three stated points.
pub fn piston_speed(ride: &Ride) -> Figure {
    let mut series = ride_series(ride, |m| m.2);
    series.push(Series {
        name: "paper (REC comfort)".into(),
        points: vec![(100.0, 0.135), (100.0, 0.31), (35.0, 0.17)],
        style: Style::Points,
    });
    Figure {
        id: "fig12-piston-speed".into(),
        title: "Fig. 12: rms piston speed against speed, ISO B and C".into(),
        paper: "Paper: rms piston speed 0.135 m/s on B at 100 km/h, 0.31 m/s on C at 100 km/h, 0.17 m/s on C \
                at 35 km/h (REC damper, comfort)."
            .into(),
        charts: vec![Chart {
            title: "rms piston speed".into(),
            x_label: "speed (km/h)".into(),
            y_label: "rms piston speed (m/s)".into(),
            log_x: false,
            y_names: &[],
            series,
        }],
    }
}

/// Fig. 15.
pub fn body_transfer_function(p: &RunParams) -> Figure {
    let q = p.models.quarter_car;
    let (f_body, f_wheel) = q.natural_frequencies_hz();
    let series = [300.0, 600.0, 1200.0, 2500.0, 3500.0, 5000.0]
        .iter()
        .map(|&c| {
            let pts = (0..=400)
                .map(|k| {
                    let f = 0.1 * 10f64.powf(f64::from(k) / 400.0 * 2.5);
                    (f, q.body_transmissibility(c, f))
                })
                .collect();
            line(&format!("c = {c} N·s/m"), pts)
        })
        .collect();
    Figure {
        id: "fig15-body-transfer".into(),
        title: "Fig. 15: body transfer function for a range of damping".into(),
        paper: format!(
            "Paper (Table 1: m_s = {} kg, m_u = {} kg, k_s = {} N/m, k_t = {} N/m): the body resonance near \
             the body natural frequency, damped as c grows, and the wheel-hop resonance. Undamped natural \
             frequencies of this quarter car: body {f_body:.3} Hz, wheel {f_wheel:.2} Hz.",
            q.sprung_mass_kg, q.unsprung_mass_kg, q.spring_stiffness_n_per_m, q.tyre_stiffness_n_per_m
        ),
        charts: vec![Chart {
            title: "|z_s / z_r|".into(),
            x_label: "frequency (Hz)".into(),
            y_label: "body displacement / road displacement".into(),
            log_x: true,
            y_names: &[],
            series,
        }],
    }
}
