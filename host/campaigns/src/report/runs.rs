//! The report's inputs: plan folders (their `results.json`) and MCAP logs, read back into
//! verdict rows and time series.
//!
//! A log may come from anywhere: it is streamed through `recd_log`'s bounded reader (never held
//! whole), and what is kept of it is bounded whatever its length: the plant series' min/max
//! envelopes (`super::envelope`, at most 2 × 750 points each), [`MAX_STATE_CHANGES`] changes of the firmware state,
//! the windows around the first fail-safe events and the distributions (`super::detail`), a
//! summary of at most [`MAX_SUMMARY_BYTES`]. A log whose firmware faulted is read twice: the
//! second time for the plant ticks around its fail-safe events (`super::events` says why). A malformed log is bad input (exit 2, the reason
//! named); a log cut short (a crash) is plotted as far as it goes.

use super::figures::{Chart, Figure, Series, Style};
use crate::error::CampaignError;
use recd_engine::error::HostError;
use recd_engine::log::mcap_stream::{read_messages_from, Event};
use recd_engine::log::topics as table;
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
    /// An FE sweep's table (`case = "fe"`) for the design curves of Fig. 7a.
    pub fe_sweep: Option<PathBuf>,
}

fn bad(path: &Path, why: &str) -> HostError {
    HostError::BadValue {
        option: "DIR|LOG.mcap",
        why: format!("{}: {why}", path.display()),
    }
}

/// Sorts the inputs into plan folders and logs; anything else is bad input.
pub fn gather(inputs: &[PathBuf]) -> Result<Inputs, CampaignError> {
    let mut out = Inputs::default();
    for p in inputs {
        if p.is_dir() {
            let results = p.join("results.json");
            if results.is_file() {
                out.plans.push(verdicts(&results)?);
            }
            let mut logs: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|source| CampaignError::Io {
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
                let (slot, what) = if super::design::is_fe_table(&table)? {
                    (&mut out.fe_sweep, "FE sweep")
                } else {
                    (&mut out.sweep, "sweep")
                };
                if slot.is_some() {
                    return Err(CampaignError::from(bad(
                        p,
                        &format!("a second {what} table (give one {what} folder)"),
                    )));
                }
                *slot = Some(table.clone());
            }
            if logs.is_empty() && !results.is_file() && !table.is_file() {
                return Err(CampaignError::from(bad(
                    p,
                    "a folder without results.json, results.csv or .mcap logs",
                )));
            }
            out.logs.extend(logs);
        } else if p.extension().is_some_and(|x| x == "mcap") && p.is_file() {
            out.logs.push(p.clone());
        } else {
            return Err(CampaignError::from(bad(
                p,
                "neither a plan or sweep folder nor an .mcap log",
            )));
        }
    }
    Ok(out)
}

/// `--out` naming one of the inputs (a log, a plan's `results.json`, a sweep table), by any path
/// or link: refused before anything is read, as the page would replace it.
pub fn refuse_to_overwrite(inputs: &Inputs, out: &Path) -> Result<(), CampaignError> {
    use std::os::unix::fs::MetadataExt;
    let Ok(page) = std::fs::metadata(out) else {
        return Ok(());
    };
    let results: Vec<PathBuf> = inputs
        .plans
        .iter()
        .map(|p| p.dir.join("results.json"))
        .collect();
    for input in inputs
        .logs
        .iter()
        .chain(&results)
        .chain(&inputs.sweep)
        .chain(&inputs.fe_sweep)
    {
        if std::fs::metadata(input).is_ok_and(|m| (m.dev(), m.ino()) == (page.dev(), page.ino())) {
            return Err(CampaignError::from(HostError::BadValue {
                option: "--out",
                why: format!(
                    "{} is an input of the report ({}): the page would replace it",
                    out.display(),
                    input.display()
                ),
            }));
        }
    }
    Ok(())
}

