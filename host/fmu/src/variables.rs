//! The FMU's variables: one table, read by the model description ([`crate::description`]) and by
//! `fmi2Get*`/`fmi2Set*` ([`crate::instance`]), so a value reference means the same in both.
//!
//! Signs as docs/contract.md §2: the piston (relative) velocity and position are positive in
//! extension, and the damper force is positive when it resists extension, so a linear damper
//! gives `F = c·v`.
//!
//! The damper's, stage's and firmware's parameters are every numeric key of the `[rec]`,
//! `[hydraulic]`, `[firmware]` and `[stage]` sections of `recd params`, named `section.key`,
//! read from the parameter document itself (so a key added there is a parameter here), and
//! checked when the instance leaves initialization by the same reader as `recd sim --params`.

use recd_engine::devices::inject::FaultKind;
use recd_engine::params::RunParams;
use std::sync::OnceLock;

/// A variable's FMI type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
}

/// A variable's causality (FMI 2.0 §2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the importer before each step, held over it.
    Input,
    /// Computed at the end of each step.
    Output,
    /// Fixed before the simulation starts.
    Parameter,
    /// The independent variable: simulation time.
    Independent,
}

/// What a value reference stands for.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// Simulation time.
    Time,
    /// The piston (relative) velocity input.
    PistonVelocity,
    /// The piston (relative) position input.
    PistonPosition,
    /// The body's vertical velocity input (skyhook).
    BodyVelocity,
    /// Damper force output.
    Force,
    /// Terminal voltage of a phase.
    PhaseVoltage(usize),
    /// Current of a phase.
    PhaseCurrent(usize),
    /// Load resistance the stage applied to a phase.
    LoadResistance(usize),
    /// Power into the loads.
    HarvestedPower,
    /// Power lost in the coils and the back iron.
    DissipatedPower,
    /// The firmware's state (the LOAD_COMMAND's).
    FirmwareState,
    /// The firmware's fault flags.
    FaultFlags,
    /// The controller parameter.
    Controller,
    /// The blend weight parameter.
    BlendWeight,
    /// The onset of an injected fault, s (negative: never).
    FaultOnset(FaultKind),
    /// A key of the parameter document: section and key.
    Param(&'static str, &'static str),
}

/// One variable.
#[derive(Debug, Clone)]
pub struct Variable {
    /// The value reference.
    pub vr: u32,
    /// The name in the model description.
    pub name: String,
    /// Real or Integer.
    pub ty: Type,
    /// Input, output or parameter.
    pub causality: Causality,
    /// The SI unit (Real variables; FMI 2.0 Integers have none).
    pub unit: Option<&'static str>,
    /// What it is.
    pub description: String,
    /// The start value (inputs and parameters).
    pub start: Option<f64>,
    /// The least value allowed, if any.
    pub min: Option<f64>,
    /// The largest value allowed, if any.
    pub max: Option<f64>,
    /// What it stands for.
    pub role: Role,
}

/// The controller parameter's values.
pub const CONTROLLERS: [(i32, &str); 4] =
    [(1, "comfort"), (2, "harvest"), (3, "blend"), (4, "skyhook")];

/// The parameter document's sections that the FMU exposes.
const SECTIONS: [&str; 4] = ["rec", "hydraulic", "firmware", "stage"];

/// The unit of a parameter key, from its name's unit suffix.
fn unit_of(key: &str) -> Option<&'static str> {
    const SUFFIXES: [(&str, &str); 12] = [
        ("_vs_per_m", "V.s/m"),
        ("_ns_per_m", "N.s/m"),
        ("_mps2", "m/s2"),
        ("_mps", "m/s"),
        ("_ohm", "Ohm"),
        ("_kg", "kg"),
        ("_h", "H"),
        ("_m", "m"),
        ("_v", "V"),
        ("_a", "A"),
        ("_c", "degC"),
        ("_s", "s"),
    ];
    SUFFIXES
        .iter()
        .find(|(suffix, _)| key.ends_with(suffix))
        .map(|(_, unit)| *unit)
}

