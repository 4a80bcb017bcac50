//! `recd sim`: runs a [`SimPlan`] (a [`crate::spec::SimSpec`] resolved) in lockstep or paced in
//! real time, and sums it up.

use crate::closed_loop::{ClosedLoop, ClosedLoopConfig};
use crate::error::HostError;
use crate::log::{Backpressure, LogSink, Record};
use crate::progress::{Progress, CHECK_MASK};
use crate::spec::{SimPlan, SimSpec};
use crate::summary::Lateness;
use crate::summary::SimSummary;
use models::{PhaseLoads, SimConfig, Simulation, SpeedProfile};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// `recd sim`: the run's docs/contract.md §5.3 summary, as text or JSON.
pub fn command(spec: &SimSpec, json: bool) -> Result<crate::render::Output, HostError> {
    let plan = spec.plan()?;
    // SIGINT/SIGTERM end the run early: the summary covers what ran, nothing is lost.
    let stop = crate::realtime::runner::stop_on_signals()?;
    let options = RunOptions {
        progress: !json,
        stop: Some(&stop),
    };
    Ok(super::output(&run(plan, &options)?, json, None))
}

/// How a caller runs a plan.
#[derive(Debug, Default, Clone, Copy)]
pub struct RunOptions<'a> {
    /// Draw a progress bar on a terminal's stderr.
    pub progress: bool,
    /// Set, the run ends at its next tick with a summary of what ran (`recd sweep` runs many on
    /// threads; `recd sim` sets it on SIGINT/SIGTERM).
    pub stop: Option<&'a AtomicBool>,
}

/// The stop flag of a run without one: never set.
static NEVER: AtomicBool = AtomicBool::new(false);

/// Runs a simulation plan to its end (or the stop flag) and returns its summary; its logs, if
/// the plan has any, are complete when it returns.
pub fn run(plan: SimPlan, options: &RunOptions<'_>) -> Result<SimSummary, HostError> {
    let stop = options.stop.unwrap_or(&NEVER);
    let quiet = !options.progress;
    let SimPlan {
        config,
        damper_name,
        cycle_name,
        run_params,
        corner,
        is_rec,
        bus,
        command_wait,
        controller,
        injections,
        realtime,
        log,
        candump,
        mf4,
        live,
        log_fields,
        measured_body_accel,
    } = plan;
    // Bound before anything runs: a busy port is refused input.
    let live = live.map(crate::live::Live::bind).transpose()?;
    let bus_name = bus.name().to_string();
    let stopped = || stop.load(Ordering::Relaxed);
    let mut log = crate::run_log::RunLog {
        mcap: log,
        candump,
        mf4,
        iface: &bus_name,
        command: "sim",
        params: &run_params,
        fields: log_fields,
        // Real time drops and counts; lockstep waits for the writer (a complete log).
        backpressure: realtime.map_or(Backpressure::Block, |_| Backpressure::Drop),
        live: live.as_ref(),
    }
    .start()?;
    let (mut realtime_setup, mut cpu_steal_pct) = (Vec::new(), None);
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
            realtime: realtime.is_some(),
        })?;
        if let Some(sink) = log.take() {
            run.attach_log(sink);
        }
        (realtime_setup, cpu_steal_pct) = drive(&mut run, realtime, quiet, stop)?;
        run.finish()?;
        let stats = run.stats();
        log = run.take_log();
        (run.sim().clone(), Some(stats), Some(controller.name()))
    } else {
        (run_passive(config, &mut log, quiet, &stopped), None, None)
    };
    let summary = summarize(
        Ran {
            sim,
            stats: stats.unwrap_or_default(),
            controller: controller_name,
            wall_time_s: started.elapsed().as_secs_f64(),
            realtime_setup,
            cpu_steal_pct,
        },
        cycle_name,
        damper_name,
        &bus_name,
        is_rec,
        measured_body_accel.as_ref(),
    )?;
    finish_logs(summary, log, live)
}

