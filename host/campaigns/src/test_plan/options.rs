//! What a plan may set of the `recd` commands it runs (steps and services), and the checks of a
//! step's options against it: every output is the plan's (see [`super::plan`]).
//!
//! A step's options (and a service's command line) are checked by deserializing them into the
//! kind's spec ([`recd_engine::spec`]): the names are the flags', unknown ones are refused, and the
//! values are checked as the spec checks them, so a plan is refused when it is read, naming the
//! line and key. What runs is a `recd` child with the step's options as `--key=value` (the
//! process boundary that lets a step be timed out and killed with its process group): the
//! command line a plan builds is that child's, and is never parsed here.

use super::plan::{get, Step, Table, PLAN_KEYS};
use crate::error::CampaignError;
use crate::toml_file::At;
use recd_engine::error::HostError;
use recd_engine::spec::{self, TableRefused};

/// What a plan may set of each `recd` subcommand it runs, as a step kind or as a service, by
/// flag name. A flag in neither list (one added to `recd` later) is refused until it is put in
/// one; a test of the command line checks that every flag is.
pub struct Options {
    /// The subcommand.
    pub command: &'static str,
    /// The flags (long names, without the dashes) a plan sets.
    pub settable: &'static [&'static str],
    /// The flags the plan runner sets itself or refuses: every output.
    pub owned: &'static [&'static str],
}

/// [`Options`] of the step kinds and services.
pub const OPTIONS: &[Options] = &[
    Options {
        command: "sim",
        settable: &[
            "road",
            "speed",
            "cycle",
            "dbc",
            "speed-signal",
            "max-gap",
            "road-class-signal",
            "body-accel-signal",
            "duration",
            "damper",
            "controller",
            "corner",
            "bus",
            "firmware",
            "command-wait-ms",
            "realtime",
            "no-rt-priority",
            "inject",
            "seed",
            "params",
        ],
        // `live`: a viewer watches a run by hand, not a plan's step (nor its port).
        owned: &["log", "candump", "mf4", "live", "json"],
    },
    Options {
        command: "replay",
        settable: &[
            "params", "bus", "m4", "realtime", "wait-ms", "corner", "show",
        ],
        // The step's `log` key is the log replayed (the positional `LOG`); `--log` is the
        // re-run's own.
        owned: &["log", "verify", "live", "json"],
    },
    Options {
        command: "bench",
        settable: &[
            "bus",
            "rig-bus",
            "profile",
            "params",
            "seed",
            "hil-wait-ms",
            "duration",
            "controller",
            "corner",
            "feedback-timeout-ms",
            "no-rt-priority",
            "lockstep",
            "rig-lost-ms",
        ],
        owned: &["log", "live", "json"],
    },
    Options {
        command: "firmware",
        settable: &[
            "bus",
            "corner",
            "params",
            "lockstep",
            "sample-timeout-ms",
            "host-lost-ms",
            "once",
        ],
        owned: &["log", "candump", "json"],
    },
    Options {
        command: "rig-sim",
        settable: &[
            "bus",
            "rig-bus",
            "corner",
            "params",
            "command-wait-ms",
            "host-lost-ms",
        ],
        owned: &[],
    },
];

/// The [`Options`] of a step kind or service.
pub fn options_of(command: &str) -> Option<&'static Options> {
    OPTIONS.iter().find(|o| o.command == command)
}

/// The flags (`log`, `candump`) of the options `command` owns.
pub(super) fn owned_longs(command: &str) -> &'static [&'static str] {
    options_of(command).map_or(&[], |o| o.owned)
}

