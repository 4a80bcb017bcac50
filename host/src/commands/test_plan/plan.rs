//! The test plan file: an ordered list of steps, each a `recd` run with its checks.
//!
//! ```toml
//! [plan]
//! name = "paper"                    # optional; default: the file's stem
//!
//! [[step]]
//! name = "C at 35 km/h, comfort"    # unique; a JUnit test suite
//! run = "sim"                       # sim | replay | bench
//! road = "C"                        # any option of `recd <run>`, named as its flag
//! speed = 35
//! duration = 600
//! inject = ["crc@5"]                # repeatable options as arrays; a flag as `true`
//! checks = ["rms_piston_speed_mps = 0.17 ± 10%", "failsafe none"]
//!
//! [[step]]
//! name = "its log re-runs"
//! run = "replay"
//! log = "C at 35 km/h, comfort"     # an earlier step's log, by name (or a file)
//! checks = ["mismatches == 0", "frames_compared > 0"]
//! ```
//!
//! Every `sim` and `bench` step logs its MCAP into the output folder (`NN-slug.mcap`); a
//! `replay` step re-runs a log with `--verify`. A step's `services` (`recd firmware …`,
//! `recd rig-sim …` command lines) run beside it: a `sim` on a bus with an external firmware,
//! a `bench` against `rig-sim`. The plan owns `--json`, `--log` and `--verify`. Checks are
//! described in [`super::check`]; every step also has the key `exit_status`. Each step's command
//! line is parsed as `recd` parses it and each check against the keys its kind produces, when the
//! plan is read: a malformed plan exits 2 naming the line and key, before any step runs.

use super::check::Check;
use crate::cli::{Cli, Command};
use crate::error::HostError;
use clap::Parser;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Step kinds.
pub const KINDS: &[&str] = &["sim", "replay", "bench"];

/// The keys of a `sim` step's summary (SPEC §5): the sweep table's columns, the wall-clock
/// keys it leaves out, the seed, and the step's exit status.
pub fn sim_keys() -> Vec<&'static str> {
    use crate::commands::sweep::table::{SUMMARY_COLUMNS, WALL_CLOCK_KEYS};
    let mut keys: Vec<&'static str> = SUMMARY_COLUMNS
        .iter()
        .chain(WALL_CLOCK_KEYS)
        .copied()
        .collect();
    keys.extend(["seed", "exit_status"]);
    keys
}

/// The keys of a `replay` step's summary.
pub const REPLAY_KEYS: &[&str] = &[
    "log",
    "format",
    "messages_recovered",
    "chunks_skipped",
    "truncated",
    "sim_time_s",
    "last_message_wall_s",
    "frames_in",
    "frames_out",
    "verified",
    "ticks",
    "frames_compared",
    "mismatches",
    "first_mismatches",
    "params_source",
    "streamed",
    "wall_time_s",
    "read_time_s",
    "throughput",
    "exit_status",
];

/// The keys of a `bench` step's summary.
pub const BENCH_KEYS: &[&str] = &[
    "profile",
    "duration_s",
    "rms_piston_speed_mps",
    "equivalent_damping_ns_per_m",
    "mean_harvested_power_w",
    "force_velocity",
    "feedback_frames",
    "firmware_states",
    "loop_lateness_us",
    "loop_lateness_histogram_us",
    "deadline_misses",
    "stopped_after_feedback_loss_ms",
    "hold_lateness_ms",
    "stopped_on_rig_limit",
    "arming_ms",
    "firmware_at_start",
    "quarter_car",
    "exit_status",
];

/// Every key of every kind (to tell a key of another kind from an unknown one).
pub fn all_keys() -> Vec<&'static str> {
    let mut keys = sim_keys();
    keys.extend(REPLAY_KEYS.iter().chain(BENCH_KEYS));
    keys.sort_unstable();
    keys.dedup();
    keys
}

/// Options the plan sets itself.
const OWNED: &[&str] = &["json", "log", "verify", "candump"];

/// A parsed, checked plan.
#[derive(Debug)]
pub struct Plan {
    /// The file.
    pub path: PathBuf,
    /// The plan's name.
    pub name: String,
    /// The steps, in order.
    pub steps: Vec<Step>,
}

