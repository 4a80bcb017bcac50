//! `docs/contract.md` against the code: its tables marked *checked* are read out of the document
//! and compared with the definitions they describe, both ways (every row names something the
//! code has, with the code's values, and everything the code has has its row), so the contract
//! cannot drift from the program:
//! - §3.2 the message set and §3.3 the signal table: the codec's `Kind` and `Kind::signals`
//!   (which `firmware/tests/dbc.rs` holds the DBC file to);
//! - §4.2 the fault flags: `Faults::NAMES`; §4.6 the fail-safe defaults: `recd params`;
//! - §5.1 the commands and options: the clap definition of the command line;
//! - §5.3 the keys of `recd sim --json`: the serialized `SimSummary`; §5.4 the replay and bench
//!   keys: the key lists the test plans check against real runs (`tests/test_plan.rs`).

use firmware::protocol::Kind;
use firmware::Faults;
use std::collections::{BTreeMap, BTreeSet};

const CONTRACT: &str = include_str!("../../docs/contract.md");

/// One table row: its line number in the document and its cells (trimmed, backticks removed).
type Row = (usize, Vec<String>);

/// The rows (header and separator left out) of the first table in `text`'s section whose
/// heading carries the anchor `id`.
fn table_in(text: &str, id: &str) -> Vec<Row> {
    let anchor = format!("<a id=\"{id}\"></a>");
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.starts_with('#') && l.contains(&anchor))
        .unwrap_or_else(|| panic!("docs/contract.md has no section with the anchor `{id}`"));
    let rows: Vec<Row> = lines
        .iter()
        .enumerate()
        .skip(start + 1)
        .take_while(|(_, l)| !l.starts_with('#'))
        .skip_while(|(_, l)| !l.starts_with('|'))
        .take_while(|(_, l)| l.starts_with('|'))
        .skip(2)
        .map(|(i, l)| {
            let inner = l.trim().trim_start_matches('|').trim_end_matches('|');
            let cells = inner
                .split('|')
                .map(|c| c.trim().replace('`', ""))
                .collect();
            (i + 1, cells)
        })
        .collect();
    assert!(!rows.is_empty(), "docs/contract.md §{id}: no table rows");
    rows
}

fn table(id: &str) -> Vec<Row> {
    table_in(CONTRACT, id)
}

/// Fails with every problem found, each naming its line of the document.
fn assert_no_problems(section: &str, problems: &[String]) {
    assert!(
        problems.is_empty(),
        "docs/contract.md {section} disagrees with the code:\n{}",
        problems.join("\n")
    );
}

/// `0.01`, `1e-6` or a fraction `1/255`.
fn number(text: &str) -> Option<f64> {
    match text.split_once('/') {
        Some((a, b)) => Some(a.trim().parse::<f64>().ok()? / b.trim().parse::<f64>().ok()?),
        None => text.parse().ok(),
    }
}

fn yes_no(text: &str) -> Option<bool> {
    match text {
        "yes" => Some(true),
        "no" => Some(false),
        _ => None,
    }
}

/// Compares the rows of §3.2 with the codec's message kinds; returns the problems.
fn message_problems(rows: &[Row]) -> Vec<String> {
    let mut problems = Vec::new();
    let mut seen = BTreeSet::new();
    for (line, c) in rows {
        let at = format!("line {line}");
        let Some(kind) = Kind::ALL.into_iter().find(|k| k.name() == c[1]) else {
            problems.push(format!("{at}: no message `{}` in the codec", c[1]));
            continue;
        };
        if !seen.insert(kind.name()) {
            problems.push(format!("{at}: {} listed twice", c[1]));
        }
        let id = u16::from_str_radix(c[0].trim_start_matches("0x"), 16).ok();
        if id != Some(kind.base_id()) {
            problems.push(format!(
                "{at}: {} has base id {:#05x}",
                c[1],
                kind.base_id()
            ));
        }
        // Every frame is a full classic frame, and its signals fit in it.
        let end_bit = kind
            .signals()
            .iter()
            .map(|s| u32::from(s.start_bit) + u32::from(s.len))
            .max()
            .unwrap_or(0);
        if c[2] != "8" || end_bit > 64 {
            problems.push(format!(
                "{at}: {} has 8 bytes (its signals end at bit {end_bit})",
                c[1]
            ));
        }
        if c[3].parse::<u64>().ok() != Some(kind.period_us() / 1000) {
            problems.push(format!(
                "{at}: {} has a period of {} ms",
                c[1],
                kind.period_us() / 1000
            ));
        }
        let (from, to) = c[4].split_once('→').unwrap_or((&c[4], ""));
        if (from.trim() == "firmware") != kind.firmware_output()
            || to.contains("firmware") != kind.firmware_input()
        {
            problems.push(format!(
                "{at}: {}: the firmware sends it: {}, takes it in: {}",
                c[1],
                kind.firmware_output(),
                kind.firmware_input()
            ));
        }
        if yes_no(&c[5]) != Some(kind.per_corner()) {
            problems.push(format!(
                "{at}: {}: offset by the corner: {}",
                c[1],
                kind.per_corner()
            ));
        }
    }
    for kind in Kind::ALL {
        if !seen.contains(kind.name()) {
            problems.push(format!("message {} has no row", kind.name()));
        }
    }
    problems
}

