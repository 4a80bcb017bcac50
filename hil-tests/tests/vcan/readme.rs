//! The examples of the README and `docs/` that need a CAN bus, run over vcan as the documents
//! give them (the rest: `tests/readme.rs`), some with a shorter `--duration`.

use hil_tests::{run_readme_examples, Example, Plan};

const PLANS: &[Plan] = &[
    Plan {
        command: "hil-tests/guest-run bash -c 'recd firmware --bus vcan0 --lockstep --once & recd sim --bus vcan0 --firmware external'",
        extra: "--duration 10",
        status: 0,
    },
    Plan {
        command: "recd sim --bus vcan0",
        extra: "--duration 10",
        status: 0,
    },
    Plan {
        command: "recd firmware --bus vcan0 --lockstep",
        extra: "",
        status: 0,
    },
    Plan {
        command: "recd sim --bus vcan0 --firmware external",
        extra: "--duration 10",
        status: 0,
    },
    Plan {
        command: "recd replay run.mcap --bus vcan0",
        extra: "",
        status: 0,
    },
    Plan {
        command: "recd rig-sim --bus vcan0 --rig-bus vcan1",
        extra: "",
        status: 0,
    },
    Plan {
        command: "recd bench --bus vcan0 --rig-bus vcan1 --profile sine:4.5:15 --lockstep",
        extra: "",
        status: 0,
    },
    Plan {
        command:
            "recd bench --bus vcan0 --rig-bus vcan1 --profile quarter-car:C:35 --duration 30.5 --lockstep",
        extra: "--duration 5.5",
        status: 0,
    },
];

fn needs_a_bus(e: &Example) -> bool {
    e.command.contains("vcan")
}

/// The vcan examples in the documents' order in a scratch directory: the guest-run line (from the
/// repository root), then the SocketCAN lines of `docs/usage.md` and `docs/bench.md`. `run.mcap`
/// there is the log of a 3 s run (the documents' own is the whole NEDC, which `tests/readme.rs`
/// makes and verifies offline).
pub fn examples_over_vcan() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("readme-vcan");
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("run.mcap");
    hil_tests::json_of(&hil_tests::recd(&[
        "sim",
        "--duration",
        "3",
        "--log",
        log.to_str().expect("utf8"),
        "--json",
    ]));
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let guest_run = |e: &Example| needs_a_bus(e) && e.command.starts_with("hil-tests/");
    let in_root: Vec<Plan> = PLANS
        .iter()
        .copied()
        .filter(|p| p.command.starts_with("hil-tests/"))
        .collect();
    let in_dir: Vec<Plan> = PLANS
        .iter()
        .copied()
        .filter(|p| !p.command.starts_with("hil-tests/"))
        .collect();
    run_readme_examples(&in_root, guest_run, root);
    let outputs = run_readme_examples(&in_dir, |e| needs_a_bus(e) && !guest_run(e), &dir);
    assert_eq!(outputs.len(), 5, "five foreground examples ran");
    let _ = std::fs::remove_file(&log);
}
