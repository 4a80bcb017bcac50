//! Streamed run statistics (rms, max, means): constant memory whatever the run length.

use crate::plant::PlantSample;
use serde::Serialize;

/// Running rms and maximum absolute value of one signal.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningRms {
    count: u64,
    sum_sq: f64,
    max_abs: f64,
}

impl RunningRms {
    /// Adds one sample.
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        self.sum_sq += x * x;
        let a = x.abs();
        if a > self.max_abs || a.is_nan() {
            self.max_abs = a;
        }
    }

    /// rms of the samples so far (0 with none).
    pub fn rms(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.sum_sq / self.count as f64).sqrt()
        }
    }

    /// Largest |x| so far.
    pub fn max_abs(&self) -> f64 {
        self.max_abs
    }
}

/// Running mean of one signal.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningMean {
    count: u64,
    sum: f64,
}

impl RunningMean {
    /// Adds one sample.
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        self.sum += x;
    }

    /// Mean so far (0 with none).
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum / self.count as f64
        }
    }

    /// Sum of the samples.
    pub fn sum(&self) -> f64 {
        self.sum
    }
}

/// The physics metrics of docs/contract.md §2.3, accumulated tick by tick.
#[derive(Debug, Clone, Default)]
pub struct RideMetrics {
    piston_speed: RunningRms,
    weighted_accel: RunningRms,
    road_holding: RunningRms,
    load_power: RunningMean,
    coil_loss: RunningMean,
    iron_loss: RunningMean,
    damper_power: RunningMean,
    harvested_energy_j: f64,
}

/// The metrics of a run, as reported in the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RideSummary {
    /// rms piston speed, m/s.
    pub rms_piston_speed_mps: f64,
    /// rms of the ISO 2631 (eq. 10) weighted body acceleration, m/s².
    pub rms_weighted_body_accel_mps2: f64,
    /// rms road-holding index.
    pub rms_road_holding: f64,
    /// Largest |road-holding index|.
    pub max_road_holding: f64,
    /// Mean power into the load resistors, W.
    pub mean_load_power_w: f64,
    /// Mean power lost in the coil resistance, W.
    pub mean_coil_loss_w: f64,
    /// Mean power lost in the back iron, W.
    pub mean_iron_loss_w: f64,
    /// Mean mechanical power absorbed by the damper, W.
    pub mean_damper_power_w: f64,
    /// Energy delivered to the load resistors, J.
    pub harvested_energy_j: f64,
}

impl RideMetrics {
    /// Empty statistics.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one tick: the plant sample at its end, the weighted acceleration, and the tick length.
    #[inline]
    pub fn push(&mut self, sample: &PlantSample, weighted_accel_mps2: f64, dt_s: f64) {
        self.piston_speed.push(sample.piston_velocity_mps);
        self.weighted_accel.push(weighted_accel_mps2);
        self.road_holding.push(sample.road_holding);
        self.load_power.push(sample.load_power_w);
        self.coil_loss.push(sample.coil_loss_w);
        self.iron_loss.push(sample.iron_loss_w);
        self.damper_power.push(sample.damper_power_w);
        self.harvested_energy_j += sample.load_power_w * dt_s;
    }

    /// The summary so far.
    pub fn summary(&self) -> RideSummary {
        RideSummary {
            rms_piston_speed_mps: self.piston_speed.rms(),
            rms_weighted_body_accel_mps2: self.weighted_accel.rms(),
            rms_road_holding: self.road_holding.rms(),
            max_road_holding: self.road_holding.max_abs(),
            mean_load_power_w: self.load_power.mean(),
            mean_coil_loss_w: self.coil_loss.mean(),
            mean_iron_loss_w: self.iron_loss.mean(),
            mean_damper_power_w: self.damper_power.mean(),
            harvested_energy_j: self.harvested_energy_j,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_of_a_sine_is_peak_over_root_two() {
        let mut r = RunningRms::default();
        for k in 0..1000 {
            r.push(2.0 * (2.0 * core::f64::consts::PI * k as f64 / 1000.0).sin());
        }
        assert!((r.rms() - 2.0 / 2f64.sqrt()).abs() < 1e-9);
        assert!((r.max_abs() - 2.0).abs() < 1e-4);
        assert_eq!(RunningRms::default().rms(), 0.0);
    }

    #[test]
    fn nan_shows_in_the_max() {
        let mut r = RunningRms::default();
        r.push(1.0);
        r.push(f64::NAN);
        r.push(2.0);
        assert!(r.max_abs().is_nan());
    }
}