/// Compares the rows of §3.3 with the codec's signal table; returns the problems.
fn signal_problems(rows: &[Row]) -> Vec<String> {
    let mut problems = Vec::new();
    let mut seen = BTreeSet::new();
    for (line, c) in rows {
        let at = format!("line {line}: {}.{}", c[0], c[1]);
        if c.len() != 9 {
            problems.push(format!("{at}: {} cells, not 9", c.len()));
            continue;
        }
        let spec = Kind::ALL
            .into_iter()
            .find(|k| k.name() == c[0])
            .and_then(|k| k.signals().iter().find(|s| s.name == c[1]));
        let Some(spec) = spec else {
            problems.push(format!("{at}: no such signal in the codec"));
            continue;
        };
        if !seen.insert((c[0].clone(), c[1].clone())) {
            problems.push(format!("{at}: listed twice"));
        }
        let unit = if c[7] == "-" { "" } else { c[7].as_str() };
        let scale_ok =
            number(&c[5]).is_some_and(|f| (f - spec.factor).abs() <= 1e-12 * spec.factor);
        let checks = [
            (
                "start bit",
                c[2].parse().ok() == Some(spec.start_bit),
                spec.start_bit.to_string(),
            ),
            (
                "length",
                c[3].parse().ok() == Some(spec.len),
                spec.len.to_string(),
            ),
            (
                "signed",
                yes_no(&c[4]) == Some(spec.signed),
                spec.signed.to_string(),
            ),
            ("scale", scale_ok, spec.factor.to_string()),
            ("offset", number(&c[6]) == Some(0.0), "0".to_string()),
            ("unit", unit == spec.unit, format!("`{}`", spec.unit)),
        ];
        for (what, ok, code) in checks {
            if !ok {
                problems.push(format!("{at}: {what} is {code} in the codec"));
            }
        }
    }
    for kind in Kind::ALL {
        for s in kind.signals() {
            if !seen.contains(&(kind.name().to_string(), s.name.to_string())) {
                problems.push(format!("signal {}.{} has no row", kind.name(), s.name));
            }
        }
    }
    problems
}

#[test]
fn message_set_is_the_codecs() {
    assert_no_problems("§3.2", &message_problems(&table("s3-2")));
}

#[test]
fn signal_table_is_the_codecs() {
    assert_no_problems("§3.3", &signal_problems(&table("s3-3")));
}

/// The checks above fail on a changed row: a start bit, a scale, a unit, a period, a row left
/// out; the document as it is passes them.
#[test]
fn a_changed_row_is_caught() {
    let signals = table("s3-3");
    assert!(signal_problems(&signals).is_empty());
    let edits: [(usize, &str); 4] = [(2, "1"), (5, "0.1"), (7, "V"), (4, "yes")];
    for (cell, value) in edits {
        let mut changed = signals.clone();
        changed[0].1[cell] = value.to_string();
        let problems = signal_problems(&changed);
        assert_eq!(problems.len(), 1, "cell {cell} = {value}: {problems:?}");
    }
    let mut shorter = signals.clone();
    shorter.remove(3);
    assert_eq!(signal_problems(&shorter).len(), 1);
    let mut messages = table("s3-2");
    messages[0].1[3] = "2".to_string();
    assert_eq!(message_problems(&messages).len(), 1);
}

