//! One simulated run: road + quarter car + damper + comfort filter + streamed metrics.
//!
//! Pure and deterministic: time is the tick counter, nothing reads a clock or allocates per tick.
//! The caller supplies the per-phase loads of every tick (the power stage's output); passive
//! dampers ignore them.
//!
//! Tick `k` covers `[k·dt, (k+1)·dt]`: the vehicle speed is taken at the middle of the tick
//! (exact distance for a linear speed trace), the road advances by `v·dt`, the plant integrates
//! with the road interpolated linearly between the two elevations, the comfort filter takes the
//! new body acceleration, and the metrics take the sample at the end of the tick.

use crate::comfort::ComfortFilter;
use crate::cycle::{CycleCursor, DriveCycle};
use crate::damper::DamperModel;
use crate::metrics::{RideMetrics, RideSummary};
use crate::params::Params;
use crate::plant::{PhaseLoads, Plant, PlantSample};
use crate::road::{RoadClass, RoadGenerator};

/// How the vehicle speed evolves.
#[derive(Debug, Clone, PartialEq)]
pub enum SpeedProfile {
    /// Constant cruise speed.
    Constant {
        /// km/h (≥ 0).
        speed_kmh: f64,
    },
    /// A drive cycle (repeats if the run is longer).
    Cycle(DriveCycle),
}

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Model parameters.
    pub params: Params,
    /// Road class (a cycle's own `road_class` column overrides it where given).
    pub road_class: RoadClass,
    /// Speed.
    pub speed: SpeedProfile,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Road seed.
    pub seed: u64,
    /// The damper.
    pub damper: DamperModel,
}

/// A run in progress.
#[derive(Debug, Clone)]
pub struct Simulation {
    config: SimConfig,
    plant: Plant,
    road: RoadGenerator,
    comfort: ComfortFilter,
    metrics: RideMetrics,
    cursor: Option<CycleCursor>,
    tick: u64,
    total_ticks: u64,
    dt_s: f64,
    last: PlantSample,
}

impl Simulation {
    /// Sets up a run at rest at static equilibrium on a level road.
    pub fn new(config: SimConfig) -> Self {
        let plant = Plant::new(
            config.params.quarter_car,
            config.damper,
            Plant::default_substeps(&config.damper),
        );
        let cursor = match &config.speed {
            SpeedProfile::Cycle(c) => Some(CycleCursor::new(c)),
            SpeedProfile::Constant { .. } => None,
        };
        let dt_s = config.params.sim.tick_s;
        let total_ticks = (config.duration_s / dt_s).round().max(0.0) as u64;
        Self {
            road: RoadGenerator::new(config.params.road, config.seed),
            plant,
            comfort: ComfortFilter::new(),
            metrics: RideMetrics::new(),
            cursor,
            tick: 0,
            total_ticks,
            dt_s,
            last: PlantSample::default(),
            config,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Ticks done so far.
    pub fn ticks_done(&self) -> u64 {
        self.tick
    }

    /// Ticks in the whole run.
    pub fn total_ticks(&self) -> u64 {
        self.total_ticks
    }

    /// Whether the run is complete.
    pub fn finished(&self) -> bool {
        self.tick >= self.total_ticks
    }

    /// Simulated time at the end of the last tick, s.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }

    /// The tick length, s.
    pub fn tick_s(&self) -> f64 {
        self.dt_s
    }

    /// Distance travelled, m.
    pub fn distance_m(&self) -> f64 {
        self.road.distance_m()
    }

    /// The last sample (all zeros before the first tick).
    pub fn last_sample(&self) -> &PlantSample {
        &self.last
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Speed (km/h) and road class in effect at time `t_s`.
    #[inline]
    fn conditions(&mut self, t_s: f64) -> (f64, RoadClass) {
        match (&self.config.speed, &mut self.cursor) {
            (SpeedProfile::Cycle(cycle), Some(cursor)) => {
                let (v, class) = cursor.at(cycle, t_s);
                (v, class.unwrap_or(self.config.road_class))
            }
            (SpeedProfile::Constant { speed_kmh }, _) => (*speed_kmh, self.config.road_class),
            (SpeedProfile::Cycle(_), None) => (0.0, self.config.road_class),
        }
    }

    /// Advances one tick with the given loads and returns the sample at its end.
    #[inline]
    pub fn tick(&mut self, loads: &PhaseLoads) -> &PlantSample {
        let t_mid = (self.tick as f64 + 0.5) * self.dt_s;
        let (speed_kmh, class) = self.conditions(t_mid);
        let road_start = self.road.elevation_m();
        let road_end = self.road.advance(speed_kmh / 3.6 * self.dt_s, class);
        self.last = self.plant.step(self.dt_s, road_start, road_end, loads);
        let weighted = self.comfort.step(self.dt_s, self.last.body_accel_mps2);
        self.metrics.push(&self.last, weighted, self.dt_s);
        self.tick += 1;
        &self.last
    }

    /// Advances one tick with the damper force given from outside (a HIL bench, see
    /// [`Plant::step_with_force`]) and returns the sample at its end; road, comfort filter and
    /// metrics as in [`Simulation::tick`].
    #[inline]
    pub fn tick_with_force(&mut self, force_n: f64) -> &PlantSample {
        let t_mid = (self.tick as f64 + 0.5) * self.dt_s;
        let (speed_kmh, class) = self.conditions(t_mid);
        let road_start = self.road.elevation_m();
        let road_end = self.road.advance(speed_kmh / 3.6 * self.dt_s, class);
        self.last = self
            .plant
            .step_with_force(self.dt_s, road_start, road_end, force_n);
        let weighted = self.comfort.step(self.dt_s, self.last.body_accel_mps2);
        self.metrics.push(&self.last, weighted, self.dt_s);
        self.tick += 1;
        &self.last
    }

    /// The metrics so far.
    pub fn summary(&self) -> RideSummary {
        self.metrics.summary()
    }

    /// Mean vehicle speed so far, km/h.
    pub fn mean_speed_kmh(&self) -> f64 {
        let t = self.time_s();
        if t > 0.0 {
            self.distance_m() / t * 3.6
        } else {
            match &self.config.speed {
                SpeedProfile::Constant { speed_kmh } => *speed_kmh,
                SpeedProfile::Cycle(_) => 0.0,
            }
        }
    }
}
