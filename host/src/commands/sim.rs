//! `recd sim`: the lockstep simulation runner.

use crate::cli::{BusArg, FirmwareSide, SimArgs};
use crate::closed_loop::{BusChoice, ClosedLoop, ClosedLoopConfig};
use crate::error::HostError;
use crate::log::{Backpressure, LogSink, Record};
use crate::params::RunParams;
use crate::progress::{Progress, CHECK_MASK};
use crate::summary::Lateness;
use crate::summary::SimSummary;
use models::cycle::DriveCycle;
use models::{DamperModel, Params, PhaseLoads, SimConfig, Simulation, SpeedProfile};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// `recd sim`: the run's docs/contract.md §5.3 summary.
pub fn command(args: &SimArgs) -> Result<String, HostError> {
    super::output(&run(args)?, args.json, None)
}

/// `--damper` as clap parses it; [`DamperChoice::model`] gives it the parameters of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DamperChoice {
    /// The REC damper under the firmware.
    Rec,
    /// The paper's hydraulic reference damper.
    Hydraulic,
    /// A linear damper.
    Passive {
        /// Damping, N·s/m (positive).
        damping_ns_per_m: f64,
    },
}

impl core::str::FromStr for DamperChoice {
    type Err = String;

    /// Parses `rec`, `hydraulic` or `passive:C` (C in N·s/m, positive).
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "hydraulic" => Ok(Self::Hydraulic),
            "rec" => Ok(Self::Rec),
            _ => {
                let c = text.strip_prefix("passive:").ok_or_else(|| {
                    format!("`{text}`: expected `rec`, `hydraulic` or `passive:C` (C in N·s/m)")
                })?;
                let c: f64 = c
                    .parse()
                    .map_err(|_| format!("`{c}` in `{text}` is not a number (N·s/m)"))?;
                if !(c.is_finite() && c > 0.0) {
                    return Err(format!("damping {c} N·s/m must be positive"));
                }
                Ok(Self::Passive {
                    damping_ns_per_m: c,
                })
            }
        }
    }
}

impl core::fmt::Display for DamperChoice {
    /// The spelling of the command line (and of the summary's `damper`).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Rec => f.write_str("rec"),
            Self::Hydraulic => f.write_str("hydraulic"),
            Self::Passive { damping_ns_per_m } => write!(f, "passive:{damping_ns_per_m}"),
        }
    }
}

impl DamperChoice {
    /// The damper model with the run's parameters.
    pub fn model(self, params: &Params) -> DamperModel {
        match self {
            Self::Rec => DamperModel::Rec(params.rec),
            Self::Hydraulic => DamperModel::Hydraulic(params.hydraulic),
            Self::Passive { damping_ns_per_m } => DamperModel::Linear { damping_ns_per_m },
        }
    }
}

/// Parses `--cycle`.
pub fn load_cycle(text: &str) -> Result<DriveCycle, HostError> {
    if text.eq_ignore_ascii_case("nedc") {
        return Ok(DriveCycle::nedc());
    }
    let path = PathBuf::from(text);
    let body = crate::files::read_text(&path)?;
    let name = path
        .file_name()
        .map_or_else(|| text.to_string(), |n| n.to_string_lossy().into_owned());
    DriveCycle::from_csv(&name, &body).map_err(|source| HostError::Cycle { path, source })
}

/// Builds the run from the command line.
pub fn config_from_args(args: &SimArgs) -> Result<(SimConfig, String, RunParams), HostError> {
    config_with_params(args, RunParams::load(args.params.as_deref())?)
}

