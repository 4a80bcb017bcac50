//! The `recd` subcommands, one module each: parsed arguments in, a report (text or JSON) out.

pub mod bench;
pub mod bench_report;
pub mod calibrate;
pub mod firmware_process;
pub mod replay;
pub mod report;
pub mod rig_sim;
pub mod sim;
pub mod sweep;
pub mod test_plan;