fn var(
    vr: u32,
    name: &str,
    ty: Type,
    causality: Causality,
    unit: Option<&'static str>,
    description: &str,
    role: Role,
) -> Variable {
    Variable {
        vr,
        name: name.into(),
        ty,
        causality,
        unit,
        description: description.into(),
        start: matches!(causality, Causality::Input).then_some(0.0),
        min: None,
        max: None,
        role,
    }
}

/// Value reference of the first parameter-document key.
pub const FIRST_PARAM_VR: u32 = 1000;

/// Every variable, in value-reference order.
pub fn all() -> &'static [Variable] {
    static ALL: OnceLock<Vec<Variable>> = OnceLock::new();
    ALL.get_or_init(build)
}

/// The variable of value reference `vr`.
pub fn by_vr(vr: u32) -> Option<&'static Variable> {
    all()
        .binary_search_by_key(&vr, |v| v.vr)
        .ok()
        .map(|i| &all()[i])
}

fn build() -> Vec<Variable> {
    use Causality::{Input, Output};
    use Type::Real;
    let mut v = vec![
        var(
            0,
            "piston_velocity",
            Real,
            Input,
            Some("m/s"),
            "Piston (relative) velocity, positive in extension",
            Role::PistonVelocity,
        ),
        var(
            1,
            "piston_position",
            Real,
            Input,
            Some("m"),
            "Piston (relative) position from mid-stroke, positive in extension",
            Role::PistonPosition,
        ),
        var(
            2,
            "body_velocity",
            Real,
            Input,
            Some("m/s"),
            "Vehicle body vertical velocity, upwards positive (the skyhook controller's input)",
            Role::BodyVelocity,
        ),
        var(
            10,
            "damper_force",
            Real,
            Output,
            Some("N"),
            "Damper force, positive when it resists extension (a linear damper gives F = c*v)",
            Role::Force,
        ),
    ];
    v.extend(phase_variables());
    v.extend(status_variables());
    v.extend(control_variables());
    v.extend(param_variables());
    v.push(var(
        9,
        "time",
        Real,
        Causality::Independent,
        Some("s"),
        "Simulation time",
        Role::Time,
    ));
    // In value-reference order, for `by_vr`.
    v.sort_by_key(|v| v.vr);
    v
}

/// The per-phase outputs: voltage, current, load resistance.
fn phase_variables() -> Vec<Variable> {
    use Causality::Output;
    use Type::Real;
    let phase = ["a", "b", "c"];
    let mut v = Vec::new();
    for (p, name) in phase.iter().enumerate() {
        let p32 = p as u32;
        v.push(var(
            11 + p32,
            &format!("phase_voltage_{name}"),
            Real,
            Output,
            Some("V"),
            &format!("Terminal voltage of phase {name} across its load"),
            Role::PhaseVoltage(p),
        ));
    }
    for (p, name) in phase.iter().enumerate() {
        let p32 = p as u32;
        v.push(var(
            14 + p32,
            &format!("phase_current_{name}"),
            Real,
            Output,
            Some("A"),
            &format!("Current of phase {name}"),
            Role::PhaseCurrent(p),
        ));
    }
    for (p, name) in phase.iter().enumerate() {
        let p32 = p as u32;
        v.push(var(17 + p32, &format!("load_resistance_{name}"), Real, Output, Some("Ohm"),
            &format!("Load resistance R_L the power stage applied to phase {name} over the last 1 ms tick (0: short circuit; inf: open)"),
            Role::LoadResistance(p)));
    }
    v
}

/// The powers, the firmware's state and its faults.
fn status_variables() -> Vec<Variable> {
    use Causality::Output;
    use Type::{Integer, Real};
    vec![
        var(
        20,
        "harvested_power",
        Real,
        Output,
        Some("W"),
        "Power into the load resistors (harvested)",
        Role::HarvestedPower,
    ),
        var(
        21,
        "dissipated_power",
        Real,
        Output,
        Some("W"),
        "Power lost in the coil resistance and the back iron",
        Role::DissipatedPower,
    ),
        var(30, "firmware_state", Integer, Output, None,
        "Firmware state as its LOAD_COMMAND carries it: 0 boot, 1 standby, 2 active, 3 fault (short circuit)",
        Role::FirmwareState),
        var(31, "fault_flags", Integer, Output, None,
        "Firmware fault flags: bit 0 sensor timeout, 1 host timeout, 2 E2E, 3 implausible, 4 saturated, 5 overvoltage, 6 overtemperature, 7 bus, 8 watchdog, 9 clock lost, 15 overtemperature warning", Role::FaultFlags),
    ]
}

