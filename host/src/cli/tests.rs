//! The command line's unit tests: each command's flags left out give its spec's defaults, and
//! each flag lands in its own field of the spec.
use super::*;

/// The command line's defaults are the spec's: one definition, whichever front end.
#[test]
fn flags_left_out_give_the_spec_s_defaults() {
    let Command::Sim(args) = Cli::try_parse_from(["recd", "sim"])
        .expect("parses")
        .command
    else {
        panic!("not sim")
    };
    assert_eq!(args.spec(), SimSpec::default());
    let Command::Calibrate(args) = Cli::try_parse_from(["recd", "calibrate", "fe.csv"])
        .expect("parses")
        .command
    else {
        panic!("not calibrate")
    };
    assert_eq!(args.spec(), recd_engine::spec::CalibrateSpec::new("fe.csv"));
    let parse = |argv: &[&str]| Cli::try_parse_from(argv).expect("parses").command;
    let Command::RigSim(args) = parse(&["recd", "rig-sim", "--bus", "vcan0"]) else {
        panic!("not rig-sim")
    };
    assert_eq!(args.spec(), RigSimSpec::new("vcan0"));
    let Command::Firmware(args) = parse(&["recd", "firmware", "--bus", "vcan0"]) else {
        panic!("not firmware")
    };
    assert_eq!(args.spec(), FirmwareSpec::new("vcan0"));
    // `--bus` and `--profile` have no default.
    assert!(Cli::try_parse_from(["recd", "bench"]).is_err());
    let Command::Bench(args) = parse(&[
        "recd",
        "bench",
        "--bus",
        "vcan0",
        "--profile",
        "sine:4.5:15",
    ]) else {
        panic!("not bench")
    };
    let sine = "sine:4.5:15".parse().expect("profile");
    assert_eq!(args.spec(), BenchSpec::new("vcan0", sine));
    let Command::Sweep(args) = parse(&["recd", "sweep", "s.toml", "--out", "o"]) else {
        panic!("not sweep")
    };
    assert!(args.action.is_none());
    assert_eq!(args.spec(), SweepSpec::new("s.toml", "o"));
    let Command::Sweep(args) = parse(&["recd", "sweep", "merge", "o"]) else {
        panic!("not sweep")
    };
    let Some(SweepAction::Merge(merge)) = &args.action else {
        panic!("not merge")
    };
    assert_eq!(merge.spec(), SweepMergeSpec::new("o"));
    let Command::Test(args) = parse(&["recd", "test", "p.toml"]) else {
        panic!("not test")
    };
    assert_eq!(args.spec(), TestSpec::new("p.toml"));
    let Command::Report(args) = parse(&["recd", "report", "--out", "r.html"]) else {
        panic!("not report")
    };
    assert_eq!(args.spec(), ReportSpec::new("r.html"));
}

/// `recd fe`'s flags left out give `FeSpec::new`, and each lands in its field.
#[test]
fn fe_flags_fill_their_fields() {
    let parse = |argv: &[&str]| Cli::try_parse_from(argv).expect("parses").command;
    let Command::Fe(args) = parse(&["recd", "fe", "--out", "o"]) else {
        panic!("not fe")
    };
    assert_eq!(args.spec(), recd_fe::run::FeSpec::new("o".into()));
    let Command::Fe(args) = parse(&[
        "recd",
        "fe",
        "--out",
        "o",
        "--mesh",
        "fine",
        "--geometry",
        "g.toml",
        "--positions",
        "24",
        "--jobs",
        "3",
        "--json",
    ]) else {
        panic!("not fe")
    };
    let spec = args.spec();
    assert_eq!(spec.mesh, recd_fe::damper::MeshLevel::Fine);
    assert_eq!(
        spec.geometry.as_deref(),
        Some(std::path::Path::new("g.toml"))
    );
    assert_eq!((spec.positions, spec.jobs, spec.quiet), (24, Some(3), true));
}

/// `recd replay X` is the replay spec of X with the spec's defaults.
#[test]
fn replay_flags_left_out_give_the_spec_s_defaults() {
    let Command::Replay(args) = Cli::try_parse_from(["recd", "replay", "x.mcap"])
        .expect("parses")
        .command
    else {
        panic!("not replay")
    };
    assert_eq!(
        args.spec(),
        ReplaySpec {
            log: "x.mcap".into(),
            ..ReplaySpec::default()
        }
    );
}

