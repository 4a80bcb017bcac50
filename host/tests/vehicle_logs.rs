//! Logged drive cycles from a test car (issue 25): a drive log written by the engineer's own
//! tools (cantools encodes the frames with a small vehicle DBC, python-can writes candump, ASC
//! and BLF: `hil-tests/readers/vehicle_log.py`), used as `--cycle` with `--dbc` and
//! `--speed-signal`, against the WLTC built in and the regulation's totals; `recd convert`
//! against python-can's converter and readers; bad logs refused by name.

mod common;

use common::{assert_bad_input, json_ok, recd, s, temp_dir};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| common::python("py-vehicle"))
}

fn run_python(args: &[&str]) -> String {
    let out = Command::new(python())
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "python {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The folder of the synthetic drive logs (written once for the tests of this file).
fn drive_logs() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = temp_dir("vehicle", "drive");
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let script = root.join("hil-tests/readers/vehicle_log.py");
        let table = root.join("models/data/wltc-class3b.csv");
        assert_eq!(run_python(&[s(&script), s(&dir), s(&table)]).trim(), "ok");
        dir
    })
}

fn sim_on(log: &str, signal: &str) -> serde_json::Value {
    let d = drive_logs();
    json_ok(&recd(&[
        "sim",
        "--cycle",
        s(&d.join(log)),
        "--dbc",
        s(&d.join("vehicle.dbc")),
        "--speed-signal",
        signal,
        "--json",
    ]))
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

/// The drive log follows WLTC class 3b: as the cycle, each format gives the WLTC's own run
/// within the signal's resolution. Bounds: a speed off by at most half a step of the signal
/// (0.005 km/h; 0.005 mph = 0.008 km/h) moves the 1800 s distance by at most 2.5 m (4 m), and
/// the ride statistics, which the speed enters through the road's spatial rate, by far less than
/// 0.5%; UN GTR No. 15 gives 23.266 km for the cycle.
#[test]
fn a_logged_drive_is_the_cycle_it_follows() {
    let wltc = json_ok(&recd(&["sim", "--cycle", "wltc", "--json"]));
    assert!((num(&wltc, "distance_m") - 23_266.0).abs() < 10.0, "{wltc}");
    for (log, signal, distance_tol_m) in [
        ("drive.log", "ESP_Speed.VehicleSpeed", 2.5),
        ("drive.asc", "ESP_Speed.VehicleSpeed", 2.5),
        ("drive.blf", "ESP_Speed.VehicleSpeed", 2.5),
        ("drive.log", "Engine_Data.VehicleSpeedMph", 4.0),
    ] {
        let run = sim_on(log, signal);
        println!(
            "{log} {signal}: distance {} m (WLTC {}), rms piston speed {} (WLTC {}) m/s",
            run["distance_m"],
            wltc["distance_m"],
            run["rms_piston_speed_mps"],
            wltc["rms_piston_speed_mps"]
        );
        assert_eq!(run["cycle"], log, "{run}");
        assert_eq!(
            run["sim_time_s"], wltc["sim_time_s"],
            "{log}: one pass of the log"
        );
        let d = num(&run, "distance_m") - num(&wltc, "distance_m");
        assert!(
            d.abs() < distance_tol_m,
            "{log} {signal}: distance off by {d} m"
        );
        for key in [
            "rms_piston_speed_mps",
            "rms_weighted_body_accel_mps2",
            "rms_road_holding",
            "mean_load_power_w",
        ] {
            let rel = num(&run, key) / num(&wltc, key) - 1.0;
            assert!(
                rel.abs() < 5e-3,
                "{log} {signal}: {key} off by {:.3}%",
                rel * 100.0
            );
        }
    }
}

/// The frames python-can's `LogReader` reads from `file`, as [`candump_frames`] writes them.
fn python_can_frames(file: &Path) -> Vec<(i64, String, String)> {
    let read = "import sys, can\nfor m in can.LogReader(sys.argv[1]):\n    \
                i = m.arbitration_id\n    \
                i = f'{i:08X}' if m.is_extended_id else f'{i:03X}'\n    \
                print(round(m.timestamp * 1e6), i, m.data.hex().upper())";
    let lines = run_python(&["-c", read, s(file)]);
    let mut t0 = None;
    lines
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            let t: i64 = f[0].parse().expect("t");
            let t0 = *t0.get_or_insert(t);
            (
                t - t0,
                f[1].to_string(),
                f.get(2).unwrap_or(&"").to_string(),
            )
        })
        .collect()
}

