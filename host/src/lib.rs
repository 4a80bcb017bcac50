//! The host side of the REC damper HIL system: the `recd` command.
//!
//! It owns every clock, file, terminal, socket and thread; the physics is in
//! `models` and is called as pure functions of state, inputs and time. What it must never do:
//! panic or print a backtrace on bad input (every error is a [`error::HostError`] with an exit
//! status), or allocate/block inside the per-tick loop.

pub mod bus;
pub mod cli;
pub mod closed_loop;
pub mod commands;
pub mod devices;
pub mod error;
/// The run-log format (its own crate, `recd-log`: a contract the simulator, firmware process,
/// bench, replay and outside readers share).
pub use recd_log as log;
pub mod params;
pub mod progress;
pub mod realtime;
pub mod summary;

use cli::{Cli, Command};
use error::HostError;

/// Runs a parsed command line; returns what to print on stdout.
pub fn run(cli: Cli) -> Result<String, HostError> {
    let name = cli.command.name();
    let _span = tracing::info_span!("recd", command = name).entered();
    tracing::debug!(args = ?cli.command, "start");
    let result = run_command(cli);
    match &result {
        Ok(_) => tracing::info!("done"),
        Err(e) => tracing::info!(error = %e, exit = e.exit_code(), "failed"),
    }
    result
}

fn run_command(cli: Cli) -> Result<String, HostError> {
    match cli.command {
        Command::Sim(args) => {
            let summary = commands::sim::run(&args)?;
            Ok(if args.json {
                json(&summary)
            } else {
                summary.to_text()
            })
        }
        Command::Calibrate(args) => {
            let report = commands::calibrate::run(&args)?;
            Ok(if args.json {
                json(&report)
            } else {
                commands::calibrate::to_text(&report)
            })
        }
        Command::Replay(args) => {
            let summary = commands::replay::run(&args)?;
            let out = if args.json {
                json(&summary)
            } else {
                commands::replay::to_text(&summary)
            };
            if summary.verified && (summary.frames_out == 0 || summary.frames_compared == 0) {
                // A check that compared nothing is no pass: a log without the firmware's frames.
                return Err(HostError::FailedWithReport {
                    stdout: out,
                    message: format!(
                        "replay: {}: the log holds no firmware frames to compare ({} messages, {} frames in): nothing was checked",
                        args.log.display(),
                        summary.messages_recovered,
                        summary.frames_in
                    ),
                });
            }
            if summary.mismatches > 0 {
                return Err(HostError::FailedWithReport {
                    stdout: out,
                    message: format!(
                        "replay --verify: {} of {} frames differ from the log (first at t = {:.3} s, id {})",
                        summary.mismatches,
                        summary.frames_compared,
                        summary.first_mismatches.first().map_or(0.0, |m| m.t_s),
                        summary.first_mismatches.first().map_or("-", |m| m.id.as_str())
                    ),
                });
            }
            Ok(out)
        }
        Command::Firmware(args) => {
            let summary = commands::firmware_process::run(&args)?;
            let out = if args.json {
                json(&summary)
            } else {
                commands::firmware_process::to_text(&summary)
            };
            if args.once && summary.ending.as_deref() == Some("clock_lost") {
                return Err(HostError::FailedWithReport {
                    stdout: out,
                    message: format!(
                        "recd firmware --once: the lockstep host was lost (no SIM_CLOCK for {} ms of wall time); the firmware faulted (clock_lost, short circuit) at t = {:.3} s",
                        args.host_lost_ms,
                        summary.last_tick_s.unwrap_or(0.0)
                    ),
                });
            }
            Ok(out)
        }
        Command::Bench(args) => {
            let corner = crate::error::parse_corner(args.corner)?;
            let controller = args.controller;
            if !(args.hil_wait_ms.is_finite() && (0.0..=100.0).contains(&args.hil_wait_ms)) {
                return Err(HostError::BadValue {
                    option: "--hil-wait-ms",
                    why: format!("{} must be in 0–100", args.hil_wait_ms),
                });
            }
            error::positive("--feedback-timeout-ms", args.feedback_timeout_ms)?;
            let rig_lost = error::positive_ms("--rig-lost-ms", args.rig_lost_ms)?;
            let s = commands::bench::bench(&commands::bench::BenchOptions {
                bus: args.bus.clone(),
                rig_bus: args.rig_bus.clone(),
                profile: args.profile.clone(),
                duration_s: args.duration,
                controller,
                corner,
                feedback_timeout_ms: args.feedback_timeout_ms,
                log: args.log.clone(),
                rt_priority: !args.no_rt_priority,
                params: params::RunParams::load(args.params.as_deref())?,
                seed: args.seed,
                quiet: args.json,
                hil_wait: std::time::Duration::from_secs_f64(args.hil_wait_ms * 1e-3),
                lockstep: args.lockstep.then_some(rig_lost),
            })?;
            let out = if args.json {
                json(&s)
            } else {
                let mut text = format!(
                    "{}: rms piston speed {:.4} m/s, equivalent damping {:.0} N·s/m, harvested {:.2} W, firmware {:?}\n",
                    s.profile, s.rms_piston_speed_mps, s.equivalent_damping_ns_per_m, s.mean_harvested_power_w, s.firmware_states
                );
                if let Some(q) = &s.quarter_car {
                    text.push_str(&format!(
                        "quarter car (class {} at {} km/h, {:.1} s in the loop): rms piston speed {:.4} m/s, rms weighted body accel {:.3} m/s², rms road holding {:.3}, max {:.3}\n",
                        q.road_class, q.speed_kmh, q.hil_time_s, q.rms_piston_speed_mps, q.rms_weighted_body_accel_mps2, q.rms_road_holding, q.max_road_holding
                    ));
                }
                text
            };
            if let Some(why) = &s.stopped_on_rig_limit {
                return Err(HostError::FailedWithReport {
                    stdout: out,
                    message: format!(
                        "rig limit: the rig was told to hold before a command with {why}"
                    ),
                });
            }
            if let Some(ms) = s.stopped_after_feedback_loss_ms {
                return Err(HostError::FailedWithReport {
                    stdout: out,
                    message: format!("RIG_FEEDBACK lost: the rig was told to hold {ms:.1} ms after the last feedback"),
                });
            }
            Ok(out)
        }
        Command::RigSim(args) => commands::rig_sim::command(&args),
        Command::Sweep(args) => commands::sweep::command(&args),
        Command::Test(args) => commands::test_plan::command(&args),
        Command::Report(args) => commands::report::command(&args),
        Command::Params => Ok(params::RunParams::default_document()),
    }
}

fn json<T: serde::Serialize>(value: &T) -> String {
    // Serialising plain structs of numbers and strings cannot fail; non-finite floats become null.
    serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}
