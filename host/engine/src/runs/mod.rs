//! The runs, one module each: a spec (or its resolved plan) in, one [`Report`] out.
//!
//! Each run module has `command(&Spec, json) -> Result<String, HostError>` for the binary and
//! a `run` that returns the run's values: it runs, then hands its report to [`output`], which
//! renders it as asked (text, or JSON) and turns a run that failed but has a report (a replay
//! mismatch, a bench that held the rig) into [`HostError::FailedWithReport`]: the report and
//! the failure together, for the binary to print and to choose the exit status of.
//!
//! [`HostError::FailedWithReport`]: crate::error::HostError::FailedWithReport

pub mod bench;
pub mod calibrate;
pub mod firmware_process;
pub mod replay;
pub mod rig_sim;
pub mod sim;

pub use crate::render::{output, render, Report};