/// |H(j·2πf)| of the ISO 2631 weighting as the paper prints it (eq. 10), evaluated here.
fn eq10_gain(f_hz: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let (num_re, num_im) = (0.02108 - 80.03 * w * w, 989.0 * w);
    let (den_re, den_im) = (5614.0 - 78.92 * w * w, 2412.0 * w - w * w * w);
    (num_re.hypot(num_im)) / (den_re.hypot(den_im))
}

/// The drive log's further signals: the road class it carries (B, then D from 900 s) gives the
/// run of the same drive as a CSV cycle with those classes (within 0.5%, as the speed alone
/// gives the WLTC's), not the run on the default class C; its body acceleration (a 0.5 Hz sine
/// of 1 m/s² on 1 g, 20 samples a second) is reported with an rms of 1/√2 m/s² about its mean
/// and an ISO 2631 weighted rms of |H(j·2π·0.5)|/√2 (eq. 10), within 0.5% and 1% (the straight
/// lines between samples take 0.2% of the sine's amplitude).
#[test]
fn a_logs_road_class_and_body_acceleration_are_read() {
    let d = drive_logs();
    let csv = json_ok(&recd(&[
        "sim",
        "--cycle",
        s(&d.join("drive-classes.csv")),
        "--json",
    ]));
    let logged = json_ok(&recd(&[
        "sim",
        "--cycle",
        s(&d.join("drive.blf")),
        "--dbc",
        s(&d.join("vehicle.dbc")),
        "--speed-signal",
        "ESP_Speed.VehicleSpeed",
        "--road-class-signal",
        "Track_Info.RoadClass",
        "--body-accel-signal",
        "Body_Accel.BodyAccelZ",
        "--json",
    ]));
    let plain = sim_on("drive.blf", "ESP_Speed.VehicleSpeed");
    for key in [
        "rms_piston_speed_mps",
        "rms_weighted_body_accel_mps2",
        "rms_road_holding",
        "mean_load_power_w",
    ] {
        let rel = |a: &serde_json::Value| num(a, key) / num(&csv, key) - 1.0;
        assert!(
            rel(&logged).abs() < 0.005,
            "{key}: {:.4}%",
            rel(&logged) * 100.0
        );
        assert!(
            rel(&plain).abs() > 0.05,
            "{key}: class C gives {:.4}%",
            rel(&plain) * 100.0
        );
    }
    assert_eq!(plain["measured_body_accel"], serde_json::Value::Null);
    let m = &logged["measured_body_accel"];
    assert_eq!(m["signal"], "Body_Accel.BodyAccelZ", "{m}");
    assert!(m["samples"].as_u64() > Some(35_000), "{m}");
    assert!((num(m, "compared_s") - 1800.0).abs() < 0.1, "{m}");
    let half = std::f64::consts::FRAC_1_SQRT_2;
    assert!(
        (num(m, "rms_body_accel_mps2") / half - 1.0).abs() < 0.005,
        "{m}"
    );
    let weighted = eq10_gain(0.5) * half;
    assert!(
        (num(m, "rms_weighted_body_accel_mps2") / weighted - 1.0).abs() < 0.01,
        "{m} vs {weighted}"
    );
    let ratio =
        num(&logged, "rms_weighted_body_accel_mps2") / num(m, "rms_weighted_body_accel_mps2");
    assert!(
        (num(m, "simulated_to_measured") / ratio - 1.0).abs() < 1e-12,
        "{m}"
    );
}

/// `candump` lines as (µs after the first frame, identifier, data).
fn candump_frames(path: &Path) -> Vec<(i64, String, String)> {
    let text = std::fs::read_to_string(path).expect("candump");
    let mut out = Vec::new();
    let mut first = None;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let mut f = line.split_whitespace();
        let t = f.next().expect("time").trim_matches(['(', ')']);
        let (secs, frac) = t.split_once('.').expect("fraction");
        let us =
            secs.parse::<i64>().expect("s") * 1_000_000 + frac[..6].parse::<i64>().expect("us");
        let t0 = *first.get_or_insert(us);
        let (id, data) = f.nth(1).expect("frame").split_once('#').expect("#");
        out.push((us - t0, id.to_string(), data.to_string()));
    }
    out
}

