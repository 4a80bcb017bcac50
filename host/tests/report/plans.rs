//! The reports of the shipped plans (`plans/paper.toml`, `plans/faults.toml`), checked against
//! the logs' own messages (read here with `recd_log::messages`) and the plans' `results.json`,
//! and looked at in headless Chromium: every chart's data inside its axes and clear of its
//! legend, screenshots kept in `target/report-screenshots/`.

use super::common::{recd, s, temp_dir, text};
use super::{browse, verdict_rows, Charts};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A shipped plan's results folder, its report page and the page's data folder.
pub struct Shipped {
    results: PathBuf,
    page: PathBuf,
    data: PathBuf,
}

/// The log of the paper plan that the tests read (the others, 100 MB or more each, are removed
/// once the page is made).
const PAPER_LOG: &str = "04-c-at-35-km-h-harvest.mcap";

/// Runs `plans/<plan>.toml` and reports it, once per test binary.
fn shipped(plan: &'static str) -> &'static Shipped {
    static PAPER: OnceLock<Shipped> = OnceLock::new();
    static FAULTS: OnceLock<Shipped> = OnceLock::new();
    let cell = if plan == "paper" { &PAPER } else { &FAULTS };
    cell.get_or_init(|| {
        let dir = temp_dir("report-plans", plan);
        let toml = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../plans/{plan}.toml"));
        let results = dir.join("results");
        let o = recd(&["test", s(&toml), "--out", s(&results)]);
        assert!(o.status.success(), "{plan}: {}", text(&o));
        let page = dir.join(format!("{plan}.html"));
        let started = std::time::Instant::now();
        let o = recd(&["report", s(&results), "--out", s(&page), "--json"]);
        assert!(o.status.success(), "{plan}: {}", text(&o));
        eprintln!(
            "report of {plan}: {} ({:.2} s)",
            String::from_utf8_lossy(&o.stdout).replace('\n', " "),
            started.elapsed().as_secs_f64()
        );
        if plan == "paper" {
            for e in std::fs::read_dir(&results).expect("results").flatten() {
                let name = e.file_name();
                if name.to_string_lossy().ends_with(".mcap") && name != PAPER_LOG {
                    std::fs::remove_file(e.path()).expect("remove log");
                }
            }
        }
        Shipped {
            results,
            data: dir.join(format!("{plan}-data")),
            page,
        }
    })
}

/// `chart → series → points` of a CSV of the report's data folder.
fn csv_of(path: &Path) -> Charts {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Charts::new();
    for row in r.records() {
        let row = row.expect("row");
        let (x, y): (f64, f64) = (row[2].parse().expect("x"), row[3].parse().expect("y"));
        out.entry(row[0].to_string())
            .or_default()
            .entry(row[1].to_string())
            .or_default()
            .push((x, y));
    }
    out
}

/// What a run log holds, read independently of the report: the plant ticks (µs, piston speed,
/// R_L a/b/c, load power) and the firmware statuses (µs, state, fault bits), each in time order.
#[derive(Default)]
struct Log {
    ticks: Vec<(u64, f64, [f64; 3], f64)>,
    statuses: Vec<(u64, u8, u16)>,
    /// Each STAGE_STATUS the host sent: (time, `hardware_short`).
    stage: Vec<(u64, bool)>,
}

fn read(log: &Path) -> Log {
    use recd_log::messages::Message;
    let mut out = Log::default();
    recd_log::messages::for_each(std::fs::File::open(log).expect("log"), |m| match m {
        Message::Plant { t_us, state } => out.ticks.push((
            t_us,
            f64::from(state.piston_velocity_mps),
            state.load_ohm.map(f64::from),
            f64::from(state.load_power_w),
        )),
        Message::Frame {
            t_us,
            dir: recd_log::Dir::HostToFirmware,
            frame,
        } => {
            let corner = firmware::protocol::Corner::new(0).expect("corner 0");
            if let Ok(d) = firmware::protocol::decode(&frame, corner) {
                if let firmware::protocol::Message::StageStatus(st) = d.message {
                    out.stage.push((t_us, st.hardware_short));
                }
            }
        }
        Message::Other { t_us, topic, data } if topic == "/firmware/status" && data.len() >= 3 => {
            out.statuses
                .push((t_us, data[0], u16::from_le_bytes([data[1], data[2]])))
        }
        _ => {}
    })
    .expect("reads");
    out.ticks.sort_by_key(|t| t.0);
    out.statuses.sort_by_key(|t| t.0);
    out.stage.sort_by_key(|t| t.0);
    out
}

/// The stage's own shorts: a STAGE_STATUS with `hardware_short` after one without, more than
/// 1 s from every firmware fault event (those are the same event).
fn stage_events(stage: &[(u64, bool)], faults: &[(u64, u16)]) -> Vec<u64> {
    stage
        .windows(2)
        .filter(|w| w[1].1 && !w[0].1)
        .map(|w| w[1].0)
        .filter(|t| faults.iter().all(|f| f.0.abs_diff(*t) > 1_000_000))
        .collect()
}

/// The statuses that turn to Fault (state 3) from another state, or start in it.
fn fault_events(statuses: &[(u64, u8, u16)]) -> Vec<(u64, u16)> {
    let mut before = None;
    let mut out = Vec::new();
    for &(t, state, bits) in statuses {
        if state == 3 && before != Some(3) {
            out.push((t, bits));
        }
        before = Some(state);
    }
    out
}

/// The series `name` of the chart whose title starts with `title`.
fn series<'a>(f: &'a Charts, title: &str, name: &str) -> &'a [(f64, f64)] {
    f.iter()
        .filter(|(k, _)| k.starts_with(title))
        .find_map(|(_, s)| s.get(name))
        .unwrap_or_else(|| panic!("no `{name}` in `{title}…` among {:?}", f.keys()))
}

