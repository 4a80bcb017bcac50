//! `recd calibrate`: fits the REC model to an FE table, reports every row, writes a `[rec]` TOML.

use crate::error::HostError;
use crate::spec::CalibrateSpec;
use models::calibrate::{calibrate, CalibrationReport, FeTable, TestCondition};
use serde::Serialize;

/// Runs the calibration and returns the report (and writes the parameter file, if asked for).
pub fn run(args: &CalibrateSpec) -> Result<CalibrationReport, HostError> {
    args.check()?;
    let text = crate::files::read_text(&args.file)?;
    let calibration_error = |source| HostError::Calibration {
        path: args.file.clone(),
        source,
    };
    let table = FeTable::parse(&text).map_err(calibration_error)?;
    let cond = TestCondition {
        frequency_hz: args.frequency_hz,
        amplitude_m: args.amplitude_mm * 1e-3,
    };
    let report = calibrate(&table, cond).map_err(calibration_error)?;
    if let Some(out) = &args.out {
        crate::files::write_atomically(out, rec_toml(&report, args).as_bytes())?;
    }
    Ok(report)
}

#[derive(Serialize)]
struct RecSection {
    rec: models::RecParams,
}

/// The `[rec]` parameter file for `recd sim --params`.
pub fn rec_toml(report: &CalibrationReport, args: &CalibrateSpec) -> String {
    let rec = report.rec_params(args.pole_pitch_mm * 1e-3);
    let body = toml::to_string(&RecSection { rec }).unwrap_or_default();
    format!(
        "# REC damper parameters calibrated by `recd calibrate {}`\n# rms relative error {:.3e}; inductance {}\n{body}",
        args.file.display(),
        report.rms_rel_error,
        if report.inductance_resolved { "fitted" } else { "not resolved by the data: default kept" },
    )
}

/// `recd calibrate`: the fit's report (and the parameter file with `--out`).
pub fn command(spec: &CalibrateSpec, json: bool) -> Result<crate::render::Output, HostError> {
    Ok(super::output(&run(spec)?, json, None))
}

impl super::Report for CalibrationReport {
    fn to_text(&self) -> String {
        text(self)
    }
}

/// The human-readable report.
fn text(report: &CalibrationReport) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "K_e    = {:.4} V·s/m (per-phase peak)\nc_iron = {:.3} N·s/m\nR_i    = {:.4} Ω\nL      = {:.4} mH ({})\n",
        report.k_e_vs_per_m,
        report.c_iron_ns_per_m,
        report.r_i_ohm,
        report.inductance_h * 1e3,
        if report.inductance_resolved { "fitted" } else { "not resolved by the data: default" },
    ));
    out.push_str(&format!(
        "rms relative error {:.3e}, max damping error {:.3}% ({} iterations)\n",
        report.rms_rel_error,
        100.0 * report.max_damping_rel_error,
        report.iterations
    ));
    out.push_str("line  R_L [Ω]     c meas     c fit   err %    P meas    P fit   err W\n");
    for p in &report.points {
        out.push_str(&format!(
            "{:>4}  {:>9.4} {:>9.1} {:>9.1} {:>+7.3}",
            p.line,
            p.load_resistance_ohm,
            p.measured_damping_ns_per_m,
            p.fitted_damping_ns_per_m,
            100.0 * p.damping_rel_error
        ));
        if let (Some(m), Some(f), Some(e)) = (
            p.measured_load_power_w,
            p.fitted_load_power_w,
            p.load_power_error_w,
        ) {
            out.push_str(&format!(" {m:>9.3} {f:>8.3} {e:>+7.3}"));
        }
        out.push('\n');
    }
    out
}
