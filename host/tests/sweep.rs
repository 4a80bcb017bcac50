//! `recd sweep` as a user runs it: rows that `recd sim` reproduces, threads and shards that do
//! not change a cell, a shard killed mid-run, refusals.

mod common;

use common::{json_ok, recd, s, stderr, temp_dir};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

/// A header and rows of a CSV file (a plain reader, not the one `recd` writes with).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("table");
    let mut r = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header = r
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows = r
        .records()
        .map(|x| x.expect("row").iter().map(String::from).collect())
        .collect();
    (header, rows)
}

const SWEEP: &str = r#"
[sweep]
name = "test"
replicates = 2

[fixed]
duration = 1.5

[axes]
road = ["B", "C"]
speed = [20, 80]
setup = [
    { label = "hydraulic", damper = "hydraulic" },
    { label = "comfort", damper = "rec", controller = "comfort" },
    { label = "harvest", damper = "rec", controller = "harvest" },
]
"rec.r_i_ohm" = [16.67, 25]
"#;

/// Each row is the `recd sim` run of its options: the same numbers from the command line,
/// with the override as a parameter file, to the last bit.
#[test]
fn a_row_is_the_recd_sim_run_of_its_options() {
    let dir = temp_dir("sweep-test", "rows");
    let sweep = dir.join("s.toml");
    std::fs::write(&sweep, SWEEP).expect("write");
    let report = json_ok(&recd(&["sweep", s(&sweep), "--out", s(&dir), "--json"]));
    assert_eq!(report["total_cases"], 48);
    assert_eq!(report["failed"], 0);
    let (header, rows) = read_csv(&dir.join("results.csv"));
    assert_eq!(rows.len(), 48);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    // Case indexes in order, ids distinct.
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[col("case")], k.to_string());
    }
    let ids: std::collections::BTreeSet<&String> =
        rows.iter().map(|r| &r[col("case_id")]).collect();
    assert_eq!(ids.len(), 48);
    for k in [0, 13, 30, 47] {
        let r = &rows[k];
        let params = dir.join(format!("p{k}.toml"));
        std::fs::write(
            &params,
            format!("[rec]\nr_i_ohm = {}\n", r[col("rec.r_i_ohm")]),
        )
        .expect("params");
        let mut args = vec![
            "sim",
            "--json",
            "--duration",
            "1.5",
            "--road",
            &r[col("road")],
            "--speed",
            &r[col("speed")],
            "--seed",
            &r[col("seed")],
            "--damper",
            &r[col("damper")],
            "--params",
            s(&params),
        ];
        if !r[col("controller")].is_empty() {
            args.extend(["--controller", &r[col("controller")]]);
        }
        let o = recd(&args);
        let sim = json_ok(&o);
        // The number as `recd sim` printed it (serde_json's own parse may be 1 ulp off).
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let printed = |key: &str| -> f64 {
            let at = text.find(&format!("\"{key}\": ")).expect(key) + key.len() + 4;
            let token: String = text[at..]
                .chars()
                .take_while(|c| !matches!(c, ',' | '\n'))
                .collect();
            token.trim().parse().expect(key)
        };
        for key in [
            "rms_piston_speed_mps",
            "rms_weighted_body_accel_mps2",
            "rms_road_holding",
            "max_road_holding",
            "mean_load_power_w",
            "harvested_energy_j",
            "distance_m",
            "frames_sent",
            "bus_load_pct",
        ] {
            let cell: f64 = r[col(key)].parse().expect(key);
            assert_eq!(cell, printed(key), "case {k} `{key}`");
        }
        assert_eq!(
            r[col("road_class")],
            sim["road_class"].as_str().unwrap_or_default()
        );
    }
    // Replicates run on successive seeds, and two dampers of one replicate on the same road.
    assert_eq!(rows[0][col("seed")], "1");
    assert_eq!(rows[1][col("seed")], "2");
    assert_eq!(rows[0][col("setup")], rows[0][col("damper")]);
}

