//! `recd test` as a user runs it: the shipped plans pass, the JUnit XML reads back with an
//! independent reader (Python's `junitparser`) with the plan's counts, a failing limit exits 1
//! naming the check, and malformed plans exit 2 naming the line and key.

mod common;

use common::{recd, s, stderr, temp_dir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../plans")
        .join(name)
}

/// A Python with `junitparser` (see [`common::python`]).
fn python() -> &'static Path {
    static PYTHON: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PYTHON.get_or_init(|| common::python("py-junit"))
}

/// (suites, tests, failures) and each failure's message, as junitparser reads the file.
fn junit(path: &Path) -> (usize, usize, usize, Vec<String>) {
    let code = r#"
import sys
from junitparser import JUnitXml, Failure
xml = JUnitXml.fromfile(sys.argv[1])
suites = list(xml)
tests = sum(1 for s in suites for c in s)
fails = [r.message for s in suites for c in s for r in c.result if isinstance(r, Failure)]
print(len(suites)); print(tests); print(len(fails))
for m in fails: print(m)
"#;
    let o = Command::new(python())
        .args(["-c", code, s(path)])
        .output()
        .expect("python runs");
    assert!(o.status.success(), "junitparser: {}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let mut lines = text.lines();
    let mut n = || lines.next().and_then(|l| l.parse().ok()).expect("count");
    let (a, b, c) = (n(), n(), n());
    (a, b, c, text.lines().skip(3).map(String::from).collect())
}

fn checks_in_plan(plan: &Path) -> (usize, usize) {
    let t: toml::Table = std::fs::read_to_string(plan)
        .expect("plan")
        .parse()
        .expect("toml");
    let steps = t["step"].as_array().expect("steps");
    let checks = steps
        .iter()
        .map(|s| s["checks"].as_array().map_or(0, Vec::len))
        .sum();
    (steps.len(), checks)
}

/// Runs a shipped plan; it must pass, and its JUnit and JSON agree with the plan.
fn shipped_plan_passes(name: &str) -> serde_json::Value {
    let plan = shipped(name);
    let out = temp_dir("plan-test", name);
    let o = recd(&["test", s(&plan), "--out", s(&out)]);
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    eprintln!("{table}");
    assert!(o.status.success(), "{name}: {}\n{table}", stderr(&o));
    let (steps, checks) = checks_in_plan(&plan);
    let (suites, tests, failures, _) = junit(&out.join("junit.xml"));
    assert_eq!((suites, tests, failures), (steps, checks, 0), "{name}");
    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).expect("results.json"))
            .expect("json");
    assert_eq!(results["checks"], checks);
    assert_eq!(results["failed"], 0);
    // Every sim step left its log in the folder.
    for step in results["steps"].as_array().expect("steps") {
        if step["run"] == "sim" {
            let log = PathBuf::from(step["log"].as_str().expect("log"));
            assert!(log.starts_with(&out) && log.is_file(), "{}", log.display());
        }
    }
    // The logs are large (a 600 s run is about 140 MB): not kept.
    let _ = std::fs::remove_dir_all(&out);
    results
}

#[test]
fn the_paper_plan_passes_with_junit_counts_that_match() {
    let r = shipped_plan_passes("paper.toml");
    eprintln!(
        "paper plan: {:.1} s",
        r["wall_time_s"].as_f64().unwrap_or(0.0)
    );
}

#[test]
fn the_fault_plan_passes_every_kind_at_two_onsets() {
    let r = shipped_plan_passes("faults.toml");
    // Nine kinds, two onsets each, every one with a fail-safe event.
    let steps = r["steps"].as_array().expect("steps");
    assert_eq!(steps.len(), 18);
    for st in steps {
        let events = st["summary"]["failsafe_events"].as_array().expect("events");
        assert_eq!(events.len(), 1, "{}", st["name"]);
    }
}

