//! A simulation run through the library alone, no command line: the REC damper under the
//! comfort controller on an ISO 8608 class B road at 80 km/h for 2 s, then its ride numbers.
//!
//! `cargo run --release -p host --example simulate`

use recd_engine::runs::sim::{run, RunOptions};
use recd_engine::spec::SimSpec;

fn main() -> Result<(), recd_engine::error::HostError> {
    let spec = SimSpec {
        road: models::RoadClass::B,
        speed: Some(80.0),
        duration: Some(2.0),
        ..SimSpec::default()
    };
    let summary = run(spec.plan()?, &RunOptions::default())?;
    println!(
        "{} s on road {}: weighted body acceleration {:.3} m/s² RMS, load power {:.1} W, {} frames sent",
        summary.sim_time_s,
        summary.road_class,
        summary.ride.rms_weighted_body_accel_mps2,
        summary.ride.mean_load_power_w,
        summary.frames_sent
    );
    Ok(())
}
