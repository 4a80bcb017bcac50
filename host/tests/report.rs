//! `recd report`: the page opens in a real browser (headless Chromium, network off) with every
//! figure drawn and no console error, and the figures' CSVs hold the paper's and the textbook's
//! numbers (independent of the code that drew them).

mod common;
#[path = "report/plans.rs"]
mod plans;

use common::{recd, s, text};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The report of a short fault plan, made once for all tests of this file.
fn report() -> &'static (PathBuf, PathBuf) {
    static REPORT: std::sync::OnceLock<(PathBuf, PathBuf)> = std::sync::OnceLock::new();
    REPORT.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("recd-report-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let plan = dir.join("plan.toml");
        std::fs::write(
            &plan,
            "[plan]\nname = \"report test\"\n[[step]]\nname = \"crc at 1 s\"\nrun = \"sim\"\nduration = 2\ninject = [\"crc@1\"]\nchecks = [\"failsafe e2e <= 10 ms\", \"rms_road_holding < 1\", \"rms_piston_speed_mps <= 0.5\"]\n",
        )
        .expect("plan");
        let results = dir.join("results");
        let o = recd(&["test", s(&plan), "--out", s(&results)]);
        assert!(o.status.success(), "{}", text(&o));
        let page = dir.join("report.html");
        let o = recd(&["report", s(&results), "--out", s(&page), "--json"]);
        assert!(o.status.success(), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        eprintln!("report: {v}");
        (page, dir.join("report-data"))
    })
}

/// `chart → series → points` of a figure's CSV.
type Charts = BTreeMap<String, BTreeMap<String, Vec<(f64, f64)>>>;

fn figure(name: &str) -> Charts {
    let path = report().1.join(format!("{name}.csv"));
    let mut r = csv::Reader::from_path(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out: Charts = BTreeMap::new();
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

fn chart<'a>(f: &'a Charts, starts: &str) -> &'a BTreeMap<String, Vec<(f64, f64)>> {
    f.iter()
        .find(|(k, _)| k.starts_with(starts))
        .map(|(_, v)| v)
        .unwrap_or_else(|| panic!("no chart `{starts}` in {:?}", f.keys().collect::<Vec<_>>()))
}

/// A value of `recd params` (the calibrated defaults), read as a user reads them.
fn param(section: &str, key: &str) -> f64 {
    let o = recd(&["params"]);
    let t: toml::Table = String::from_utf8_lossy(&o.stdout)
        .parse()
        .expect("params toml");
    t[section][key].as_float().expect(key)
}

/// Fig. 10b: the load power peaks at R_L = R_i = 16.667 Ω (the paper) within 5%; the damping at
/// short circuit is c_iron + 1.5·K_e²/R_i within 0.5%.
#[test]
fn fig10b_power_peaks_at_the_internal_resistance_and_short_circuit_damping_is_analytic() {
    let f = figure("fig10b-damping-power-vs-load");
    let power = &chart(&f, "Cycle-averaged load power")["model"];
    let peak = power.iter().copied().fold(
        (0.0, f64::NEG_INFINITY),
        |a, p| if p.1 > a.1 { p } else { a },
    );
    assert!(
        (peak.0 / 16.667 - 1.0).abs() < 0.05,
        "power peak at {} Ω",
        peak.0
    );
    let damping = &chart(&f, "Cycle-equivalent damping")["model"];
    let at_short = damping.iter().find(|p| p.0 == 0.0).expect("R_L = 0").1;
    let (k_e, r_i, c_iron) = (
        param("rec", "k_e_vs_per_m"),
        param("rec", "r_i_ohm"),
        param("rec", "c_iron_ns_per_m"),
    );
    let analytic = c_iron + 1.5 * k_e * k_e / r_i;
    assert!(
        (at_short / analytic - 1.0).abs() < 0.005,
        "{at_short} vs {analytic}"
    );
    // The FE table's points are there too.
    assert!(chart(&f, "Cycle-averaged load power")["FE table"].len() >= 5);
}

