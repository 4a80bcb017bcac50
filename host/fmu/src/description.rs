//! The FMI 2.0 `modelDescription.xml`, written from [`crate::variables`]: the same table the
//! instance answers from, so the value references cannot disagree.

use crate::variables::{self, Causality, Type};
use std::fmt::Write;

/// The model identifier: the shared library's name in the FMU (`binaries/linux64/<id>.so`).
pub const MODEL_IDENTIFIER: &str = "recd_damper";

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

/// The whole `modelDescription.xml`.
pub fn model_description() -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="REC damper with firmware" guid="{}" description="Regenerative eddy-current damper (3 phases, calibrated reduced-order model), its power stage and the recd firmware core scheduling R_L per phase, exchanging CAN frames every 1 ms on the simulation clock as recd sim does" generationTool="recd {}" version="{}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        crate::GUID,
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
    );
    unit_definitions(&mut x);
    let _ = writeln!(
        x,
        r#"  <LogCategories><Category name="logStatusError" description="Refused calls and bad inputs"/><Category name="logStatusFatal" description="Internal errors"/></LogCategories>"#
    );
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>"#
    );
    let outputs = model_variables(&mut x);
    let _ = writeln!(x, "  <ModelStructure>");
    let _ = writeln!(x, "    <Outputs>");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(x, "    </Outputs>");
    let _ = writeln!(x, "    <InitialUnknowns>");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(x, "    </InitialUnknowns>");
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

/// The `<ModelVariables>`; returns the outputs' indices (from 1) for `<ModelStructure>`.
fn model_variables(x: &mut String) -> Vec<usize> {
    let _ = writeln!(x, "  <ModelVariables>");
    let mut outputs = Vec::new();
    for (index, v) in variables::all().iter().enumerate() {
        let (causality, variability, initial) = match (v.causality, v.ty) {
            (Causality::Input, _) => ("input", "continuous", None),
            (Causality::Output, Type::Real) => ("output", "continuous", Some("calculated")),
            (Causality::Output, Type::Integer) => ("output", "discrete", Some("calculated")),
            (Causality::Parameter, _) => ("parameter", "fixed", Some("exact")),
        };
        if v.causality == Causality::Output {
            // ModelStructure indices count from 1.
            outputs.push(index + 1);
        }
        let _ = write!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}""#,
            escape(&v.name),
            v.vr,
            escape(&v.description),
        );
        if let Some(initial) = initial {
            let _ = write!(x, r#" initial="{initial}""#);
        }
        x.push('>');
        let mut attrs = String::new();
        if let Some(unit) = v.unit {
            let _ = write!(attrs, r#" unit="{}""#, escape(unit));
        }
        for (name, value) in [("min", v.min), ("max", v.max), ("start", v.start)] {
            if let Some(value) = value {
                let text = match v.ty {
                    Type::Real => number(value),
                    Type::Integer => format!("{}", value as i64),
                };
                let _ = write!(attrs, r#" {name}="{text}""#);
            }
        }
        let element = match v.ty {
            Type::Real => "Real",
            Type::Integer => "Integer",
        };
        let _ = writeln!(x, "<{element}{attrs}/></ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    outputs
}
