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
//! timeout_s = 120                   # optional; default 60 s + 4 × the step's duration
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
//! a `bench` against `rig-sim`. Checks are described in [`super::check`]; every step also has
//! the key `exit_status`. Each step's options are checked as its kind's spec checks them and each check
//! against the keys its kind produces, when the plan is read: a malformed plan exits 2 naming
//! the line and key, before any step runs.
//!
//! A plan comes from someone else's machine, so what it may do is bounded:
//! - **It writes only inside the output folder.** The plan owns every option that names an
//!   output or changes where output goes ([`OPTIONS`](super::options::OPTIONS): `log`,
//!   `candump`, `json`, `verify`): the step's log is `DIR/NN-slug.mcap`, the slug made of the
//!   name's letters, digits and dashes (at most 48), so no name (`../`, `/`, a NUL, a very long
//!   one) places it elsewhere.
//!   An owned option is refused in every spelling: as its key, as a key that is not an option's
//!   name (`"candump=/x" = true`, `"--log"`, `LOG`: a key is lower-case letters, digits, `-`
//!   and `_`), and as whatever else would name it (every key must be a flag a plan may set, by
//!   its exact name: an abbreviation is an unknown option; the step's options deserialize into
//!   its kind's spec, so a value is never taken for an option). The child's command line has
//!   each value glued to its option (`--road=C`), so a value is never read as an option of its
//!   own there either. Inputs may lie anywhere (`params`, `cycle`, a replay's log as a file).
//! - **Services** are `recd firmware` and `recd rig-sim` only: the servers a step talks to on a
//!   bus. The other subcommands are steps (their outputs placed by the plan) or write where
//!   their options say (`sweep`, `test`, `report`, `calibrate`). A service's output options
//!   (`firmware`'s `--log`, `--candump`, `--json`) are refused: a service writes no file (the
//!   step's own log records the bus) and its stdout is discarded.
//! - **A replay's `log` by name** is an earlier step's log only: the name of this step or a
//!   later one is refused (never taken as a file of that name). A name of no step is a file,
//!   relative to the plan's folder.
//! - **A step name** is printable text: a control character (a NUL, a terminal escape) is
//!   refused.
//! - **Every step is bounded in time**: `timeout_s` (positive, at most 1e7 s) or by default
//!   [`TIMEOUT_MARGIN_S`] + [`TIMEOUT_PER_DURATION`] × the step's duration in simulated seconds
//!   (a `sim`'s `duration` or its cycle's length, a `bench`'s `duration`, for a `replay` that of
//!   the step whose log it re-runs, [`FILE_REPLAY_DURATION_S`] for a file): a lockstep run goes
//!   about 100 times faster than real time, a real-time one at real time, and an emulated guest
//!   somewhat slower; the factor 4 and the minute leave room for all of them. A step past its
//!   timeout is an error; each service has 60 s to say it is ready.
//! - The plan file is read up to [`MAX_PLAN_BYTES`].

use super::check::Check;
use super::options::{check_command_line, kill_of, owned_longs, push_option, services_of};
use crate::error::CampaignError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Step kinds.
pub const KINDS: &[&str] = &["sim", "replay", "bench"];

/// The keys of a `sim` step's summary (docs/contract.md §5.3): the sweep table's columns, the
/// wall-clock keys it leaves out, the seed, and the step's exit status.
pub fn sim_keys() -> Vec<&'static str> {
    use recd_engine::summary::{summary_columns, WALL_CLOCK_KEYS};
    let mut keys: Vec<&'static str> = summary_columns()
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
    "live",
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
    "cpu_steal_pct",
    "stopped_after_feedback_loss_ms",
    "hold_lateness_ms",
    "stopped_on_rig_limit",
    "arming_ms",
    "firmware_at_start",
    "quarter_car",
    "live",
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

/// The longest plan file read.
pub const MAX_PLAN_BYTES: u64 = 1 << 20;

/// A step's default timeout: this margin, s, …
pub const TIMEOUT_MARGIN_S: f64 = 60.0;

/// … plus this many seconds of wall time per second of the step's duration.
pub const TIMEOUT_PER_DURATION: f64 = 4.0;