/// Fig. 11: rms road holding below 1 on B and C up to 100 km/h, for both dampers.
#[test]
fn fig11_road_holding_stays_below_1_up_to_100_kmh() {
    let f = figure("fig11-comfort-road-holding");
    let rh = chart(&f, "rms road holding");
    assert_eq!(rh.len(), 4, "{:?}", rh.keys().collect::<Vec<_>>());
    for (series, pts) in rh {
        let upto: Vec<_> = pts.iter().filter(|p| p.0 <= 100.0).collect();
        assert!(upto.len() >= 10, "{series}");
        for p in upto {
            assert!(p.1 < 1.0 && p.1 > 0.0, "{series} at {} km/h: {}", p.0, p.1);
        }
    }
}

/// Fig. 15: the body resonance of the lightest damping lies within 5% of the body natural
/// frequency of the Table 1 quarter car (m_s 333.54 kg, m_u 41.46 kg, k_s 21,600 N/m,
/// k_t 194,400 N/m: the lower root of det(K − ω²M) = 0).
#[test]
fn fig15_body_peak_is_at_the_body_natural_frequency() {
    let (ms, mu, ks, kt): (f64, f64, f64, f64) = (333.54, 41.46, 21_600.0, 194_400.0);
    let (a, b, c) = (ms * mu, -(ks * mu + (ks + kt) * ms), ks * kt);
    let w1 = ((-b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)).sqrt();
    let f_body = w1 / (2.0 * std::f64::consts::PI);
    let f = figure("fig15-body-transfer");
    let tf = chart(&f, "|z_s / z_r|");
    let lightest = tf
        .iter()
        .min_by_key(|(name, _)| {
            name.trim_start_matches("c = ")
                .split(' ')
                .next()
                .and_then(|c| c.parse::<f64>().ok())
                .map_or(u64::MAX, |c| c as u64)
        })
        .expect("series");
    let peak = lightest
        .1
        .iter()
        .filter(|p| p.0 < 4.0)
        .fold((0.0, 0.0), |a, p| if p.1 > a.1 { *p } else { a });
    assert!(
        (peak.0 / f_body - 1.0).abs() < 0.05,
        "{}: peak at {} Hz, body natural frequency {f_body} Hz",
        lightest.0,
        peak.0
    );
}

/// Chromium (from `cargo xtask setup`; a missing one fails the test naming that command).
fn chromium() -> PathBuf {
    hil_tests::tools::command("chromium")
}

/// Headless Chromium with the network off (no proxy, every host unresolvable).
fn browse(extra: &[&str], page: &Path) -> Output {
    let mut c = Command::new(chromium());
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--no-proxy-server",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=10000",
        "--window-size=1280,2400",
    ]);
    c.args(extra);
    c.arg(format!("file://{}", page.display()));
    c.output().expect("chromium runs")
}

/// The page loads in a real browser from disk with the network off: no console message or
/// failed load, nothing fetched, every figure's SVG drawn with a non-empty bounding box; one
/// screenshot is kept as a CI artifact (`target/report-screenshots/short-fault-plan.png`).
#[test]
fn the_page_renders_in_chromium_without_errors() {
    let (page, _) = report();
    let html = std::fs::read_to_string(page).expect("page");
    assert!(!html.contains("<script"), "the page carries a script");
    for remote in ["src=\"http", "href=\"http", "url(http", "@import"] {
        assert!(!html.contains(remote), "the page refers to `{remote}`");
    }
    let svgs = html.matches("<svg").count();
    assert!(svgs >= 10, "{svgs} charts");
    // A copy with a checker that writes each SVG's bounding box and what was fetched into the DOM.
    let probe = page.with_file_name("probe.html");
    let checker = "<script>window.addEventListener('load',()=>{const r=[...document.querySelectorAll('svg')].map(s=>{const b=s.getBBox();return b.width+'x'+b.height});const p=document.createElement('pre');p.id='probe';p.textContent='BOXES '+r.join(' ')+' FETCHED '+performance.getEntriesByType('resource').length;document.body.appendChild(p)});</script>";
    std::fs::write(
        &probe,
        html.replace("</body>", &format!("{checker}</body>")),
    )
    .expect("probe");
    let o = browse(&["--dump-dom"], &probe);
    let dom = String::from_utf8_lossy(&o.stdout);
    let line = dom
        .lines()
        .find(|l| l.contains("<pre id=\"probe\">"))
        .unwrap_or_else(|| panic!("the checker did not run: {}", text(&o)));
    let boxes: Vec<&str> = line
        .split("BOXES ")
        .nth(1)
        .and_then(|r| r.split(" FETCHED").next())
        .unwrap_or_default()
        .split(' ')
        .collect();
    assert_eq!(boxes.len(), svgs, "{line}");
    for b in &boxes {
        let (w, h) = b.split_once('x').expect("WxH");
        let (w, h): (f64, f64) = (w.parse().expect("w"), h.parse().expect("h"));
        assert!(w > 100.0 && h > 100.0, "an empty figure: {b}");
    }
    assert!(
        line.contains("FETCHED 0"),
        "the page fetched something: {line}"
    );
    plans::screenshot("short-fault-plan", page);
}

