//! The closed loop against the sum of its parts (issue 26): the REC damper under the comfort
//! controller on an ISO C road at 35 km/h, over the in-process loopback bus, and its two parts
//! run alone on the same inputs — the quarter car with the REC plant stepping with the loop's
//! R_L sequence, and the firmware core stepping on the loop's frames. Both parts are checked to
//! reproduce the loop bit for bit (the plant's last sample, every firmware frame), so they do
//! the same work.
//!
//!     cargo build --release -p host --example loop_parts
//!     target/release/examples/loop_parts wall 10000 5        # interleaved rounds, wall time
//!     valgrind --tool=callgrind --toggle-collect='*loop_parts*run_loop*' \
//!         target/release/examples/loop_parts loop 10000      # instructions of the loop alone
//!
//! (`plant`, `rec-plant` and `firmware` with `*run_plant*`, `*run_rec_plant*` and
//! `*run_firmware*` the same way; the recording run and the checks are outside the collected
//! functions). `plant` is the whole physics run (`Simulation::tick`: road generator, quarter
//! car with the REC damper, ISO 2631 filter, metrics); `rec-plant` the quarter car with the REC
//! damper alone (`Plant::step`) on the same road.

use firmware::{Firmware, Frame};
use models::{PhaseLoads, Simulation};
use recd_engine::closed_loop::{ClosedLoop, ClosedLoopConfig, Controller};
use recd_engine::params::RunParams;
use recd_log::messages::{for_each, Message};
use recd_log::{Backpressure, Dir, LogSink};
use std::hint::black_box;
use std::time::Instant;

fn config(ticks: u64) -> ClosedLoopConfig {
    ClosedLoopConfig::loopback(
        models::RoadClass::C,
        35.0,
        ticks as f64 * 1e-3,
        1,
        Controller::Comfort,
    )
}

/// What the parts need: the loop's R_L of every tick, and each tick's frames into the firmware
/// with the firmware's frames out of it, read back from the loop's own log.
struct Recording {
    loads: Vec<PhaseLoads>,
    to_firmware: Vec<(u64, Vec<Frame>)>,
    from_firmware: Vec<Frame>,
    last: models::PlantSample,
}

fn record(ticks: u64) -> Recording {
    let path = std::env::temp_dir().join(format!("loop-parts-{}.mcap", std::process::id()));
    let mut lp = ClosedLoop::new(config(ticks)).expect("loop");
    let sink = LogSink::start(
        Some(path.clone()),
        None,
        "loopback",
        std::time::SystemTime::now(),
        Backpressure::Block,
    )
    .expect("log")
    .expect("a sink");
    lp.attach_log(sink);
    let mut loads = Vec::new();
    while lp.tick().expect("tick") {
        loads.push(*lp.applied_loads());
    }
    let last = *lp.sim().last_sample();
    lp.take_log().expect("log").finish().expect("finish");
    let mut to_firmware: Vec<(u64, Vec<Frame>)> = Vec::new();
    let mut from_firmware = Vec::new();
    let file = std::fs::File::open(&path).expect("log");
    for_each(std::io::BufReader::new(file), |m| {
        if let Message::Frame { t_us, dir, frame } = m {
            match dir {
                Dir::HostToFirmware => match to_firmware.last_mut() {
                    Some((t, frames)) if *t == t_us => frames.push(frame),
                    _ => to_firmware.push((t_us, vec![frame])),
                },
                Dir::FirmwareToHost => from_firmware.push(frame),
            }
        }
    })
    .expect("read back");
    let _ = std::fs::remove_file(&path);
    Recording {
        loads,
        to_firmware,
        from_firmware,
        last,
    }
}

#[inline(never)]
fn run_loop(ticks: u64) -> models::PlantSample {
    let mut lp = ClosedLoop::new(config(ticks)).expect("loop");
    while lp.tick().expect("tick") {}
    *lp.sim().last_sample()
}

#[inline(never)]
fn run_plant(ticks: u64, loads: &[PhaseLoads]) -> models::PlantSample {
    let mut sim = Simulation::new(config(ticks).sim);
    for l in loads {
        sim.tick(black_box(l));
    }
    *sim.last_sample()
}

/// The road under the tyre at each tick's ends, as the loop's `Simulation` draws it (same
/// generator, seed and speed).
fn road(ticks: u64) -> Vec<f64> {
    let params = config(ticks).sim.params;
    let mut road = models::road::RoadGenerator::new(params.road, 1);
    let mut e = vec![road.elevation_m()];
    for _ in 0..ticks {
        e.push(road.advance(35.0 / 3.6 * 1e-3, models::RoadClass::C));
    }
    e
}

/// The REC plant alone (quarter car with the REC damper: derivative, RK4 step, observe), no
/// road generator, comfort filter or metrics.
#[inline(never)]
fn run_rec_plant(ticks: u64, loads: &[PhaseLoads], road: &[f64]) -> models::PlantSample {
    let cfg = config(ticks).sim;
    let mut plant = models::Plant::new(
        cfg.params.quarter_car,
        cfg.damper,
        models::Plant::default_substeps(&cfg.damper),
    );
    let mut last = models::PlantSample::default();
    for (k, l) in loads.iter().enumerate() {
        last = plant.step(1e-3, road[k], road[k + 1], black_box(l));
    }
    last
}

#[inline(never)]
fn run_firmware(to_firmware: &[(u64, Vec<Frame>)], out: &mut Vec<Frame>) {
    let cfg = RunParams::default().firmware_config(firmware::Corner::default());
    let mut fw = Firmware::new(cfg);
    for (t_us, frames) in to_firmware {
        for f in fw.step(*t_us, black_box(frames)) {
            out.push(f);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map_or("wall", String::as_str);
    let ticks: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(10_000);
    let rounds: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(5);
    let rec = record(ticks);
    let check_plant = |last: models::PlantSample| {
        assert_eq!(
            last, rec.last,
            "the plant alone is the loop's plant, bit for bit"
        );
    };
    let check_firmware = |out: &[Frame]| {
        assert_eq!(
            out, rec.from_firmware,
            "the firmware alone sends the loop's frames"
        );
    };
    let mut out = Vec::with_capacity(rec.from_firmware.len());
    match mode {
        "loop" => check_plant(run_loop(ticks)),
        "plant" => check_plant(run_plant(ticks, &rec.loads)),
        "rec-plant" => check_plant(run_rec_plant(ticks, &rec.loads, &road(ticks))),
        "firmware" => {
            run_firmware(&rec.to_firmware, &mut out);
            check_firmware(&out);
        }
        _ => {
            let mut rows = Vec::new();
            for r in 0..rounds {
                let t = Instant::now();
                check_plant(run_loop(ticks));
                let lp = t.elapsed().as_secs_f64();
                let t = Instant::now();
                check_plant(run_plant(ticks, &rec.loads));
                let plant = t.elapsed().as_secs_f64();
                out.clear();
                let t = Instant::now();
                run_firmware(&rec.to_firmware, &mut out);
                let fw = t.elapsed().as_secs_f64();
                check_firmware(&out);
                let per = |s: f64| s / ticks as f64 * 1e9;
                println!(
                    "round {}: loop {:.0} ns/tick, plant {:.0}, firmware {:.0}: loop / parts {:.2}",
                    r + 1,
                    per(lp),
                    per(plant),
                    per(fw),
                    lp / (plant + fw)
                );
                rows.push(lp / (plant + fw));
            }
            rows.sort_by(f64::total_cmp);
            println!("median loop / parts: {:.2}", rows[rows.len() / 2]);
        }
    }
}
