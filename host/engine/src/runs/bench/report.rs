//! `recd bench`'s report: what a bench run measured (docs/contract.md §5.4's bench keys), as text
//! and JSON.

use serde::Serialize;

/// The bench summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BenchSummary {
    /// Profile as given.
    pub profile: String,
    /// Duration, s.
    pub duration_s: f64,
    /// rms piston speed from the measured displacement (between the ramps), m/s.
    pub rms_piston_speed_mps: f64,
    /// Equivalent damping `∮F·dz / ∫v²dt` from the measurements (between the ramps), N·s/m.
    pub equivalent_damping_ns_per_m: f64,
    /// Mean load power the firmware reported (FW_STATUS), W.
    pub mean_harvested_power_w: f64,
    /// Measured force against velocity: bins of 0.05 m/s with the mean force in each.
    pub force_velocity: Vec<(f64, f64)>,
    /// RIG_FEEDBACK frames received.
    pub feedback_frames: u64,
    /// Firmware states seen in FW_STATUS (e.g. ["Active"] or ["Fault"]).
    pub firmware_states: Vec<String>,
    /// Tick lateness, µs.
    pub loop_lateness_us: Option<crate::summary::Lateness>,
    /// Real time: the tick lateness histogram as `[bin start µs, ticks]` for its non-empty bins
    /// (empty in lockstep).
    pub loop_lateness_histogram_us: Vec<(f64, u64)>,
    /// Ticks more than half a period late.
    pub deadline_misses: u64,
    /// Real time: the CPU time the hypervisor took from this machine over the run, % of all CPU
    /// time (`/proc/stat`'s steal), beside the deadline misses; null in lockstep.
    pub cpu_steal_pct: Option<f64>,
    /// Set when the run stopped on lost feedback: ms from the last feedback to the hold command.
    /// At most the feedback timeout plus [`BenchSummary::hold_lateness_ms`].
    pub stopped_after_feedback_loss_ms: Option<f64>,
    /// Set with `stopped_after_feedback_loss_ms`: how late, ms, the tick that sent the hold ran
    /// after its deadline (the operating system's scheduling delay; microseconds under
    /// SCHED_FIFO, up to tens of milliseconds on a loaded machine without it).
    pub hold_lateness_ms: Option<f64>,
    /// Set when the run stopped because a command would break a rig limit (quarter-car).
    pub stopped_on_rig_limit: Option<String>,
    /// How long the bench waited for the firmware before the profile started, ms (see
    /// [`super::ARM_MAX_MS`]).
    pub arming_ms: u64,
    /// The firmware's state when the profile started (null: no FW_STATUS, a dead firmware).
    pub firmware_at_start: Option<String>,
    /// The quarter car's ride (profile `quarter-car`), from the HIL integration.
    pub quarter_car: Option<QuarterCarReport>,
    /// What `--live` served, or null without it.
    pub live: Option<crate::live::LiveSummary>,
}

/// The ride of a `quarter-car` bench run (the quarter car integrated with the measured force).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct QuarterCarReport {
    /// Road class.
    pub road_class: String,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Road seed.
    pub seed: u64,
    /// Simulated time in the loop (the final ramp back to centre excluded), s.
    pub hil_time_s: f64,
    /// rms piston speed of the quarter car, m/s.
    pub rms_piston_speed_mps: f64,
    /// rms ISO 2631 weighted body acceleration, m/s².
    pub rms_weighted_body_accel_mps2: f64,
    /// rms road-holding index.
    pub rms_road_holding: f64,
    /// Largest |road-holding index|.
    pub max_road_holding: f64,
    /// Ticks integrated with a force older than the last setpoint (its feedback had not come
    /// within the HIL wait, [`super::HIL_FEEDBACK_WAIT`] by default).
    pub stale_force_ticks: u64,
}

impl crate::runs::Report for BenchSummary {
    fn to_text(&self) -> String {
        let s = self;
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
    }
}

impl BenchSummary {
    /// Why the run failed although it has a report: the rig was held (exit 1).
    pub fn failure(&self) -> Option<String> {
        if let Some(why) = &self.stopped_on_rig_limit {
            return Some(format!(
                "rig limit: the rig was told to hold before a command with {why}"
            ));
        }
        self.stopped_after_feedback_loss_ms.map(|ms| {
            format!(
                "RIG_FEEDBACK lost: the rig was told to hold {ms:.1} ms after the last feedback"
            )
        })
    }
}