/// Builds the run from the command line with the parameters already loaded (`args.params` is
/// not read): `recd sweep` builds each case's parameters in memory.
pub fn config_with_params(
    args: &SimArgs,
    run_params: RunParams,
) -> Result<(SimConfig, String, RunParams), HostError> {
    let params = run_params.models;
    let road_class = args.road;
    let (damper, damper_name) = (args.damper.model(&params), args.damper.to_string());
    let (speed, default_duration) = match &args.cycle {
        Some(c) => {
            let cycle = load_cycle(c)?;
            let d = cycle.duration_s();
            (SpeedProfile::Cycle(cycle), d)
        }
        None => {
            let speed_kmh = args.speed.unwrap_or(35.0);
            (SpeedProfile::Constant { speed_kmh }, 60.0)
        }
    };
    let duration_s = args.duration.unwrap_or(default_duration);
    Ok((
        SimConfig {
            params,
            road_class,
            speed,
            duration_s,
            seed: args.seed,
            damper,
        },
        damper_name,
        run_params,
    ))
}

/// A `recd sim` command line checked and resolved: everything the run needs before its first
/// tick. `recd sweep` builds one per case up front, so a bad case stops the sweep before any runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The simulation.
    pub config: SimConfig,
    /// The damper's name in the summary.
    pub damper_name: String,
    /// Physics, firmware and stage parameters.
    pub run_params: RunParams,
    /// The damper corner.
    pub corner: firmware::Corner,
    /// Whether the damper is the REC damper under the firmware (a closed loop).
    pub is_rec: bool,
    /// The bus of the closed loop.
    pub bus: BusChoice,
    /// Lockstep wait for each LOAD_COMMAND over SocketCAN.
    pub command_wait: std::time::Duration,
}

/// Checks a `recd sim` command line against its parameters and resolves it.
pub fn plan(args: &SimArgs, run_params: RunParams) -> Result<Plan, HostError> {
    let (config, damper_name, run_params) = config_with_params(args, run_params)?;
    let corner = args.corner;
    let is_rec = matches!(config.damper, DamperModel::Rec(_));
    if args.realtime && !is_rec {
        return Err(HostError::BadValue {
            option: "--realtime",
            why: "the real-time loop paces the firmware closed loop: use `--damper rec`".into(),
        });
    }
    if !is_rec && !args.inject.is_empty() {
        return Err(HostError::BadValue {
            option: "--inject",
            why: "faults are injected into the firmware loop: use `--damper rec`".into(),
        });
    }
    let bus = match (&args.bus, args.firmware) {
        (BusArg::Loopback, FirmwareSide::Internal) => BusChoice::Loopback,
        (BusArg::Loopback, FirmwareSide::External) => {
            return Err(HostError::BadValue {
                option: "--firmware",
                why: "`external`: the loopback bus carries only the in-process firmware (use --bus IFACE for `external`)".into(),
            })
        }
        (BusArg::Can(iface), FirmwareSide::Internal) => BusChoice::CanInternal(iface.clone()),
        (BusArg::Can(iface), FirmwareSide::External) => BusChoice::CanExternal(iface.clone()),
    };
    if !is_rec && bus != BusChoice::Loopback {
        return Err(HostError::BadValue {
            option: "--bus",
            why: "only the REC damper has a firmware and a bus: use `--damper rec`".into(),
        });
    }
    let command_wait = std::time::Duration::from_secs_f64(args.command_wait_ms * 1e-3);
    Ok(Plan {
        config,
        damper_name,
        run_params,
        corner,
        is_rec,
        bus,
        command_wait,
    })
}

/// Runs `recd sim` and returns its summary.
pub fn run(args: &SimArgs) -> Result<SimSummary, HostError> {
    let run_params = RunParams::load(args.params.as_deref())?;
    // SIGINT/SIGTERM end the run early: the summary covers what ran, nothing is lost.
    let stop = crate::realtime::runner::stop_on_signals()?;
    run_with(args, run_params, &stop)
}

