//! The FMI 2.0 `modelDescription.xml`, written from [`crate::variables`]: the same table the
//! instance answers from, so the value references cannot disagree.

use crate::variables::{self, Causality, Type};
use std::fmt::Write;

/// The model identifier: the shared library's name in the FMU (`binaries/…/<id>.so`).
pub const MODEL_IDENTIFIER: &str = "recd_damper";

/// The FMI version an `.fmu` declares (the shared library serves both).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0 (what most importers still use).
    V2,
    /// FMI 3.0.
    V3,
}

impl FmiVersion {
    /// From the command line's `--fmi 2|3`.
    pub const fn new(major: u8) -> Option<Self> {
        match major {
            2 => Some(Self::V2),
            3 => Some(Self::V3),
            _ => None,
        }
    }

    /// The folder of the x86-64 Linux binary in the archive (FMI 2.0 §2.3, FMI 3.0 §2.5.1).
    pub const fn binaries_dir(self) -> &'static str {
        match self {
            Self::V2 => "binaries/linux64",
            Self::V3 => "binaries/x86_64-linux",
        }
    }

    /// `fmiVersion`.
    pub const fn text(self) -> &'static str {
        match self {
            Self::V2 => "2.0",
            Self::V3 => "3.0",
        }
    }
}

/// The units the variables use, with their SI base-unit exponents (kg, m, s, A, K) and, where
/// it is not 1, the factor and offset to the base unit.
const UNITS: &[(&str, [i8; 5], f64, f64)] = &[
    ("1", [0, 0, 0, 0, 0], 1.0, 0.0),
    ("m", [0, 1, 0, 0, 0], 1.0, 0.0),
    ("m/s", [0, 1, -1, 0, 0], 1.0, 0.0),
    ("m/s2", [0, 1, -2, 0, 0], 1.0, 0.0),
    ("s", [0, 0, 1, 0, 0], 1.0, 0.0),
    ("kg", [1, 0, 0, 0, 0], 1.0, 0.0),
    ("N", [1, 1, -2, 0, 0], 1.0, 0.0),
    ("N.s/m", [1, 0, -1, 0, 0], 1.0, 0.0),
    ("V", [1, 2, -3, -1, 0], 1.0, 0.0),
    ("V.s/m", [1, 1, -2, -1, 0], 1.0, 0.0),
    ("A", [0, 0, 0, 1, 0], 1.0, 0.0),
    ("Ohm", [1, 2, -3, -2, 0], 1.0, 0.0),
    ("W", [1, 2, -3, 0, 0], 1.0, 0.0),
    ("H", [1, 2, -2, -2, 0], 1.0, 0.0),
    ("degC", [0, 0, 0, 0, 1], 1.0, 273.15),
];

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number as XML writes it: the shortest text that reads back to the same f64.
fn number(v: f64) -> String {
    if v == f64::INFINITY {
        "INF".into()
    } else {
        format!("{v:?}")
    }
}

