//! The report's inputs: plan folders (their `results.json`) and MCAP logs, read back into
//! verdict rows and time series.

use super::figures::{Chart, Figure, Series, Style};
use crate::error::HostError;
use crate::log::mcap_stream::{read_messages, Event};
use crate::log::topics as table;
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
    /// A sweep's table (`recd sweep --out DIR`'s `results.csv`) for Figs. 11–12.
    pub sweep: Option<PathBuf>,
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
            let table = p.join("results.csv");
            if table.is_file() {
                if out.sweep.is_some() {
                    return Err(bad(p, "a second sweep table (give one sweep folder)"));
                }
                out.sweep = Some(table.clone());
            }
            if logs.is_empty() && !results.is_file() && !table.is_file() {
                return Err(bad(
                    p,
                    "a folder without results.json, results.csv or .mcap logs",
                ));
            }
            out.logs.extend(logs);
        } else if p.extension().is_some_and(|x| x == "mcap") && p.is_file() {
            out.logs.push(p.clone());
        } else {
            return Err(bad(p, "neither a plan or sweep folder nor an .mcap log"));
        }
    }
    Ok(out)
}

fn verdicts(path: &Path) -> Result<PlanVerdicts, HostError> {
    let text = crate::files::read_text(path)?;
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

/// Figs. 11–12 from a sweep's table: the mean over its rows (replicates) of the weighted body
/// acceleration, road holding and piston speed per (setup, road, speed). The table needs the
/// columns `road`, `speed` and `setup` (a zipped axis of the dampers, as in
/// `cluster/sweeps/paper-fig11-12.toml`); rows whose case failed are left out.
pub fn ride_from_sweep(path: &Path) -> Result<super::figures::Ride, HostError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| bad(path, &e.to_string()))?;
    let header = r.headers().map_err(|e| bad(path, &e.to_string()))?.clone();
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            bad(
                path,
                &format!("no `{name}` column (Figs. 11-12 need road, speed, setup)"),
            )
        })
    };
    let cols = [
        col("setup")?,
        col("road")?,
        col("speed")?,
        col("rms_weighted_body_accel_mps2")?,
        col("rms_road_holding")?,
        col("rms_piston_speed_mps")?,
        col("error")?,
    ];
    let mut sums: BTreeMap<(String, String, i64), [f64; 4]> = BTreeMap::new();
    for (i, row) in r.records().enumerate() {
        let row = row.map_err(|e| bad(path, &e.to_string()))?;
        if !row[cols[6]].is_empty() {
            continue;
        }
        let num = |k: usize| -> Result<f64, HostError> {
            row[cols[k]].parse().map_err(|_| {
                bad(
                    path,
                    &format!("row {}: `{}` is not a number", i + 2, &row[cols[k]]),
                )
            })
        };
        let key = (
            row[cols[0]].to_string(),
            row[cols[1]].to_string(),
            num(2)?.round() as i64,
        );
        let e = sums.entry(key).or_default();
        e[0] += num(3)?;
        e[1] += num(4)?;
        e[2] += num(5)?;
        e[3] += 1.0;
    }
    if sums.is_empty() {
        return Err(bad(path, "no case of the sweep ran"));
    }
    Ok(sums
        .into_iter()
        .map(|(k, e)| (k, (e[0] / e[3], e[1] / e[3], e[2] / e[3])))
        .collect())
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
                Some(name) if name == table::PLANT.name => plant.push((
                    t,
                    f32_at(m.data, 6),
                    [f32_at(m.data, 10), f32_at(m.data, 11), f32_at(m.data, 12)],
                    f32_at(m.data, 22),
                )),
                Some(name) if name == table::FW_STATUS.name && m.data.len() >= 3 => {
                    states.push((
                        t,
                        f64::from(m.data[0]),
                        u16::from_le_bytes([m.data[1], m.data[2]]),
                    ));
                }
                Some(name) if name == table::RUN_SUMMARY.name => {
                    summary = String::from_utf8_lossy(m.data).into_owned()
                }
                _ => {}
            }
        }
    })
    .map_err(|e| bad(path, &format!("not a readable MCAP log: {e}")))?;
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