/// The verdict table's cells: (check, measured, limit) of each row.
fn verdict_rows(html: &str) -> Vec<(String, String, String)> {
    html.split("<tr class=\"")
        .skip(1)
        .filter(|r| r.starts_with("pass") || r.starts_with("fail"))
        .map(|r| {
            let cells: Vec<String> = r
                .split("<td>")
                .skip(1)
                .map(|c| {
                    let c = c.split("</td>").next().unwrap_or_default();
                    c.replace("<code>", "")
                        .replace("</code>", "")
                        .replace("&lt;", "<")
                        .replace("&gt;", ">")
                        .replace("&amp;", "&")
                })
                .collect();
            (cells[1].clone(), cells[2].clone(), cells[3].clone())
        })
        .collect()
}

/// The verdict table shows each measured value with its unit and the digits its limit needs
/// (issue 27: `0.1368756372366497` without a unit): the piston speed checked against 0.5 m/s
/// reads `0.NN m/s`, the road holding against 1 `0.NN`, each within half its last digit of
/// what `results.json` holds.
#[test]
fn the_verdict_table_gives_units_and_the_digits_the_limits_need() {
    let (page, _) = report();
    let html = std::fs::read_to_string(page).expect("page");
    let results = page.with_file_name("results").join("results.json");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(results).expect("results")).expect("json");
    let measured_of = |check: &str| -> f64 {
        json["steps"][0]["checks"]
            .as_array()
            .expect("checks")
            .iter()
            .find(|c| c["check"] == check)
            .and_then(|c| c["measured"].as_str()?.parse().ok())
            .unwrap_or_else(|| panic!("{check} in {json}"))
    };
    let rows = verdict_rows(&html);
    assert_eq!(rows.len(), 3, "{rows:?}");
    for (check, unit, limit) in [
        ("rms_piston_speed_mps <= 0.5", " m/s", "<= 0.5 m/s"),
        ("rms_road_holding < 1", "", "< 1"),
    ] {
        let (_, shown, shown_limit) = rows.iter().find(|r| r.0 == check).expect(check);
        let number = shown
            .strip_suffix(unit)
            .unwrap_or_else(|| panic!("{shown}: no `{unit}`"));
        let (int, frac) = number.split_once('.').expect("a decimal");
        assert!(int == "0" && frac.len() == 2, "{check}: {shown}");
        let v: f64 = number.parse().expect("number");
        assert!((v - measured_of(check)).abs() <= 0.005, "{check}: {shown}");
        assert_eq!(shown_limit, limit);
    }
}

