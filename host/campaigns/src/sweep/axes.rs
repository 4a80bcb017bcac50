//! The axes of a sweep file: its keys (the `recd sim` options and `recd params` keys a case may
//! set), their values, ranges and zipped values, and the product that makes the cases. See
//! [`super::file`] for the format.

use super::fe_case::{FE_OPTIONS, FE_REFUSED};
use super::file::{Base, CaseKind};
use crate::error::CampaignError;
use std::path::Path;
use toml::Spanned;

/// The `recd sim` options a sweep may set.
pub const SIM_OPTIONS: &[&str] = &[
    "road",
    "speed",
    "cycle",
    "duration",
    "damper",
    "controller",
    "corner",
    "seed",
    "inject",
];

/// `recd sim` options a sweep refuses, and why.
pub(super) const REFUSED: &[(&str, &str)] = &[
    ("bus", "every case runs in this process on the loopback bus"),
    ("firmware", "every case runs the in-process firmware"),
    ("realtime", "cases run lockstep, as fast as the cores allow"),
    ("no_rt_priority", "cases run lockstep, not in real time"),
    ("command_wait_ms", "cases run on the loopback bus"),
    ("log", "a sweep writes its table, not one log per case"),
    ("candump", "a sweep writes its table, not one log per case"),
    ("mf4", "a sweep writes its table, not one log per case"),
    (
        "live",
        "cases run lockstep on threads of one process: watch a single run with `recd sim --live`",
    ),
    ("json", "a sweep writes its table"),
    (
        "params",
        "set the base parameter file as `params` in [sweep]",
    ),
];

/// One setting: a key, its value, and the line it was written on.
#[derive(Debug, Clone)]
pub(super) struct Setting {
    pub(super) key: String,
    /// The value given to `recd sim` (a relative cycle file resolved from the sweep's folder).
    pub(super) value: toml::Value,
    /// The value as written: the table cell and what the case id covers, so that neither
    /// depends on the folder the sweep is run from.
    pub(super) cell: String,
    pub(super) line: usize,
}

/// One value of an axis: its label (the table cell) and what it sets.
#[derive(Debug, Clone)]
pub(super) struct Level {
    pub(super) label: String,
    pub(super) settings: Vec<Setting>,
}

pub(super) use crate::toml_file::At;

/// The setting columns: each axis key (a zipped axis: its label, then the keys it sets), in
/// axis order, without repeats.
pub(super) fn axis_columns(levels: &[(String, Vec<Level>)]) -> Vec<String> {
    let mut columns: Vec<String> = Vec::new();
    let mut push = |c: &str| {
        if !columns.iter().any(|x| x == c) {
            columns.push(c.to_string());
        }
    };
    for (key, ls) in levels {
        push(key);
        for l in ls {
            for s in &l.settings {
                push(&s.key);
            }
        }
    }
    columns
}

/// Calls `f` with each combination of one level per axis, the first axis outermost.
pub(super) fn for_each_combination<'a>(
    levels: &'a [(String, Vec<Level>)],
    f: &mut dyn FnMut(&[&'a Level]) -> Result<(), CampaignError>,
) -> Result<(), CampaignError> {
    let mut at = vec![0usize; levels.len()];
    loop {
        let chosen: Vec<&Level> = levels.iter().zip(&at).map(|((_, l), &i)| &l[i]).collect();
        f(&chosen)?;
        // The last axis turns fastest.
        let mut k = levels.len();
        loop {
            if k == 0 {
                return Ok(());
            }
            k -= 1;
            at[k] += 1;
            if at[k] < levels[k].1.len() {
                break;
            }
            at[k] = 0;
        }
    }
}

/// A TOML value as a table cell and a command-line argument.
pub(super) fn cell(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => f.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Array(a) => a.iter().map(cell).collect::<Vec<_>>().join(" "),
        other => other.to_string(),
    }
}