/// The whole `modelDescription.xml` of `version`.
pub fn model_description(version: FmiVersion) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let (token, extra) = match version {
        FmiVersion::V2 => ("guid", r#" numberOfEventIndicators="0""#),
        FmiVersion::V3 => ("instantiationToken", ""),
    };
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="{}" modelName="REC damper with firmware" {token}="{}" description="Regenerative eddy-current damper (3 phases, calibrated reduced-order model), its power stage and the recd firmware core scheduling R_L per phase, exchanging CAN frames every 1 ms on the simulation clock as recd sim does" generationTool="recd {}" version="{}" variableNamingConvention="flat"{extra}>"#,
        version.text(),
        crate::GUID,
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let cosim = match version {
        FmiVersion::V2 => format!(
            r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
        ),
        FmiVersion::V3 => format!(
            r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" fixedInternalStepSize="0.001" maxOutputDerivativeOrder="0" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false" canSerializeFMUState="false" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" hasEventMode="false" canReturnEarlyAfterIntermediateUpdate="false" providesIntermediateUpdate="false"/>"#
        ),
    };
    let _ = writeln!(x, "{cosim}");
    unit_definitions(&mut x);
    let _ = writeln!(
        x,
        r#"  <LogCategories><Category name="logStatusError" description="Refused calls and bad inputs"/><Category name="logStatusFatal" description="Internal errors"/></LogCategories>"#
    );
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>"#
    );
    let outputs = model_variables(&mut x, version);
    let _ = writeln!(x, "  <ModelStructure>");
    match version {
        FmiVersion::V2 => {
            let _ = writeln!(x, "    <Outputs>");
            for (index, _) in &outputs {
                let _ = writeln!(x, r#"      <Unknown index="{index}"/>"#);
            }
            let _ = writeln!(x, "    </Outputs>");
            let _ = writeln!(x, "    <InitialUnknowns>");
            for (index, _) in &outputs {
                let _ = writeln!(x, r#"      <Unknown index="{index}"/>"#);
            }
            let _ = writeln!(x, "    </InitialUnknowns>");
        }
        FmiVersion::V3 => {
            for (_, vr) in &outputs {
                let _ = writeln!(x, r#"    <Output valueReference="{vr}"/>"#);
            }
            for (_, vr) in &outputs {
                let _ = writeln!(x, r#"    <InitialUnknown valueReference="{vr}"/>"#);
            }
        }
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

fn unit_definitions(x: &mut String) {
    let _ = writeln!(x, "  <UnitDefinitions>");
    for (name, [kg, m, s, a, k], factor, offset) in UNITS {
        let mut base = String::new();
        for (attr, e) in [("kg", kg), ("m", m), ("s", s), ("A", a), ("K", k)] {
            if *e != 0 {
                let _ = write!(base, r#" {attr}="{e}""#);
            }
        }
        if *factor != 1.0 {
            let _ = write!(base, r#" factor="{}""#, number(*factor));
        }
        if *offset != 0.0 {
            let _ = write!(base, r#" offset="{}""#, number(*offset));
        }
        let _ = writeln!(
            x,
            r#"    <Unit name="{}"><BaseUnit{base}/></Unit>"#,
            escape(name)
        );
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
}

/// The `<ModelVariables>`; returns each output's index (from 1, for FMI 2.0's
/// `<ModelStructure>`) and value reference (FMI 3.0's).
fn model_variables(x: &mut String, version: FmiVersion) -> Vec<(usize, u32)> {
    let _ = writeln!(x, "  <ModelVariables>");
    let mut outputs = Vec::new();
    for (index, v) in variables::all().iter().enumerate() {
        let (causality, variability, initial) = match (v.causality, v.ty) {
            (Causality::Independent, _) => ("independent", "continuous", None),
            (Causality::Input, _) => ("input", "continuous", None),
            (Causality::Output, Type::Real) => ("output", "continuous", Some("calculated")),
            (Causality::Output, Type::Integer) => ("output", "discrete", Some("calculated")),
            (Causality::Parameter, _) => ("parameter", "fixed", Some("exact")),
        };
        if v.causality == Causality::Output {
            outputs.push((index + 1, v.vr));
        }
        let mut attrs = format!(
            r#"name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}""#,
            escape(&v.name),
            v.vr,
            escape(&v.description),
        );
        if let Some(initial) = initial {
            let _ = write!(attrs, r#" initial="{initial}""#);
        }
        let mut values = String::new();
        if let Some(unit) = v.unit {
            let _ = write!(values, r#" unit="{}""#, escape(unit));
        }
        for (name, value) in [("min", v.min), ("max", v.max), ("start", v.start)] {
            if let Some(value) = value {
                let text = match v.ty {
                    Type::Real => number(value),
                    Type::Integer => format!("{}", value as i64),
                };
                let _ = write!(values, r#" {name}="{text}""#);
            }
        }
        let _ = match (version, v.ty) {
            (FmiVersion::V2, Type::Real) => {
                writeln!(
                    x,
                    "    <ScalarVariable {attrs}><Real{values}/></ScalarVariable>"
                )
            }
            (FmiVersion::V2, Type::Integer) => {
                writeln!(
                    x,
                    "    <ScalarVariable {attrs}><Integer{values}/></ScalarVariable>"
                )
            }
            (FmiVersion::V3, Type::Real) => writeln!(x, "    <Float64 {attrs}{values}/>"),
            (FmiVersion::V3, Type::Integer) => writeln!(x, "    <Int32 {attrs}{values}/>"),
        };
    }
    let _ = writeln!(x, "  </ModelVariables>");
    outputs
}