fn verdicts(path: &Path) -> Result<PlanVerdicts, CampaignError> {
    let text = recd_engine::files::read_text(path)?;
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

/// A sweep table's reader and the positions of `names` in its header; a missing column is bad
/// input, `why` saying what needs it.
pub(super) fn sweep_table<const N: usize>(
    path: &Path,
    names: [&str; N],
    why: &str,
) -> Result<(csv::Reader<std::fs::File>, [usize; N]), CampaignError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| bad(path, &e.to_string()))?;
    let header = r.headers().map_err(|e| bad(path, &e.to_string()))?.clone();
    let mut cols = [0; N];
    for (c, name) in cols.iter_mut().zip(names) {
        *c = header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(path, &format!("no `{name}` column ({why})")))?;
    }
    Ok((r, cols))
}

/// Figs. 11–12 from a sweep's table: the mean over its rows (replicates) of the weighted body
/// acceleration, road holding and piston speed per (setup, road, speed). The table needs the
/// columns `road`, `speed` and `setup` (a zipped axis of the dampers, as in
/// `cluster/sweeps/paper-fig11-12.toml`); rows whose case failed are left out.
pub fn ride_from_sweep(path: &Path) -> Result<super::figures::Ride, CampaignError> {
    let (mut r, cols) = sweep_table(
        path,
        [
            "setup",
            "road",
            "speed",
            "rms_weighted_body_accel_mps2",
            "rms_road_holding",
            "rms_piston_speed_mps",
            "error",
        ],
        "Figs. 11-12 need road, speed, setup",
    )?;
    let mut sums: BTreeMap<(String, String, i64), [f64; 4]> = BTreeMap::new();
    for (i, row) in r.records().enumerate() {
        let row = row.map_err(|e| bad(path, &e.to_string()))?;
        if !row[cols[6]].is_empty() {
            continue;
        }
        let num = |k: usize| -> Result<f64, CampaignError> {
            Ok(row[cols[k]].parse().map_err(|_| {
                bad(
                    path,
                    &format!("row {}: `{}` is not a number", i + 2, &row[cols[k]]),
                )
            })?)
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
        return Err(CampaignError::from(bad(path, "no case of the sweep ran")));
    }
    Ok(sums
        .into_iter()
        .map(|(k, e)| (k, (e[0] / e[3], e[1] / e[3], e[2] / e[3])))
        .collect())
}

/// An open phase, drawn at this resistance.
const OPEN_DRAWN_OHM: f64 = 1000.0;

fn f32_at(data: &[u8], i: usize) -> f64 {
    data.get(4 * i..4 * i + 4).map_or(f64::NAN, |b| {
        f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    })
}

/// Longest `/run/summary` message read (a run's is a few kB; its JSON is parsed twice).
const MAX_SUMMARY_BYTES: usize = 1 << 20;

/// Changes of the firmware state drawn per run (a run has a handful; a hostile log could have
/// one per status): later ones are counted, not drawn.
const MAX_STATE_CHANGES: usize = 10_000;

/// What a channel carries, for the report.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Carries {
    Plant,
    FwStatus,
    /// The frames the host sent: STAGE_STATUS among them.
    HostToFirmware,
    Summary,
    Other,
}

/// Plant ticks each side of the largest piston speed drawn at full resolution (1 s at 1 kHz).
const PEAK_HALF_TICKS: usize = 1000;

/// The plant series drawn (piston speed, R_L of phases a/b/c, load power): their envelopes
/// over the whole run, every tick around the largest piston speed, and the run's detail (the
/// ticks around each fail-safe event, the distributions).
struct Plant {
    envelope: super::envelope::Envelope<5>,
    peak: super::envelope::PeakWindow<5>,
    detail: super::detail::Detail,
}

impl Default for Plant {
    fn default() -> Self {
        Self {
            envelope: Default::default(),
            peak: super::envelope::PeakWindow::new(PEAK_HALF_TICKS, 0),
            detail: Default::default(),
        }
    }
}