/// The duration assumed for the default timeout of a replay of a file (its length is not known
/// before it is read).
pub const FILE_REPLAY_DURATION_S: f64 = 600.0;

/// The longest `timeout_s`.
pub const MAX_TIMEOUT_S: f64 = 1e7;

/// Keys of a step that are the plan's, not options of its command.
pub(super) const PLAN_KEYS: &[&str] = &["name", "run", "checks", "services", "kill", "timeout_s"];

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
    /// `sim`, `replay` or `bench`.
    pub kind: String,
    /// Its kind and the options of the plan file, as `--key=value` (the log, `--verify` and
    /// `--json` are added by [`Step::command_line`]).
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
    /// Its duration, simulated s (what its default timeout is made of).
    pub duration_s: f64,
    /// Its timeout, wall-clock s.
    pub timeout_s: f64,
}

impl Step {
    /// The command line after `recd` with `log` as the log it writes (`sim`, `bench`) or
    /// re-runs (`replay`): its options, then the plan's own.
    pub fn command_line(&self, log: &Path) -> Vec<String> {
        let log = log.display().to_string();
        let mut c = Vec::with_capacity(self.args.len() + 4);
        c.push(self.kind.clone());
        if self.kind == "replay" {
            c.push(log);
            c.extend(self.args.iter().skip(1).cloned());
            c.push("--verify".into());
        } else {
            c.extend(self.args.iter().skip(1).cloned());
            c.extend(["--log".into(), log]);
        }
        c.push("--json".into());
        c
    }
}

/// A step's log.
#[derive(Debug, Clone, PartialEq)]
pub enum StepLog {
    /// A `sim` or `bench` step writes this file in the output folder.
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
    name: Option<Spanned<String>>,
}

use crate::toml_file::At;

/// Reads and checks a plan.
pub fn load(path: &Path) -> Result<Plan, CampaignError> {
    let text = recd_engine::files::read_text_bounded(path, MAX_PLAN_BYTES)?;
    parse(path, &text)
}

/// [`load`] on a file's text.
pub fn parse(path: &Path, text: &str) -> Result<Plan, CampaignError> {
    let at = At::new(path, text, crate::toml_file::Kind::Plan);
    let raw: RawPlan = at.parse()?;
    if raw.step.is_empty() {
        return Err(at.err(1, "step", "the plan has no [[step]]"));
    }
    if let Some(name) = &raw.plan.name {
        printable(&at, at.line(name.span().start), "name", name.get_ref())?;
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let names: Vec<Option<String>> = raw
        .step
        .iter()
        .map(|t| match get(t.get_ref(), "name") {
            Some((toml::Value::String(s), _, _)) => Some(s.clone()),
            _ => None,
        })
        .collect();
    let mut steps: Vec<Step> = Vec::new();
    for (i, table) in raw.step.iter().enumerate() {
        let step = parse_step(&at, i, table, &steps, &names, dir)?;
        steps.push(step);
    }
    let name = raw.plan.name.map(Spanned::into_inner).unwrap_or_else(|| {
        path.file_stem()
            .map_or_else(|| "plan".into(), |s| s.to_string_lossy().into_owned())
    });
    Ok(Plan {
        path: path.to_path_buf(),
        name,
        steps,
    })
}

pub(super) type Table = BTreeMap<Spanned<String>, Spanned<toml::Value>>;

pub(super) fn get<'a>(
    t: &'a Table,
    key: &str,
) -> Option<(&'a toml::Value, usize, &'a Spanned<String>)> {
    t.iter()
        .find(|(k, _)| k.get_ref() == key)
        .map(|(k, v)| (v.get_ref(), k.span().start, k))
}

/// A name shown on the terminal and in file names is printable text.
fn printable(at: &At<'_>, line: usize, key: &str, name: &str) -> Result<(), CampaignError> {
    if name.chars().any(char::is_control) {
        return Err(at.err(
            line,
            key,
            format!(
                "\"{}\" has a control character: a name is printable text",
                name.escape_debug()
            ),
        ));
    }
    Ok(())
}

