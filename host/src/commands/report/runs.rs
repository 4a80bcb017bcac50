//! The report's inputs: plan folders (their `results.json`) and MCAP logs, read back into
//! verdict rows and time series.

use super::figures::{Chart, Figure, Series, Style};
use crate::error::HostError;
use crate::log::mcap_stream::{read_messages, Event};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A plan folder's verdicts.
#[derive(Debug, Clone)]
pub struct PlanVerdicts {
    /// The plan's name.
    pub name: String,
    /// Where it was read.
    pub dir: PathBuf,
    /// (step, check, measured, limit, passed).
    pub rows: Vec<(String, String, String, String, bool)>,
}

/// What the command line named.
#[derive(Debug, Default)]
pub struct Inputs {
    /// Plan folders.
    pub plans: Vec<PlanVerdicts>,
    /// MCAP logs.
    pub logs: Vec<PathBuf>,
}

fn bad(path: &Path, why: &str) -> HostError {
    HostError::BadValue {
        option: "DIR|LOG.mcap",
        why: format!("{}: {why}", path.display()),
    }
}

/// Sorts the inputs into plan folders and logs; anything else is bad input.
pub fn gather(inputs: &[PathBuf]) -> Result<Inputs, HostError> {
    let mut out = Inputs::default();
    for p in inputs {
        if p.is_dir() {
            let results = p.join("results.json");
            if results.is_file() {
                out.plans.push(verdicts(&results)?);
            }
            let mut logs: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|source| HostError::Io {
                    path: p.clone(),
                    source,
                })?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| f.extension().is_some_and(|x| x == "mcap"))
                .collect();
            logs.sort();
            if logs.is_empty() && !results.is_file() {
                return Err(bad(p, "a folder without results.json or .mcap logs"));
            }
            out.logs.extend(logs);
        } else if p.extension().is_some_and(|x| x == "mcap") && p.is_file() {
            out.logs.push(p.clone());
        } else {
            return Err(bad(p, "neither a plan folder nor an .mcap log"));
        }
    }
    Ok(out)
}

fn verdicts(path: &Path) -> Result<PlanVerdicts, HostError> {
    let text = std::fs::read_to_string(path).map_err(|source| HostError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(path, &format!("not a results.json: {e}")))?;
    let s = |x: &serde_json::Value| x.as_str().map_or_else(|| x.to_string(), str::to_string);
    let mut rows = Vec::new();
    for step in v["steps"].as_array().into_iter().flatten() {
        for c in step["checks"].as_array().into_iter().flatten() {
            rows.push((
                s(&step["name"]),
                s(&c["check"]),
                s(&c["measured"]),
                s(&c["limit"]),
                c["passed"].as_bool().unwrap_or(false),
            ));
        }
    }
    Ok(PlanVerdicts {
        name: s(&v["plan"]),
        dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
        rows,
    })
}

/// Points kept per series.
const MAX_POINTS: usize = 1500;

/// An open phase, drawn at this resistance.
const OPEN_DRAWN_OHM: f64 = 1000.0;

fn f32_at(data: &[u8], i: usize) -> f64 {
    data.get(4 * i..4 * i + 4).map_or(f64::NAN, |b| {
        f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    })
}

/// A log's ticks, firmware statuses (t, state, faults) and summary JSON.
type LogData = (Vec<Tick>, Vec<(f64, f64, u16)>, String);