/// Checks a key and its value's type; resolves relative cycle files.
pub(super) fn setting(
    at: &At<'_>,
    key: &Spanned<String>,
    value: &Spanned<toml::Value>,
    base: &Base,
    dir: &Path,
) -> Result<Setting, CampaignError> {
    let line = at.line(key.span().start);
    let name = key.get_ref().as_str();
    let mut value = value.get_ref().clone();
    if let Some((section, field)) = name.split_once('.') {
        return param_setting(at, line, (name, section, field), value, base);
    }
    if base.kind == CaseKind::Fe {
        if let Some((_, why)) = FE_REFUSED.iter().find(|(k, _)| *k == name) {
            return Err(at.err(line, name, format!("not in a sweep: {why}")));
        }
        if !FE_OPTIONS.contains(&name) {
            return Err(at.err(
                line,
                name,
                format!(
                    "neither a `recd fe` option a sweep sets ({}) nor a geometry key (section.key, e.g. piston.zeta)",
                    FE_OPTIONS.join(", ")
                ),
            ));
        }
    } else if let Some((_, why)) = REFUSED.iter().find(|(k, _)| *k == name.replace('-', "_")) {
        return Err(at.err(line, name, format!("not in a sweep: {why}")));
    }
    if base.kind == CaseKind::Sim && !SIM_OPTIONS.contains(&name) {
        return Err(at.err(
            line,
            name,
            format!(
                "neither a `recd sim` option a sweep sets ({}) nor a `recd params` key (section.key)",
                SIM_OPTIONS.join(", ")
            ),
        ));
    }
    match (&value, name) {
        (toml::Value::Array(items), "inject") if items.iter().all(|v| v.is_str()) => {}
        (toml::Value::String(_) | toml::Value::Integer(_) | toml::Value::Float(_), _) => {}
        _ => {
            return Err(at.err(
                line,
                name,
                format!("`{value}`: expected a string or a number"),
            ))
        }
    }
    let written = cell(&value);
    if let (toml::Value::String(c), "cycle") = (&value, name) {
        if !c.eq_ignore_ascii_case("nedc") && Path::new(c).is_relative() {
            value = toml::Value::String(dir.join(c).display().to_string());
        }
    }
    Ok(Setting {
        key: name.to_string(),
        value,
        cell: written,
        line,
    })
}

/// A `recd params` key (`section.key`): it must exist, and its value have the default's type.
fn param_setting(
    at: &At<'_>,
    line: usize,
    (name, section, field): (&str, &str, &str),
    mut value: toml::Value,
    base: &Base,
) -> Result<Setting, CampaignError> {
    let Some(default) = base
        .table
        .get(section)
        .and_then(toml::Value::as_table)
        .and_then(|t| t.get(field))
    else {
        return Err(at.err(
            line,
            name,
            match base.kind {
                CaseKind::Sim => "not a key of `recd params` (section.key, e.g. rec.r_i_ohm)",
                CaseKind::Fe => "not a key of the geometry file (section.key, e.g. piston.zeta)",
            },
        ));
    };
    // An integer where the parameter is a float (`r_i_ohm = 16`) means that number.
    if let (toml::Value::Integer(i), toml::Value::Float(_)) = (&value, default) {
        value = toml::Value::Float(*i as f64);
    }
    if std::mem::discriminant(&value) != std::mem::discriminant(default) {
        return Err(at.err(
            line,
            name,
            format!(
                "`{value}` is a {}, the parameter is a {}",
                value.type_str(),
                default.type_str()
            ),
        ));
    }
    Ok(Setting {
        key: name.to_string(),
        cell: cell(&value),
        value,
        line,
    })
}

/// An axis's values.
pub(super) fn axis_levels(
    at: &At<'_>,
    key: &Spanned<String>,
    value: &Spanned<toml::Value>,
    base: &Base,
    dir: &Path,
) -> Result<Vec<Level>, CampaignError> {
    let line = at.line(key.span().start);
    let name = key.get_ref();
    let single = |v: toml::Value| -> Result<Level, CampaignError> {
        let s = setting(at, key, &Spanned::new(value.span(), v), base, dir)?;
        Ok(Level {
            label: s.cell.clone(),
            settings: vec![s],
        })
    };
    match value.get_ref() {
        toml::Value::Array(items) if items.is_empty() => {
            Err(at.err(line, name, "the axis is empty: give it at least one value"))
        }
        toml::Value::Array(items) if items.len() > MAX_AXIS_VALUES => Err(at.err(
            line,
            name,
            format!(
                "{} values: at most {MAX_AXIS_VALUES} per axis",
                items.len()
            ),
        )),
        toml::Value::Array(items) if items.iter().all(toml::Value::is_table) => items
            .iter()
            .enumerate()
            .map(|(i, item)| zipped_level(at, line, name, i, item, base, dir))
            .collect(),
        toml::Value::Array(items) => items.iter().cloned().map(single).collect(),
        toml::Value::Table(t) => range(at, line, name, t)?.into_iter().map(single).collect(),
        other => Err(at.err(
            line,
            name,
            format!("`{other}`: an axis is an array of values, an array of tables or a range {{ from, to, step | count }}"),
        )),
    }
}