impl Plant {
    /// One `/plant` message at `t_ns`.
    fn push(&mut self, t_ns: u64, data: &[u8]) {
        let t = t_ns as f64 * 1e-9;
        let speed_mps = f32_at(data, 6);
        let ohm = [f32_at(data, 10), f32_at(data, 11), f32_at(data, 12)];
        let drawn = ohm.map(drawn_ohm);
        let power_w = f32_at(data, 22);
        let values = [speed_mps, drawn[0], drawn[1], drawn[2], power_w];
        self.envelope.push(t, values);
        self.peak.push(t, values);
        self.detail.plant(speed_mps, ohm, power_w);
    }
}

/// The firmware state as a step line, built status by status: the first status, one point on
/// each side of every change, the last status (a 100 Hz status stream of a long run, without
/// its thousands of repeats); and the statuses where a fault is first latched (again after a
/// reset). At most [`MAX_STATE_CHANGES`] changes and latches are drawn.
#[derive(Debug, Default)]
struct StateLine {
    points: Vec<(f64, f64)>,
    faults: Vec<(f64, f64)>,
    /// The last status: (t, state, faults), and whether it is drawn already.
    last: Option<((f64, f64, u16), bool)>,
    changes: usize,
    not_drawn: usize,
}

impl StateLine {
    fn push(&mut self, s: (f64, f64, u16)) {
        let before = self.last.map(|(b, _)| b);
        let changed = before.is_some_and(|b| b.1 != s.1);
        let latched = s.2 != 0 && before.map_or(0, |b| b.2) == 0;
        if changed || latched {
            self.changes += 1;
            if self.changes > MAX_STATE_CHANGES {
                self.not_drawn += 1;
                self.last = Some((s, false));
                return;
            }
        }
        if latched {
            self.faults.push((s.0, s.1));
        }
        if let (true, Some(b)) = (changed, before) {
            self.points.push((s.0, b.1));
        }
        let drawn = before.is_none() || changed;
        if drawn {
            self.points.push((s.0, s.1));
        }
        self.last = Some((s, drawn));
    }

    fn finish(mut self) -> Self {
        if let Some((s, false)) = self.last {
            self.points.push((s.0, s.1));
            self.last = Some((s, true));
        }
        self
    }
}

/// A log's plant ticks (decimated), firmware state, summary JSON, and where it was cut, if it
/// was.
type LogData = (Plant, StateLine, String, Option<String>);

fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>, CampaignError> {
    let file = std::fs::File::open(path).map_err(|source| CampaignError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(std::io::BufReader::with_capacity(64 << 10, file))
}

/// The second reading of a log whose statuses had fail-safe events: the plant ticks, for the
/// windows around them (see `super::events` for why the log is read twice).
fn read_windows(
    path: &Path,
    mut windows: super::events::FaultWindows,
) -> Result<super::events::FaultWindows, CampaignError> {
    // Whether each channel (by id) carries the plant.
    let mut plant: Vec<bool> = Vec::new();
    read_messages_from(
        open(path)?,
        |topic| topic != table::PLANT.name,
        |e| match e {
            Event::Channel { id, topic } => {
                let id = usize::from(id);
                if plant.len() <= id {
                    plant.resize(id + 1, false);
                }
                plant[id] = topic == table::PLANT.name;
            }
            Event::Message(m) if plant.get(usize::from(m.channel_id)) == Some(&true) => {
                let [a, b, c] = [10, 11, 12].map(|k| drawn_ohm(f32_at(m.data, k)));
                windows.plant(m.log_time_ns, [f32_at(m.data, 6), a, b, c]);
            }
            _ => {}
        },
    )
    .map_err(|e| bad(path, &format!("not a readable MCAP log: {e}")))?;
    Ok(windows)
}

/// A logged frame's `hardware_short`, where it is a valid STAGE_STATUS (of any corner). Only
/// a STAGE_STATUS identifier is decoded: the phase frames, a thousand a second, are not.
fn stage_short(data: &[u8]) -> Option<bool> {
    use firmware::protocol::{decode, Corner, Kind, Message};
    let frame = recd_engine::log::ros1::parse_can_frame(data)?;
    let corner = (0..=3)
        .filter_map(Corner::new)
        .find(|c| Kind::from_id(frame.id, *c) == Some(Kind::StageStatus))?;
    match decode(&frame, corner).ok()?.message {
        Message::StageStatus(s) => Some(s.hardware_short),
        _ => None,
    }
}

fn read_log(path: &Path) -> Result<LogData, CampaignError> {
    let mut carries: Vec<Carries> = Vec::new();
    let mut plant = Plant::default();
    let mut states = StateLine::default();
    let mut summary = String::new();
    let mut malformed: Option<String> = None;
    let end = read_messages_from(
        open(path)?,
        |_| false,
        |e| match e {
            Event::Channel { id, topic } => {
                let id = usize::from(id);
                if carries.len() <= id {
                    carries.resize(id + 1, Carries::Other);
                }
                carries[id] = match topic {
                    t if t == table::PLANT.name => Carries::Plant,
                    t if t == table::FW_STATUS.name => Carries::FwStatus,
                    t if t == table::HOST_TO_FIRMWARE.name => Carries::HostToFirmware,
                    t if t == table::RUN_SUMMARY.name => Carries::Summary,
                    _ => Carries::Other,
                };
            }
            Event::Message(m) => {
                let t = m.log_time_ns as f64 * 1e-9;
                match carries.get(usize::from(m.channel_id)) {
                    Some(Carries::Plant) => plant.push(m.log_time_ns, m.data),
                    Some(Carries::FwStatus) if m.data.len() >= 3 => {
                        let faults = u16::from_le_bytes([m.data[1], m.data[2]]);
                        plant.detail.status(m.log_time_ns, m.data[0], faults);
                        states.push((t, f64::from(m.data[0]), faults));
                    }
                    Some(Carries::HostToFirmware) => {
                        if let Some(short) = stage_short(m.data) {
                            plant.detail.stage(m.log_time_ns, short);
                        }
                    }
                    Some(Carries::Summary) if m.data.len() > MAX_SUMMARY_BYTES => {
                        malformed.get_or_insert_with(|| {
                            format!(
                                "its {} message is {} bytes, more than the {MAX_SUMMARY_BYTES} read",
                                table::RUN_SUMMARY.name,
                                m.data.len()
                            )
                        });
                    }
                    Some(Carries::Summary) => {
                        summary = String::from_utf8_lossy(m.data).into_owned()
                    }
                    _ => {}
                }
            }
        },
    )
    .map_err(|e| bad(path, &format!("not a readable MCAP log: {e}")))?;
    if let Some(why) = malformed {
        return Err(CampaignError::from(bad(
            path,
            &format!("not a readable MCAP log: {why}"),
        )));
    }
    Ok((plant, states.finish(), summary, end.truncated))
}

/// The text beside a run's charts: what was plotted, real-time lateness, fail-safe events.
fn notes(ticks: usize, step: usize, summary: &str) -> String {
    let mut paper = format!(
        "{} ticks, each series drawn as its minimum and maximum over every {step} (no tick left out); firmware states 0 Boot, 1 Standby, 2 Active, 3 Fault.",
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

/// The state as a step line (see [`StateLine`]) of a whole list of statuses.
#[cfg(test)]
fn steps(states: &[(f64, f64, u16)]) -> Vec<(f64, f64)> {
    let mut line = StateLine::default();
    for s in states {
        line.push(*s);
    }
    line.finish().points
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

/// `R_L` as drawn: an open phase at [`OPEN_DRAWN_OHM`].
fn drawn_ohm(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        OPEN_DRAWN_OHM
    }
}

/// A logged run's time series.
pub fn time_series(path: &Path) -> Result<Figure, CampaignError> {
    let (plant, states, summary, truncated) = read_log(path)?;
    let ticks = plant.envelope.ticks();
    let (window, peak) = plant.peak.finish();
    let (detail, detail_note) = plant.detail.finish(|w| read_windows(path, w))?;
    let (plant, step) = plant.envelope.finish();
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let mut paper = notes(ticks, step, &summary);
    if ticks == 0 {
        paper.insert_str(
            0,
            "No plant state in this log (a bench log holds the bus frames). ",
        );
    }
    if let Some(cut) = truncated {
        paper.push_str(&format!(
            " The log is cut short ({cut}): drawn as far as it goes."
        ));
    }
    if states.not_drawn > 0 {
        paper.push_str(&format!(
            " The firmware state changed or latched a fault {} more times than drawn (the first {MAX_STATE_CHANGES} are).",
            states.not_drawn
        ));
    }
    paper.push_str(&detail_note);
    // A bench log holds frames, not the plant: only what a log has is drawn.
    let mut charts = plant_charts(plant);
    charts.extend(peak_charts(&window, peak));
    charts.extend(state_chart(states));
    charts.extend(detail);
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
        y_names: &[],
        series,
    }
}

/// Piston speed, R_L per phase, harvested power: each series' min/max envelope.
fn plant_charts(envelopes: [Vec<(f64, f64)>; 5]) -> Vec<Chart> {
    if envelopes[0].is_empty() {
        return Vec::new();
    }
    let [piston, a, b, c, power] = envelopes;
    let series = |name: &str, points| Series {
        name: name.into(),
        points,
        style: Style::Line,
    };
    vec![
        time_chart(
            "Piston speed",
            "piston velocity (m/s)",
            vec![series("piston velocity", piston)],
        ),
        time_chart(
            "Load resistance per phase (open drawn at 1000 Ω)",
            "R_L (Ω)",
            vec![
                series("phase a", a),
                series("phase b", b),
                series("phase c", c),
            ],
        ),
        time_chart(
            "Harvested power",
            "load power (W)",
            vec![series("load power", power)],
        ),
    ]
}

/// Piston speed and R_L per phase at every tick around the largest piston speed.
fn peak_charts(window: &[(f64, [f64; 5])], peak_mps: f64) -> Vec<Chart> {
    if window.len() < 2 {
        return Vec::new();
    }
    let series = |name: &str, k: usize| Series {
        name: name.into(),
        points: window.iter().map(|(t, v)| (*t, v[k])).collect(),
        style: Style::Line,
    };
    let (t0, t1) = (window[0].0, window[window.len() - 1].0);
    let span = format!("{t0:.3}–{t1:.3} s, every tick");
    vec![
        time_chart(
            &format!("Around the largest piston speed, {peak_mps:.3} m/s ({span})"),
            "piston velocity (m/s)",
            vec![series("piston velocity", 0)],
        ),
        time_chart(
            &format!("Load resistance per phase, {span}"),
            "R_L (Ω)",
            vec![
                series("phase a", 1),
                series("phase b", 2),
                series("phase c", 3),
            ],
        ),
    ]
}

/// The firmware state as a step line, faults marked where first latched (and again after a
/// reset), not at every status after.
fn state_chart(states: StateLine) -> Option<Chart> {
    if states.points.is_empty() {
        return None;
    }
    let StateLine { points, faults, .. } = states;
    let mut chart = time_chart(
        "Firmware state (faults marked)",
        "firmware state",
        vec![
            Series {
                name: "state".into(),
                points,
                style: Style::Line,
            },
            Series {
                name: "fault latched".into(),
                points: faults,
                style: Style::Points,
            },
        ],
    );
    chart.y_names = &STATE_NAMES;
    Some(chart)
}

/// The firmware states by their FW_STATUS code (docs/contract.md §3).
pub(super) const STATE_NAMES: [&str; 4] = ["Boot", "Standby", "Active", "Fault"];

/// A real-time run's tick lateness histogram, from the summary at the end of the log.
fn lateness_chart(summary: &str) -> Option<Chart> {
    let bins = lateness_histogram(summary)?;
    Some(Chart {
        title: "Loop lateness (real time)".into(),
        x_label: "tick start after its deadline (µs)".into(),
        y_label: "ticks".into(),
        log_x: false,
        y_names: &[],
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