/// Runs `recd sim` with its parameters loaded and a stop flag of the caller's (set, the run
/// ends at its next tick with a summary of what ran): `recd sweep` runs many on threads.
pub fn run_with(
    args: &SimArgs,
    run_params: RunParams,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<SimSummary, HostError> {
    let Plan {
        config,
        damper_name,
        run_params,
        corner,
        is_rec,
        bus,
        command_wait,
    } = plan(args, run_params)?;
    let cycle_name = match &config.speed {
        SpeedProfile::Cycle(c) => Some(c.name().to_string()),
        SpeedProfile::Constant { .. } => None,
    };
    let injections = args.inject.clone();
    let controller = args.controller;
    let bus_name = bus.name().to_string();
    let stopped = || stop.load(Ordering::Relaxed);
    let mut log = start_log(args, &run_params, &bus_name)?;
    let mut realtime_setup = Vec::new();
    let started = Instant::now();
    let (sim, stats, controller_name) = if is_rec {
        let mut run = ClosedLoop::new(ClosedLoopConfig {
            sim: config,
            params: run_params,
            controller,
            corner,
            injections,
            bus,
            command_wait,
            realtime: args.realtime,
        })?;
        if let Some(sink) = log.take() {
            run.attach_log(sink);
        }
        realtime_setup = drive(&mut run, args, stop)?;
        run.finish()?;
        let stats = run.stats();
        log = run.take_log();
        (run.sim().clone(), Some(stats), Some(controller.name()))
    } else {
        (
            run_passive(config, &mut log, args.json, &stopped),
            None,
            None,
        )
    };
    let mut summary = summarize(
        Ran {
            sim,
            stats: stats.unwrap_or_default(),
            controller: controller_name,
            wall_time_s: started.elapsed().as_secs_f64(),
            realtime_setup,
        },
        cycle_name,
        damper_name,
        &bus_name,
        is_rec,
    )?;
    if let Some(log) = log {
        let stats = log.finish_with_summary(&summary)?;
        summary.log_dropped_records = stats.dropped;
    }
    Ok(summary)
}

/// Runs the closed loop to its end (or the stop flag): paced on the real-time thread with
/// `--realtime`, else as fast as it goes. Returns the real-time set-up notes.
fn drive(
    run: &mut ClosedLoop,
    args: &SimArgs,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Vec<String>, HostError> {
    if args.realtime {
        // The loop on the real-time thread; signals and the progress bar on tokio's side.
        let options = crate::realtime::runner::RtOptions {
            fifo: !args.no_rt_priority,
            total_ticks: run.sim().total_ticks(),
            quiet: args.json,
        };
        let (result, notes) =
            crate::realtime::runner::run(options, stop, |ctx| -> Result<(), HostError> {
                while !ctx.stop_requested() && run.tick()? {
                    let done = run.sim().ticks_done();
                    if done.is_multiple_of(100) {
                        ctx.report(crate::realtime::runner::Status {
                            ticks: done,
                            deadline_misses: run.deadline_misses(),
                        });
                    }
                }
                Ok(())
            })?;
        result?;
        Ok(notes)
    } else {
        let mut progress = Progress::new(run.sim().total_ticks(), "ticks", args.json);
        while !stop.load(Ordering::Relaxed) && run.tick()? {
            if run.sim().ticks_done() & CHECK_MASK == 0 {
                progress.update(run.sim().ticks_done());
            }
        }
        progress.finish();
        Ok(Vec::new())
    }
}

/// The run's log (MCAP and/or candump), with its parameters written first, when asked for.
fn start_log(
    args: &SimArgs,
    run_params: &RunParams,
    bus_name: &str,
) -> Result<Option<LogSink>, HostError> {
    let mut log = LogSink::start(
        args.log.clone(),
        args.candump.clone(),
        if bus_name == "loopback" {
            "loopback"
        } else {
            bus_name
        },
        std::time::SystemTime::now(),
        if args.realtime {
            Backpressure::Drop
        } else {
            Backpressure::Block
        },
    )?;
    if let Some(log) = &mut log {
        let fields = sim_fields(args, run_params, bus_name);
        log.run_params("sim", &run_params.to_toml(), fields);
    }
    Ok(log)
}

/// What the loop left for the summary.
struct Ran {
    sim: Simulation,
    stats: crate::closed_loop::LoopStats,
    controller: Option<String>,
    wall_time_s: f64,
    realtime_setup: Vec<String>,
}

/// The run's summary (its log's counts are added by the caller); a diverged run is an error.
fn summarize(
    ran: Ran,
    cycle_name: Option<String>,
    damper_name: String,
    bus_name: &str,
    is_rec: bool,
) -> Result<SimSummary, HostError> {
    let Ran {
        sim,
        stats,
        controller: controller_name,
        wall_time_s,
        realtime_setup,
    } = ran;
    let ride = sim.summary();
    if !ride.rms_piston_speed_mps.is_finite() || !ride.max_road_holding.is_finite() {
        return Err(HostError::RunFailed(
            "the simulation diverged (non-finite state); check the parameters".into(),
        ));
    }
    let sim_time_s = sim.time_s();
    Ok(SimSummary {
        sim_time_s,
        wall_time_s,
        realtime_factor: if wall_time_s > 0.0 {
            sim_time_s / wall_time_s
        } else {
            f64::INFINITY
        },
        road_class: sim.config().road_class.to_string(),
        speed_kmh: match &sim.config().speed {
            SpeedProfile::Constant { speed_kmh } => *speed_kmh,
            SpeedProfile::Cycle(_) => sim.mean_speed_kmh(),
        },
        cycle: cycle_name,
        damper: damper_name,
        bus: controller_name.as_ref().map(|_| bus_name.to_string()),
        controller: controller_name,
        seed: sim.config().seed,
        distance_m: sim.distance_m(),
        ride,
        frames_sent: stats.frames_sent,
        frames_received: stats.frames_received,
        e2e_errors: stats.e2e_errors,
        failsafe_events: stats.failsafe_events,
        deadline_misses: stats.deadline_misses,
        loop_lateness_us: stats
            .loop_lateness_us
            .map(|(p50, p99, max)| Lateness { p50, p99, max }),
        loop_lateness_histogram_us: stats.loop_lateness_histogram_us,
        bus_load_pct: stats.bus_load_pct,
        sim_clock_frames: stats.sim_clock_frames,
        sim_clock_load_pct: stats.sim_clock_load_pct,
        velocity_estimate_rms_error_mps: is_rec.then_some(stats.velocity_estimate_rms_error_mps),
        dropped_frames: stats.dropped_frames,
        missed_commands: stats.missed_commands,
        round_trip_us: stats
            .round_trip_us
            .map(|(p50, p99, max)| Lateness { p50, p99, max }),
        log_dropped_records: 0,
        realtime_setup,
    })
}

/// A passive damper on the road: no power stage (the loads are not used), no bus.
fn run_passive(
    config: SimConfig,
    log: &mut Option<LogSink>,
    quiet: bool,
    stopped: &dyn Fn() -> bool,
) -> Simulation {
    let mut sim = Simulation::new(config);
    let mut progress = Progress::new(sim.total_ticks(), "ticks", quiet);
    let loads = PhaseLoads::SHORT;
    while !sim.finished() && !stopped() {
        let sample = *sim.tick(&loads);
        if let Some(log) = log {
            log.push(Record::Plant {
                t_us: (sim.time_s() * 1e6).round() as u64,
                plant: crate::log::plant_record(&sample, &loads),
            });
        }
        if sim.ticks_done() & CHECK_MASK == 0 {
            progress.update(sim.ticks_done());
        }
    }
    progress.finish();
    sim
}

/// The run's own fields of its `/run/params` document.
fn sim_fields(args: &SimArgs, params: &RunParams, bus: &str) -> serde_json::Value {
    serde_json::json!({
        "road": args.road.letter().to_string(),
        "speed_kmh": args.speed,
        "cycle": args.cycle,
        "duration_s": args.duration,
        "damper": args.damper.to_string(),
        "controller": args.controller.name(),
        "corner": args.corner.raw(),
        "seed": args.seed,
        "bus": bus,
        "firmware": args.firmware.to_string(),
        "inject": args.inject.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "tick_s": params.models.sim.tick_s,
    })
}