/// The fault plan's report draws each fail-safe event at every tick (issue 27): for every run,
/// as many windows as its log's statuses turn to Fault, each titled with the status's time, the
/// fault the run's summary names and the status's bits, and as many again as the stage's own
/// shorts far from those (the dead firmware's runs, which send no Fault status); its piston speed
/// and R_L are the log's plant ticks within 1 s of that status, one for one, and its state at
/// each tick the state of the last status at or before it, unknown (NaN) where that is over
/// 50 ms old.
#[test]
fn each_fail_safe_event_is_drawn_at_every_tick_around_its_status() {
    let r = shipped("faults");
    let json: serde_json::Value = serde_json::from_slice(
        &std::fs::read(r.results.join("results.json")).expect("results.json"),
    )
    .expect("json");
    let html = std::fs::read_to_string(&r.page).expect("page");
    let mut with_windows = 0;
    for step in json["steps"].as_array().expect("steps") {
        let log = PathBuf::from(step["log"].as_str().expect("log"));
        let Log {
            ticks,
            statuses,
            stage,
        } = read(&log);
        let events = fault_events(&statuses);
        let shorts = stage_events(&stage, &events);
        let stem = log
            .file_stem()
            .expect("stem")
            .to_string_lossy()
            .into_owned();
        let f = csv_of(&r.data.join(format!("run-{stem}.csv")));
        let drawn = f.keys().filter(|k| k.starts_with("Fail-safe ")).count();
        let all = events.len() + shorts.len();
        assert_eq!(drawn, 3 * all.min(8), "{stem}: {events:?} {shorts:?}");
        with_windows += usize::from(all > 0);
        // In time order, as the report finds them (no run here has more than 8).
        let mut each: Vec<(u64, Option<u16>)> = events.iter().map(|e| (e.0, Some(e.1))).collect();
        each.extend(shorts.iter().map(|t| (*t, None)));
        each.sort_by_key(|e| e.0);
        for (k, (t_us, bits)) in each.iter().enumerate() {
            let head = format!("Fail-safe {} at {:.3} s: ", k + 1, *t_us as f64 * 1e-6);
            let title = f.keys().find(|t| t.starts_with(&head)).expect(&head);
            let named = match bits {
                Some(bits) => {
                    let fault = step["summary"]["failsafe_events"][0]["fault"]
                        .as_str()
                        .expect("the summary's fault");
                    format!("{fault} (0x{bits:04x})")
                }
                None => "stage short".to_string(),
            };
            assert!(title.contains(&named), "{title}");
            assert!(html.contains(&head), "{head} not on the page");
            let near: Vec<_> = ticks
                .iter()
                .filter(|p| p.0.abs_diff(*t_us) <= 1_000_000)
                .collect();
            let speed = series(&f, &head, "piston velocity");
            let phase_c = series(&f, &head, "phase c");
            let state = series(&f, &head, "state");
            assert_eq!(speed.len(), near.len(), "{head}");
            assert!(near.len() > 1500, "{head}: {} ticks", near.len());
            for (((got, c), st), want) in speed.iter().zip(phase_c).zip(state).zip(&near) {
                let t = want.0 as f64 * 1e-6;
                assert!(
                    (got.0 - t).abs() < 1e-9 && got.1 == want.1,
                    "{got:?} vs {want:?}"
                );
                let drawn_c = if want.2[2].is_finite() {
                    want.2[2]
                } else {
                    1000.0
                };
                assert!(
                    (c.0 - t).abs() < 1e-9 && c.1 == drawn_c,
                    "{c:?} vs {want:?}"
                );
                let last = statuses
                    .iter()
                    .rev()
                    .find(|s| s.0 <= want.0)
                    .expect("a status");
                // A status over 50 ms old (5 status periods) leaves the state unknown.
                if want.0 - last.0 > 50_000 {
                    assert!(st.1.is_nan(), "state at {t} s: {}", st.1);
                } else {
                    assert_eq!(st.1, f64::from(last.1), "state at {t} s");
                }
            }
        }
    }
    // Every fault kind at two onsets; the dead firmware's by the stage's own short.
    assert_eq!(with_windows, 18);
}