/// One thread, all cores, four shards merged: the same bytes.
#[test]
fn threads_and_shards_do_not_change_a_cell() {
    let dir = temp_dir("sweep-test", "shards");
    let sweep = dir.join("s.toml");
    std::fs::write(&sweep, SWEEP).expect("write");
    let one = dir.join("one");
    let all = dir.join("all");
    let sharded = dir.join("sharded");
    json_ok(&recd(&[
        "sweep",
        s(&sweep),
        "--out",
        s(&one),
        "--jobs",
        "1",
        "--json",
    ]));
    json_ok(&recd(&["sweep", s(&sweep), "--out", s(&all), "--json"]));
    let mut counted = 0;
    for i in 0..4 {
        let r = json_ok(&recd(&[
            "sweep",
            s(&sweep),
            "--out",
            s(&sharded),
            "--shard",
            &format!("{i}/4"),
            "--json",
        ]));
        counted += r["cases"].as_u64().unwrap_or(0);
    }
    assert_eq!(counted, 48);
    let m = json_ok(&recd(&[
        "sweep",
        "merge",
        s(&sharded),
        "--sweep",
        s(&sweep),
        "--json",
    ]));
    assert_eq!(
        (m["shards"].as_u64(), m["cases"].as_u64()),
        (Some(4), Some(48))
    );
    let bytes = |d: &Path| std::fs::read(d.join("results.csv")).expect("table");
    assert_eq!(bytes(&one), bytes(&all), "1 thread vs all cores");
    assert_eq!(
        bytes(&one),
        bytes(&sharded),
        "one process vs 4 shards merged"
    );
}

/// A shard killed with SIGKILL while its cases run leaves no file (or its old one); run again,
/// the merge is the same as the one-process sweep's.
#[test]
fn a_shard_killed_mid_run_and_run_again_merges_the_same() {
    let dir = temp_dir("sweep-test", "kill");
    let sweep = dir.join("s.toml");
    // Long enough cases that the process is still running when the first one is done.
    std::fs::write(&sweep, SWEEP.replace("duration = 1.5", "duration = 40")).expect("write");
    let one = dir.join("one");
    json_ok(&recd(&["sweep", s(&sweep), "--out", s(&one), "--json"]));
    let sharded = dir.join("sharded");
    for i in [0, 2, 3] {
        json_ok(&recd(&[
            "sweep",
            s(&sweep),
            "--out",
            s(&sharded),
            "--shard",
            &format!("{i}/4"),
            "--json",
        ]));
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_recd"))
        .args([
            "sweep",
            s(&sweep),
            "--out",
            s(&sharded),
            "--shard",
            "1/4",
            "--json",
            "--jobs",
            "1",
        ])
        .env("RUST_LOG", "recd_campaigns=debug")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // Readiness: the first finished case, announced on stderr.
    let mut lines = BufReader::new(child.stderr.take().expect("stderr")).lines();
    let first = lines
        .by_ref()
        .map_while(Result::ok)
        .find(|l| l.contains("case done"));
    assert!(first.is_some(), "no `case done` event from the shard");
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("wait");
    assert_eq!(
        status.code(),
        None,
        "the shard had finished before the kill: {status}"
    );
    assert!(
        !sharded.join("shard-1-of-4.csv").exists(),
        "a killed shard left a table"
    );
    let refused = recd(&["sweep", "merge", s(&sharded)]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        stderr(&refused).contains("shard-1-of-4.csv"),
        "{}",
        stderr(&refused)
    );
    json_ok(&recd(&[
        "sweep",
        s(&sweep),
        "--out",
        s(&sharded),
        "--shard",
        "1/4",
        "--json",
    ]));
    json_ok(&recd(&["sweep", "merge", s(&sharded), "--json"]));
    assert_eq!(
        std::fs::read(one.join("results.csv")).expect("one"),
        std::fs::read(sharded.join("results.csv")).expect("merged")
    );
}

/// A diverging case fills its row's error cell; the others run; exit 1 with the table written.
#[test]
fn a_failed_case_is_a_row_with_its_error_and_exit_1() {
    let dir = temp_dir("sweep-test", "failed");
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "[fixed]\nduration = 1\ndamper = \"hydraulic\"\n[axes]\n\"quarter_car.tyre_stiffness_n_per_m\" = [194400, 1e12]\n",
    )
    .expect("write");
    let o = recd(&["sweep", s(&sweep), "--out", s(&dir), "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 2 cases failed (first: case 1"),
        "{}",
        stderr(&o)
    );
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("report");
    assert_eq!(report["failed"], 1);
    let (header, rows) = read_csv(&dir.join("results.csv"));
    let e = header
        .iter()
        .position(|h| h == "error")
        .expect("error column");
    assert_eq!(rows[0][e], "");
    assert!(rows[1][e].contains("diverged"), "{}", rows[1][e]);
}

