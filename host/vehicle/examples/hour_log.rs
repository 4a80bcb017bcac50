//! The benchmark of reading a one-hour vehicle log as a cycle (docs/benchmarks.md).
//!
//! `cargo run --release -p recd-vehicle --example hour_log -- write DIR` writes `hour.log`
//! (candump) and `hour.blf` (zlib-compressed 128 KiB containers, as python-can and Vector write
//! them) of one hour of a 500 kbit/s body bus at 2000 frames/s: the speed message (0x1A0,
//! `Speed.VehicleSpeed` of `hour.dbc`, km/h) at 50 Hz and 39 other messages at 50 Hz each, 7.2
//! million frames. `… -- read FILE DBC` reads one as the cycle and prints the seconds, the frames
//! and samples, and the process's peak resident memory (VmHWM), each read in its own process so
//! that the peaks are the reader's.

use recd_vehicle::cycle::{read_cycle, CycleSource};
use recd_vehicle::write::candump_line;
use recd_vehicle::BusFrame;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

const DBC: &str = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: ESP\n\nBO_ 416 Speed: 8 ESP\n SG_ VehicleSpeed : 0|16@1+ (0.01,0) [0|655.35] \"km/h\" ESP\n";

/// The frames of the hour, in time order.
fn frames() -> impl Iterator<Item = BusFrame> {
    let start_ns = 1_797_936_627_000_000_000u64;
    (0..3600 * 50u64).flat_map(move |k| {
        let t_ns = start_ns + k * 20_000_000;
        let speed = 60.0 + 40.0 * ((k as f64) * 0.0005).sin();
        (0..40u32).map(move |m| {
            let mut data = [0u8; 8];
            if m == 0 {
                data[..2].copy_from_slice(&((speed * 100.0) as u16).to_le_bytes());
            } else {
                data = (k.wrapping_mul(2_654_435_761) ^ u64::from(m)).to_le_bytes();
            }
            let id = if m == 0 { 0x1A0 } else { 0x100 + m * 7 };
            BusFrame::new(t_ns + u64::from(m) * 400_000, id, false, &data)
        })
    })
}

fn blf_object(out: &mut Vec<u8>, obj_type: u32, header_extra: &[u8], body: &[u8]) {
    let size = 16 + header_extra.len() + body.len();
    out.extend_from_slice(b"LOBJ");
    out.extend_from_slice(&((16 + header_extra.len()) as u16).to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&(size as u32).to_le_bytes());
    out.extend_from_slice(&obj_type.to_le_bytes());
    out.extend_from_slice(header_extra);
    out.extend_from_slice(body);
}

fn write(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("hour.dbc"), DBC)?;
    let mut log = std::io::BufWriter::new(std::fs::File::create(dir.join("hour.log"))?);
    let mut blf = std::io::BufWriter::new(std::fs::File::create(dir.join("hour.blf"))?);
    let mut header = vec![0u8; 144];
    header[..4].copy_from_slice(b"LOGG");
    header[4..8].copy_from_slice(&144u32.to_le_bytes());
    blf.write_all(&header)?;
    let (mut line, mut pending) = (String::new(), Vec::new());
    let flush = |pending: &mut Vec<u8>, blf: &mut dyn Write| -> std::io::Result<()> {
        let packed = miniz_oxide::deflate::compress_to_vec_zlib(pending, 1);
        let mut head = vec![0u8; 16];
        head[..2].copy_from_slice(&2u16.to_le_bytes());
        head[8..12].copy_from_slice(&(pending.len() as u32).to_le_bytes());
        let mut obj = Vec::new();
        let mut body = head;
        body.extend_from_slice(&packed);
        blf_object(&mut obj, 10, &[], &body);
        obj.resize(obj.len() + obj.len() % 4, 0);
        pending.clear();
        blf.write_all(&obj)
    };
    for f in frames() {
        line.clear();
        candump_line(&mut line, &f, "can0");
        log.write_all(line.as_bytes())?;
        // Version 1 header: flags (1 ns), client, version, timestamp since the start.
        let mut extra = Vec::with_capacity(16);
        extra.extend_from_slice(&2u32.to_le_bytes());
        extra.extend_from_slice(&[0; 4]);
        extra.extend_from_slice(&(f.time_ns - 1_797_936_627_000_000_000).to_le_bytes());
        let mut body = vec![1, 0, 0, f.len];
        body.extend_from_slice(&f.id.to_le_bytes());
        body.extend_from_slice(&f.data[..8]);
        blf_object(&mut pending, 1, &extra, &body);
        if pending.len() >= 128 << 10 {
            flush(&mut pending, &mut blf)?;
        }
    }
    if !pending.is_empty() {
        flush(&mut pending, &mut blf)?;
    }
    log.flush()?;
    blf.flush()
}

fn peak_rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .as_slice()
    {
        ["write", dir] => {
            if let Err(e) = write(Path::new(dir)) {
                eprintln!("hour_log: {e}");
                std::process::exit(1);
            }
        }
        ["read", log, dbc] => {
            let t = Instant::now();
            match read_cycle(&CycleSource {
                log: Path::new(log),
                dbc: Path::new(dbc),
                speed_signal: "Speed.VehicleSpeed",
                max_gap_s: 1.0,
                road_class_signal: None,
                body_accel_signal: None,
            }) {
                Ok(c) => println!(
                    "{log}: {} frames, {} samples, {:.0} s of cycle, read in {:.2} s, peak RSS {} KiB",
                    c.frames,
                    c.samples,
                    c.cycle.duration_s(),
                    t.elapsed().as_secs_f64(),
                    peak_rss_kib()
                ),
                Err(e) => {
                    eprintln!("hour_log: {e}");
                    std::process::exit(1);
                }
            }
        }
        _ => {
            eprintln!("usage: hour_log write DIR | hour_log read LOG DBC");
            std::process::exit(2);
        }
    }
}