/// The R_L classes of the report's occupancy chart, by their lower edges (Ω): short circuit is
/// 0 Ω exactly, open is ∞; each class holds `[lower, next lower)`.
fn rl_class(ohm: f64) -> usize {
    const LOWER_OHM: [f64; 10] = [0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0];
    if ohm == 0.0 {
        0
    } else if ohm == f64::INFINITY {
        11
    } else {
        LOWER_OHM.iter().filter(|&&l| ohm >= l).count()
    }
}

/// A histogram's bars against a count of `values` in each `[edge, edge + width)`, the width
/// being the bars' spacing: every share within 1e-9 % of the count's, and every value in a bar.
fn check_histogram(what: &str, bars: &[(f64, f64)], values: &[f64]) {
    assert!(bars.len() >= 2, "{what}: {bars:?}");
    let w = bars[1].0 - bars[0].0;
    let n = values.len() as f64;
    let mut counted = 0;
    for (edge, share) in bars {
        let c = values
            .iter()
            .filter(|v| **v >= *edge && **v < edge + w)
            .count();
        counted += c;
        assert!(
            (share - 100.0 * c as f64 / n).abs() < 1e-9,
            "{what}: bin {edge}: {share} % vs {c} of {n}"
        );
    }
    assert_eq!(counted, values.len(), "{what}: values outside the bars");
    let sum: f64 = bars.iter().map(|b| b.1).sum();
    assert!((sum - 100.0).abs() < 1e-9, "{what}: {sum} %");
}

/// The distributions (issue 27) are the log's own counts: each phase's R_L occupancy shares
/// sum to 100 % and match the share of the log's plant ticks in each class, counted here; the
/// load-power and piston-speed histograms hold every tick, each bar the share of the ticks in
/// its bin. On a run of each shipped plan (the paper's harvest run, whose power is the paper's
/// result, and a fault run, whose R_L is shorted after its event).
#[test]
fn the_distributions_are_the_logs_own_counts() {
    for (plan, log) in [("paper", PAPER_LOG), ("faults", "07-crc-at-2-s.mcap")] {
        let r = shipped(plan);
        let Log { ticks, .. } = read(&r.results.join(log));
        assert!(ticks.len() >= 3000, "{log}: {} ticks", ticks.len());
        let stem = log.trim_end_matches(".mcap");
        let f = csv_of(&r.data.join(format!("run-{stem}.csv")));
        for (k, phase) in ["phase a", "phase b", "phase c"].iter().enumerate() {
            let dots = series(&f, "R_L occupancy per phase", phase);
            assert_eq!(dots.len(), 12, "{log} {phase}");
            let mut sum = 0.0;
            for (share, y) in dots {
                let class = y.round() as usize;
                let c = ticks.iter().filter(|t| rl_class(t.2[k]) == class).count();
                let want = 100.0 * c as f64 / ticks.len() as f64;
                assert!(
                    (share - want).abs() < 1e-9,
                    "{log} {phase} class {class}: {share} vs {want}"
                );
                sum += share;
            }
            assert!((sum - 100.0).abs() < 1e-9, "{log} {phase}: {sum} %");
        }
        let power: Vec<f64> = ticks.iter().map(|t| t.3).collect();
        let speed: Vec<f64> = ticks.iter().map(|t| t.1).collect();
        let bars = |title| {
            let c = f.iter().find(|(k, _)| k.starts_with(title)).expect(title).1;
            assert_eq!(c.len(), 1, "{title}");
            c.values().next().expect("a series").clone()
        };
        check_histogram(log, &bars("Load power distribution"), &power);
        check_histogram(log, &bars("Piston speed distribution"), &speed);
        let html = std::fs::read_to_string(&r.page).expect("page");
        for axis in [
            "load power (W)",
            "piston velocity (m/s)",
            "share of time (%)",
            "R_L class (Ω)",
        ] {
            assert!(html.contains(axis), "no axis `{axis}`");
        }
    }
}