/// The controller, its blend weight and the fault onsets.
fn control_variables() -> Vec<Variable> {
    use Causality::Parameter;
    use Type::{Integer, Real};
    let mut v = Vec::new();
    let mut controller = var(100, "controller", Integer, Parameter, None,
        "Controller: 1 comfort (the hydraulic reference curve), 2 harvest (R_L = R_i), 3 blend (blend_weight), 4 skyhook",
        Role::Controller);
    (controller.start, controller.min, controller.max) = (Some(1.0), Some(1.0), Some(4.0));
    v.push(controller);
    let mut weight = var(
        101,
        "blend_weight",
        Real,
        Parameter,
        Some("1"),
        "Blend controller's weight: 0 comfort, 1 harvest",
        Role::BlendWeight,
    );
    (weight.start, weight.min, weight.max) = (Some(0.5), Some(0.0), Some(1.0));
    v.push(weight);
    for (i, (kind, name)) in FaultKind::ALL.iter().enumerate() {
        let mut onset = var(200 + i as u32, &format!("fault.{name}_at"), Real, Parameter, Some("s"),
            &format!("Simulation time at which the `{name}` fault is injected (as recd sim --inject {name}@T); negative: never"),
            Role::FaultOnset(*kind));
        onset.start = Some(-1.0);
        v.push(onset);
    }
    v
}

/// The parameter document's numeric keys of [`SECTIONS`], with their defaults.
fn param_variables() -> Vec<Variable> {
    let doc: toml::Table = RunParams::default().to_toml().parse().unwrap_or_default();
    let mut out = Vec::new();
    for section in SECTIONS {
        let Some(table) = doc.get(section).and_then(toml::Value::as_table) else {
            continue;
        };
        for (key, value) in table {
            let (ty, start) = match value {
                toml::Value::Float(f) => (Type::Real, *f),
                toml::Value::Integer(i) => (Type::Integer, *i as f64),
                _ => continue,
            };
            // Named once for the process: the names live as long as the table.
            let key: &'static str = Box::leak(key.clone().into_boxed_str());
            let name = format!("{section}.{key}");
            let vr = FIRST_PARAM_VR + out.len() as u32;
            let mut p = var(
                vr,
                &name,
                ty,
                Causality::Parameter,
                if ty == Type::Real { unit_of(key) } else { None },
                &format!("`{key}` of the [{section}] section of `recd params`"),
                Role::Param(section, key),
            );
            p.start = Some(start);
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_unique_and_ordered() {
        let vrs: Vec<u32> = all().iter().map(|v| v.vr).collect();
        assert!(vrs.windows(2).all(|w| w[0] < w[1]), "{vrs:?}");
        assert_eq!(by_vr(10).map(|v| v.name.as_str()), Some("damper_force"));
    }

    /// Every numeric key of the four sections is a parameter, with its unit from its name.
    #[test]
    fn every_damper_stage_and_firmware_key_is_a_parameter() {
        let names: Vec<&str> = all().iter().map(|v| v.name.as_str()).collect();
        for name in [
            "rec.k_e_vs_per_m",
            "rec.r_i_ohm",
            "rec.inductance_h",
            "hydraulic.c1_ns_per_m",
            "firmware.max_current_a",
            "firmware.sensor_timeout_ms",
            "stage.command_timeout_ms",
        ] {
            assert!(names.contains(&name), "{name} missing from {names:?}");
        }
        let unit = |n: &str| all().iter().find(|v| v.name == n).and_then(|v| v.unit);
        assert_eq!(unit("rec.r_i_ohm"), Some("Ohm"));
        assert_eq!(unit("rec.k_e_vs_per_m"), Some("V.s/m"));
        assert_eq!(unit("firmware.overtemp_c"), Some("degC"));
    }
}