fn parse_step(
    at: &At<'_>,
    index: usize,
    table: &Spanned<Table>,
    earlier: &[Step],
    names: &[Option<String>],
    dir: &Path,
) -> Result<Step, CampaignError> {
    let start = at.line(table.span().start);
    let t = table.get_ref();
    let (name, kind) = name_and_kind(at, t, start, index, earlier)?;
    let keys = match kind.as_str() {
        "sim" => sim_keys(),
        "bench" => BENCH_KEYS.to_vec(),
        _ => REPLAY_KEYS.to_vec(),
    };
    let checks = parse_checks(at, t, &keys, &kind, start)?;
    let here = Here {
        index,
        name: &name,
        earlier,
        names,
        dir,
    };
    let (args, log) = command_of(at, t, &kind, &here)?;
    if kind == "replay" && matches!(log, StepLog::Writes(_)) {
        return Err(at.err(
            start,
            "log",
            format!("replay step `{name}` names no `log` (an earlier step's name or a file)"),
        ));
    }
    let timeout = timeout_of(at, t)?;
    let mut step = Step {
        name,
        kind,
        args,
        log,
        checks,
        services: services_of(at, t)?,
        kill: Vec::new(),
        duration_s: 0.0,
        timeout_s: 0.0,
    };
    step.kill = kill_of(at, t, &step.services)?;
    bound_in_time(at, t, start, &mut step, earlier, timeout)?;
    Ok(step)
}

/// A step's `name` (printable, unique) and `run` (one of [`KINDS`]).
fn name_and_kind(
    at: &At<'_>,
    t: &Table,
    start: usize,
    index: usize,
    earlier: &[Step],
) -> Result<(String, String), CampaignError> {
    let line_of = |key: &str| get(t, key).map_or(start, |(_, off, _)| at.line(off));
    let string = |key: &str| -> Result<Option<String>, CampaignError> {
        match get(t, key) {
            None => Ok(None),
            Some((toml::Value::String(s), _, _)) => Ok(Some(s.clone())),
            Some((v, off, _)) => Err(at.err(at.line(off), key, format!("`{v}` is not a string"))),
        }
    };
    let name = string("name")?
        .ok_or_else(|| at.err(start, "name", format!("step {} has no name", index + 1)))?;
    printable(at, line_of("name"), "name", &name)?;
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
    Ok((name, kind))
}

/// The step's command line checked, its duration and its timeout: `timeout_s`, or the margin
/// plus the factor times the duration.
fn bound_in_time(
    at: &At<'_>,
    t: &Table,
    start: usize,
    step: &mut Step,
    earlier: &[Step],
    timeout: Option<f64>,
) -> Result<(), CampaignError> {
    step.duration_s = match (check_command_line(at, t, start, step)?, &step.log) {
        (Some(d), _) => d,
        (None, StepLog::OfStep(i)) => earlier[*i].duration_s,
        (None, _) => FILE_REPLAY_DURATION_S,
    };
    // A duration that is not a positive number gives the margin alone, never a negative or NaN
    // timeout.
    let duration_s = Some(step.duration_s)
        .filter(|d| d.is_finite() && *d > 0.0)
        .unwrap_or(0.0);
    step.timeout_s = timeout.unwrap_or_else(|| {
        (TIMEOUT_MARGIN_S + TIMEOUT_PER_DURATION * duration_s).min(MAX_TIMEOUT_S)
    });
    Ok(())
}

/// Where a step stands in its plan.
struct Here<'a> {
    index: usize,
    name: &'a str,
    earlier: &'a [Step],
    names: &'a [Option<String>],
    dir: &'a Path,
}

/// `timeout_s`, when the step sets it.
fn timeout_of(at: &At<'_>, t: &Table) -> Result<Option<f64>, CampaignError> {
    let Some((value, off, _)) = get(t, "timeout_s") else {
        return Ok(None);
    };
    let line = at.line(off);
    let s = match value {
        toml::Value::Integer(i) => *i as f64,
        toml::Value::Float(f) => *f,
        v => {
            return Err(at.err(
                line,
                "timeout_s",
                format!("`{v}` is not a number of seconds"),
            ))
        }
    };
    if !(s.is_finite() && s > 0.0 && s <= MAX_TIMEOUT_S) {
        return Err(at.err(
            line,
            "timeout_s",
            format!("{s} s: a timeout is positive and at most {MAX_TIMEOUT_S} s"),
        ));
    }
    Ok(Some(s))
}