/// What the in-page checker (`probe.js`) measured of one chart: its caption, its data elements
/// and their points, its legend's elements (marks and names), how many points lie outside the
/// axes' frame or inside a legend element's box, and the frame (x0, y0, x1, y1, px).
#[derive(serde::Deserialize, Debug)]
struct Measured {
    title: String,
    data: usize,
    points: usize,
    legend: usize,
    marks: usize,
    outside: usize,
    overlap: usize,
    frame: [f64; 4],
}

/// A chart the checker must flag: the page's first chart with a point drawn after its data,
/// right of the axes and on its legend's first name.
fn planted(html: &str) -> String {
    let first = html
        .split("<svg")
        .nth(1)
        .and_then(|s| s.split("</svg>").next())
        .expect("a chart");
    format!("<svg{first}<circle cx=\"600\" cy=\"48\" r=\"4\" fill=\"#D62728\"/></svg>")
}

/// Each chart of the page `page` as Chromium lays it out (`probe.js`, run in the page, writes
/// its findings into the DOM; `--dump-dom` returns them), the planted chart last.
fn measure(page: &Path) -> Vec<Measured> {
    let html = std::fs::read_to_string(page).expect("page");
    let probe = page.with_file_name("probe.html");
    let script = include_str!("probe.js");
    let planted = planted(&html);
    std::fs::write(
        &probe,
        html.replace(
            "</body>",
            &format!("{planted}<script>{script}</script></body>"),
        ),
    )
    .expect("probe");
    let o = browse(&["--dump-dom"], &probe);
    let dom = String::from_utf8_lossy(&o.stdout);
    let found = dom
        .rsplit_once("<pre id=\"probe\">")
        .and_then(|(_, r)| r.split("</pre>").next())
        .unwrap_or_else(|| panic!("the checker did not run: {}", text(&o)));
    let found = found
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    serde_json::from_str(&found).unwrap_or_else(|e| panic!("{e}: {found}"))
}

/// Chromium's picture of the page, kept in
/// `target/report-screenshots/NAME.png`; the browser logs no error.
pub fn screenshot(name: &str, page: &Path) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/report-screenshots");
    std::fs::create_dir_all(&dir).expect("screenshot dir");
    let shot = dir.join(format!("{name}.png"));
    let o = browse(&[&format!("--screenshot={}", shot.display())], page);
    let log = String::from_utf8_lossy(&o.stderr);
    for bad in ["CONSOLE", "Uncaught", "Failed to load resource", "ERR_"] {
        assert!(!log.contains(bad), "the browser logged `{bad}`:\n{log}");
    }
    let png = std::fs::read(&shot).expect("screenshot");
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 50_000,
        "{name}: {} bytes",
        png.len()
    );
    eprintln!(
        "report: screenshot {} ({} bytes)",
        shot.display(),
        png.len()
    );
}