/// A 2 s run logged as `run.log` (candump) and `run.mcap` in `d`.
fn logged_run(d: &Path) -> (PathBuf, PathBuf) {
    let (run_log, mcap) = (d.join("run.log"), d.join("run.mcap"));
    json_ok(&recd(&[
        "sim",
        "--duration",
        "2",
        "--candump",
        s(&run_log),
        "--log",
        s(&mcap),
        "--json",
    ]));
    (run_log, mcap)
}

/// Frames equal one for one, times within 1 µs (python-can holds times as float seconds: at
/// 1.8e9 s a float resolves 0.24 µs, and its BLF writer truncates to whole nanoseconds).
fn assert_same_frames(got: &[(i64, String, String)], want: &[(i64, String, String)], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: frame count");
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a.0 - b.0).abs() <= 1 && a.1 == b.1 && a.2 == b.2,
            "{what}: frame {i}: {a:?}, expected {b:?}"
        );
    }
}

/// A run's candump through python-can's converter to BLF and ASC, and back through `recd
/// convert`, is the run's frames again (times to the microsecond); `recd convert`'s ASC and
/// candump read in python-can's readers give the same frames; the run's MCAP log converts to
/// the same frames as its candump.
#[test]
fn conversions_read_back_as_the_runs_frames() {
    let d = temp_dir("vehicle", "convert");
    let (run_log, mcap) = logged_run(&d);
    let original = candump_frames(&run_log);
    assert!(original.len() > 6000, "{} frames", original.len());
    for ext in ["blf", "asc"] {
        let theirs = d.join(format!("run.{ext}"));
        run_python(&["-m", "can.logconvert", s(&run_log), s(&theirs)]);
        let back = d.join(format!("back-{ext}.log"));
        let report = json_ok(&recd(&["convert", s(&theirs), s(&back), "--json"]));
        assert_eq!(report["input_format"], ext);
        assert_eq!(report["frames"], original.len());
        assert_same_frames(&candump_frames(&back), &original, ext);
    }
    let from_mcap = d.join("back-mcap.log");
    json_ok(&recd(&["convert", s(&mcap), s(&from_mcap), "--json"]));
    assert_same_frames(&candump_frames(&from_mcap), &original, "mcap");
    // recd's own ASC and candump in python-can's readers.
    let ours_asc = d.join("ours.asc");
    json_ok(&recd(&["convert", s(&run_log), s(&ours_asc), "--json"]));
    for file in [&ours_asc, &from_mcap] {
        assert_same_frames(
            &python_can_frames(file),
            &original,
            &file.display().to_string(),
        );
    }
}

/// A vehicle log converted to MCAP plays in Foxglove's reader (`@mcap/core`, decoded by
/// `@foxglove/rosmsg-serialization` with the advertised `recd/BusFrame` schema): its frames are
/// python-can's reading of the BLF it came from (identifiers, the 29-bit flag, data, times within
/// 1 µs), and the MCAP converts back to python-can's candump of the same drive.
#[test]
fn a_vehicle_log_as_mcap_plays_in_foxglove() {
    let d = temp_dir("vehicle", "mcap");
    let blf = drive_logs().join("drive.blf");
    let mcap = d.join("drive.mcap");
    let report = json_ok(&recd(&["convert", s(&blf), s(&mcap), "--json"]));
    assert_eq!(report["output_format"], "mcap");
    let want = python_can_frames(&blf);
    assert!(
        want.iter().any(|f| f.1.len() == 8) && want.len() > 1000,
        "the drive has 29-bit frames"
    );
    let decoded = hil_tests::log_read::foxglove_decoded(&mcap);
    let mut t0 = None;
    let got: Vec<(i64, String, String)> = decoded
        .iter()
        .map(|m| {
            assert_eq!(m["topic"], "/can/bus", "{m}");
            let f = &m["message"];
            let id = f["id"].as_u64().expect("id");
            let ext = f["extended"].as_bool().expect("extended");
            assert_eq!(f["fd"], false, "{m}");
            let data: String = f["data"]
                .as_array()
                .expect("data")
                .iter()
                .map(|b| format!("{:02X}", b.as_u64().expect("byte")))
                .collect();
            let ns: i64 = m["log_time_ns"]
                .as_str()
                .expect("time")
                .parse()
                .expect("ns");
            let t0 = *t0.get_or_insert(ns);
            let id = if ext {
                format!("{id:08X}")
            } else {
                format!("{id:03X}")
            };
            ((ns - t0 + 500) / 1000, id, data)
        })
        .collect();
    assert_same_frames(&got, &want, "Foxglove's reading of the MCAP");
    let back = d.join("back.log");
    json_ok(&recd(&["convert", s(&mcap), s(&back), "--json"]));
    assert_same_frames(
        &candump_frames(&back),
        &candump_frames(&drive_logs().join("drive.log")),
        "MCAP to candump",
    );
}