#[test]
fn fault_flags_are_the_firmwares() {
    let mut problems = Vec::new();
    let mut seen = BTreeSet::new();
    for (line, c) in table("s4-2") {
        match Faults::NAMES.iter().find(|(_, n)| *n == c[1]) {
            None => problems.push(format!("line {line}: no fault flag `{}`", c[1])),
            Some((f, n)) => {
                seen.insert(*n);
                let bit = f.bits().trailing_zeros();
                if c[0].parse().ok() != Some(bit) {
                    problems.push(format!("line {line}: `{n}` is bit {bit}"));
                }
            }
        }
    }
    for (_, n) in Faults::NAMES {
        if !seen.contains(n) {
            problems.push(format!("fault flag `{n}` has no row"));
        }
    }
    assert_no_problems("§4.2", &problems);
}

#[test]
fn fail_safe_defaults_are_recd_params() {
    let document: toml::Table = recd_engine::params::RunParams::default_document()
        .parse()
        .expect("recd params is TOML");
    let mut problems = Vec::new();
    let mut seen = BTreeSet::new();
    for (line, c) in table("s4-6") {
        let value = c[0]
            .split_once('.')
            .and_then(|(section, key)| document.get(section)?.get(key));
        let value = value.and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
        match value {
            None => problems.push(format!("line {line}: `recd params` has no `{}`", c[0])),
            Some(v) if number(&c[1]) != Some(v) => {
                problems.push(format!("line {line}: `{}` defaults to {v}", c[0]))
            }
            Some(_) => {}
        }
        seen.insert(c[0].clone());
    }
    for section in ["firmware", "stage"] {
        for key in document[section].as_table().expect("a section").keys() {
            if !seen.contains(&format!("{section}.{key}")) {
                problems.push(format!("`{section}.{key}` has no row"));
            }
        }
    }
    assert_no_problems("§4.6", &problems);
}

/// Every subcommand path (`["sweep", "merge"]`) of `cmd` with its long options and whether it
/// takes positional arguments.
fn commands_of(
    cmd: &clap::Command,
    path: &mut Vec<String>,
    out: &mut BTreeMap<String, (BTreeSet<String>, bool)>,
) {
    for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
        path.push(sub.get_name().to_string());
        let longs = sub
            .get_arguments()
            .filter_map(|a| a.get_long())
            .filter(|l| !["help", "version"].contains(l))
            .map(|l| format!("--{l}"))
            .collect();
        let positional = sub.get_positionals().next().is_some();
        out.insert(format!("recd {}", path.join(" ")), (longs, positional));
        commands_of(sub, path, out);
        path.pop();
    }
}

#[test]
fn command_line_is_the_clis() {
    use clap::CommandFactory;
    let mut cli = BTreeMap::new();
    commands_of(&host::cli::Cli::command(), &mut Vec::new(), &mut cli);
    let mut problems = Vec::new();
    let mut seen = BTreeSet::new();
    for (line, c) in table("s5-1") {
        let Some((longs, positional)) = cli.get(&c[0]) else {
            problems.push(format!("line {line}: `{}` is no command", c[0]));
            continue;
        };
        seen.insert(c[0].clone());
        let doc: BTreeSet<String> = c[2]
            .split(',')
            .map(str::trim)
            .filter(|o| o.starts_with("--"))
            .map(str::to_string)
            .collect();
        for o in doc.difference(longs) {
            problems.push(format!("line {line}: `{}` has no option `{o}`", c[0]));
        }
        for o in longs.difference(&doc) {
            problems.push(format!("line {line}: `{}`'s option `{o}` is missing", c[0]));
        }
        if (c[1] != "–") != *positional {
            problems.push(format!(
                "line {line}: `{}` takes positional arguments: {positional}",
                c[0]
            ));
        }
    }
    for name in cli.keys().filter(|n| !seen.contains(*n)) {
        problems.push(format!("`{name}` has no row"));
    }
    assert_no_problems("§5.1", &problems);
}

/// The key paths of a JSON value: `a`, `a.b` for an object's keys, `a[].b` for the keys of a
/// list's objects.
fn key_paths(value: &serde_json::Value, prefix: &str, out: &mut BTreeSet<String>) {
    match value {
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                out.insert(path.clone());
                key_paths(v, &path, out);
            }
        }
        serde_json::Value::Array(items) => {
            for item in items.iter().filter(|i| i.is_object()) {
                key_paths(item, &format!("{prefix}[]"), out);
            }
        }
        _ => {}
    }
}

