//! What a plan may set of the `recd` commands it runs (steps and services), and the checks of a
//! step's command line against it: every output is the plan's (see [`super::plan`]).

use super::plan::{get, Step, Table, PLAN_KEYS};
use crate::cli::{Cli, Command};
use crate::error::HostError;
use crate::toml_file::At;
use clap::{CommandFactory, Parser};
use std::path::Path;

/// What a plan may set of each `recd` subcommand it runs, as a step kind or as a service. An
/// argument in neither list (one added to `recd` later) is refused until it is put in one; the
/// unit tests check that every argument is.
pub struct Options {
    /// The subcommand.
    pub command: &'static str,
    /// The arguments (clap ids) a plan sets.
    pub settable: &'static [&'static str],
    /// The arguments the plan runner sets itself or refuses: every output.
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
            "duration",
            "damper",
            "controller",
            "corner",
            "bus",
            "firmware",
            "command_wait_ms",
            "realtime",
            "no_rt_priority",
            "inject",
            "seed",
            "params",
        ],
        owned: &["log", "candump", "json"],
    },
    Options {
        command: "replay",
        settable: &[
            "params", "bus", "m4", "realtime", "wait_ms", "corner", "show",
        ],
        // `log` is the positional input (the step's `log` key), `out_log` is `--log`.
        owned: &["log", "out_log", "verify", "json"],
    },
    Options {
        command: "bench",
        settable: &[
            "bus",
            "rig_bus",
            "profile",
            "params",
            "seed",
            "hil_wait_ms",
            "duration",
            "controller",
            "corner",
            "feedback_timeout_ms",
            "no_rt_priority",
            "lockstep",
            "rig_lost_ms",
        ],
        owned: &["log", "json"],
    },
    Options {
        command: "firmware",
        settable: &[
            "bus",
            "corner",
            "params",
            "lockstep",
            "sample_timeout_ms",
            "host_lost_ms",
            "once",
        ],
        owned: &["log", "candump", "json"],
    },
    Options {
        command: "rig-sim",
        settable: &[
            "bus",
            "rig_bus",
            "corner",
            "params",
            "command_wait_ms",
            "host_lost_ms",
        ],
        owned: &[],
    },
];

pub(super) fn options_of(command: &str) -> Option<&'static Options> {
    OPTIONS.iter().find(|o| o.command == command)
}

/// The long names (`log`, `candump`) of the options `command` owns.
pub(super) fn owned_longs(command: &str) -> Vec<String> {
    let cli = Cli::command();
    let (Some(sub), Some(opts)) = (cli.find_subcommand(command), options_of(command)) else {
        return Vec::new();
    };
    sub.get_arguments()
        .filter(|a| opts.owned.contains(&a.get_id().as_str()))
        .filter_map(|a| a.get_long().map(str::to_string))
        .collect()
}

/// Appends `--key=value` (`--key` for `true`; repeated for an array). The value is glued to its
/// option, so that no value is ever read as an option of its own.
pub(super) fn push_option(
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

/// The first line of a clap error, without its `error: `.
fn clap_why(e: &clap::Error) -> String {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        return "`--help` and `--version` print and exit: not a run".into();
    }
    let why = e.to_string();
    why.lines()
        .next()
        .unwrap_or_default()
        .trim_start_matches("error: ")
        .to_string()
}

/// The long names (`--log`) of the arguments `argv` (a `recd` command line) sets that a plan
/// may not: those of [`Options::owned`] and any not in [`Options::settable`]. `positional` is
/// the one value the plan itself put there (a replay's log), allowed as that value only.
fn not_settable(argv: &[String], positional: Option<&str>) -> Result<Vec<String>, clap::Error> {
    use clap::parser::ValueSource;
    let cli = Cli::command();
    let matches = cli.clone().try_get_matches_from(argv)?;
    let Some((name, sub_matches)) = matches.subcommand() else {
        return Ok(Vec::new());
    };
    let (Some(sub), Some(opts)) = (cli.find_subcommand(name), options_of(name)) else {
        return Ok(vec![name.to_string()]);
    };
    let mut refused = Vec::new();
    for arg in sub.get_arguments() {
        let id = arg.get_id().as_str();
        if sub_matches.value_source(id) != Some(ValueSource::CommandLine)
            || opts.settable.contains(&id)
        {
            continue;
        }
        if arg.is_positional() {
            let raw: Vec<_> = sub_matches
                .get_raw(id)
                .into_iter()
                .flatten()
                .map(|v| v.to_string_lossy().into_owned())
                .collect();
            if positional.is_some_and(|p| raw == [p]) {
                continue;
            }
        }
        refused.push(
            arg.get_long()
                .map_or_else(|| id.to_uppercase(), |l| format!("--{l}")),
        );
    }
    Ok(refused)
}