/// One step.
#[derive(Debug)]
pub struct Step {
    /// Its name.
    pub name: String,
    /// `sim` or `replay`.
    pub kind: String,
    /// The command line after `recd` (the log path is added when the plan runs).
    pub args: Vec<String>,
    /// For `sim`: the log file name in the output folder. For `replay`: the log it re-runs
    /// (another step's, by index, or a file).
    pub log: StepLog,
    /// The checks, with their text.
    pub checks: Vec<(String, Check)>,
    /// `recd` servers the step needs (a `firmware`, a `rig-sim`): started before it, each
    /// awaited until it says it is ready, stopped after it.
    pub services: Vec<Vec<String>>,
    /// Indexes of services SIGKILLed once all are ready, before the step runs (`kill =
    /// ["firmware"]`: a dead firmware).
    pub kill: Vec<usize>,
}

/// A step's log.
#[derive(Debug, Clone, PartialEq)]
pub enum StepLog {
    /// A `sim` step writes this file in the output folder.
    Writes(String),
    /// A `replay` step re-runs the log of an earlier step.
    OfStep(usize),
    /// A `replay` step re-runs this file.
    File(PathBuf),
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlan {
    #[serde(default)]
    plan: Header,
    #[serde(default)]
    step: Vec<Spanned<BTreeMap<Spanned<String>, Spanned<toml::Value>>>>,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    name: Option<String>,
}

use crate::toml_file::At;

/// Reads and checks a plan.
pub fn load(path: &Path) -> Result<Plan, HostError> {
    let text = crate::files::read_text(path)?;
    parse(path, &text)
}

/// [`load`] on a file's text.
pub fn parse(path: &Path, text: &str) -> Result<Plan, HostError> {
    let at = At::new(path, text, crate::toml_file::Kind::Plan);
    let raw: RawPlan = at.parse()?;
    if raw.step.is_empty() {
        return Err(at.err(1, "step", "the plan has no [[step]]"));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut steps: Vec<Step> = Vec::new();
    for (i, table) in raw.step.iter().enumerate() {
        let step = parse_step(&at, i, table, &steps, dir)?;
        steps.push(step);
    }
    let name = raw.plan.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map_or_else(|| "plan".into(), |s| s.to_string_lossy().into_owned())
    });
    Ok(Plan {
        path: path.to_path_buf(),
        name,
        steps,
    })
}

type Table = BTreeMap<Spanned<String>, Spanned<toml::Value>>;

fn get<'a>(t: &'a Table, key: &str) -> Option<(&'a toml::Value, usize, &'a Spanned<String>)> {
    t.iter()
        .find(|(k, _)| k.get_ref() == key)
        .map(|(k, v)| (v.get_ref(), k.span().start, k))
}

fn parse_step(
    at: &At<'_>,
    index: usize,
    table: &Spanned<Table>,
    earlier: &[Step],
    dir: &Path,
) -> Result<Step, HostError> {
    let start = at.line(table.span().start);
    let t = table.get_ref();
    let line_of = |key: &str| get(t, key).map_or(start, |(_, off, _)| at.line(off));
    let string = |key: &str| -> Result<Option<String>, HostError> {
        match get(t, key) {
            None => Ok(None),
            Some((toml::Value::String(s), _, _)) => Ok(Some(s.clone())),
            Some((v, off, _)) => Err(at.err(at.line(off), key, format!("`{v}` is not a string"))),
        }
    };
    let name = string("name")?
        .ok_or_else(|| at.err(start, "name", format!("step {} has no name", index + 1)))?;
    if earlier.iter().any(|s| s.name == name) {
        return Err(at.err(
            line_of("name"),
            "name",
            format!("a second step named `{name}`"),
        ));
    }
    let kind = string("run")?.ok_or_else(|| {
        at.err(
            start,
            "run",
            format!("step `{name}` has no `run` ({})", KINDS.join(" | ")),
        )
    })?;
    if !KINDS.contains(&kind.as_str()) {
        return Err(at.err(
            line_of("run"),
            "run",
            format!(
                "unknown step kind `{kind}` (a step runs one of: {})",
                KINDS.join(", ")
            ),
        ));
    }
    let keys = match kind.as_str() {
        "sim" => sim_keys(),
        "bench" => BENCH_KEYS.to_vec(),
        _ => REPLAY_KEYS.to_vec(),
    };
    let checks = parse_checks(at, t, &keys, &kind, start)?;
    let (args, log) = command_of(at, t, index, &name, &kind, earlier, dir)?;
    if kind == "replay" && matches!(log, StepLog::Writes(_)) {
        return Err(at.err(
            start,
            "log",
            format!("replay step `{name}` names no `log` (an earlier step's name or a file)"),
        ));
    }
    check_command_line(at, t, start, &kind, &args)?;
    let services = services_of(at, t)?;
    let kill = kill_of(at, t, &services)?;
    Ok(Step {
        name,
        kind,
        args,
        log,
        checks,
        services,
        kill,
    })
}