/// The MF4 asammdf reads: `hil-tests/readers/mf4_check.py`'s findings for `mf4` against the
/// candump `reference` of the same frames, decoded with `dbc`.
fn asammdf_reads(mf4: &Path, reference: &Path, dbc: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hil-tests/readers/mf4_check.py");
    let out = run_python(&[s(&script), s(mf4), s(reference), s(dbc)]);
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

/// A run's MCAP log and a vehicle log converted to MF4, and the MF4 `recd sim --mf4` writes,
/// open in asammdf: the bus-logging
/// group's frames are the candump's (identifiers, payloads, times to the µs), the plant channels
/// carry their units, and asammdf's `extract_bus_logging` with the DBC (read by canmatrix)
/// decodes every signal to what cantools decodes from the candump.
#[test]
fn mf4_files_open_in_asammdf_as_the_runs_frames() {
    let d = temp_dir("vehicle", "mf4");
    let (run_log, mcap) = logged_run(&d);
    let mf4 = d.join("run.mf4");
    let report = json_ok(&recd(&["convert", s(&mcap), s(&mf4), "--json"]));
    assert_eq!(report["output_format"], "mf4");
    let project_dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware/rec_damper.dbc");
    let seen = asammdf_reads(&mf4, &run_log, &project_dbc);
    println!("run.mf4 in asammdf: {seen}");
    assert_eq!(seen["version"], "4.10");
    assert_eq!(seen["frames"], report["frames"]);
    assert_eq!(seen["first_difference"], serde_json::Value::Null);
    for (channel, unit) in [
        ("piston_velocity_mps", "m/s"),
        ("damper_force_n", "N"),
        ("load_a_ohm", "Ohm"),
        ("current_c_a", "A"),
        ("Timestamp", "s"),
    ] {
        assert_eq!(seen["units"][channel], unit, "{channel}");
    }
    assert!(seen["signals_compared"].as_u64() >= Some(20), "{seen}");
    assert_eq!(seen["count_mismatch"], serde_json::Value::Null);
    assert_eq!(seen["max_difference"], 0.0);
    // `recd sim --mf4` writes the same during the run.
    let (live, live_log) = (d.join("live.mf4"), d.join("live.log"));
    json_ok(&recd(&[
        "sim",
        "--duration",
        "2",
        "--mf4",
        s(&live),
        "--candump",
        s(&live_log),
        "--json",
    ]));
    let seen = asammdf_reads(&live, &live_log, &project_dbc);
    println!("--mf4 in asammdf: {seen}");
    assert_eq!(seen["first_difference"], serde_json::Value::Null);
    assert_eq!(seen["units"]["terminal_voltage_b_v"], "V");
    assert!(seen["signals_compared"].as_u64() >= Some(20), "{seen}");
    assert_eq!(seen["max_difference"], 0.0);
    // A vehicle log (BLF, 29-bit identifiers, multiplexed signals) as MF4.
    let logs = drive_logs();
    let drive = d.join("drive.mf4");
    json_ok(&recd(&[
        "convert",
        s(&logs.join("drive.blf")),
        s(&drive),
        "--json",
    ]));
    let seen = asammdf_reads(&drive, &logs.join("drive.log"), &logs.join("vehicle.dbc"));
    println!("drive.mf4 in asammdf: {seen}");
    assert_eq!(seen["first_difference"], serde_json::Value::Null);
    assert!(seen["signals_compared"].as_u64() >= Some(6), "{seen}");
    assert_eq!(seen["max_difference"], 0.0);
}

/// MF4 logs as asammdf writes them (the BLF drive log converted to MF4 by recd, then saved by
/// asammdf stored, deflated, and transposed and deflated) are the cycle, as the BLF is, and
/// convert back to the drive log's frames.
#[test]
fn mf4_logs_asammdf_saved_are_the_cycle() {
    let logs = drive_logs();
    let d = temp_dir("vehicle", "mf4-in");
    let ours = d.join("drive.mf4");
    json_ok(&recd(&[
        "convert",
        s(&logs.join("drive.blf")),
        s(&ours),
        "--json",
    ]));
    let save = "import sys\nfrom asammdf import MDF\nm = MDF(sys.argv[1])\n\
                for c in (0, 1, 2):\n    m.save(f'{sys.argv[2]}/saved-{c}.mf4', compression=c, overwrite=True)";
    run_python(&["-c", save, s(&ours), s(&d)]);
    let blf = sim_on("drive.blf", "ESP_Speed.VehicleSpeed");
    let want = candump_frames(&logs.join("drive.log"));
    for c in 0..3 {
        let saved = d.join(format!("saved-{c}.mf4"));
        let run = json_ok(&recd(&[
            "sim",
            "--cycle",
            s(&saved),
            "--dbc",
            s(&logs.join("vehicle.dbc")),
            "--speed-signal",
            "ESP_Speed.VehicleSpeed",
            "--json",
        ]));
        for key in ["distance_m", "rms_piston_speed_mps", "harvested_energy_j"] {
            let rel = num(&run, key) / num(&blf, key) - 1.0;
            assert!(rel.abs() < 1e-9, "saved-{c}.mf4: {key} off by {rel:e}");
        }
        let back = d.join(format!("back-{c}.log"));
        json_ok(&recd(&["convert", s(&saved), s(&back), "--json"]));
        assert_same_frames(&candump_frames(&back), &want, &format!("saved-{c}.mf4"));
    }
    // An MF4 without bus logging (asammdf's own signal file).
    let plain = d.join("signals.mf4");
    let write =
        "import sys, numpy as np\nfrom asammdf import MDF, Signal\nm = MDF(version='4.10')\n\
                 m.append([Signal(np.arange(5.0), np.arange(5.0), name='speed', unit='km/h')])\n\
                 m.save(sys.argv[1], overwrite=True)";
    run_python(&["-c", write, s(&plain)]);
    assert_bad_input(
        &recd(&[
            "sim",
            "--cycle",
            s(&plain),
            "--dbc",
            s(&logs.join("vehicle.dbc")),
            "--speed-signal",
            "ESP_Speed.VehicleSpeed",
        ]),
        &["signals.mf4", "no CAN bus logging"],
    );
}

#[test]
fn bad_vehicle_logs_exit_2_naming_the_problem() {
    let d = drive_logs();
    let scratch = temp_dir("vehicle", "bad");
    let dbc = d.join("vehicle.dbc");
    let sim = |log: &Path, dbc: &Path, signal: &str, extra: &[&str]| {
        let mut args = vec![
            "sim",
            "--cycle",
            s(log),
            "--dbc",
            s(dbc),
            "--speed-signal",
            signal,
        ];
        args.extend_from_slice(extra);
        recd(&args)
    };
    let drive = d.join("drive.log");
    assert_bad_input(
        &sim(&drive, &dbc, "ESP_Speed.Speed", &[]),
        &["vehicle.dbc", "no signal `Speed`", "VehicleSpeed"],
    );
    assert_bad_input(
        &sim(&drive, &dbc, "ESP.VehicleSpeed", &[]),
        &["no message `ESP`"],
    );
    assert_bad_input(
        &sim(&drive, &dbc, "Engine_Data.EngineSpeed", &[]),
        &["unit `rpm`, not a speed"],
    );
    let speed = "ESP_Speed.VehicleSpeed";
    assert_bad_input(
        &sim(&drive, &dbc, speed, &["--body-accel-signal", speed]),
        &["unit `km/h`, not an acceleration"],
    );
    assert_bad_input(
        &sim(
            &drive,
            &dbc,
            speed,
            &["--road-class-signal", "Body_Accel.BodyAccelZ"],
        ),
        &["`Body_Accel.BodyAccelZ` is 9.81 at", "0 = A to 7 = H"],
    );
    assert_bad_input(
        &recd(&["sim", "--road-class-signal", "Track_Info.RoadClass"]),
        &["--dbc"],
    );
    let broken = scratch.join("broken.dbc");
    let text = std::fs::read_to_string(&dbc).expect("dbc");
    std::fs::write(&broken, text.replacen("BO_ 416", "BO_ x416", 1)).expect("write");
    assert_bad_input(
        &sim(&drive, &broken, "ESP_Speed.VehicleSpeed", &[]),
        &["broken.dbc", "does not parse as a DBC at line"],
    );
    assert_bad_input(
        &sim(&d.join("gap.log"), &dbc, "ESP_Speed.VehicleSpeed", &[]),
        &[
            "gap.log",
            "for 3.050 s from 99.950 s of the cycle",
            "--max-gap",
        ],
    );
    // The same gap within a larger limit is a straight line across it.
    json_ok(&sim(
        &d.join("gap.log"),
        &dbc,
        "ESP_Speed.VehicleSpeed",
        &["--max-gap", "4", "--duration", "1", "--json"],
    ));
    let blf = std::fs::read(d.join("drive.blf")).expect("blf");
    let cut = scratch.join("cut.blf");
    std::fs::write(&cut, &blf[..blf.len() / 2]).expect("write");
    assert_bad_input(
        &sim(&cut, &dbc, "ESP_Speed.VehicleSpeed", &[]),
        &["cut.blf, byte", "the file ends inside"],
    );
    let mf4 = scratch.join("drive.mf4");
    std::fs::write(&mf4, b"MDF     4.10    amdf5.0 ").expect("write");
    assert_bad_input(
        &sim(&mf4, &dbc, "ESP_Speed.VehicleSpeed", &[]),
        &["drive.mf4, byte 0", "past the end of the file"],
    );
    // A header block that claims more bytes than the file has.
    let mut cut_mf4 = b"MDF     4.10    recd    ".to_vec();
    cut_mf4.resize(64, 0);
    cut_mf4.extend_from_slice(b"##HD\0\0\0\0");
    cut_mf4.extend_from_slice(&1000u64.to_le_bytes());
    cut_mf4.extend_from_slice(&6u64.to_le_bytes());
    let cut_path = scratch.join("cut.mf4");
    std::fs::write(&cut_path, &cut_mf4).expect("write");
    assert_bad_input(
        &sim(&cut_path, &dbc, "ESP_Speed.VehicleSpeed", &[]),
        &["cut.mf4, byte 64", "a block of 1000 bytes"],
    );
    let garbage = scratch.join("noise.log");
    std::fs::write(&garbage, "(1.000000) can0 123#00\nnot a frame\n").expect("write");
    assert_bad_input(
        &sim(&garbage, &dbc, "ESP_Speed.VehicleSpeed", &[]),
        &["noise.log, line 2"],
    );
    let other = scratch.join("other.log");
    std::fs::write(&other, "(1.000000) can0 123#00\n(1.100000) can0 123#00\n").expect("write");
    assert_bad_input(
        &sim(&other, &dbc, "ESP_Speed.VehicleSpeed", &[]),
        &["other.log", "0 samples", "0x1A0", "among 2 frames"],
    );
    assert_bad_input(
        &recd(&["sim", "--cycle", s(&drive)]),
        &["is a vehicle log", "--dbc"],
    );
    assert_bad_input(
        &recd(&["convert", s(&drive), s(&scratch.join("out.blf"))]),
        &["out.blf", "ASC (`.asc`), MF4 (`.mf4`) or MCAP (`.mcap`)"],
    );
    assert!(!scratch.join("out.blf").exists());
    let run_mcap = scratch.join("run.mcap");
    json_ok(&recd(&[
        "sim",
        "--duration",
        "0.1",
        "--log",
        s(&run_mcap),
        "--json",
    ]));
    assert_bad_input(
        &recd(&["convert", s(&run_mcap), s(&scratch.join("copy.mcap"))]),
        &["invalid value for OUT", "run.mcap` is an MCAP log already"],
    );
    // A failed conversion leaves no output and no scratch file.
    for out in ["noise.mf4", "noise.mcap"] {
        assert_bad_input(
            &recd(&["convert", s(&garbage), s(&scratch.join(out))]),
            &["noise.log, line 2"],
        );
    }
    let left: Vec<_> = std::fs::read_dir(&scratch)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".mf4") || n.starts_with(".recd") || n.starts_with("noise.m"))
        .collect();
    assert!(
        left.iter().all(|n| n == "drive.mf4" || n == "cut.mf4"),
        "{left:?}"
    );
}
