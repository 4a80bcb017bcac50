//! A plan step's checks: one line of text each, parsed when the plan is read, evaluated on the
//! step's JSON summary.
//!
//! ```text
//! rms_road_holding < 1                      # <, <=, >, >=, ==, != against a number
//! rms_piston_speed_mps = 0.135 ± 10%        # within a relative (%) or absolute (± 0.01) band
//! mean_load_power_w in 10..25               # inclusive range
//! loop_lateness_us.p99 < 200                # a field of an object key
//! failsafe e2e <= 10 ms                     # a fail-safe event whose fault includes e2e, latency ≤ 10 ms
//! failsafe only e2e+sensor_timeout          # at least one event, and every event's faults among these
//! failsafe none                             # no fail-safe event
//! ```
//!
//! `±` may be written `+-`. A fault name is one of the firmware's (`sensor_timeout`, `e2e`, …)
//! or the stage's `stage_timeout`; an event's fault is the `+`-joined set the run reports.

use serde_json::Value;

/// Comparison operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
    /// `!=`
    Ne,
}

impl Op {
    const ALL: [(&'static str, Op); 6] = [
        ("<=", Op::Le),
        (">=", Op::Ge),
        ("==", Op::Eq),
        ("!=", Op::Ne),
        ("<", Op::Lt),
        (">", Op::Gt),
    ];

    fn holds(self, a: f64, b: f64) -> bool {
        match self {
            Op::Lt => a < b,
            Op::Le => a <= b,
            Op::Gt => a > b,
            Op::Ge => a >= b,
            Op::Eq => a == b,
            Op::Ne => a != b,
        }
    }

    fn text(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, o)| *o == self)
            .map_or("?", |(t, _)| t)
    }
}

/// One check.
#[derive(Debug, Clone, PartialEq)]
pub enum Check {
    /// `KEY OP LIMIT`.
    Compare {
        /// Summary key (dotted for an object's field).
        key: String,
        /// Operator.
        op: Op,
        /// Limit.
        limit: f64,
    },
    /// `KEY = TARGET ± TOL[%]` or `KEY in LO..HI`: `lo ≤ value ≤ hi`.
    Band {
        /// Summary key.
        key: String,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
        /// The band as written (`0.135 ± 10%`).
        text: String,
    },
    /// `failsafe FAULT OP MS ms`: an event with this fault, its latency compared.
    Latency {
        /// Fault name.
        fault: String,
        /// Operator.
        op: Op,
        /// Limit, ms.
        limit_ms: f64,
    },
    /// `failsafe only A+B`: every event's faults among these.
    Only {
        /// Fault names.
        faults: Vec<String>,
    },
    /// `failsafe none`.
    None,
}

/// The names a `failsafe` check may use.
pub fn fault_names() -> Vec<&'static str> {
    let mut names: Vec<&str> = firmware::Faults::NAMES.iter().map(|(_, n)| *n).collect();
    names.push("stage_timeout");
    names
}

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("`{}` is not a number", s.trim()))
}

fn fault(name: &str) -> Result<String, String> {
    let names = fault_names();
    if names.contains(&name) {
        Ok(name.to_string())
    } else {
        Err(format!(
            "`{name}` is not a fault name ({})",
            names.join(", ")
        ))
    }
}

impl Check {
    /// Parses one check; `keys` are the summary keys the step produces.
    pub fn parse(text: &str, keys: &[&str], kind: &str) -> Result<Self, String> {
        let text = text.trim();
        let key_ok = |key: &str| -> Result<String, String> {
            let top = key.split('.').next().unwrap_or(key);
            if keys.contains(&top) {
                Ok(key.to_string())
            } else if super::plan::all_keys().contains(&top) {
                Err(format!(
                    "a limit on `{top}`: a `{kind}` step does not produce it"
                ))
            } else {
                Err(format!(
                    "unknown summary key `{top}` (a `{kind}` step has: {})",
                    keys.join(", ")
                ))
            }
        };
        if let Some(rest) = text.strip_prefix("failsafe ") {
            return parse_failsafe(rest.trim());
        }
        if let Some((key, range)) = text.split_once(" in ") {
            let (lo, hi) = range
                .split_once("..")
                .ok_or_else(|| format!("`{range}`: a range is LO..HI"))?;
            let (lo, hi) = (number(lo)?, number(hi)?);
            if lo > hi {
                return Err(format!("range {lo}..{hi}: LO above HI"));
            }
            return Ok(Check::Band {
                key: key_ok(key.trim())?,
                lo,
                hi,
                text: range.trim().to_string(),
            });
        }
        let normalised = text.replace("+-", "±");
        if let Some((lhs, tol)) = normalised.split_once('±') {
            let (key, target) = lhs
                .split_once('=')
                .ok_or_else(|| "expected `KEY = TARGET ± TOL[%]`".to_string())?;
            let target = number(target)?;
            let tol = tol.trim();
            let abs = match tol.strip_suffix('%') {
                Some(p) => number(p)?.abs() / 100.0 * target.abs(),
                None => number(tol)?.abs(),
            };
            return Ok(Check::Band {
                key: key_ok(key.trim())?,
                lo: target - abs,
                hi: target + abs,
                text: format!("{target} ± {tol}"),
            });
        }
        for (t, op) in Op::ALL {
            if let Some((key, limit)) = text.split_once(t) {
                return Ok(Check::Compare {
                    key: key_ok(key.trim())?,
                    op,
                    limit: number(limit)?,
                });
            }
        }
        Err("expected `KEY OP NUMBER`, `KEY = T ± TOL[%]`, `KEY in LO..HI` or `failsafe …`".into())
    }