/// The step's command line after `recd` (its options as flags) and its log.
fn command_of(
    at: &At<'_>,
    t: &Table,
    index: usize,
    name: &str,
    kind: &str,
    earlier: &[Step],
    dir: &Path,
) -> Result<(Vec<String>, StepLog), HostError> {
    let mut args = vec![kind.to_string()];
    let mut log = StepLog::Writes(format!("{:02}-{}.mcap", index + 1, slug(name)));
    for (key, value) in t {
        let k = key.get_ref().as_str();
        if ["name", "run", "checks", "services", "kill"].contains(&k) {
            continue;
        }
        let line = at.line(key.span().start);
        if kind == "replay" && k == "log" {
            log = replay_log(at, line, value.get_ref(), earlier, dir)?;
            continue;
        }
        if OWNED.contains(&k) {
            return Err(at.err(
                line,
                k,
                "the plan sets this itself (every step logs into the output folder)",
            ));
        }
        push_option(at, line, k, value.get_ref(), &mut args)?;
    }
    Ok((args, log))
}

fn parse_checks(
    at: &At<'_>,
    t: &Table,
    keys: &[&str],
    kind: &str,
    start: usize,
) -> Result<Vec<(String, Check)>, HostError> {
    let Some((value, off, _)) = get(t, "checks") else {
        return Err(at.err(start, "checks", "a step without checks checks nothing"));
    };
    let line = at.line(off);
    let toml::Value::Array(items) = value else {
        return Err(at.err(line, "checks", "`checks` is an array of strings"));
    };
    if items.is_empty() {
        return Err(at.err(line, "checks", "a step without checks checks nothing"));
    }
    items
        .iter()
        .map(|item| {
            let text = item
                .as_str()
                .ok_or_else(|| at.err(line, "checks", format!("`{item}` is not a string")))?;
            Check::parse(text, keys, kind)
                .map(|c| (text.to_string(), c))
                .map_err(|why| at.err(line, "checks", format!("`{text}`: {why}")))
        })
        .collect()
}

fn replay_log(
    at: &At<'_>,
    line: usize,
    value: &toml::Value,
    earlier: &[Step],
    dir: &Path,
) -> Result<StepLog, HostError> {
    let Some(name) = value.as_str() else {
        return Err(at.err(
            line,
            "log",
            format!("`{value}` is not a step name or a file"),
        ));
    };
    if let Some(i) = earlier.iter().position(|s| s.name == name) {
        if earlier[i].kind == "replay" {
            return Err(at.err(
                line,
                "log",
                format!("step `{name}` writes no log (only `sim` and `bench` steps do)"),
            ));
        }
        return Ok(StepLog::OfStep(i));
    }
    let path = dir.join(name);
    if path.is_file() {
        return Ok(StepLog::File(path));
    }
    Err(at.err(
        line,
        "log",
        format!("`{name}` is neither an earlier step nor a file"),
    ))
}

/// Appends `--key value` (`--key` for `true`; repeated for an array).
fn push_option(
    at: &At<'_>,
    line: usize,
    key: &str,
    value: &toml::Value,
    args: &mut Vec<String>,
) -> Result<(), HostError> {
    let flag = format!("--{}", key.replace('_', "-"));
    let values = match value {
        toml::Value::Array(items) => items.clone(),
        v => vec![v.clone()],
    };
    for v in values {
        match v {
            toml::Value::Boolean(true) => args.push(flag.clone()),
            toml::Value::Boolean(false) => {}
            toml::Value::String(s) => args.extend([flag.clone(), s]),
            toml::Value::Integer(i) => args.extend([flag.clone(), i.to_string()]),
            toml::Value::Float(f) => args.extend([flag.clone(), f.to_string()]),
            other => {
                return Err(at.err(
                    line,
                    key,
                    format!("`{other}`: expected a string, a number or a boolean"),
                ))
            }
        }
    }
    Ok(())
}

