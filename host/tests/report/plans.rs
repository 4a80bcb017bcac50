//! The reports of the shipped plans (`plans/paper.toml`, `plans/faults.toml`), checked against
//! the logs' own messages (read here with `recd_log::messages`) and the plans' `results.json`.

use super::common::{recd, s, temp_dir, text};
use super::Charts;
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
        Message::Other { t_us, topic, data } if topic == "/firmware/status" && data.len() >= 3 => {
            out.statuses
                .push((t_us, data[0], u16::from_le_bytes([data[1], data[2]])))
        }
        _ => {}
    })
    .expect("reads");
    out.ticks.sort_by_key(|t| t.0);
    out.statuses.sort_by_key(|t| t.0);
    out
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

/// The fault plan's report draws each firmware fail-safe event at every tick (issue 27): for
/// every run, as many windows as its log's statuses turn to Fault, each titled with the
/// status's time, the fault the run's summary names and the status's bits; its piston speed
/// and R_L are the log's plant ticks within 1 s of that status, one for one, and its state at
/// each tick the state of the last status at or before it.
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
        let Log { ticks, statuses } = read(&log);
        let events = fault_events(&statuses);
        let stem = log
            .file_stem()
            .expect("stem")
            .to_string_lossy()
            .into_owned();
        let f = csv_of(&r.data.join(format!("run-{stem}.csv")));
        let drawn = f.keys().filter(|k| k.starts_with("Fail-safe ")).count();
        assert_eq!(drawn, 3 * events.len().min(8), "{stem}: {events:?}");
        with_windows += usize::from(!events.is_empty());
        for (k, (t_us, bits)) in events.iter().enumerate() {
            let head = format!("Fail-safe {} at {:.3} s: ", k + 1, *t_us as f64 * 1e-6);
            let title = f.keys().find(|t| t.starts_with(&head)).expect(&head);
            let named = step["summary"]["failsafe_events"][0]["fault"]
                .as_str()
                .expect("the summary's fault");
            assert!(
                title.contains(&format!("{named} (0x{bits:04x})")),
                "{title}"
            );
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
                assert_eq!(st.1, f64::from(last.1), "state at {t} s");
            }
        }
    }
    // Every fault kind but the dead firmware's (the stage, not the firmware, faults) at two
    // onsets.
    assert_eq!(with_windows, 16);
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