/// The firmware state is drawn against its named states (issue 27: it was a float line on an
/// axis from 1.0 to 3.0): the state chart's Y labels are the four states, no number between.
#[test]
fn the_firmware_state_is_drawn_as_named_states() {
    let (page, _) = report();
    let html = std::fs::read_to_string(page).expect("page");
    let svg = html
        .split("<svg")
        .find(|s| s.contains("Firmware state (faults marked)"))
        .expect("the state chart");
    let labels: Vec<&str> = svg
        .split("</text>")
        .filter_map(|t| t.rsplit('>').next())
        .map(str::trim)
        .collect();
    for state in ["Boot", "Standby", "Active", "Fault"] {
        assert!(labels.contains(&state), "{state} not among {labels:?}");
    }
    assert!(
        !labels.iter().any(|l| ["2.5", "1.5", "2.9"].contains(l)),
        "{labels:?}"
    );
}

/// Beside the run's envelopes, the 2 s around its largest piston speed are drawn at every tick
/// (issue 27): the chart's points are the log's own plant messages within 1 s of the largest
/// |piston speed| the log holds (read here with `recd_log::messages`), one for one.
#[test]
fn the_largest_piston_speed_is_drawn_at_full_resolution() {
    let (page, _) = report();
    let log = page.with_file_name("results").join("01-crc-at-1-s.mcap");
    let mut speeds: Vec<(f64, f64)> = Vec::new();
    recd_log::messages::for_each(std::fs::File::open(&log).expect("log"), |m| {
        if let recd_log::messages::Message::Plant { t_us, state } = m {
            speeds.push((t_us as f64 * 1e-6, f64::from(state.piston_velocity_mps)));
        }
    })
    .expect("reads");
    speeds.sort_by(|a, b| a.0.total_cmp(&b.0));
    let peak = speeds.iter().copied().fold((0.0, 0.0), |m, p| {
        if p.1.abs() > m.1 {
            (p.0, p.1.abs())
        } else {
            m
        }
    });
    let want: Vec<(f64, f64)> = speeds
        .iter()
        .copied()
        .filter(|p| (p.0 - peak.0).abs() <= 1.0005)
        .collect();
    let figure = figure("run-01-crc-at-1-s");
    let got = &chart(&figure, "Around the largest piston speed")["piston velocity"];
    assert_eq!(got.len(), want.len(), "every tick within 1 s of {peak:?}");
    for (g, w) in got.iter().zip(&want) {
        assert!(
            (g.0 - w.0).abs() < 1e-6 && (g.1 - w.1).abs() < 1e-6,
            "{g:?} vs {w:?}"
        );
    }
    let title = figure
        .keys()
        .find(|k| k.starts_with("Around"))
        .expect("title");
    assert!(
        title.contains(&format!("{:.3} m/s", peak.1)),
        "{title} vs {peak:?}"
    );
}

/// The figure of docs/campaigns.md is the one this build draws (regenerate it with
/// `recd report --out r.html && cp r-data/fig10b-damping-power-vs-load-3.svg docs/fig10b-load-power.svg`).
#[test]
fn the_documented_figure_is_the_current_one() {
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/fig10b-load-power.svg");
    let drawn = report().1.join("fig10b-damping-power-vs-load-3.svg");
    assert_eq!(
        std::fs::read_to_string(&committed).expect("docs/fig10b-load-power.svg"),
        std::fs::read_to_string(&drawn).expect("drawn"),
        "docs/fig10b-load-power.svg is stale"
    );
    let page =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/campaigns.md"))
            .expect("docs/campaigns.md");
    assert!(page.contains("](fig10b-load-power.svg)"));
}