    /// Evaluates the check on a step's summary.
    pub fn evaluate(&self, summary: &Value) -> Outcome {
        match self {
            Check::Compare { key, op, limit } => {
                let v = lookup(summary, key);
                Outcome {
                    measured: show(v),
                    limit: format!("{} {limit}", op.text()),
                    passed: v
                        .and_then(Value::as_f64)
                        .is_some_and(|x| op.holds(x, *limit)),
                }
            }
            Check::Band { key, lo, hi, text } => {
                let v = lookup(summary, key);
                Outcome {
                    measured: show(v),
                    limit: format!("{text} ({}..{})", short(*lo), short(*hi)),
                    passed: v
                        .and_then(Value::as_f64)
                        .is_some_and(|x| (*lo..=*hi).contains(&x)),
                }
            }
            Check::Latency {
                fault,
                op,
                limit_ms,
            } => {
                let hit = events(summary)
                    .into_iter()
                    .find(|(faults, _)| faults.iter().any(|f| f == fault));
                Outcome {
                    measured: hit.as_ref().map_or_else(
                        || format!("no {fault} event ({})", describe(summary)),
                        |(f, l)| format!("{} after {l} ms", f.join("+")),
                    ),
                    limit: format!("{fault} {} {limit_ms} ms", op.text()),
                    passed: hit.is_some_and(|(_, l)| op.holds(l, *limit_ms)),
                }
            }
            Check::Only { faults } => {
                let events = events(summary);
                let other = events
                    .iter()
                    .flat_map(|(f, _)| f)
                    .find(|f| !faults.contains(f));
                Outcome {
                    measured: describe(summary),
                    limit: format!("only {}", faults.join("+")),
                    passed: !events.is_empty() && other.is_none(),
                }
            }
            Check::None => Outcome {
                measured: describe(summary),
                limit: "no event".into(),
                passed: events(summary).is_empty(),
            },
        }
    }
}

/// A check's result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Outcome {
    /// What the step measured.
    pub measured: String,
    /// The limit, as text.
    pub limit: String,
    /// Whether it holds.
    pub passed: bool,
}

/// `failsafe none`, `failsafe only FAULTS`, `failsafe FAULT OP MS ms`.
fn parse_failsafe(rest: &str) -> Result<Check, String> {
    if rest == "none" {
        return Ok(Check::None);
    }
    if let Some(list) = rest.strip_prefix("only ") {
        let faults = list
            .split(['+', ',', ' '])
            .filter(|f| !f.is_empty())
            .map(fault)
            .collect::<Result<Vec<_>, _>>()?;
        return Ok(Check::Only { faults });
    }
    let (name, cond) = rest.split_once(' ').ok_or_else(|| {
        "expected `failsafe FAULT <= MS ms`, `failsafe only FAULTS` or `failsafe none`".to_string()
    })?;
    let (op, limit) = op_and_rest(cond)?;
    let limit = limit
        .trim()
        .strip_suffix("ms")
        .ok_or_else(|| format!("`{cond}`: a latency limit is in ms (`<= 10 ms`)"))?;
    Ok(Check::Latency {
        fault: fault(name)?,
        op,
        limit_ms: number(limit)?,
    })
}

/// A bound without the float noise of its arithmetic (0.12150000000000001 → 0.1215).
fn short(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(12 - x.abs().log10().ceil() as i32);
    (x * scale).round() / scale
}

fn op_and_rest(s: &str) -> Result<(Op, &str), String> {
    let s = s.trim();
    Op::ALL
        .iter()
        .find_map(|(t, op)| s.strip_prefix(t).map(|rest| (*op, rest)))
        .ok_or_else(|| format!("`{s}`: expected an operator (<, <=, >, >=, ==, !=)"))
}

fn lookup<'a>(summary: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(summary, |v, k| v.get(k))
}