/// The summary's lateness histogram (`loop_lateness_histogram_us`), when it has bins.
fn lateness_histogram(summary: &str) -> Option<Vec<(f64, f64)>> {
    let v: serde_json::Value = serde_json::from_str(summary).ok()?;
    let bins: Vec<(f64, f64)> = v
        .get("loop_lateness_histogram_us")?
        .as_array()?
        .iter()
        .filter_map(|b| Some((b.get(0)?.as_f64()?, b.get(1)?.as_f64()?)))
        .collect();
    (!bins.is_empty()).then_some(bins)
}

/// One logged tick: (t, piston speed, R_L of phases a/b/c, load power).
type Tick = (f64, f64, [f64; 3], f64);

/// A logged run's time series.
pub fn time_series(path: &Path) -> Result<Figure, HostError> {
    let (plant, states, summary) = read_log(path)?;
    let step = plant.len().div_ceil(MAX_POINTS).max(1);
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let mut paper = notes(plant.len(), step, &summary);
    if plant.is_empty() {
        paper.insert_str(
            0,
            "No plant state in this log (a bench log holds the bus frames). ",
        );
    }
    // A bench log holds frames, not the plant: only what a log has is drawn.
    let mut charts = plant_charts(&plant, step);
    charts.extend(state_chart(&states));
    charts.extend(lateness_chart(&summary));
    Ok(Figure {
        id: format!("run-{}", name.trim_end_matches(".mcap")),
        title: format!("Run {name}"),
        paper,
        charts,
    })
}

fn time_chart(title: &str, y: &str, series: Vec<Series>) -> Chart {
    Chart {
        title: title.into(),
        x_label: "time (s)".into(),
        y_label: y.into(),
        log_x: false,
        series,
    }
}

/// Piston speed, R_L per phase, harvested power: every `step`-th tick.
fn plant_charts(plant: &[Tick], step: usize) -> Vec<Chart> {
    if plant.is_empty() {
        return Vec::new();
    }
    let kept: Vec<&Tick> = plant.iter().step_by(step).collect();
    let series = |name: &str, f: &dyn Fn(&Tick) -> f64| Series {
        name: name.into(),
        points: kept.iter().map(|p| (p.0, f(p))).collect(),
        style: Style::Line,
    };
    let ohm = |x: f64| if x.is_finite() { x } else { OPEN_DRAWN_OHM };
    vec![
        time_chart(
            "Piston speed",
            "piston velocity (m/s)",
            vec![series("piston velocity", &|p| p.1)],
        ),
        time_chart(
            "Load resistance per phase (open drawn at 1000 Ω)",
            "R_L (Ω)",
            vec![
                series("phase a", &|p| ohm(p.2[0])),
                series("phase b", &|p| ohm(p.2[1])),
                series("phase c", &|p| ohm(p.2[2])),
            ],
        ),
        time_chart(
            "Harvested power",
            "load power (W)",
            vec![series("load power", &|p| p.3)],
        ),
    ]
}

/// The firmware state as a step line, faults marked where first latched (and again after a
/// reset), not at every status after.
fn state_chart(states: &[(f64, f64, u16)]) -> Option<Chart> {
    if states.is_empty() {
        return None;
    }
    let faults: Vec<(f64, f64)> = states
        .iter()
        .zip(std::iter::once(&(0.0, 0.0, 0u16)).chain(states))
        .filter(|(s, before)| s.2 != 0 && before.2 == 0)
        .map(|(s, _)| (s.0, s.1))
        .collect();
    Some(time_chart(
        "Firmware state (faults marked)",
        "state",
        vec![
            Series {
                name: "state".into(),
                points: steps(states),
                style: Style::Line,
            },
            Series {
                name: "fault latched".into(),
                points: faults,
                style: Style::Points,
            },
        ],
    ))
}

/// A real-time run's tick lateness histogram, from the summary at the end of the log.
fn lateness_chart(summary: &str) -> Option<Chart> {
    let bins = lateness_histogram(summary)?;
    Some(Chart {
        title: "Loop lateness (real time)".into(),
        x_label: "tick start after its deadline (µs)".into(),
        y_label: "ticks".into(),
        log_x: false,
        series: vec![Series {
            name: "ticks per 1 µs bin".into(),
            points: bins,
            style: Style::Points,
        }],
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
