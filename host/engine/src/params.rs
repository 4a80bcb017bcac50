//! The run's parameters: the physics (`models::Params`), the firmware's limits and timeouts
//! (`[firmware]`, `firmware::Limits`) and the simulated power stage's own timeout (`[stage]`), in
//! one TOML document. The firmware's damper constants are derived from the calibrated `[rec]` and
//! `[hydraulic]` sections, never typed twice.

use crate::devices::stage::StageParams;
use crate::error::HostError;
use firmware::{Config, Corner, DamperConstants, Limits, ReferenceCurve};
use models::Params;
use std::path::Path;

/// Physics + firmware + stage parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunParams {
    /// Physics.
    pub models: Params,
    /// Firmware limits and timeouts.
    pub firmware: Limits,
    /// The simulated power stage (`sim`'s plant and `rig-sim`).
    pub stage: StageSettings,
}

/// The simulated power stage's settings (`[stage]`): on the bench these are the real stage's,
/// in its hardware; here they make the simulated one match it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StageSettings {
    /// No valid LOAD_COMMAND for longer than this and the stage shorts the phases by itself, ms
    /// (docs/contract.md §4.4: 5 ms).
    pub command_timeout_ms: u64,
}

impl Default for StageSettings {
    fn default() -> Self {
        Self {
            command_timeout_ms: StageParams::default().command_timeout_us / 1000,
        }
    }
}

fn params_error(path: &Path, why: String) -> HostError {
    HostError::Params {
        path: path.to_path_buf(),
        source: models::params::ParamsError::Syntax(why),
    }
}

impl RunParams {
    /// Parses a TOML document (any subset of the keys `recd params` prints).
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, HostError> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| params_error(path, e.to_string()))?;
        let firmware = match table.remove("firmware") {
            Some(value) => {
                let limits: Limits = value
                    .try_into()
                    .map_err(|e: toml::de::Error| params_error(path, format!("[firmware]: {e}")))?;
                validate_limits(&limits).map_err(|why| params_error(path, why))?;
                limits
            }
            None => Limits::default(),
        };
        let stage = match table.remove("stage") {
            Some(value) => {
                let stage: StageSettings = value
                    .try_into()
                    .map_err(|e: toml::de::Error| params_error(path, format!("[stage]: {e}")))?;
                if stage.command_timeout_ms == 0 {
                    return Err(params_error(
                        path,
                        "`stage.command_timeout_ms` = 0: must be at least 1 ms".into(),
                    ));
                }
                stage
            }
            None => StageSettings::default(),
        };
        let rest = toml::to_string(&table).map_err(|e| params_error(path, e.to_string()))?;
        let models = Params::from_toml(&rest).map_err(|source| HostError::Params {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self {
            models,
            firmware,
            stage,
        })
    }

    /// Reads `--params FILE`, or the defaults.
    pub fn load(path: Option<&Path>) -> Result<Self, HostError> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let text = crate::files::read_text(path)?;
        Self::from_toml(path, &text)
    }

    /// What `recd params` prints: the defaults as a commented TOML document.
    pub fn default_document() -> String {
        format!(
            "# recd default parameters (REC values: calibration of the shipped FE table)\n{}\n",
            Self::default().to_toml()
        )
    }

    /// The TOML form (what `recd params` prints).
    pub fn to_toml(&self) -> String {
        #[derive(serde::Serialize)]
        struct Sections<'a> {
            firmware: &'a Limits,
            stage: &'a StageSettings,
        }
        let fw = toml::to_string(&Sections {
            firmware: &self.firmware,
            stage: &self.stage,
        })
        .unwrap_or_default();
        format!("{}\n{fw}", self.models.to_toml())
    }

    /// The simulated stage's constants.
    pub fn stage_params(&self) -> StageParams {
        StageParams {
            command_timeout_us: self.stage.command_timeout_ms.saturating_mul(1000),
            ..StageParams::default()
        }
    }

    /// The firmware configuration for `corner`: damper constants from the calibrated model.
    pub fn firmware_config(&self, corner: Corner) -> Config {
        let rec = &self.models.rec;
        let h = &self.models.hydraulic;
        Config {
            damper: DamperConstants {
                k_e_vs_per_m: rec.k_e_vs_per_m as f32,
                r_i_ohm: rec.r_i_ohm as f32,
                c_iron_ns_per_m: rec.c_iron_ns_per_m as f32,
                inductance_h: rec.inductance_h as f32,
            },
            reference: ReferenceCurve {
                c1_ns_per_m: h.c1_ns_per_m as f32,
                blow_off_mps: h.blow_off_mps as f32,
                c2_ns_per_m: h.c2_ns_per_m as f32,
                c3_ns_per_m: h.c3_ns_per_m as f32,
            },
            limits: self.firmware,
            corner,
        }
    }
}

fn validate_limits(l: &Limits) -> Result<(), String> {
    let positive = [
        ("firmware.voltage_limit_v", l.voltage_limit_v),
        ("firmware.overvoltage_v", l.overvoltage_v),
        ("firmware.max_current_a", l.max_current_a),
        ("firmware.max_velocity_mps", l.max_velocity_mps),
        ("firmware.skyhook_ns_per_m", l.skyhook_ns_per_m),
    ];
    for (key, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("`{key}` = {v}: must be a positive number"));
        }
    }
    for (key, v) in [
        ("firmware.sensor_timeout_ms", l.sensor_timeout_ms),
        ("firmware.host_timeout_ms", l.host_timeout_ms),
        ("firmware.watchdog_ms", l.watchdog_ms),
        ("firmware.status_period_ms", l.status_period_ms),
    ] {
        if v == 0 {
            return Err(format!("`{key}` = 0: must be at least 1 ms"));
        }
    }
    if l.e2e_fault_threshold == 0 {
        return Err("`firmware.e2e_fault_threshold` = 0: must be at least 1".into());
    }
    if l.voltage_limit_v >= l.overvoltage_v {
        return Err(format!(
            "`firmware.voltage_limit_v` = {} must be below `firmware.overvoltage_v` = {}",
            l.voltage_limit_v, l.overvoltage_v
        ));
    }
    Ok(())
}