/// Each replay flag lands in its own field: the re-run's `--log` in `out-log`, not in the
/// input `log`.
#[test]
fn replay_flags_fill_their_fields() {
    let Command::Replay(args) = Cli::try_parse_from([
        "recd",
        "replay",
        "in.mcap",
        "--verify",
        "--params",
        "p.toml",
        "--bus",
        "vcan2",
        "--realtime",
        "--wait-ms",
        "3.5",
        "--corner",
        "1",
        "--log",
        "out.mcap",
        "--show",
        "2",
        "--live",
        "127.0.0.1:0",
    ])
    .expect("parses")
    .command
    else {
        panic!("not replay")
    };
    assert_eq!(
        args.spec(),
        ReplaySpec {
            log: "in.mcap".into(),
            verify: true,
            params: Some("p.toml".into()),
            bus: Some("vcan2".into()),
            m4: None,
            realtime: true,
            wait_ms: 3.5,
            corner: Corner::new(1),
            out_log: Some("out.mcap".into()),
            show: 2,
            live: Some("127.0.0.1:0".parse().expect("address")),
        }
    );
    assert_eq!(flag_of("out-log"), "log");
    assert_eq!(flag_of("wait-ms"), "wait-ms");
}

/// Each flag of the campaigns lands in its own field.
#[test]
fn campaign_flags_fill_their_fields() {
    let parse = |argv: &[&str]| Cli::try_parse_from(argv).expect("parses").command;
    let argv = [
        "recd",
        "sweep",
        "s.toml",
        "--out",
        "o",
        "--shard",
        "1/3",
        "--jobs",
        "2",
        "--max-cases",
        "9",
    ];
    let Command::Sweep(args) = parse(&argv) else {
        panic!("not sweep")
    };
    assert_eq!(
        args.spec(),
        SweepSpec {
            shard: Shard::new(1, 3),
            jobs: std::num::NonZeroUsize::new(2),
            max_cases: 9,
            ..SweepSpec::new("s.toml", "o")
        }
    );
    let argv = [
        "recd",
        "sweep",
        "merge",
        "o",
        "--sweep",
        "s.toml",
        "--max-cases",
        "9",
    ];
    let Command::Sweep(args) = parse(&argv) else {
        panic!("not sweep")
    };
    let Some(SweepAction::Merge(merge)) = &args.action else {
        panic!("not merge")
    };
    assert_eq!(
        merge.spec(),
        SweepMergeSpec {
            dir: "o".into(),
            sweep: Some("s.toml".into()),
            max_cases: 9,
        }
    );
    let Command::Test(args) = parse(&["recd", "test", "p.toml", "--out", "o"]) else {
        panic!("not test")
    };
    assert_eq!(
        args.spec(),
        TestSpec {
            plan: "p.toml".into(),
            out: Some("o".into()),
        }
    );
    let Command::Report(args) = parse(&["recd", "report", "a", "b.mcap", "--out", "r.html"]) else {
        panic!("not report")
    };
    assert_eq!(
        args.spec(),
        ReportSpec {
            inputs: vec!["a".into(), "b.mcap".into()],
            out: "r.html".into(),
        }
    );
}

/// Each bench flag lands in its own field.
#[test]
fn bench_flags_fill_their_fields() {
    let Command::Bench(args) = Cli::try_parse_from([
        "recd",
        "bench",
        "--bus",
        "vcan0",
        "--rig-bus",
        "vcan1",
        "--profile",
        "quarter-car:B:80",
        "--params",
        "p.toml",
        "--seed",
        "7",
        "--hil-wait-ms",
        "2.5",
        "--duration",
        "3",
        "--controller",
        "skyhook",
        "--corner",
        "3",
        "--feedback-timeout-ms",
        "20",
        "--no-rt-priority",
        "--lockstep",
        "--rig-lost-ms",
        "900",
        "--log",
        "b.mcap",
        "--live",
        "0.0.0.0:9000",
    ])
    .expect("parses")
    .command
    else {
        panic!("not bench")
    };
    assert_eq!(
        args.spec(),
        BenchSpec {
            bus: "vcan0".into(),
            rig_bus: Some("vcan1".into()),
            profile: "quarter-car:B:80".parse().expect("profile"),
            params: Some("p.toml".into()),
            seed: 7,
            hil_wait_ms: 2.5,
            duration: 3.0,
            controller: Controller::Skyhook,
            corner: Corner::new(3).expect("corner"),
            feedback_timeout_ms: 20.0,
            no_rt_priority: true,
            lockstep: true,
            rig_lost_ms: 900.0,
            log: Some("b.mcap".into()),
            live: Some("0.0.0.0:9000".parse().expect("address")),
        }
    );
}