/// The step's kind and options as command-line arguments (`--key=value`), and its log.
fn command_of(
    at: &At<'_>,
    t: &Table,
    kind: &str,
    here: &Here<'_>,
) -> Result<(Vec<String>, StepLog), CampaignError> {
    let mut args = vec![kind.to_string()];
    let mut log = StepLog::Writes(format!("{:02}-{}.mcap", here.index + 1, slug(here.name)));
    let owned = owned_longs(kind);
    for (key, value) in t {
        let k = key.get_ref().as_str();
        if PLAN_KEYS.contains(&k) {
            continue;
        }
        let line = at.line(key.span().start);
        if kind == "replay" && k == "log" {
            log = replay_log(at, line, value.get_ref(), here)?;
            continue;
        }
        let well_formed = k
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_lowercase() || c.is_ascii_digit())
            && k.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_');
        let bare = k
            .trim_start_matches('-')
            .split('=')
            .next()
            .unwrap_or_default()
            .to_ascii_lowercase()
            .replace('_', "-");
        if owned.contains(&bare.as_str()) {
            let why = if well_formed {
                "the plan sets this itself (it places every output: the step's log in the output folder, its summary in results.json)".to_string()
            } else {
                format!("the plan sets `--{bare}` itself, in any spelling (it places every output: the step's log in the output folder, its summary in results.json)")
            };
            return Err(at.err(line, k, why));
        }
        if !well_formed {
            return Err(at.err(
                line,
                k,
                format!("`{k}` is not an option's name (lower-case letters, digits, `-` and `_`, as `recd {kind} --help` spells them without the dashes)"),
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
) -> Result<Vec<(String, Check)>, CampaignError> {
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

/// A replay's `log`: an earlier step's, by name, or else a file (relative to the plan's
/// folder); never the log of this step or a later one.
fn replay_log(
    at: &At<'_>,
    line: usize,
    value: &toml::Value,
    here: &Here<'_>,
) -> Result<StepLog, CampaignError> {
    let Some(name) = value.as_str() else {
        return Err(at.err(
            line,
            "log",
            format!("`{value}` is not a step name or a file"),
        ));
    };
    if let Some(i) = here.earlier.iter().position(|s| s.name == name) {
        if here.earlier[i].kind == "replay" {
            return Err(at.err(
                line,
                "log",
                format!("step `{name}` writes no log (only `sim` and `bench` steps do)"),
            ));
        }
        return Ok(StepLog::OfStep(i));
    }
    if name == here.name {
        return Err(at.err(
            line,
            "log",
            format!("step `{name}` is this step: a replay re-runs an earlier step's log"),
        ));
    }
    if here.names[here.index..]
        .iter()
        .any(|n| n.as_deref() == Some(name))
    {
        return Err(at.err(
            line,
            "log",
            format!("step `{name}` runs after this one: a replay re-runs an earlier step's log"),
        ));
    }
    let path = here.dir.join(name);
    if path.is_file() {
        // Absolute, so that it never starts with `-` on the step's command line.
        let path = std::path::absolute(&path).unwrap_or(path);
        return Ok(StepLog::File(path));
    }
    Err(at.err(
        line,
        "log",
        format!("`{name}` is neither an earlier step nor a file"),
    ))
}

/// A step name as a file name: lower-case letters, digits and dashes, at most 48 of them (so
/// `NN-slug.mcap` is a plain name in the output folder whatever the step's name is).
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    let s: String = s.trim_matches('-').chars().take(48).collect();
    s.trim_end_matches('-').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan, CampaignError> {
        parse(Path::new("p.toml"), text)
    }

    /// The default timeout is the margin and four times the duration (a sim's own, its cycle's,
    /// a bench's, a replayed step's), `timeout_s` overrides it, and a bad one names its line.
    #[test]
    fn timeouts_default_from_the_duration() {
        let p = plan(
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nduration = 600\nchecks = [\"exit_status == 0\"]\n\n\
             [[step]]\nname = \"b\"\nrun = \"sim\"\nchecks = [\"exit_status == 0\"]\n\n\
             [[step]]\nname = \"c\"\nrun = \"sim\"\ncycle = \"nedc\"\ntimeout_s = 7.5\nchecks = [\"exit_status == 0\"]\n\n\
             [[step]]\nname = \"d\"\nrun = \"replay\"\nlog = \"a\"\nchecks = [\"mismatches == 0\"]\n\n\
             [[step]]\nname = \"e\"\nrun = \"bench\"\nbus = \"vcan0\"\nprofile = \"sine:1:1\"\nchecks = [\"exit_status == 0\"]\n",
        )
        .expect("plan");
        let t: Vec<f64> = p.steps.iter().map(|s| s.timeout_s).collect();
        // 60 + 4 × 600; 60 + 4 × 60 (the default duration); as set; as step a; 60 + 4 × 5.
        assert_eq!(t, [2460.0, 300.0, 7.5, 2460.0, 80.0]);
        // A bench duration that holds no profile between the ramps is refused when the plan is
        // read (as `recd bench` refuses it), so no timeout is made of it.
        for duration in ["-100", "1", "nan", "inf"] {
            let e = plan(&format!(
                "[[step]]\nname = \"e\"\nrun = \"bench\"\nbus = \"vcan0\"\nprofile = \"sine:1:1\"\nduration = {duration}\nchecks = [\"exit_status == 0\"]\n"
            ))
            .expect_err(duration)
            .to_string();
            assert!(e.contains("line 6, `duration`"), "{duration}: {e}");
        }
        let long = plan(
            "[[step]]\nname = \"f\"\nrun = \"bench\"\nbus = \"vcan0\"\nprofile = \"sine:1:1\"\nduration = 1e300\nchecks = [\"exit_status == 0\"]\n",
        )
        .expect("plan");
        assert_eq!(
            long.steps[0].timeout_s, 1e7,
            "bounded whatever the duration"
        );
        assert_eq!(p.steps[2].duration_s, 1180.0, "the NEDC's length");
        for (text, needle) in [
            (
                "timeout_s = 0",
                "line 5, `timeout_s`: 0 s: a timeout is positive",
            ),
            ("timeout_s = -3", "line 5, `timeout_s`"),
            ("timeout_s = 1e300", "line 5, `timeout_s`"),
            ("timeout_s = nan", "line 5, `timeout_s`"),
            (
                "timeout_s = \"1\"",
                "line 5, `timeout_s`: `\"1\"` is not a number",
            ),
        ] {
            let e = plan(&format!(
                "[[step]]\nname = \"a\"\nrun = \"sim\"\nduration = 1\n{text}\nchecks = [\"exit_status == 0\"]\n"
            ))
            .expect_err(text)
            .to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    /// A step's values are glued to their options, and the plan's own come last.
    #[test]
    fn the_command_line_is_the_options_then_the_plan_s_own() {
        let p = plan(
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nroad = \"B\"\nrealtime = false\ninject = [\"crc@1\", \"bus-off@2\"]\nduration = 1\nchecks = [\"exit_status == 0\"]\n\n\
             [[step]]\nname = \"b\"\nrun = \"replay\"\nlog = \"a\"\nshow = 3\nchecks = [\"mismatches == 0\"]\n",
        )
        .expect("plan");
        let log = Path::new("/out/01-a.mcap");
        assert_eq!(
            p.steps[0].command_line(log),
            [
                "sim",
                "--duration=1",
                "--inject=crc@1",
                "--inject=bus-off@2",
                "--road=B",
                "--log",
                "/out/01-a.mcap",
                "--json"
            ]
        );
        assert_eq!(
            p.steps[1].command_line(log),
            ["replay", "/out/01-a.mcap", "--show=3", "--verify", "--json"]
        );
        assert_eq!(p.steps[0].log, StepLog::Writes("01-a.mcap".into()));
    }

    #[test]
    fn slugs_are_plain_file_names() {
        assert_eq!(slug("../../etc/passwd"), "etc-passwd");
        assert_eq!(slug("/"), "");
        assert_eq!(slug("C at 35 km/h, comfort"), "c-at-35-km-h-comfort");
        assert_eq!(slug(&"a/".repeat(1000)).len(), 47);
    }
}
