//! [`CalibrateSpec`]: a fit of the REC damper model to an FE result table (`recd calibrate`).
//!
//! ```
//! use recd_engine::spec::CalibrateSpec;
//!
//! let spec: CalibrateSpec = toml::from_str("file = \"fe.csv\"\nfrequency-hz = 5").unwrap();
//! assert_eq!(spec.frequency_hz, 5.0);
//! assert_eq!(spec.amplitude_mm, CalibrateSpec::DEFAULT_AMPLITUDE_MM);
//! assert!(toml::from_str::<CalibrateSpec>("file = \"fe.csv\"\nfrequency = 5").is_err());
//! ```

use super::{check, text, SpecError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A `recd calibrate` run: the options of the command line under its flags' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CalibrateSpec {
    /// The FE result table (CSV): `load_resistance_ohm,damping_ns_per_m[,load_power_w]` or
    /// `velocity_mps,force_n,load_resistance_ohm`.
    pub file: PathBuf,
    /// Where to write the calibrated `[rec]` parameters (readable by `recd sim --params`).
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// Frequency of the FE sinusoidal test, Hz (positive).
    #[serde(default = "default_frequency_hz", deserialize_with = "text::number")]
    pub frequency_hz: f64,
    /// Displacement amplitude of the FE sinusoidal test, mm (positive).
    #[serde(default = "default_amplitude_mm", deserialize_with = "text::number")]
    pub amplitude_mm: f64,
    /// Pole pitch to write with the parameters, mm (positive).
    #[serde(default = "default_pole_pitch_mm", deserialize_with = "text::number")]
    pub pole_pitch_mm: f64,
}

fn default_frequency_hz() -> f64 {
    CalibrateSpec::DEFAULT_FREQUENCY_HZ
}

fn default_amplitude_mm() -> f64 {
    CalibrateSpec::DEFAULT_AMPLITUDE_MM
}

fn default_pole_pitch_mm() -> f64 {
    CalibrateSpec::DEFAULT_POLE_PITCH_MM
}

impl CalibrateSpec {
    /// The paper's FE test: 10 Hz.
    pub const DEFAULT_FREQUENCY_HZ: f64 = 10.0;
    /// The paper's FE test: 4.5 mm.
    pub const DEFAULT_AMPLITUDE_MM: f64 = 4.5;
    /// The paper's damper: an 18 mm pole pitch.
    pub const DEFAULT_POLE_PITCH_MM: f64 = 18.0;

    /// A fit of `file` with the paper's test conditions.
    pub fn new(file: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            out: None,
            frequency_hz: Self::DEFAULT_FREQUENCY_HZ,
            amplitude_mm: Self::DEFAULT_AMPLITUDE_MM,
            pole_pitch_mm: Self::DEFAULT_POLE_PITCH_MM,
        }
    }

    /// Checks each value as the command line's parsers do.
    pub fn check(&self) -> Result<(), SpecError> {
        check::positive_fields(&[
            ("frequency-hz", self.frequency_hz),
            ("amplitude-mm", self.amplitude_mm),
            ("pole-pitch-mm", self.pole_pitch_mm),
        ])?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_out_of_range_name_their_field() {
        for (spec, field) in [
            (
                CalibrateSpec {
                    frequency_hz: 0.0,
                    ..CalibrateSpec::new("a.csv")
                },
                "frequency-hz",
            ),
            (
                CalibrateSpec {
                    amplitude_mm: f64::NAN,
                    ..CalibrateSpec::new("a.csv")
                },
                "amplitude-mm",
            ),
            (
                CalibrateSpec {
                    pole_pitch_mm: -1.0,
                    ..CalibrateSpec::new("a.csv")
                },
                "pole-pitch-mm",
            ),
        ] {
            assert_eq!(spec.check().expect_err(field).field, field);
        }
        assert!(CalibrateSpec::new("a.csv").check().is_ok());
        let e = toml::from_str::<CalibrateSpec>("out = \"x.toml\"").expect_err("no file");
        assert!(e.to_string().contains("file"), "{e}");
    }
}