fn read_log(path: &Path) -> Result<LogData, HostError> {
    let bytes = std::fs::read(path).map_err(|source| HostError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut plant: Vec<Tick> = Vec::new();
    let mut states: Vec<(f64, f64, u16)> = Vec::new();
    let mut summary = String::new();
    read_messages(&bytes, |e| match e {
        Event::Channel { id, topic } => {
            topics.insert(id, topic.to_string());
        }
        Event::Message(m) => {
            let t = m.log_time_ns as f64 * 1e-9;
            match topics.get(&m.channel_id).map(String::as_str) {
                Some("/plant") => plant.push((
                    t,
                    f32_at(m.data, 6),
                    [f32_at(m.data, 10), f32_at(m.data, 11), f32_at(m.data, 12)],
                    f32_at(m.data, 22),
                )),
                Some("/firmware/status") if m.data.len() >= 3 => {
                    states.push((
                        t,
                        f64::from(m.data[0]),
                        u16::from_le_bytes([m.data[1], m.data[2]]),
                    ));
                }
                Some("/run/summary") => summary = String::from_utf8_lossy(m.data).into_owned(),
                _ => {}
            }
        }
    })
    .map_err(|e| bad(path, &format!("not a readable MCAP log: {e}")))?;
    if plant.is_empty() {
        return Err(bad(path, "the log has no /plant messages to plot"));
    }
    Ok((plant, states, summary))
}

/// The text beside a run's charts: what was plotted, real-time lateness, fail-safe events.
fn notes(ticks: usize, step: usize, summary: &str) -> String {
    let mut paper = format!(
        "{} ticks, plotted every {step}; firmware states 0 Boot, 1 Standby, 2 Active, 3 Fault.",
        ticks
    );
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(summary) {
        if let Some(l) = v.get("loop_lateness_us").filter(|l| !l.is_null()) {
            paper.push_str(&format!(
                " Loop lateness (real time): p50 {} µs, p99 {} µs, max {} µs.",
                l["p50"], l["p99"], l["max"]
            ));
        }
        for ev in v["failsafe_events"].as_array().into_iter().flatten() {
            paper.push_str(&format!(
                " Fail-safe at {} s: {} ({} ms).",
                ev["t_s"], ev["fault"], ev["latency_ms"]
            ));
        }
    }
    paper
}

/// The state as a step line: the first status, one point on each side of every change, the
/// last status (a 100 Hz status stream of a long run, without its thousands of repeats).
fn steps(states: &[(f64, f64, u16)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (i, s) in states.iter().enumerate() {
        let changed = i > 0 && states[i - 1].1 != s.1;
        if changed {
            out.push((s.0, states[i - 1].1));
        }
        if i == 0 || changed || i + 1 == states.len() {
            out.push((s.0, s.1));
        }
    }
    out
}

/// One logged tick: (t, piston speed, R_L of phases a/b/c, load power).
type Tick = (f64, f64, [f64; 3], f64);

/// A logged run's time series.
pub fn time_series(path: &Path) -> Result<Figure, HostError> {
    let (plant, states, summary) = read_log(path)?;
    let step = plant.len().div_ceil(MAX_POINTS).max(1);
    let kept: Vec<_> = plant.iter().step_by(step).collect();
    let series = |name: &str, f: &dyn Fn(&Tick) -> f64| Series {
        name: name.into(),
        points: kept.iter().map(|p| (p.0, f(p))).collect(),
        style: Style::Line,
    };
    let ohm = |x: f64| if x.is_finite() { x } else { OPEN_DRAWN_OHM };
    // Where a fault is first latched (and again after a reset), not every status after it.
    let faults: Vec<(f64, f64)> = states
        .iter()
        .zip(std::iter::once(&(0.0, 0.0, 0u16)).chain(&states))
        .filter(|(s, before)| s.2 != 0 && before.2 == 0)
        .map(|(s, _)| (s.0, s.1))
        .collect();
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let paper = notes(plant.len(), step, &summary);
    let time = |title: &str, y: &str, series: Vec<Series>| Chart {
        title: title.into(),
        x_label: "time (s)".into(),
        y_label: y.into(),
        log_x: false,
        series,
    };
    Ok(Figure {
        id: format!("run-{}", name.trim_end_matches(".mcap")),
        title: format!("Run {name}"),
        paper,
        charts: vec![
            time(
                "Piston speed",
                "piston velocity (m/s)",
                vec![series("piston velocity", &|p| p.1)],
            ),
            time(
                "Load resistance per phase (open drawn at 1000 Ω)",
                "R_L (Ω)",
                vec![
                    series("phase a", &|p| ohm(p.2[0])),
                    series("phase b", &|p| ohm(p.2[1])),
                    series("phase c", &|p| ohm(p.2[2])),
                ],
            ),
            time(
                "Harvested power",
                "load power (W)",
                vec![series("load power", &|p| p.3)],
            ),
            time(
                "Firmware state (faults marked)",
                "state",
                vec![
                    Series {
                        name: "state".into(),
                        points: steps(&states),
                        style: Style::Line,
                    },
                    Series {
                        name: "fault latched".into(),
                        points: faults,
                        style: Style::Points,
                    },
                ],
            ),
        ],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_line_keeps_its_changes_only() {
        let states = [
            (0.0, 1.0, 0),
            (0.01, 1.0, 0),
            (0.02, 2.0, 0),
            (0.03, 2.0, 0),
            (0.04, 3.0, 4),
            (0.05, 3.0, 4),
        ];
        assert_eq!(
            steps(&states),
            [
                (0.0, 1.0),
                (0.02, 1.0),
                (0.02, 2.0),
                (0.04, 2.0),
                (0.04, 3.0),
                (0.05, 3.0)
            ]
        );
        assert_eq!(steps(&[]), []);
        assert_eq!(steps(&[(1.0, 2.0, 0)]), [(1.0, 2.0)]);
    }
}