/// A shared option keeps each command's own help: its group's, or the command's `mut_arg`.
#[test]
fn shared_options_keep_each_command_s_help() {
    let cli = <Cli as clap::CommandFactory>::command();
    let help = |command: &str, id: &str| {
        let sub = cli.find_subcommand(command).expect("command");
        let arg = sub.get_arguments().find(|a| a.get_id() == id).expect("arg");
        arg.get_help().expect("help").to_string()
    };
    for command in ["firmware", "bench", "rig-sim"] {
        assert_eq!(help(command, "corner"), "Damper corner 0–3");
    }
    assert_eq!(
        help("sim", "corner"),
        "Damper corner 0–3 (offsets the CAN identifiers)"
    );
    for command in ["replay", "bench", "report", "sweep"] {
        assert_eq!(help(command, "json"), "Print one JSON object");
    }
    assert_eq!(help("firmware", "json"), "Print the exit summary as JSON");
    assert_eq!(
        help("calibrate", "json"),
        "Print one JSON object instead of the text report"
    );
    assert_eq!(
        help("sim", "params"),
        "Parameter file (TOML; any subset of `recd params`)"
    );
    assert_eq!(
        help("rig-sim", "params"),
        "Parameter file (the `[rec]` section sets the simulated damper)"
    );
    assert_eq!(
        help("sim", "candump"),
        "Log the CAN frames to this file in the `candump -l` format"
    );
    assert!(help("firmware", "log").contains("`recd replay --verify` re-runs it"));
    assert!(help("bench", "log").starts_with("Log the bench frames"));
    // The replay's `--log` is its output, an argument of its own, not the group.
    assert!(help("replay", "out_log").starts_with("Log the re-run"));
}

/// `recd sim`'s vehicle-log flags land in their fields and need each other; `recd convert`'s
/// arguments land in its spec.
#[test]
fn vehicle_log_and_convert_flags_fill_their_fields() {
    let parse = |argv: &[&str]| Cli::try_parse_from(argv).map(|c| c.command);
    let Ok(Command::Sim(args)) = parse(&[
        "recd",
        "sim",
        "--cycle",
        "drive.blf",
        "--dbc",
        "car.dbc",
        "--speed-signal",
        "ESP.Speed",
        "--max-gap",
        "2.5",
        "--road-class-signal",
        "Track.Class",
        "--body-accel-signal",
        "Imu.AccZ",
    ]) else {
        panic!("not sim")
    };
    let spec = args.spec();
    assert_eq!(spec.cycle.as_deref(), Some("drive.blf"));
    assert_eq!(spec.dbc, Some(PathBuf::from("car.dbc")));
    assert_eq!(spec.speed_signal.as_deref(), Some("ESP.Speed"));
    assert_eq!(spec.max_gap, Some(2.5));
    assert_eq!(spec.road_class_signal.as_deref(), Some("Track.Class"));
    assert_eq!(spec.body_accel_signal.as_deref(), Some("Imu.AccZ"));
    for lacking in [
        &["recd", "sim", "--cycle", "d.log", "--dbc", "c.dbc"][..],
        &["recd", "sim", "--cycle", "d.log", "--speed-signal", "M.S"],
        &["recd", "sim", "--dbc", "c.dbc", "--speed-signal", "M.S"],
        &["recd", "sim", "--cycle", "d.log", "--max-gap", "2"],
        &[
            "recd",
            "sim",
            "--cycle",
            "d.log",
            "--body-accel-signal",
            "M.S",
        ],
    ] {
        assert!(parse(lacking).is_err(), "{lacking:?}");
    }
    let Ok(Command::Convert(args)) =
        parse(&["recd", "convert", "a.blf", "b.asc", "--iface", "vcan1"])
    else {
        panic!("not convert")
    };
    assert_eq!(
        args.spec(),
        recd_engine::spec::ConvertSpec {
            input: "a.blf".into(),
            output: "b.asc".into(),
            iface: "vcan1".into(),
        }
    );
}

/// `--live` without a value serves this machine only, on the protocol's usual port, and does not
/// take the next flag for its value; with one it is that address.
#[test]
fn live_without_a_value_is_localhost_8765() {
    let sim = |argv: &[&str]| {
        let Command::Sim(args) = Cli::try_parse_from(argv).expect("parses").command else {
            panic!("not sim")
        };
        args.spec()
    };
    let spec = sim(&["recd", "sim", "--live", "--duration", "5"]);
    assert_eq!(spec.live, Some("127.0.0.1:8765".parse().expect("address")));
    assert_eq!(spec.duration, Some(5.0));
    let spec = sim(&["recd", "sim", "--live", "[::1]:9001"]);
    assert_eq!(spec.live, Some("[::1]:9001".parse().expect("address")));
    assert_eq!(
        sim(&["recd", "sim", "--live"]).duration,
        SimSpec::default().duration
    );
}