/// Parses the step's command line as `recd` would (with a stand-in log path), and checks a sim
/// step's values as `recd sim` does; an error names the option's line.
fn check_command_line(
    at: &At<'_>,
    t: &Table,
    start: usize,
    kind: &str,
    args: &[String],
) -> Result<(), HostError> {
    let mut argv = vec!["recd".to_string()];
    argv.extend(args.iter().cloned());
    if kind == "replay" {
        argv.insert(2, "log.mcap".into());
    }
    let line_of = |option: &str| {
        let key = option
            .trim_start_matches("--")
            .split([' ', '='])
            .next()
            .unwrap_or_default();
        let found = t.iter().find(|(k, _)| k.get_ref().replace('_', "-") == key);
        found.map_or((start, String::new()), |(k, _)| {
            (at.line(k.span().start), k.get_ref().clone())
        })
    };
    let parsed = match Cli::try_parse_from(&argv) {
        Ok(cli) => cli,
        Err(e) => {
            let option = e
                .get(clap::error::ContextKind::InvalidArg)
                .map(|a| a.to_string())
                .unwrap_or_default();
            let (line, key) = line_of(&option);
            let why = e.to_string();
            let why = why
                .lines()
                .next()
                .unwrap_or_default()
                .trim_start_matches("error: ");
            return Err(at.err(line, &key, why));
        }
    };
    if let Command::Sim(args) = &parsed.command {
        let params = crate::params::RunParams::load(args.params.as_deref())?;
        if let Err(e) = crate::commands::sim::plan(args, params) {
            let option = match &e {
                HostError::BadValue { option, .. } => option.to_string(),
                _ => String::new(),
            };
            let (line, key) = line_of(&option);
            return Err(at.err(line, &key, e.to_string()));
        }
    }
    Ok(())
}

/// `services = ["firmware --bus vcan0 --once", "rig-sim --bus vcan0 --rig-bus vcan1"]`: each a
/// `recd` command line of a server (`firmware` or `rig-sim`), parsed as `recd` parses it.
fn services_of(at: &At<'_>, t: &Table) -> Result<Vec<Vec<String>>, HostError> {
    let Some((value, off, _)) = get(t, "services") else {
        return Ok(Vec::new());
    };
    let line = at.line(off);
    let items = value.as_array().ok_or_else(|| {
        at.err(
            line,
            "services",
            "`services` is an array of `recd` command lines",
        )
    })?;
    items
        .iter()
        .map(|item| {
            let text = item
                .as_str()
                .ok_or_else(|| at.err(line, "services", format!("`{item}` is not a string")))?;
            let args: Vec<String> = text.split_whitespace().map(String::from).collect();
            if !matches!(
                args.first().map(String::as_str),
                Some("firmware" | "rig-sim")
            ) {
                return Err(at.err(
                    line,
                    "services",
                    format!("`{text}`: a service is `firmware …` or `rig-sim …`"),
                ));
            }
            let argv = std::iter::once("recd".to_string()).chain(args.iter().cloned());
            Cli::try_parse_from(argv).map_err(|e| {
                let why = e.to_string();
                let why = why
                    .lines()
                    .next()
                    .unwrap_or_default()
                    .trim_start_matches("error: ")
                    .to_string();
                at.err(line, "services", format!("`{text}`: {why}"))
            })?;
            Ok(args)
        })
        .collect()
}

/// `kill = ["firmware"]`: the services of those names, to be SIGKILLed before the step.
fn kill_of(at: &At<'_>, t: &Table, services: &[Vec<String>]) -> Result<Vec<usize>, HostError> {
    let Some((value, off, _)) = get(t, "kill") else {
        return Ok(Vec::new());
    };
    let line = at.line(off);
    let names = value
        .as_array()
        .ok_or_else(|| at.err(line, "kill", "`kill` is an array of service names"))?;
    let mut out = Vec::new();
    for n in names {
        let n = n.as_str().unwrap_or_default();
        let found: Vec<usize> = (0..services.len())
            .filter(|&i| services[i][0] == n)
            .collect();
        if found.is_empty() {
            return Err(at.err(
                line,
                "kill",
                format!("`{n}` is not one of the step's services"),
            ));
        }
        out.extend(found);
    }
    Ok(out)
}

/// A step name as a file name: lower-case letters, digits and dashes.
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    s.trim_matches('-').chars().take(48).collect()
}