/// Bad inputs exit 2 naming the file, and write no page.
#[test]
fn bad_inputs_exit_2_naming_them() {
    let dir = std::env::temp_dir().join(format!("recd-report-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").expect("junk");
    let notes = dir.join("notes.txt");
    std::fs::write(&notes, "x").expect("notes");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("empty dir");
    for (input, needle) in [
        (junk.clone(), "not a readable MCAP log"),
        (notes, "nor an .mcap log"),
        (dir.join("absent.mcap"), "nor an .mcap log"),
        (empty, "without results.json, results.csv or .mcap logs"),
    ] {
        let page = dir.join("page.html");
        let o = recd(&["report", s(&input), "--out", s(&page)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(s(&input)) && err.contains(needle), "{err}");
        assert!(!page.exists(), "a page was written for {}", input.display());
    }
}

/// A sweep folder feeds Figs. 11–12: one series per (setup, road) of its table, each point the
/// mean of its replicates as the table gives them.
#[test]
fn a_sweep_table_feeds_figures_11_and_12() {
    let dir = std::env::temp_dir().join(format!("recd-report-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "[sweep]\nreplicates = 2\n[fixed]\nduration = 5\n[axes]\nroad = [\"B\", \"C\"]\nspeed = [30, 90]\nsetup = [{ label = \"hyd\", damper = \"hydraulic\" }, { label = \"harvest\", damper = \"rec\", controller = \"harvest\" }]\n",
    )
    .expect("sweep");
    let out = dir.join("sweep");
    let o = recd(&["sweep", s(&sweep), "--out", s(&out)]);
    assert!(o.status.success(), "{}", text(&o));
    let page = dir.join("r.html");
    let o = recd(&["report", s(&out), "--out", s(&page)]);
    assert!(o.status.success(), "{}", text(&o));
    // The table's own mean of piston speed for harvest on C at 90 km/h.
    let mut r = csv::Reader::from_path(out.join("results.csv")).expect("table");
    let h = r.headers().expect("header").clone();
    let c = |n: &str| h.iter().position(|x| x == n).expect(n);
    let xs: Vec<f64> = r
        .records()
        .map(|x| x.expect("row"))
        .filter(|x| &x[c("setup")] == "harvest" && &x[c("road")] == "C" && &x[c("speed")] == "90")
        .map(|x| x[c("rms_piston_speed_mps")].parse().expect("number"))
        .collect();
    assert_eq!(xs.len(), 2);
    let mean = (xs[0] + xs[1]) / 2.0;
    let f = std::fs::read_to_string(dir.join("r-data/fig12-piston-speed.csv")).expect("fig12");
    let row = f
        .lines()
        .find(|l| l.contains("\"harvest, ISO C\",90,"))
        .unwrap_or_else(|| panic!("no harvest C 90 row:\n{f}"));
    let y: f64 = row.rsplit(',').next().expect("y").parse().expect("y");
    assert!((y - mean).abs() < 1e-12, "{y} vs {mean}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A real-time run's log gets its loop-lateness histogram: one count per tick of the run.
#[test]
fn a_real_time_run_gets_its_lateness_histogram() {
    let dir = std::env::temp_dir().join(format!("recd-report-rt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("rt.mcap");
    let o = recd(&[
        "sim",
        "--realtime",
        "--no-rt-priority",
        "--duration",
        "1",
        "--log",
        s(&log),
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let page = dir.join("r.html");
    let o = recd(&["report", s(&log), "--out", s(&page)]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(dir.join("r-data/run-rt.csv")).expect("run csv");
    let ticks: f64 = csv
        .lines()
        .filter(|l| l.starts_with("\"Loop lateness (real time)"))
        .map(|l| {
            l.rsplit(',')
                .next()
                .and_then(|y| y.parse::<f64>().ok())
                .expect("count")
        })
        .sum();
    assert_eq!(ticks, 1000.0, "ticks in the lateness histogram");
    assert!(std::fs::read_to_string(&page)
        .expect("page")
        .contains("Loop lateness (real time)"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A log without plant state (a replay's re-run log, like a bench log: frames only) is shown
/// with what it has and a note, not refused.
#[test]
fn a_log_without_plant_state_is_shown_with_a_note() {
    let dir = std::env::temp_dir().join(format!("recd-report-frames-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let (log, rerun) = (dir.join("a.mcap"), dir.join("rerun.mcap"));
    let o = recd(&["sim", "--duration", "1", "--log", s(&log), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = recd(&["replay", s(&log), "--verify", "--log", s(&rerun), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let page = dir.join("r.html");
    let o = recd(&["report", s(&rerun), "--out", s(&page)]);
    assert!(o.status.success(), "{}", text(&o));
    let html = std::fs::read_to_string(&page).expect("page");
    assert!(html.contains("No plant state in this log"), "no note");
    let _ = std::fs::remove_dir_all(&dir);
}