/// The line and key an option of a step was spelled from (an exact name, or one clap took as an
/// abbreviation); the step's first line and no key for an option the table does not hold.
fn key_of(at: &At<'_>, t: &Table, start: usize, option: &str) -> (usize, String) {
    let long = option
        .trim_start_matches("--")
        .split([' ', '='])
        .next()
        .unwrap_or_default();
    let norm = |k: &String| k.replace('_', "-");
    let found = t
        .iter()
        .find(|(k, _)| norm(k.get_ref()) == long)
        .or_else(|| {
            t.iter().find(|(k, _)| {
                !PLAN_KEYS.contains(&k.get_ref().as_str())
                    && !norm(k.get_ref()).is_empty()
                    && long.starts_with(&norm(k.get_ref()))
            })
        });
    found.map_or((start, String::new()), |(k, _)| {
        (at.line(k.span().start), k.get_ref().clone())
    })
}

/// Parses the step's command line as `recd` would: its own options must be ones a plan may set,
/// and with the plan's own added (a stand-in log) it must be a valid run (a sim step's values
/// are checked as `recd sim` checks them, a replay step's as its spec checks them); an error
/// names the option's line. Returns the step's duration (simulated s) for a `sim` or `bench`.
pub(super) fn check_command_line(
    at: &At<'_>,
    t: &Table,
    start: usize,
    step: &Step,
) -> Result<Option<f64>, HostError> {
    let key_of = |option: &str| key_of(at, t, start, option);
    let clap_err = |e: clap::Error| {
        let option = e
            .get(clap::error::ContextKind::InvalidArg)
            .map(|a| a.to_string())
            .unwrap_or_default();
        let (line, key) = key_of(&option);
        at.err(line, &key, clap_why(&e))
    };
    let stand_in = Path::new("/recd-test-out/log.mcap");
    let mut own = vec!["recd".to_string()];
    own.extend(step.args.iter().cloned());
    if step.kind == "replay" {
        own.insert(2, stand_in.display().to_string());
    }
    let positional = (step.kind == "replay").then(|| stand_in.display().to_string());
    let refused = not_settable(&own, positional.as_deref()).map_err(clap_err)?;
    if let Some(option) = refused.first() {
        let (line, key) = key_of(option);
        return Err(at.err(
            line,
            &key,
            format!("`{option}` is not for a plan to set (the plan places every output itself)"),
        ));
    }
    let mut argv = vec!["recd".to_string()];
    argv.extend(step.command_line(stand_in));
    let parsed = Cli::try_parse_from(&argv).map_err(clap_err)?;
    // A run's error, on the line of the option it names.
    let run_err = |e: HostError| {
        let option = match &e {
            HostError::BadValue { option, .. } => option.to_string(),
            HostError::Spec(e) => format!("--{}", crate::cli::flag_of(e.field)),
            _ => String::new(),
        };
        let (line, key) = key_of(&option);
        at.err(line, &key, e.to_string())
    };
    match &parsed.command {
        Command::Sim(args) => {
            let spec = args.spec();
            let params = crate::params::RunParams::load(spec.params.as_deref())?;
            let plan = spec.plan_with(params).map_err(run_err)?;
            Ok(Some(plan.config.duration_s))
        }
        // The replay's values and conflicts, as its spec checks them (its files are read when
        // the step runs).
        Command::Replay(args) => {
            args.spec()
                .check()
                .map_err(|e| run_err(HostError::Spec(e)))?;
            Ok(None)
        }
        Command::Bench(args) => Ok(Some(args.duration)),
        _ => Ok(None),
    }
}

/// `services = ["firmware --bus vcan0 --once", "rig-sim --bus vcan0 --rig-bus vcan1"]`: each a
/// `recd` command line of a server (`firmware` or `rig-sim`), parsed as `recd` parses it, with
/// no output option (see the module doc).
pub(super) fn services_of(at: &At<'_>, t: &Table) -> Result<Vec<Vec<String>>, HostError> {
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
            let argv: Vec<String> = std::iter::once("recd".to_string())
                .chain(args.iter().cloned())
                .collect();
            let refused = not_settable(&argv, None)
                .map_err(|e| at.err(line, "services", format!("`{text}`: {}", clap_why(&e))))?;
            if let Some(option) = refused.first() {
                return Err(at.err(
                    line,
                    "services",
                    format!("`{text}`: `{option}` is refused: a service writes no file and its output is discarded (the step's own log records the bus)"),
                ));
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
) -> Result<Vec<usize>, HostError> {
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