/// Malformed sweeps: exit 2 with the file, line and key, and no case run (no table).
#[test]
fn malformed_sweeps_exit_2_naming_line_and_key_before_any_case_runs() {
    let dir = temp_dir("sweep-test", "bad");
    for (i, (text, needle)) in [
        (
            "[axes]\nroad = [\"B\"]\nspeed = [10, 400]\n",
            "line 3, `speed`",
        ),
        (
            "[axes]\nroad = [\"B\"]\nsetup = []\n",
            "line 3, `setup`: the axis is empty",
        ),
        (
            "[fixed]\nduration = 1\n[axes]\nwheels = [4]\n",
            "line 4, `wheels`",
        ),
        (
            "[axes]\n\"rec.r_i_ohm\" = [16, -1]\n",
            "line 2, `rec.r_i_ohm`",
        ),
        ("[axes]\nroad = [\"B\"]\n[axis]\nspeed = [1]\n", "line 3"),
        // Hostile sizes (issue 21): a range with an infinite count, a product of axes over the
        // case limit, one case twice.
        (
            "[axes]\nspeed = { from = 0, to = 1, step = 1e-320 }\n",
            "line 2, `speed`",
        ),
        (
            "[sweep]\nreplicates = 4000000000\n[axes]\nroad = [\"B\", \"C\"]\n",
            "line 3, `axes`: 8000000000 cases",
        ),
        (
            "[axes]\nroad = [\"B\", \"B\"]\n",
            "line 1, `axes`: cases 1 and 2 are the same run",
        ),
    ]
    .iter()
    .enumerate()
    {
        let sweep = dir.join(format!("bad{i}.toml"));
        std::fs::write(&sweep, text).expect("write");
        let out = dir.join(format!("out{i}"));
        let o = recd(&["sweep", s(&sweep), "--out", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains(&format!("bad{i}.toml: {needle}")),
            "{text}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.join("results.csv").exists());
    }
    // The case limit is the user's to raise or lower.
    let two = dir.join("two.toml");
    std::fs::write(
        &two,
        "[fixed]\nduration = 0.1\n[axes]\nroad = [\"B\", \"C\"]\n",
    )
    .expect("write");
    let o = recd(&[
        "sweep",
        s(&two),
        "--out",
        s(&dir.join("two")),
        "--max-cases",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("over the limit of 1 (--max-cases"),
        "{}",
        stderr(&o)
    );
    let o = recd(&[
        "sweep",
        s(&two),
        "--out",
        s(&dir.join("two")),
        "--max-cases",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = recd(&["sweep", s(&dir.join("absent.toml")), "--out", s(&dir)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("absent.toml"), "{}", stderr(&o));
    let o = recd(&[
        "sweep",
        s(&dir.join("absent.toml")),
        "--out",
        s(&dir),
        "--shard",
        "4/4",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
}

/// A cycle file that never ends (a device, `/dev/zero`) is refused once the 64 MiB that bound
/// every text input are read, exit 2 naming it: recd never reads more (its peak resident memory
/// stays far below what reading on would take; the run is under a 4 GiB address-space limit so
/// that a reader without a bound fails there rather than filling the machine).
#[test]
fn a_cycle_file_that_never_ends_is_refused_in_bounded_memory() {
    use nix::sys::resource::{getrusage, UsageWho};
    let dir = temp_dir("sweep-test", "endless");
    let sweep = dir.join("endless.toml");
    std::fs::write(
        &sweep,
        "[fixed]\ncycle = \"/dev/zero\"\n[axes]\nroad = [\"B\", \"C\"]\n",
    )
    .expect("write");
    let o = Command::new("sh")
        .args([
            "-c",
            "ulimit -v 4194304 && exec \"$0\" \"$@\"",
            env!("CARGO_BIN_EXE_recd"),
            "sweep",
            s(&sweep),
            "--out",
            s(&dir.join("out")),
        ])
        .output()
        .expect("sh runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("/dev/zero"), "{err}");
    assert!(err.contains("larger than 64 MiB"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // The largest child of this test process so far (the other tests' runs are far smaller):
    // the 64 MiB read, the binary and its threads.
    let peak_mib = getrusage(UsageWho::RUSAGE_CHILDREN)
        .expect("rusage")
        .max_rss()
        >> 10;
    assert!(
        peak_mib < 512,
        "a recd of this test peaked at {peak_mib} MiB"
    );
}