/// A summary with every optional part present, so that every key path shows.
fn full_summary() -> recd_engine::summary::SimSummary {
    use recd_engine::summary::{FailsafeEvent, Lateness, SimSummary};
    let lateness = Lateness {
        p50: 1.0,
        p99: 2.0,
        max: 3.0,
    };
    SimSummary {
        sim_time_s: 1.0,
        wall_time_s: 1.0,
        realtime_factor: 1.0,
        road_class: "C".into(),
        speed_kmh: 35.0,
        cycle: Some("nedc".into()),
        damper: "rec".into(),
        controller: Some("comfort".into()),
        bus: Some("loopback".into()),
        seed: 1,
        distance_m: 1.0,
        ride: models::metrics::RideSummary {
            rms_piston_speed_mps: 0.0,
            rms_weighted_body_accel_mps2: 0.0,
            rms_road_holding: 0.0,
            max_road_holding: 0.0,
            mean_load_power_w: 0.0,
            mean_coil_loss_w: 0.0,
            mean_iron_loss_w: 0.0,
            mean_damper_power_w: 0.0,
            harvested_energy_j: 0.0,
        },
        frames_sent: 0,
        frames_received: 0,
        e2e_errors: 0,
        failsafe_events: vec![FailsafeEvent {
            t_s: 0.0,
            fault: "e2e".into(),
            latency_ms: 0.0,
        }],
        deadline_misses: 0,
        cpu_steal_pct: Some(0.5),
        loop_lateness_us: Some(lateness),
        loop_lateness_histogram_us: vec![(1.0, 1)],
        bus_load_pct: 0.0,
        sim_clock_frames: 0,
        sim_clock_load_pct: 0.0,
        velocity_estimate_rms_error_mps: Some(0.0),
        dropped_frames: 0,
        missed_commands: 0,
        round_trip_us: Some(lateness),
        realtime_setup: vec!["mlockall".into()],
        log_dropped_records: 0,
        measured_body_accel: Some(Default::default()),
        live: Some(Default::default()),
    }
}

#[test]
fn summary_keys_are_the_summarys() {
    let value = serde_json::to_value(full_summary()).expect("serializes");
    let mut code = BTreeSet::new();
    key_paths(&value, "", &mut code);
    let mut problems = Vec::new();
    let mut doc = BTreeSet::new();
    for (line, c) in table("s5-3") {
        if !doc.insert(c[0].clone()) {
            problems.push(format!("line {line}: `{}` listed twice", c[0]));
        }
        if !code.contains(&c[0]) {
            problems.push(format!("line {line}: `{}` is no key of the summary", c[0]));
        }
    }
    for k in code.difference(&doc) {
        problems.push(format!("summary key `{k}` has no row"));
    }
    assert_no_problems("§5.3", &problems);
}

#[test]
fn fe_sweep_columns_are_the_sweeps() {
    let doc: Vec<String> = table("s5-3-1")
        .into_iter()
        .map(|(_, c)| c[0].clone())
        .collect();
    assert_eq!(doc, recd_campaigns::sweep::fe_case::FE_COLUMNS);
}

#[test]
fn replay_and_bench_keys_are_the_plans() {
    use recd_campaigns::test_plan::plan::{BENCH_KEYS, REPLAY_KEYS};
    let mut problems = Vec::new();
    for (command, keys) in [("recd replay", REPLAY_KEYS), ("recd bench", BENCH_KEYS)] {
        let rows = table("s5-4");
        let Some((line, c)) = rows.iter().find(|(_, c)| c[0] == command) else {
            problems.push(format!("`{command}` has no row"));
            continue;
        };
        // The keys every report has: those before a parenthesised note.
        let always = c[1].split('(').next().unwrap_or("");
        let doc: BTreeSet<&str> = always
            .split(',')
            .map(str::trim)
            .filter(|k| !k.is_empty())
            .collect();
        // `exit_status` is the plan's own key, not the report's.
        let code: BTreeSet<&str> = keys
            .iter()
            .copied()
            .filter(|k| *k != "exit_status")
            .collect();
        for k in doc.difference(&code) {
            problems.push(format!("line {line}: `{command}` has no key `{k}`"));
        }
        for k in code.difference(&doc) {
            problems.push(format!("line {line}: `{command}`'s key `{k}` is missing"));
        }
    }
    assert_no_problems("§5.4", &problems);
}