fn show(v: Option<&Value>) -> String {
    match v {
        None | Some(Value::Null) => "null".into(),
        Some(v) => v.to_string(),
    }
}

/// The run's fail-safe events as (fault names, latency ms).
fn events(summary: &Value) -> Vec<(Vec<String>, f64)> {
    summary
        .get("failsafe_events")
        .and_then(Value::as_array)
        .map(|evs| {
            evs.iter()
                .map(|e| {
                    let faults = e
                        .get("fault")
                        .and_then(Value::as_str)
                        .unwrap_or_default()
                        .split('+')
                        .map(str::to_string)
                        .collect();
                    (
                        faults,
                        e.get("latency_ms")
                            .and_then(Value::as_f64)
                            .unwrap_or(f64::NAN),
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

fn describe(summary: &Value) -> String {
    let evs = events(summary);
    if evs.is_empty() {
        return "no event".into();
    }
    evs.iter()
        .map(|(f, l)| format!("{} after {l} ms", f.join("+")))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEYS: &[&str] = &["rms_road_holding", "failsafe_events", "loop_lateness_us"];

    fn parse(t: &str) -> Result<Check, String> {
        Check::parse(t, KEYS, "sim")
    }

    #[test]
    fn checks_parse_to_their_limits() {
        assert_eq!(
            parse("rms_road_holding < 1"),
            Ok(Check::Compare {
                key: "rms_road_holding".into(),
                op: Op::Lt,
                limit: 1.0
            })
        );
        let Ok(Check::Band { lo, hi, .. }) = parse("rms_road_holding = 0.5 ± 10%") else {
            panic!("band");
        };
        assert!(
            (lo - 0.45).abs() < 1e-12 && (hi - 0.55).abs() < 1e-12,
            "{lo} {hi}"
        );
        let Ok(Check::Band { lo, hi, .. }) = parse("rms_road_holding = 0.5 +- 0.1") else {
            panic!("band");
        };
        assert!((lo - 0.4).abs() < 1e-12 && (hi - 0.6).abs() < 1e-12);
        assert!(
            matches!(parse("rms_road_holding in 0.1..0.2"), Ok(Check::Band { lo, hi, .. }) if lo == 0.1 && hi == 0.2)
        );
        assert_eq!(
            parse("failsafe e2e <= 10 ms"),
            Ok(Check::Latency {
                fault: "e2e".into(),
                op: Op::Le,
                limit_ms: 10.0
            })
        );
        assert_eq!(
            parse("failsafe only e2e+sensor_timeout"),
            Ok(Check::Only {
                faults: vec!["e2e".into(), "sensor_timeout".into()]
            })
        );
        assert_eq!(parse("failsafe none"), Ok(Check::None));
        assert!(matches!(
            parse("loop_lateness_us.p99 < 200"),
            Ok(Check::Compare { .. })
        ));
    }

    #[test]
    fn bad_checks_say_why() {
        for (t, why) in [
            ("rms_speed < 1", "unknown summary key `rms_speed`"),
            ("mismatches == 0", "a `sim` step does not produce it"),
            ("rms_road_holding < one", "not a number"),
            ("rms_road_holding in 2..1", "LO above HI"),
            ("failsafe crc <= 10 ms", "not a fault name"),
            ("failsafe e2e <= 10", "in ms"),
            ("rms_road_holding", "expected"),
        ] {
            let e = parse(t).expect_err(t);
            assert!(e.contains(why), "{t}: {e}");
        }
    }

    #[test]
    fn checks_judge_the_summary() {
        let s = serde_json::json!({
            "rms_road_holding": 0.3,
            "loop_lateness_us": null,
            "failsafe_events": [{"t_s": 5.004, "fault": "sensor_timeout+e2e", "latency_ms": 4.0}],
        });
        let pass = |t: &str| parse(t).expect(t).evaluate(&s).passed;
        assert!(pass("rms_road_holding < 1"));
        assert!(!pass("rms_road_holding > 1"));
        assert!(pass("rms_road_holding = 0.3 ± 1%"));
        assert!(!pass("rms_road_holding = 0.4 ± 10%"));
        assert!(pass("failsafe e2e <= 10 ms"));
        assert!(!pass("failsafe e2e <= 3 ms"));
        assert!(!pass("failsafe overvoltage <= 10 ms"));
        assert!(pass("failsafe only e2e+sensor_timeout"));
        assert!(!pass("failsafe only e2e"));
        assert!(!pass("failsafe none"));
        // A null is no number: the check fails and says so.
        let o = parse("loop_lateness_us.p99 < 200")
            .expect("check")
            .evaluate(&s);
        assert_eq!((o.passed, o.measured.as_str()), (false, "null"));
    }
}
