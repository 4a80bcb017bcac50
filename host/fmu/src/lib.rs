//! The REC damper, its power stage and its firmware as an FMI 3.0 or 2.0 co-simulation FMU, so that a
//! vehicle model in Simulink, Modelica or Python drives the damper with its real controller
//! inside.
//!
//! Inside each instance is the closed loop of `recd sim` with the damper on its own
//! ([`recd_engine::closed_loop::DamperAlone`]): the calibrated REC model, the simulated power
//! stage and the same `firmware` core, exchanging encoded CAN frames over the in-process
//! loopback bus every 1 ms on the simulation clock. The importer's inputs (piston velocity and
//! position, body velocity) are held over its communication step, which is any whole number of
//! 1 ms ticks; the outputs are the damper force, the per-phase voltages, currents and loads,
//! the powers, and the firmware's state and fault flags ([`variables`]).
//!
//! The crate builds as a C shared library (`librecd_fmu.so`, the FMU's binary for both versions, [`ffi`]) and as
//! a Rust library that writes the `.fmu` around it ([`package`], `recd fmu`).
//!
//! What it must never do: abort or unwind into the importer's process (every refused call is
//! `fmi2Error` with its reason through the logger), share state between instances (each is
//! its own heap object; nothing here is global but the constant variable table), or hold
//! `unsafe` code outside [`ffi`].

#![deny(unsafe_code)]

pub mod description;
pub mod ffi;
pub mod instance;
pub mod package;
pub mod variables;

/// The FMU's GUID (`modelDescription.xml` and `fmi2Instantiate`): changed with any change of
/// the variables, so an importer never pairs a model description with another build's library.
pub const GUID: &str = "{5b1f6c0e-7d2a-4f43-9c1e-2f0a7d5e0001}";