/// In the reports of both shipped plans, as Chromium lays them out (issue 27): every chart has
/// data, a legend (a mark and a name per series at least), every plotted point (a line's
/// vertices, a marker's centre, a bar's corners) lies inside the frame its axes draw, within
/// 1.5 px, and none lies on a legend's mark or name. The checker is shown to catch both on a
/// chart planted with a point on its legend. Screenshots: each page's top, and the fault
/// plan's first run with a fail-safe window on a page of its own.
#[test]
fn every_chart_keeps_its_data_inside_its_axes_and_off_its_legend() {
    for plan in ["paper", "faults"] {
        let r = shipped(plan);
        let html = std::fs::read_to_string(&r.page).expect("page");
        let charts = html.matches("<svg").count();
        let found = measure(&r.page);
        assert_eq!(found.len(), charts + 1, "{plan}");
        let (planted, real) = found.split_last().expect("charts");
        assert!(
            planted.outside >= 1 && planted.overlap >= 1,
            "the checker missed {planted:?}"
        );
        for m in real {
            let [x0, y0, x1, y1] = m.frame;
            assert!(x1 - x0 > 300.0 && y1 - y0 > 200.0, "{plan}: no axes: {m:?}");
            assert!(m.data >= 1 && m.points >= 1, "{plan}: no data: {m:?}");
            assert!(
                m.marks >= 1 && m.legend >= 2 * m.marks,
                "{plan}: legend: {m:?}"
            );
            assert_eq!((m.outside, m.overlap), (0, 0), "{plan}: {m:?}");
        }
        assert!(real.iter().any(|m| m.title.starts_with("Fail-safe 1 at")) == (plan == "faults"));
        screenshot(plan, &r.page);
    }
    // The first run's fail-safe window and distributions, alone on a page (the whole report is
    // too long for one picture): its heading, then its charts from the window's first on.
    let html = std::fs::read_to_string(&shipped("faults").page).expect("page");
    let at = html.find("Fail-safe 1 at").expect("a fail-safe window");
    let section = html[..at]
        .rfind("<section class=\"figure\"")
        .expect("its section");
    let charts = html[section..at].find("<svg").expect("its charts") + section;
    let window = html[..at].rfind("<svg").expect("the window's chart");
    let end = at + html[at..].find("</section>").expect("its end");
    let head = &html[..html.find("<body>").expect("body") + 6];
    let part = shipped("faults")
        .page
        .with_file_name("first-fail-safe.html");
    std::fs::write(
        &part,
        format!(
            "{head}{}{}</section></body></html>",
            &html[section..charts],
            &html[window..end]
        ),
    )
    .expect("part");
    screenshot("faults-first-fail-safe", &part);
}

/// The unit each shipped check's measured value carries (`None`: a count or a ratio, a bare
/// number), or the text a fail-safe check shows; a check not listed fails the test, to be added.
fn unit_of_check(check: &str) -> Option<&'static str> {
    for (prefix, unit) in [
        ("rms_piston_speed_mps", Some("m/s")),
        ("mean_load_power_w", Some("W")),
        ("failsafe none", None),
        ("failsafe ", Some("ms")),
        ("rms_road_holding", None),
        ("mismatches", None),
        ("frames_compared", None),
    ] {
        if check.starts_with(prefix) {
            return unit;
        }
    }
    panic!("a check this test does not know: `{check}` (add its unit)")
}

/// Every verdict of the shipped plans carries its unit (issue 27): a speed in m/s, a power in
/// W, a fail-safe latency as `FAULT after N ms`, a count or ratio as a bare number; each shown
/// number within half its last digit of what `results.json` holds; `failsafe none` as `no
/// event`.
#[test]
fn every_verdict_of_the_shipped_plans_carries_its_unit() {
    for plan in ["paper", "faults"] {
        let r = shipped(plan);
        let rows = verdict_rows(&std::fs::read_to_string(&r.page).expect("page"));
        let json: serde_json::Value = serde_json::from_slice(
            &std::fs::read(r.results.join("results.json")).expect("results.json"),
        )
        .expect("json");
        let checks: Vec<&serde_json::Value> = json["steps"]
            .as_array()
            .expect("steps")
            .iter()
            .flat_map(|s| s["checks"].as_array().expect("checks"))
            .collect();
        assert_eq!(rows.len(), checks.len(), "{plan}");
        for ((check, shown, _), c) in rows.iter().zip(checks) {
            assert_eq!(check, c["check"].as_str().expect("check"));
            let measured = c["measured"].as_str().expect("measured");
            let number = match unit_of_check(check) {
                None if check == "failsafe none" => {
                    assert_eq!(shown, "no event");
                    continue;
                }
                None => shown.as_str(),
                Some("ms") => {
                    assert_eq!(shown, measured, "{plan}: {check}");
                    let latency = shown.rsplit_once(" after ").expect("after").1;
                    latency
                        .strip_suffix(" ms")
                        .unwrap_or_else(|| panic!("{shown}: no ms"))
                }
                Some(unit) => shown
                    .strip_suffix(&format!(" {unit}"))
                    .unwrap_or_else(|| panic!("{plan}: {check}: `{shown}` has no `{unit}`")),
            };
            let v: f64 = number
                .parse()
                .unwrap_or_else(|_| panic!("{plan}: {check}: `{shown}`"));
            let digits = number.split_once('.').map_or(0, |(_, f)| f.len());
            let want: f64 = if check.starts_with("failsafe") {
                v
            } else {
                measured.parse().expect("a number")
            };
            assert!(
                (v - want).abs() <= 0.5 * 10f64.powi(-(digits as i32)) + 1e-12,
                "{plan}: {check}: {shown} vs {measured}"
            );
        }
    }
}