/// One value of a zipped axis: an inline table of settings with an optional `label`.
pub(super) fn zipped_level(
    at: &At<'_>,
    line: usize,
    name: &str,
    i: usize,
    item: &toml::Value,
    base: &Base,
    dir: &Path,
) -> Result<Level, CampaignError> {
    let table = item.as_table().cloned().unwrap_or_default();
    if table.is_empty() {
        return Err(at.err(line, name, format!("value {} sets nothing", i + 1)));
    }
    let mut label = None;
    let mut settings = Vec::new();
    for (k, v) in table {
        if k == "label" {
            label = Some(cell(&v));
            continue;
        }
        let span = 0..0;
        let mut s = setting(
            at,
            &Spanned::new(span.clone(), k.clone()),
            &Spanned::new(span, v),
            base,
            dir,
        )
        .map_err(|e| relocate(e, line, &format!("{name}[{}].{k}", i + 1)))?;
        s.line = line;
        settings.push(s);
    }
    let label = label.unwrap_or_else(|| {
        settings
            .iter()
            .map(|s| format!("{}={}", s.key, s.cell))
            .collect::<Vec<_>>()
            .join(" ")
    });
    Ok(Level { label, settings })
}

/// Moves an error found on a value without a span to the axis's line and names the value.
pub(super) fn relocate(e: CampaignError, line: usize, key: &str) -> CampaignError {
    match e {
        CampaignError::Sweep { path, why, .. } => CampaignError::Sweep {
            path,
            line,
            key: key.to_string(),
            why,
        },
        other => other,
    }
}

/// The most values one axis may have.
pub(super) const MAX_AXIS_VALUES: usize = 100_000;

/// `{ from, to, step }` or `{ from, to, count }`, inclusive of both ends.
pub(super) fn range(
    at: &At<'_>,
    line: usize,
    name: &str,
    t: &toml::Table,
) -> Result<Vec<toml::Value>, CampaignError> {
    let bad = |why: String| at.err(line, name, why);
    let num = |k: &str| -> Result<Option<f64>, CampaignError> {
        match t.get(k) {
            None => Ok(None),
            Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(toml::Value::Float(f)) if f.is_finite() => Ok(Some(*f)),
            Some(v) => Err(bad(format!("range `{k}` = {v} is not a finite number"))),
        }
    };
    if let Some(k) = t
        .keys()
        .find(|k| !["from", "to", "step", "count"].contains(&k.as_str()))
    {
        return Err(bad(format!(
            "range key `{k}`: a range is {{ from, to, step }} or {{ from, to, count }}"
        )));
    }
    let (Some(from), Some(to)) = (num("from")?, num("to")?) else {
        return Err(bad("a range needs `from` and `to`".into()));
    };
    let integers = [t.get("from"), t.get("to"), t.get("step")]
        .iter()
        .all(|v| v.is_none_or(toml::Value::is_integer));
    let n = match (num("step")?, t.get("count")) {
        (Some(step), None) => return stepped(&bad, from, to, step, integers),
        (None, Some(toml::Value::Integer(c))) if (1..=MAX_AXIS_VALUES as i64).contains(c) => {
            *c as usize
        }
        (None, Some(c)) => {
            return Err(bad(format!(
                "range `count` = {c}: must be 1–{MAX_AXIS_VALUES}"
            )));
        }
        _ => return Err(bad("a range has either `step` or `count`".into())),
    };
    if to < from || !(to - from).is_finite() {
        return Err(bad(format!(
            "range from {from} to {to}: needs from ≤ to and a finite span"
        )));
    }
    Ok((0..n)
        .map(|k| {
            let v = if n == 1 {
                from
            } else {
                from + (to - from) * k as f64 / (n - 1) as f64
            };
            toml::Value::Float(v)
        })
        .collect())
}

/// `{ from, to, step }`: every value from `from` on in steps of `step` up to `to`.
fn stepped(
    bad: &dyn Fn(String) -> CampaignError,
    from: f64,
    to: f64,
    step: f64,
    integers: bool,
) -> Result<Vec<toml::Value>, CampaignError> {
    if step <= 0.0 || to < from {
        return Err(bad(format!(
            "range from {from} to {to} in steps of {step}: needs from ≤ to and a positive step"
        )));
    }
    // Counted in floating point first: a span or a step at the ends of the f64 range makes an
    // infinite or enormous count, refused before any value is made.
    let intervals = (to - from) / step;
    if !intervals.is_finite() || intervals >= MAX_AXIS_VALUES as f64 {
        return Err(bad(format!(
            "range from {from} to {to} in steps of {step} has {intervals:e} values: at most {MAX_AXIS_VALUES} per axis"
        )));
    }
    // A `to` within a millionth of a step of the grid is on it.
    let n = (intervals + 1e-6).floor() as usize + 1;
    Ok((0..n)
        .map(|k| {
            let v = from + k as f64 * step;
            if integers {
                toml::Value::Integer(v.round() as i64)
            } else {
                toml::Value::Float(round_to_step(v, step))
            }
        })
        .collect())
}

/// `v` without the float noise that adding steps leaves (0.30000000000000004 → 0.3): rounded to
/// 12 significant digits of the step.
pub(super) fn round_to_step(v: f64, step: f64) -> f64 {
    let digits = 12 - step.abs().log10().ceil() as i32;
    let scale = 10f64.powi(digits.clamp(0, 15));
    (v * scale).round() / scale
}
