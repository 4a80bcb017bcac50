//! Every `recd` example of README.md and of the manual in `docs/` (`hil_tests::DOCUMENTS`) that
//! needs no CAN bus runs, as the document gives it, and exits as documented (the vcan ones run in
//! the guest: `tests/vcan.rs`). So the documents cannot drift from what works: a new example line
//! fails this test until it is added here.

use hil_tests::{run_readme_examples, Example, Plan};

const fn plan(command: &'static str, status: i32) -> Plan {
    Plan {
        command,
        extra: "",
        status,
    }
}

const PLANS: &[Plan] = &[
    plan("recd sim --controller harvest --json", 0),
    plan("recd sim --controller blend:0.5 --cycle nedc", 0),
    plan("recd sim --inject crc@10 --inject host-silent@20", 0),
    plan("recd sim --damper hydraulic --cycle nedc --json", 0),
    plan("recd sim --cycle wltc --json", 0),
    plan("recd sim --cycle ftp75 --json", 0),
    plan("recd sim --cycle nedc --log run.mcap --candump run.log", 0),
    plan("recd replay run.mcap --verify", 0),
    // Another firmware configuration (new.toml below): the re-run differs, exit 1.
    plan("recd replay run.mcap --verify --params new.toml", 1),
    plan(
        "recd sim --damper passive:2000 --road B --speed 100 --duration 600",
        0,
    ),
    plan("recd sim --cycle trace.csv", 0),
    plan(
        "recd calibrate models/data/rec-damper-fe-10hz.csv --out rec.toml",
        0,
    ),
    plan("recd sim --params rec.toml", 0),
    plan("recd params", 0),
    plan("recd sim --cycle nedc --json", 0),
    plan("recd sim --duration 20 --log c35.mcap", 0),
    plan(
        "recd replay c35.mcap --m4 firmware/cortex-m4/target/thumbv7em-none-eabihf/release/replay",
        0,
    ),
    plan("recd fmu --out rec-damper.fmu", 0),
    plan("recd fmu --fmi 2 --out rec-damper-fmi2.fmu", 0),
    plan("recd fe --out fe-results", 0),
    plan(
        "recd calibrate fe-results/rec-damper-fe-10hz.csv --out fe-rec.toml",
        0,
    ),
    plan(
        "recd sim --params fe-results/rec-params.toml --road C --speed 100 --duration 60 --json",
        0,
    ),
    plan(
        "recd sim --cycle host/vehicle/data/example-drive.log --dbc host/vehicle/data/example-vehicle.dbc --speed-signal ESP_Speed.VehicleSpeed --json",
        0,
    ),
    plan(
        "recd sim --cycle host/vehicle/data/example-drive.blf --dbc host/vehicle/data/example-vehicle.dbc --speed-signal ESP_Speed.VehicleSpeed --road-class-signal Track_Info.RoadClass --body-accel-signal Body_Accel.BodyAccelZ",
        0,
    ),
    plan(
        "recd convert host/vehicle/data/example-drive.blf example-drive.asc",
        0,
    ),
    plan("recd sim --cycle nedc --mf4 run.mf4", 0),
    plan("recd sim --realtime --duration 10 --live", 0),
    plan("recd test plans/paper.toml --out paper-results", 0),
    plan("recd test plans/faults.toml --out fault-results", 0),
    plan("recd report fault-results --out report.html", 0),
    plan(
        "recd sweep cluster/sweeps/paper-fig11-12.toml --out fig11",
        0,
    ),
    plan(
        "recd sweep cluster/sweeps/smoke-40.toml --out smoke --shard 0/2",
        0,
    ),
    plan(
        "recd sweep cluster/sweeps/smoke-40.toml --out smoke --shard 1/2",
        0,
    ),
    plan(
        "recd sweep merge smoke --sweep cluster/sweeps/smoke-40.toml",
        0,
    ),
    plan("recd report fig11 --out fig11.html", 0),
];

fn needs_no_bus(e: &Example) -> bool {
    !e.command.contains("vcan")
}