#[test]
fn a_failing_limit_exits_1_and_names_the_check() {
    let dir = temp_dir("plan-test", "failing");
    let plan = dir.join("p.toml");
    std::fs::write(
        &plan,
        "[[step]]\nname = \"short\"\nrun = \"sim\"\nduration = 2\nchecks = [\"rms_road_holding < 1\", \"rms_piston_speed_mps > 5\"]\n\n[[step]]\nname = \"again\"\nrun = \"replay\"\nlog = \"short\"\nchecks = [\"mismatches == 0\"]\n",
    )
    .expect("plan");
    let out = dir.join("out");
    let o = recd(&["test", s(&plan), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("1 of 3 checks failed")
            && err.contains("step `short`, check `rms_piston_speed_mps > 5`"),
        "{err}"
    );
    let (suites, tests, failures, messages) = junit(&out.join("junit.xml"));
    assert_eq!((suites, tests, failures), (2, 3, 1));
    assert!(
        messages[0].starts_with("measured 0.") && messages[0].ends_with("limit > 5"),
        "{messages:?}"
    );
}

/// A program runs a plan through the library, naming the `recd` its steps run: each step's
/// result comes to it as the step ends, and the report, junit.xml and results.json are the
/// same as `recd test`'s. One step on class C at 35 km/h for 2 s: its road holding is far below
/// 1 (the tyre never leaves the road on a C road at that speed), and 2 s simulated is not 100.
#[test]
fn a_plan_runs_through_the_library_with_a_named_binary() {
    let dir = temp_dir("plan-test", "library");
    let plan = dir.join("p.toml");
    std::fs::write(
        &plan,
        "[[step]]\nname = \"short\"\nrun = \"sim\"\nduration = 2\nchecks = [\"rms_road_holding < 1\", \"sim_time_s > 100\"]\n",
    )
    .expect("plan");
    let spec = recd_engine::spec::TestSpec {
        plan,
        out: Some(dir.join("out")),
    };
    let mut seen = Vec::new();
    let report = recd_campaigns::test_plan::run(
        &spec,
        Path::new(env!("CARGO_BIN_EXE_recd")),
        &mut |i, n, step| seen.push((i, n, step.name.clone(), step.checks.len())),
    )
    .expect("the plan runs");
    assert_eq!(seen, [(0, 1, "short".to_string(), 2)]);
    assert_eq!((report.checks, report.failed, report.errors), (2, 1, 0));
    let (suites, tests, failures, _) = junit(&dir.join("out/junit.xml"));
    assert_eq!((suites, tests, failures), (1, 2, 1));
}

#[test]
fn malformed_plans_exit_2_naming_line_and_key() {
    let dir = temp_dir("plan-test", "malformed");
    let ok_step = "[[step]]\nname = \"a\"\nrun = \"sim\"\nduration = 1\nchecks = [\"rms_road_holding < 1\"]\n";
    for (i, (text, needle)) in [
        (
            "[[step]]\nname = \"a\"\nrun = \"simulate\"\nchecks = [\"x < 1\"]\n".to_string(),
            "line 3, `run`: unknown step kind `simulate`",
        ),
        (
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nchecks = [\"rms_speed < 1\"]\n".into(),
            "line 4, `checks`: `rms_speed < 1`: unknown summary key `rms_speed`",
        ),
        (
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nchecks = [\"mismatches == 0\"]\n".into(),
            "a `sim` step does not produce it",
        ),
        (
            format!("{ok_step}\n[[step]]\nname = \"b\"\nrun = \"replay\"\nlog = \"a\"\nchecks = [\"rms_road_holding < 1\"]\n"),
            "line 11, `checks`: `rms_road_holding < 1`: a limit on `rms_road_holding`: a `replay` step does not produce it",
        ),
        (
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nspeed = 400\nchecks = [\"rms_road_holding < 1\"]\n".into(),
            "line 4, `speed`",
        ),
        (
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nwheels = 4\nchecks = [\"rms_road_holding < 1\"]\n".into(),
            "line 4, `wheels`",
        ),
        (
            "[[step]]\nname = \"a\"\nrun = \"sim\"\n".into(),
            "`checks`: a step without checks",
        ),
        (
            "[[step]]\nname = \"b\"\nrun = \"replay\"\nlog = \"nothing\"\nchecks = [\"mismatches == 0\"]\n".into(),
            "line 4, `log`: `nothing` is neither an earlier step nor a file",
        ),
        (format!("{ok_step}\n{ok_step}"), "line 8, `name`: a second step named `a`"),
        (
            "[[step]]\nname = \"a\"\nrun = \"sim\"\nlog = \"x.mcap\"\nchecks = [\"rms_road_holding < 1\"]\n".into(),
            "line 4, `log`: the plan sets this itself",
        ),
        ("[plan]\nname = \"x\"\n".into(), "`step`: the plan has no [[step]]"),
    ]
    .iter()
    .enumerate()
    {
        let plan = dir.join(format!("bad{i}.toml"));
        std::fs::write(&plan, text).expect("plan");
        let out = dir.join(format!("out{i}"));
        let o = recd(&["test", s(&plan), "--out", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}\n{err}");
        assert!(err.contains(needle), "{text}\n`{needle}` not in: {err}");
        assert!(!out.join("junit.xml").exists(), "a malformed plan ran");
    }
}

/// The key lists a plan is checked against are the keys the runs print: a renamed or new
/// summary key cannot leave them stale.
#[test]
fn the_plan_keys_are_the_summaries_keys() {
    use recd_campaigns::test_plan::plan::{all_keys, sim_keys, REPLAY_KEYS};
    let dir = temp_dir("plan-test", "keys");
    let log = dir.join("a.mcap");
    let keys = |o: &Output| -> Vec<String> {
        assert!(o.status.success(), "{}", stderr(o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        let mut k: Vec<String> = v.as_object().expect("object").keys().cloned().collect();
        k.push("exit_status".into());
        k.sort();
        k
    };
    let sorted = |l: &[&str]| {
        let mut v: Vec<String> = l.iter().map(|s| s.to_string()).collect();
        v.sort();
        v
    };
    let sim = keys(&recd(&[
        "sim",
        "--duration",
        "0.5",
        "--json",
        "--log",
        s(&log),
    ]));
    assert_eq!(sim, sorted(&sim_keys()));
    let replay = keys(&recd(&["replay", s(&log), "--verify", "--json"]));
    assert_eq!(replay, sorted(REPLAY_KEYS));
    let all = all_keys();
    for k in sim_keys().iter().chain(REPLAY_KEYS) {
        assert!(all.contains(k), "{k}");
    }
}

/// A plan's owned options (those that place output: `log`, `candump`, `json`, `verify`) are
/// refused in every spelling a command line takes, for every step kind and for services: the
/// plan exits 2 naming the line and the key, and nothing is written where they point.
#[test]
fn owned_options_are_refused_in_every_spelling() {
    let dir = temp_dir("plan-test", "owned");
    let outside = temp_dir("plan-test", "owned-outside");
    let head = "[[step]]\nname = \"a\"\nrun = \"sim\"\nduration = 0.2\n";
    let checks = "checks = [\"exit_status == 0\"]\n";
    let sim_first = format!("{head}{checks}\n");
    let cases: Vec<(String, &str, &str)> = vec![
        (format!("{head}\"candump=@\" = true\n{checks}"), "line 5, `candump=", "c1"),
        (format!("{head}\"--log\" = \"@\"\n{checks}"), "line 5, `--log`", "c2"),
        (format!("{head}\"--candump\" = \"@\"\n{checks}"), "line 5, `--candump`", "c3"),
        (format!("{head}LOG = \"@\"\n{checks}"), "line 5, `LOG`", "c4"),
        (format!("{head}Candump = \"@\"\n{checks}"), "line 5, `Candump`", "c5"),
        // Abbreviations (clap's `infer_long_args` is off: refused as unknown options).
        (format!("{head}cand = \"@\"\n{checks}"), "line 5, `cand`", "c6"),
        (format!("{head}lo = \"@\"\n{checks}"), "line 5, `lo`", "c7"),
        // An option's value that is itself an option.
        (format!("{head}road = \"--log=@\"\n{checks}"), "line 5, `road`", "c8"),
        (format!("{head}inject = [\"crc@2\", \"--candump=@\"]\n{checks}"), "line 5, `inject`", "c9"),
        (format!("{head}candump = \"@\"\n{checks}"), "line 5, `candump`: the plan sets this itself", "c10"),
        // A flag given a value that is an option.
        (format!("{head}no_rt_priority = \"--candump=@\"\n{checks}"), "line 5, `no_rt_priority`", "c15"),
        (format!("{head}realtime = \"--log=@\"\n{checks}"), "line 5, `realtime`", "c16"),
        // A replay step: its own `--log` (the re-run's log).
        (
            format!("{sim_first}[[step]]\nname = \"b\"\nrun = \"replay\"\nlog = \"a\"\n\"log=@\" = true\nchecks = [\"mismatches == 0\"]\n"),
            "line 11, `log=",
            "c11",
        ),
        // A bench step.
        (
            "[[step]]\nname = \"a\"\nrun = \"bench\"\nbus = \"vcan0\"\nprofile = \"sine:1:1\"\n\"log=@\" = true\nchecks = [\"exit_status == 0\"]\n".to_string(),
            "line 6, `log=",
            "c12",
        ),
        // Services: the firmware's logs, in any spelling.
        (
            format!("{head}bus = \"vcan0\"\nfirmware = \"external\"\nservices = [\"firmware --bus vcan0 --log @\"]\n{checks}"),
            "line 7, `services`: `firmware --bus vcan0 --log",
            "c13",
        ),
        (
            format!("{head}bus = \"vcan0\"\nfirmware = \"external\"\nservices = [\"firmware --bus vcan0 --candump=@\"]\n{checks}"),
            "line 7, `services`",
            "c14",
        ),
    ];
    for (i, (text, needle, target)) in cases.iter().enumerate() {
        let target = outside.join(target);
        let text = text.replace('@', s(&target));
        let plan = dir.join(format!("owned{i}.toml"));
        std::fs::write(&plan, &text).expect("plan");
        let out = dir.join(format!("out{i}"));
        let o = recd(&["test", s(&plan), "--out", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}\n{err}");
        assert!(err.contains(needle), "{text}\n`{needle}` not in: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!target.exists(), "{text}\nwrote {}", target.display());
        assert!(!out.join("junit.xml").exists(), "a malformed plan ran");
    }
}

/// A step's name becomes its log's file name, and cannot take it out of the output folder:
/// `../`, `/`, a very long name, whatever the name, the log is a plain file directly in DIR.
/// A name with control characters (a NUL, a terminal escape) is refused.
#[test]
fn a_step_name_cannot_place_its_log_outside_the_folder() {
    let dir = temp_dir("plan-test", "names");
    let out = dir.join("out").join("inner");
    let long = "x/".repeat(400);
    let names = [
        "../../escaped".to_string(),
        "../inner-sibling".to_string(),
        format!("{}/abs", dir.display()),
        "/".into(),
        "..".into(),
        long,
    ];
    let mut text = String::new();
    for n in &names {
        text.push_str(&format!(
            "[[step]]\nname = {n:?}\nrun = \"sim\"\nduration = 0.1\nchecks = [\"exit_status == 0\"]\n\n"
        ));
    }
    let plan = dir.join("names.toml");
    std::fs::write(&plan, &text).expect("plan");
    let o = recd(&["test", s(&plan), "--out", s(&out), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let out = std::path::absolute(&out).expect("absolute");
    for step in r["steps"].as_array().expect("steps") {
        let log = PathBuf::from(step["log"].as_str().expect("log"));
        assert_eq!(log.parent(), Some(out.as_path()), "{}", log.display());
        let file = log.file_name().expect("file name");
        assert!(file.len() <= 255, "{}", log.display());
        let meta = std::fs::symlink_metadata(&log).expect("the log is there");
        assert!(meta.is_file(), "{}", log.display());
    }
    // Nothing beside or above the output folder.
    let entries: Vec<String> = std::fs::read_dir(dir.join("out"))
        .expect("out")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(entries, ["inner"]);
    let entries: Vec<String> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(entries.len(), 2, "{entries:?}");

    for (i, name) in ["a\\u0000b", "\\u001b[2Jcleared", "tab\\there"]
        .iter()
        .enumerate()
    {
        let text = format!(
            "[[step]]\nname = \"ok\"\nrun = \"sim\"\nduration = 0.1\nchecks = [\"exit_status == 0\"]\n\n[[step]]\nname = \"{name}\"\nrun = \"sim\"\nduration = 0.1\nchecks = [\"exit_status == 0\"]\n"
        );
        let plan = dir.join(format!("ctl{i}.toml"));
        std::fs::write(&plan, &text).expect("plan");
        let o = recd(&["test", s(&plan), "--out", s(&dir.join("ctl-out"))]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}\n{err}");
        assert!(err.contains("line 8, `name`"), "{err}");
        assert!(!err.contains('\u{1b}'), "{err:?}");
    }
}

/// A file planted where a step's log goes (a symlink to a file outside DIR, or a stale log of
/// an earlier run) is replaced, never written through nor re-run as this run's log.
#[test]
fn a_planted_log_is_neither_written_through_nor_replayed() {
    let dir = temp_dir("plan-test", "planted");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("out");
    let victim = dir.join("victim");
    std::os::unix::fs::symlink(&victim, out.join("01-a.mcap")).expect("symlink");
    let plan = dir.join("p.toml");
    std::fs::write(
        &plan,
        "[[step]]\nname = \"a\"\nrun = \"sim\"\nduration = 0.2\nchecks = [\"exit_status == 0\"]\n",
    )
    .expect("plan");
    let o = recd(&["test", s(&plan), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!victim.exists(), "the step wrote through a planted symlink");
    let meta = std::fs::symlink_metadata(out.join("01-a.mcap")).expect("log");
    assert!(meta.is_file());

    // A stale log from an earlier run (the one just written, whose frames compare): the step
    // does not run (its firmware service finds no such CAN interface), and the replay of its
    // log must not re-run the stale one.
    let plan = dir.join("stale.toml");
    std::fs::write(
        &plan,
        "[[step]]\nname = \"a\"\nrun = \"sim\"\nduration = 0.2\nbus = \"recdnone0\"\nfirmware = \"external\"\nservices = [\"firmware --bus recdnone0 --lockstep --once\"]\nchecks = [\"exit_status == 0\"]\n\n[[step]]\nname = \"b\"\nrun = \"replay\"\nlog = \"a\"\nchecks = [\"frames_compared > 0\"]\n",
    )
    .expect("plan");
    let o = recd(&["test", s(&plan), "--out", s(&out), "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(r["steps"][0]["end"], "did_not_start", "{r}");
    assert_eq!(r["steps"][1]["checks"][0]["passed"], false, "{r}");
}

/// A replay's `log` by name is an earlier step's log only: a later step's name (or its own) is
/// refused, even where a file of that name lies beside the plan.
#[test]
fn a_replay_by_name_resolves_only_to_an_earlier_step() {
    let dir = temp_dir("plan-test", "later");
    std::fs::write(dir.join("c"), b"not a log").expect("file");
    for (i, (text, needle)) in [
        (
            "[[step]]\nname = \"b\"\nrun = \"replay\"\nlog = \"c\"\nchecks = [\"mismatches == 0\"]\n\n[[step]]\nname = \"c\"\nrun = \"sim\"\nduration = 0.2\nchecks = [\"exit_status == 0\"]\n",
            "line 4, `log`: step `c` runs after this one",
        ),
        (
            "[[step]]\nname = \"c\"\nrun = \"replay\"\nlog = \"c\"\nchecks = [\"mismatches == 0\"]\n",
            "line 4, `log`: step `c` is this step",
        ),
    ]
    .iter()
    .enumerate()
    {
        let plan = dir.join(format!("p{i}.toml"));
        std::fs::write(&plan, text).expect("plan");
        let o = recd(&["test", s(&plan), "--out", s(&dir.join("out"))]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}\n{err}");
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }
}

/// `(pid, process group)` of the processes whose parent is `parent`, from /proc.
fn children_of(parent: u32) -> Vec<(u32, u32)> {
    processes()
        .into_iter()
        .filter(|p| p.1 == parent)
        .map(|p| (p.0, p.2))
        .collect()
}

/// Every process as `(pid, parent, process group)`, from /proc/PID/stat.
fn processes() -> Vec<(u32, u32, u32)> {
    let mut all = Vec::new();
    for entry in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // `pid (comm) state ppid pgrp …`; comm may hold spaces and parentheses.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        if let (Some(ppid), Some(pgrp)) = (f.get(1), f.get(2)) {
            if let (Ok(ppid), Ok(pgrp)) = (ppid.parse(), pgrp.parse()) {
                all.push((pid, ppid, pgrp));
            }
        }
    }
    all
}

/// Polls `cond` until it holds (a readiness condition, not a sleep), for at most `within`.
fn wait_until(within: std::time::Duration, mut cond: impl FnMut() -> bool) -> bool {
    let until = std::time::Instant::now() + within;
    while std::time::Instant::now() < until {
        if cond() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    cond()
}

/// Waits for a child with a bound (the test fails rather than hangs).
fn wait_bounded(child: &mut std::process::Child, within: std::time::Duration) -> Output {
    let mut status = None;
    assert!(
        wait_until(within, || {
            status = child.try_wait().expect("try_wait");
            status.is_some()
        }),
        "recd test did not end within {within:?}"
    );
    let mut stdout = Vec::new();
    let mut stderr = Vec::new();
    use std::io::Read;
    if let Some(mut o) = child.stdout.take() {
        o.read_to_end(&mut stdout).expect("stdout");
    }
    if let Some(mut e) = child.stderr.take() {
        e.read_to_end(&mut stderr).expect("stderr");
    }
    Output {
        status: status.expect("ended"),
        stdout,
        stderr,
    }
}

/// No process is left of the step's process or its process group.
fn assert_gone(pid: u32, pgrp: u32) {
    let left: Vec<_> = processes()
        .into_iter()
        .filter(|p| p.0 == pid || p.2 == pgrp)
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// `recd test` started on `plan`, the step it runs first found among its children (its own
/// process group), once that step's log has appeared.
fn start_and_find_step(plan: &Path, out: &Path, log: &Path) -> (std::process::Child, u32, u32) {
    let child = Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(["test", s(plan), "--out", s(out)])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("recd test starts");
    let mut step = None;
    let found = wait_until(std::time::Duration::from_secs(60), || {
        step = children_of(child.id()).first().copied();
        step.is_some() && log.exists()
    });
    assert!(found, "the step did not start");
    let (pid, pgrp) = step.expect("step");
    (child, pid, pgrp)
}

fn junit_errors_and_skipped(path: &Path) -> (usize, usize, Vec<String>) {
    let code = r#"
import sys
from junitparser import JUnitXml, Error, Skipped
xml = JUnitXml.fromfile(sys.argv[1])
errors = [r.message for s in xml for c in s for r in c.result if isinstance(r, Error)]
skipped = [r for s in xml for c in s for r in c.result if isinstance(r, Skipped)]
print(len(errors)); print(len(skipped))
for m in errors: print(m)
"#;
    let o = Command::new(python())
        .args(["-c", code, s(path)])
        .output()
        .expect("python runs");
    assert!(o.status.success(), "junitparser: {}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let mut lines = text.lines();
    let e = lines.next().and_then(|l| l.parse().ok()).expect("errors");
    let k = lines.next().and_then(|l| l.parse().ok()).expect("skipped");
    (e, k, lines.map(String::from).collect())
}

/// A step that runs past its `timeout_s` is an error in junit.xml and results.json, its
/// process (group) is gone, the plan goes on with the next step and exits 1.
#[test]
fn a_step_past_its_timeout_is_an_error_and_is_killed() {
    let dir = temp_dir("plan-test", "timeout");
    let out = dir.join("out");
    let plan = dir.join("p.toml");
    // An hour of simulation takes about 36 s here (about 100 times real time): far past 2 s.
    std::fs::write(
        &plan,
        "[[step]]\nname = \"hangs\"\nrun = \"sim\"\nduration = 3600\ntimeout_s = 2\nchecks = [\"exit_status == 0\", \"rms_road_holding < 1\"]\n\n[[step]]\nname = \"after\"\nrun = \"sim\"\nduration = 0.2\nchecks = [\"exit_status == 0\"]\n",
    )
    .expect("plan");
    let (mut child, pid, pgrp) = start_and_find_step(&plan, &out, &out.join("01-hangs.mcap"));
    assert_eq!(pid, pgrp, "the step leads a process group of its own");
    let o = wait_bounded(&mut child, std::time::Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("step `hangs` timed out after 2 s"),
        "{}",
        stderr(&o)
    );
    assert_gone(pid, pgrp);
    let (errors, skipped, messages) = junit_errors_and_skipped(&out.join("junit.xml"));
    assert_eq!((errors, skipped), (2, 0), "{messages:?}");
    assert!(messages[0].contains("timed out after 2 s"), "{messages:?}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).expect("results"))
            .expect("json");
    let steps = r["steps"].as_array().expect("steps");
    assert_eq!(steps[0]["end"], "timed_out", "{r}");
    assert_eq!(steps[0]["timeout_s"], 2.0);
    assert!(steps[0]["error"]
        .as_str()
        .expect("error")
        .contains("timed out"));
    for c in steps[0]["checks"].as_array().expect("checks") {
        assert_eq!(c["verdict"], "error");
        assert_eq!(c["passed"], false);
    }
    assert_eq!(steps[1]["end"], "ran");
    assert_eq!(steps[1]["checks"][0]["verdict"], "passed");
    assert_eq!(
        (r["errors"].as_u64(), r["failed"].as_u64()),
        (Some(2), Some(0))
    );
    // Killed at its timeout, not run to its end.
    let wall = steps[0]["wall_time_s"].as_f64().expect("wall");
    assert!(wall < 10.0, "the step ran {wall} s");
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM to `recd test` in the middle of a step: the step's process group is stopped,
/// junit.xml and results.json are written with the step as an error (the rest skipped), exit 1.
#[test]
fn sigterm_stops_the_step_and_writes_the_verdicts() {
    let dir = temp_dir("plan-test", "sigterm");
    let out = dir.join("out");
    let plan = dir.join("p.toml");
    std::fs::write(
        &plan,
        "[[step]]\nname = \"long\"\nrun = \"sim\"\nduration = 3600\nchecks = [\"exit_status == 0\"]\n\n[[step]]\nname = \"next\"\nrun = \"sim\"\nduration = 0.2\nchecks = [\"exit_status == 0\", \"failsafe none\"]\n",
    )
    .expect("plan");
    let (mut child, pid, pgrp) = start_and_find_step(&plan, &out, &out.join("01-long.mcap"));
    let test_pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).expect("pid"));
    nix::sys::signal::kill(test_pid, nix::sys::signal::Signal::SIGTERM).expect("SIGTERM");
    let o = wait_bounded(&mut child, std::time::Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("interrupted during step `long`"),
        "{}",
        stderr(&o)
    );
    assert_gone(pid, pgrp);
    let (errors, skipped, messages) = junit_errors_and_skipped(&out.join("junit.xml"));
    assert_eq!((errors, skipped), (1, 2), "{messages:?}");
    assert!(messages[0].contains("interrupted"), "{messages:?}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).expect("results"))
            .expect("json");
    assert_eq!(r["interrupted"], true);
    assert_eq!(r["steps"][0]["end"], "interrupted", "{r}");
    assert_eq!(r["steps"][0]["checks"][0]["verdict"], "error");
    assert_eq!(r["steps"][1]["end"], "skipped");
    assert_eq!(r["steps"][1]["checks"][1]["verdict"], "skipped");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every flag of every subcommand a plan runs is either one a plan may set or the plan's
/// own, and each settable one is a field of the subcommand's spec (which checks it): a flag
/// added to `recd` later cannot become settable unnoticed.
#[test]
fn every_option_of_a_step_or_service_is_classified() {
    use clap::{CommandFactory, Parser};
    use host::cli::Cli;
    use recd_campaigns::test_plan::{options::options_of, options::OPTIONS, plan::KINDS};
    use recd_engine::spec::{BenchSpec, FirmwareSpec, ReplaySpec, RigSimSpec, SimSpec};
    let cli = Cli::command();
    let fields = |command: &str| -> Vec<String> {
        let spec = match command {
            "sim" => serde_json::to_value(SimSpec::default()),
            "replay" => serde_json::to_value(ReplaySpec::default()),
            "firmware" => serde_json::to_value(FirmwareSpec::new("vcan0")),
            "rig-sim" => serde_json::to_value(RigSimSpec::new("vcan0")),
            "bench" => serde_json::to_value(BenchSpec::new(
                "vcan0",
                "sine:1:1".parse().expect("a profile"),
            )),
            other => panic!("no spec for `{other}`"),
        };
        let spec = spec.expect("serializes");
        spec.as_object().expect("a table").keys().cloned().collect()
    };
    for opts in OPTIONS {
        let sub = cli.find_subcommand(opts.command).expect("a subcommand");
        let longs: Vec<&str> = sub.get_arguments().filter_map(|a| a.get_long()).collect();
        for long in longs.iter().filter(|l| !["help", "version"].contains(l)) {
            assert!(
                opts.settable.contains(long) || opts.owned.contains(long),
                "`recd {}`'s `--{long}` is neither settable nor owned",
                opts.command
            );
        }
        let fields = fields(opts.command);
        for flag in opts.settable.iter().chain(opts.owned) {
            assert!(
                longs.contains(flag),
                "`recd {}` has no `--{flag}`",
                opts.command
            );
        }
        for flag in opts.settable {
            assert!(
                fields.iter().any(|f| f == flag),
                "`recd {}`'s spec has no `{flag}`",
                opts.command
            );
        }
    }
    for kind in KINDS {
        assert!(options_of(kind).is_some(), "{kind}");
    }
    // Abbreviations (clap's `infer_long_args`) would be a way around the owned names: off.
    for argv in [
        &["recd", "sim", "--cand=/x"][..],
        &["recd", "replay", "x.mcap", "--verif"],
        &["recd", "firmware", "--bus=vcan0", "--lo=/x"],
    ] {
        let e = Cli::try_parse_from(argv).expect_err("an abbreviation");
        assert_eq!(
            e.kind(),
            clap::error::ErrorKind::UnknownArgument,
            "{argv:?}"
        );
    }
}
