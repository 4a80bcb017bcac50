//! The runs, one module each: a spec (or its resolved plan) in, one [`Report`] out.
//!
//! Each run module has a `run` that returns the run's values, and `command(&Spec, json) ->
//! Result<Output, HostError>` for the binary: it runs, then hands its report to [`output`],
//! which renders it as asked (text, or JSON) with the reason when the run failed although it
//! has a report (a replay mismatch, a bench that held the rig): an [`Output`], both as values,
//! for the binary to print and to choose the exit status of.

pub mod bench;
pub mod calibrate;
pub mod convert;
pub mod firmware_process;
pub mod replay;
pub mod rig_sim;
pub mod sim;

pub use crate::render::{output, render, Output, Report};