#[test]
fn readme_examples_run_as_documented() {
    let dir = std::env::temp_dir().join(format!("recd-readme-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("models/data")).expect("dir");
    // What the examples refer to: the shipped FE table, a user's speed trace, a configuration.
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../models/data/rec-damper-fe-10hz.csv"
        ),
        dir.join("models/data/rec-damper-fe-10hz.csv"),
    )
    .expect("FE table");
    std::fs::write(
        dir.join("trace.csv"),
        "time_s,speed_kmh,road_class\n0,0,B\n10,50,B\n20,50,C\n30,0,C\n",
    )
    .expect("trace");
    // The shipped plans and sweep files, where the documents' lines find them.
    std::fs::create_dir_all(dir.join("plans")).expect("dir");
    for name in ["paper.toml", "faults.toml"] {
        std::fs::copy(
            format!("{}/../plans/{name}", env!("CARGO_MANIFEST_DIR")),
            dir.join("plans").join(name),
        )
        .expect("plan");
    }
    std::fs::create_dir_all(dir.join("cluster/sweeps")).expect("dir");
    for name in ["paper-fig11-12.toml", "smoke-40.toml"] {
        std::fs::copy(
            format!("{}/../cluster/sweeps/{name}", env!("CARGO_MANIFEST_DIR")),
            dir.join("cluster/sweeps").join(name),
        )
        .expect("sweep file");
    }
    // The shipped example drive log and its DBC (docs/vehicle-logs.md).
    std::fs::create_dir_all(dir.join("host/vehicle/data")).expect("dir");
    for name in [
        "example-drive.log",
        "example-drive.blf",
        "example-vehicle.dbc",
    ] {
        std::fs::copy(
            format!("{}/../host/vehicle/data/{name}", env!("CARGO_MANIFEST_DIR")),
            dir.join("host/vehicle/data").join(name),
        )
        .expect("example log");
    }
    std::fs::write(dir.join("new.toml"), "[firmware]\nvoltage_limit_v = 20.0\n").expect("toml");
    // The Cortex-M4 harness where docs/cortex-m4.md's `cargo build` puts it.
    let m4 = dir.join("firmware/cortex-m4/target/thumbv7em-none-eabihf/release");
    std::fs::create_dir_all(&m4).expect("dir");
    std::fs::copy(hil_tests::cortex_m4_elf("replay"), m4.join("replay")).expect("M4 ELF");
    let outputs = run_readme_examples(PLANS, needs_no_bus, &dir);
    // The JSON ones print the summary of docs/contract.md §5.3; the calibration wrote its
    // parameters.
    for (command, out) in &outputs {
        if command.contains("--json") {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout)
                .unwrap_or_else(|e| panic!("`{command}`: not JSON: {e}"));
            assert!(v["rms_piston_speed_mps"].as_f64().is_some(), "{command}");
        }
    }
    paper_figures_11_and_12(&dir.join("fig11/results.csv"));
    // The report drew Figs. 11-12 from that table: its three setups on both roads.
    let fig12 =
        std::fs::read_to_string(dir.join("fig11-data/fig12-piston-speed.csv")).expect("fig12");
    for series in [
        "hydraulic, ISO B",
        "rec-comfort, ISO C",
        "rec-harvest, ISO C",
    ] {
        assert!(fig12.contains(series), "no `{series}` in Fig. 12");
    }
    // The FMUs are archives with their model description and library (FMPy validates and
    // drives them: host/tests/fmu.rs).
    for (fmu, binary) in [
        ("rec-damper.fmu", "binaries/x86_64-linux/recd_damper.so"),
        ("rec-damper-fmi2.fmu", "binaries/linux64/recd_damper.so"),
    ] {
        let bytes = std::fs::read(dir.join(fmu)).expect("the FMU");
        assert!(bytes.starts_with(b"PK\x03\x04"), "{fmu} is a ZIP archive");
        let names = String::from_utf8_lossy(&bytes);
        assert!(
            names.contains("modelDescription.xml") && names.contains(binary),
            "{fmu}"
        );
    }
    for out in ["paper-results", "fault-results"] {
        assert!(dir.join(out).join("junit.xml").is_file(), "{out}/junit.xml");
    }
    let page = std::fs::read_to_string(dir.join("report.html")).expect("report.html");
    assert!(page.contains("Plan faults") && page.matches("<svg").count() > 50);
    // The merged halves are the whole sweep: 40 rows.
    let merged = std::fs::read_to_string(dir.join("smoke/results.csv")).expect("merged table");
    assert_eq!(merged.lines().count(), 41, "{merged}");
    assert!(std::fs::read_to_string(dir.join("rec.toml"))
        .expect("rec.toml")
        .contains("[rec]"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped Fig. 11/12 sweep gives the paper's numbers (§3.2, Fig. 12): rms piston speed of
/// the REC damper under comfort within 10% of 0.135 m/s (B, 100 km/h) and 0.17 m/s (C,
/// 35 km/h), and within 15% of 0.31 m/s (C, 100 km/h: the quarter car with the paper's own
/// hydraulic reference damper is 8% under it there, 0.284 m/s), the mean of its road seeds; harvest on C at 35 km/h between 10
/// and 25 W; road holding below 1 on B and C up to 100 km/h for every damper; and harvest
/// harvesting more than comfort at every speed from 10 km/h.
fn paper_figures_11_and_12(table: &std::path::Path) {
    let text = std::fs::read_to_string(table).expect("fig11/results.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let (road, speed, setup) = (col("road"), col("speed"), col("setup"));
    let mean = |r: &str, v: &str, s: &str, key: &str| {
        let k = col(key);
        let xs: Vec<f64> = rows
            .iter()
            .filter(|x| x[road] == r && x[speed] == v && x[setup] == s)
            .map(|x| x[k].parse::<f64>().expect(key))
            .collect();
        assert!(!xs.is_empty(), "no rows for {r} {v} {s}");
        xs.iter().sum::<f64>() / xs.len() as f64
    };
    for (r, v, paper, tol) in [
        ("B", "100", 0.135, 0.10),
        ("C", "100", 0.31, 0.15),
        ("C", "35", 0.17, 0.10),
    ] {
        let got = mean(r, v, "rec-comfort", "rms_piston_speed_mps");
        eprintln!("  Fig. 12: {r} at {v} km/h: rms piston speed {got:.4} m/s, paper {paper}");
        assert!((got / paper - 1.0).abs() < tol, "{r} {v}: {got} vs {paper}");
    }
    let harvest = mean("C", "35", "rec-harvest", "mean_load_power_w");
    assert!(
        (10.0..=25.0).contains(&harvest),
        "harvest on C at 35 km/h: {harvest} W"
    );
    for x in &rows {
        let v: f64 = x[speed].parse().expect("speed");
        let rh: f64 = x[col("rms_road_holding")].parse().expect("road holding");
        if v <= 100.0 {
            assert!(
                rh < 1.0,
                "road holding {rh} on {} at {v} km/h ({})",
                x[road],
                x[setup]
            );
        }
        if v >= 10.0 && x[setup] == "rec-harvest" {
            let s = x[speed];
            let r = x[road];
            assert!(
                mean(r, s, "rec-harvest", "mean_load_power_w")
                    > mean(r, s, "rec-comfort", "mean_load_power_w"),
                "{r} at {s} km/h: harvest harvests no more than comfort"
            );
        }
    }
}