/// Appends `--key=value` (`--key` for `true`; repeated for an array). The value is glued to its
/// option, so that no value is ever read as an option of its own.
pub(super) fn push_option(
    at: &At<'_>,
    line: usize,
    key: &str,
    value: &toml::Value,
    args: &mut Vec<String>,
) -> Result<(), CampaignError> {
    let flag = format!("--{}", key.replace('_', "-"));
    let values = match value {
        toml::Value::Array(items) => items.clone(),
        v => vec![v.clone()],
    };
    for v in values {
        match v {
            toml::Value::Boolean(true) => args.push(flag.clone()),
            toml::Value::Boolean(false) => {}
            toml::Value::String(s) => args.push(format!("{flag}={s}")),
            toml::Value::Integer(i) => args.push(format!("{flag}={i}")),
            toml::Value::Float(f) => args.push(format!("{flag}={f}")),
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

/// The flag a plan key names: its `_` written as `-` (`no_rt_priority` is `--no-rt-priority`).
fn flag_of_key(key: &str) -> String {
    key.replace('_', "-")
}

/// The line and key of the step's option `flag` (a spec field, named as its flag); the step's
/// first line and no key where the table does not hold it (a default refused in combination).
fn key_of(at: &At<'_>, t: &Table, start: usize, flag: &str) -> (usize, String) {
    t.iter()
        .find(|(k, _)| {
            !PLAN_KEYS.contains(&k.get_ref().as_str()) && flag_of_key(k.get_ref()) == flag
        })
        .map_or((start, String::new()), |(k, _)| {
            (at.line(k.span().start), k.get_ref().clone())
        })
}

/// Checks a step's options as its kind's spec does: each must be one a plan may set (an output
/// is the plan's, see [`super::plan::Step::command_line`]), and together they must make a
/// valid run (a sim step's as `recd sim` resolves it, with its parameter file read; a replay
/// step's as its spec checks them). An error names the option's line. Returns the step's
/// duration (simulated s) for a `sim` or `bench`.
pub(super) fn check_command_line(
    at: &At<'_>,
    t: &Table,
    start: usize,
    step: &Step,
) -> Result<Option<f64>, CampaignError> {
    let Some(opts) = options_of(&step.kind) else {
        return Err(at.err(start, "run", format!("unknown step kind `{}`", step.kind)));
    };
    let mut fields = toml::Table::new();
    for (key, value) in t {
        let k = key.get_ref().as_str();
        if PLAN_KEYS.contains(&k) || (step.kind == "replay" && k == "log") {
            continue;
        }
        let flag = flag_of_key(k);
        if !opts.settable.contains(&flag.as_str()) {
            return Err(at.err(
                at.line(key.span().start),
                k,
                format!(
                    "`{k}` is not an option of `recd {}` that a plan sets (one of: {})",
                    step.kind,
                    opts.settable.join(", ")
                ),
            ));
        }
        fields.insert(flag, value.get_ref().clone());
    }
    if step.kind == "replay" {
        // A stand-in for the log replayed: the step's log is found when the plan runs.
        fields.insert("log".into(), "/recd-test-out/log.mcap".into());
    }
    let refused = |e: TableRefused| {
        let (line, key) = key_of(at, t, start, e.key.as_deref().unwrap_or_default());
        at.err(line, &key, format!("invalid value: {}", e.why))
    };
    // A run's error, on the line of the option it names.
    let run_err = |e: HostError| {
        let (line, key) = match &e {
            HostError::Spec(e) => key_of(at, t, start, e.field),
            _ => (start, String::new()),
        };
        at.err(line, &key, e.to_string())
    };
    match step.kind.as_str() {
        "sim" => {
            let spec: spec::SimSpec = spec::from_table(&fields).map_err(refused)?;
            let params = recd_engine::params::RunParams::load(spec.params.as_deref())?;
            let plan = spec.plan_with(params).map_err(run_err)?;
            Ok(Some(plan.config.duration_s))
        }
        // The replay's values and conflicts, as its spec checks them (its files are read when
        // the step runs).
        "replay" => {
            let spec: spec::ReplaySpec = spec::from_table(&fields).map_err(refused)?;
            spec.check().map_err(|e| run_err(HostError::Spec(e)))?;
            Ok(None)
        }
        "bench" => {
            let spec: spec::BenchSpec = spec::from_table(&fields).map_err(refused)?;
            spec.check().map_err(|e| run_err(HostError::Spec(e)))?;
            Ok(Some(spec.duration))
        }
        other => Err(at.err(start, "run", format!("`{other}` is a service, not a step"))),
    }
}

/// A service's command line (`firmware --bus vcan0 --once`) as its spec's fields: `--key=value`,
/// `--key value`, or `--key` alone (a flag: `true`). Refuses anything else, a flag that is not
/// settable (an output: a service writes no file) and a flag given twice.
fn service_fields(args: &[String], opts: &Options) -> Result<toml::Table, String> {
    let mut fields = toml::Table::new();
    let mut rest = args.iter().skip(1).peekable();
    while let Some(arg) = rest.next() {
        let Some(option) = arg.strip_prefix("--") else {
            return Err(format!(
                "`{arg}` is not an option (`--name value` or `--name=value`)"
            ));
        };
        let (name, value) = match option.split_once('=') {
            Some((n, v)) => (n, toml::Value::String(v.into())),
            None => match rest.peek() {
                Some(v) if !v.starts_with("--") => (
                    option,
                    toml::Value::String(rest.next().cloned().unwrap_or_default()),
                ),
                _ => (option, toml::Value::Boolean(true)),
            },
        };
        if !opts.settable.contains(&name) {
            let why = if opts.owned.contains(&name) {
                "a service writes no file and its output is discarded (the step's own log records the bus)"
            } else {
                "not an option a service sets"
            };
            return Err(format!("`--{name}` is refused: {why}"));
        }
        if fields.insert(name.to_string(), value).is_some() {
            return Err(format!("`--{name}` is given twice"));
        }
    }
    Ok(fields)
}

/// `services = ["firmware --bus vcan0 --once", "rig-sim --bus vcan0 --rig-bus vcan1"]`: each a
/// `recd` command line of a server (`firmware` or `rig-sim`), checked as its spec checks it,
/// with no output option (see the module doc).
pub(super) fn services_of(at: &At<'_>, t: &Table) -> Result<Vec<Vec<String>>, CampaignError> {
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
            let refuse = |why: String| at.err(line, "services", format!("`{text}`: {why}"));
            let opts = match args.first().map(String::as_str) {
                Some(command @ ("firmware" | "rig-sim")) => options_of(command),
                _ => None,
            }
            .ok_or_else(|| refuse("a service is `firmware …` or `rig-sim …`".into()))?;
            let fields = service_fields(&args, opts).map_err(refuse)?;
            let invalid = |e: TableRefused| {
                let key = e.key.map_or_else(String::new, |k| format!(" for `--{k}`"));
                refuse(format!("invalid value{key}: {}", e.why))
            };
            let spec_err = |e: spec::SpecError| refuse(format!("`--{}`: {}", e.field, e.why));
            if opts.command == "firmware" {
                let spec: spec::FirmwareSpec = spec::from_table(&fields).map_err(invalid)?;
                spec.check().map_err(spec_err)?;
            } else {
                let spec: spec::RigSimSpec = spec::from_table(&fields).map_err(invalid)?;
                spec.check().map_err(spec_err)?;
            }
            Ok(args)
        })
        .collect()
}

/// `kill = ["firmware"]`: the services of those names, to be SIGKILLed before the step.
pub(super) fn kill_of(
    at: &At<'_>,
    t: &Table,
    services: &[Vec<String>],
) -> Result<Vec<usize>, CampaignError> {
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
