//! Every `recd` example of README.md that needs no CAN bus runs, as the README gives it, and
//! exits as documented (the vcan ones run in the guest: `tests/vcan.rs`). So the README cannot
//! drift from what works: a new example line fails this test until it is added here.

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
    std::fs::write(dir.join("new.toml"), "[firmware]\nvoltage_limit_v = 20.0\n").expect("toml");
    // The Cortex-M4 harness where the README's `cargo build` puts it.
    let m4 = dir.join("firmware/cortex-m4/target/thumbv7em-none-eabihf/release");
    std::fs::create_dir_all(&m4).expect("dir");
    std::fs::copy(hil_tests::cortex_m4_elf("replay"), m4.join("replay")).expect("M4 ELF");
    let outputs = run_readme_examples(PLANS, needs_no_bus, &dir);
    // The JSON ones print the SPEC summary; the calibration wrote its parameters.
    for (command, out) in &outputs {
        if command.contains("--json") {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout)
                .unwrap_or_else(|e| panic!("`{command}`: not JSON: {e}"));
            assert!(v["rms_piston_speed_mps"].as_f64().is_some(), "{command}");
        }
    }
    assert!(std::fs::read_to_string(dir.join("rec.toml"))
        .expect("rec.toml")
        .contains("[rec]"));
    let _ = std::fs::remove_dir_all(&dir);
}
