//! `recd sim`: the lockstep simulation runner.

use crate::cli::SimArgs;
use crate::error::HostError;
use crate::progress::{Progress, CHECK_MASK};
use crate::summary::SimSummary;
use models::cycle::DriveCycle;
use models::{DamperModel, Params, PhaseLoads, RoadClass, SimConfig, Simulation, SpeedProfile};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Reads and validates `--params FILE`, or the defaults.
pub fn load_params(path: Option<&Path>) -> Result<Params, HostError> {
    let Some(path) = path else {
        return Ok(Params::default());
    };
    let text = std::fs::read_to_string(path).map_err(|source| HostError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Params::from_toml(&text).map_err(|source| HostError::Params {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses `--damper`.
pub fn parse_damper(text: &str, params: &Params) -> Result<(DamperModel, String), HostError> {
    let bad = |why: String| HostError::BadValue {
        option: "--damper",
        why,
    };
    match text {
        "hydraulic" => Ok((DamperModel::Hydraulic(params.hydraulic), "hydraulic".into())),
        "rec" => Err(bad(
            "the REC damper runs under the firmware controller, which this build does not have yet; use `hydraulic` or `passive:C`".into(),
        )),
        _ => {
            let Some(c) = text.strip_prefix("passive:") else {
                return Err(bad(format!("`{text}`: expected `hydraulic` or `passive:C` (C in N·s/m)")));
            };
            let c: f64 = c
                .parse()
                .map_err(|_| bad(format!("`{c}` in `{text}` is not a number (N·s/m)")))?;
            if !(c.is_finite() && c > 0.0) {
                return Err(bad(format!("damping {c} N·s/m must be positive")));
            }
            Ok((DamperModel::Linear { damping_ns_per_m: c }, format!("passive:{c}")))
        }
    }
}

/// Parses `--cycle`.
pub fn load_cycle(text: &str) -> Result<DriveCycle, HostError> {
    if text.eq_ignore_ascii_case("nedc") {
        return Ok(DriveCycle::nedc());
    }
    let path = PathBuf::from(text);
    let body = std::fs::read_to_string(&path).map_err(|source| HostError::Io {
        path: path.clone(),
        source,
    })?;
    let name = path
        .file_name()
        .map_or_else(|| text.to_string(), |n| n.to_string_lossy().into_owned());
    DriveCycle::from_csv(&name, &body).map_err(|source| HostError::Cycle { path, source })
}

/// Builds the run from the command line.
pub fn config_from_args(args: &SimArgs) -> Result<(SimConfig, String), HostError> {
    let params = load_params(args.params.as_deref())?;
    let road_class = RoadClass::parse(&args.road).ok_or_else(|| HostError::BadValue {
        option: "--road",
        why: format!("`{}` is not an ISO 8608 class A..H", args.road),
    })?;
    let (damper, damper_name) = parse_damper(&args.damper, &params)?;
    let (speed, default_duration) = match &args.cycle {
        Some(c) => {
            let cycle = load_cycle(c)?;
            let d = cycle.duration_s();
            (SpeedProfile::Cycle(cycle), d)
        }
        None => {
            let speed_kmh = args.speed.unwrap_or(35.0);
            if !(speed_kmh.is_finite() && (0.0..=300.0).contains(&speed_kmh)) {
                return Err(HostError::BadValue {
                    option: "--speed",
                    why: format!("{speed_kmh} km/h must be between 0 and 300"),
                });
            }
            (SpeedProfile::Constant { speed_kmh }, 60.0)
        }
    };
    let duration_s = args.duration.unwrap_or(default_duration);
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 1e7) {
        return Err(HostError::BadValue {
            option: "--duration",
            why: format!("{duration_s} s must be positive and at most 1e7 s"),
        });
    }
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
    ))
}

/// Runs `recd sim` and returns its summary.
pub fn run(args: &SimArgs) -> Result<SimSummary, HostError> {
    let (config, damper_name) = config_from_args(args)?;
    let cycle_name = match &config.speed {
        SpeedProfile::Cycle(c) => Some(c.name().to_string()),
        SpeedProfile::Constant { .. } => None,
    };
    let mut sim = Simulation::new(config);
    let mut progress = Progress::new(sim.total_ticks(), "ticks", args.json);
    // Passive dampers have no power stage: the loads are not used.
    let loads = PhaseLoads::SHORT;
    let started = Instant::now();
    while !sim.finished() {
        sim.tick(&loads);
        if sim.ticks_done() & CHECK_MASK == 0 {
            progress.update(sim.ticks_done());
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    progress.finish();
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
        controller: None,
        bus: None,
        seed: sim.config().seed,
        distance_m: sim.distance_m(),
        ride,
        frames_sent: 0,
        frames_received: 0,
        e2e_errors: 0,
        failsafe_events: Vec::new(),
        deadline_misses: 0,
        loop_lateness_us: None,
        bus_load_pct: 0.0,
    })
}