/// The summary into the log (the live view's last document), then the live view ended; the
/// summary with what both did.
fn finish_logs(
    mut summary: SimSummary,
    log: Option<LogSink>,
    live: Option<crate::live::Live>,
) -> Result<SimSummary, HostError> {
    if let Some(log) = log {
        let stats = log.finish_with_summary(&summary)?;
        summary.log_dropped_records = stats.dropped;
    }
    summary.live = live.map(crate::live::Live::finish);
    Ok(summary)
}

/// Runs the closed loop to its end (or the stop flag): paced on the real-time thread with
/// `--realtime`, else as fast as it goes. Returns the real-time set-up notes and the CPU steal
/// over the run (real time only: what its deadline misses are read against).
fn drive(
    run: &mut ClosedLoop,
    realtime: Option<crate::spec::sim::Realtime>,
    quiet: bool,
    stop: &AtomicBool,
) -> Result<(Vec<String>, Option<f64>), HostError> {
    if let Some(realtime) = realtime {
        let steal = crate::realtime::steal::StealMeter::start();
        // The loop on the real-time thread; signals and the progress bar on tokio's side.
        let options = crate::realtime::runner::RtOptions {
            fifo: realtime.fifo,
            total_ticks: run.sim().total_ticks(),
            quiet,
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
        Ok((notes, steal.steal_pct()))
    } else {
        let mut progress = Progress::new(run.sim().total_ticks(), "ticks", quiet);
        while !stop.load(Ordering::Relaxed) && run.tick()? {
            if run.sim().ticks_done() & CHECK_MASK == 0 {
                progress.update(run.sim().ticks_done());
            }
        }
        progress.finish();
        Ok((Vec::new(), None))
    }
}

/// What the loop left for the summary.
struct Ran {
    sim: Simulation,
    stats: crate::closed_loop::LoopStats,
    controller: Option<String>,
    wall_time_s: f64,
    realtime_setup: Vec<String>,
    cpu_steal_pct: Option<f64>,
}

/// The measured body acceleration `m` of a vehicle log, weighted as the run weights its own
/// (ISO 2631, eq. 10, at the plant's step `tick_s`) over the run's time, beside the summary's.
fn compare_body_accel(
    m: &recd_vehicle::cycle::Measured,
    summary: &SimSummary,
    tick_s: f64,
) -> Option<crate::summary::MeasuredBodyAccel> {
    let r = models::comfort::series_rms(&m.samples, tick_s, summary.sim_time_s)?;
    Some(crate::summary::MeasuredBodyAccel {
        signal: m.name.clone(),
        samples: m.samples.len(),
        compared_s: r.span_s,
        rms_body_accel_mps2: r.rms_mps2,
        rms_weighted_body_accel_mps2: r.weighted_rms_mps2,
        simulated_to_measured: summary.ride.rms_weighted_body_accel_mps2 / r.weighted_rms_mps2,
    })
}

/// The run's summary (its log's counts are added by the caller); a diverged run is an error.
fn summarize(
    ran: Ran,
    cycle_name: Option<String>,
    damper_name: String,
    bus_name: &str,
    is_rec: bool,
    measured: Option<&recd_vehicle::cycle::Measured>,
) -> Result<SimSummary, HostError> {
    let Ran {
        sim,
        stats,
        controller: controller_name,
        wall_time_s,
        realtime_setup,
        cpu_steal_pct,
    } = ran;
    let ride = sim.summary();
    if !ride.rms_piston_speed_mps.is_finite() || !ride.max_road_holding.is_finite() {
        return Err(HostError::Diverged);
    }
    let sim_time_s = sim.time_s();
    let tick_s = sim.config().params.sim.tick_s;
    let mut summary = SimSummary {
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
        cpu_steal_pct,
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
        measured_body_accel: None,
        live: None,
    };
    summary.measured_body_accel = measured.and_then(|m| compare_body_accel(m, &summary, tick_s));
    Ok(summary)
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
