//! Benchmark: `recd sweep` cases per second on all cores against one thread, and against a
//! shell loop of `recd sim` processes (one after the other, and `xargs -P` on all cores), on the
//! same 48 cases, in one run, each way timed `ROUNDS` times interleaved (medians reported).
//!
//!     cargo build --release -p host && cargo run --release -p host --example sweep_speed [DURATION_S]
//!
//! DURATION_S is each case's simulated time (default 30 s).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const ROUNDS: usize = 3;

fn recd() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    // target/release/examples/sweep_speed → target/release/recd
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let recd = dir.join("recd");
    assert!(
        recd.exists(),
        "{} is missing: cargo build --release -p host",
        recd.display()
    );
    recd
}

fn timed(c: &mut Command) -> f64 {
    let t = Instant::now();
    let out = c.output().expect("runs");
    assert!(
        out.status.success(),
        "{c:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    t.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let duration: f64 = std::env::args()
        .nth(1)
        .map_or(30.0, |d| d.parse().expect("DURATION_S"));
    let dir = std::env::temp_dir().join(format!("recd-sweep-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let sweep = dir.join("bench.toml");
    let roads = ["B", "C"];
    let speeds = [20, 50, 80, 110];
    let setups = [("hydraulic", ""), ("rec", "comfort"), ("rec", "harvest")];
    let replicates = 2;
    std::fs::write(
        &sweep,
        format!(
            "[sweep]\nreplicates = {replicates}\n[fixed]\nduration = {duration}\n[axes]\nroad = [\"B\", \"C\"]\nspeed = [20, 50, 80, 110]\nsetup = [{{ damper = \"hydraulic\" }}, {{ damper = \"rec\", controller = \"comfort\" }}, {{ damper = \"rec\", controller = \"harvest\" }}]\n"
        ),
    )
    .expect("sweep");
    // The same cases as `recd sim` command lines, in the sweep's order (seed = 1 + replicate).
    let recd = recd();
    let mut lines = Vec::new();
    for road in roads {
        for speed in speeds {
            for (damper, controller) in setups {
                for r in 0..replicates {
                    let c = if controller.is_empty() {
                        String::new()
                    } else {
                        format!(" --controller {controller}")
                    };
                    lines.push(format!(
                        "{} sim --json --duration {duration} --road {road} --speed {speed} --damper {damper}{c} --seed {}",
                        recd.display(),
                        1 + r
                    ));
                }
            }
        }
    }
    let cases = lines.len();
    let script = dir.join("loop.sh");
    std::fs::write(&script, lines.join(" >/dev/null\n") + " >/dev/null\n").expect("script");
    let list = dir.join("cases.txt");
    std::fs::write(&list, lines.join("\n") + "\n").expect("list");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (mut all, mut one, mut shell, mut xargs) = (vec![], vec![], vec![], vec![]);
    for _ in 0..ROUNDS {
        let out = dir.join("out");
        all.push(timed(
            Command::new(&recd)
                .arg("sweep")
                .arg(&sweep)
                .arg("--out")
                .arg(&out),
        ));
        one.push(timed(
            Command::new(&recd)
                .arg("sweep")
                .arg(&sweep)
                .arg("--out")
                .arg(&out)
                .args(["--jobs", "1"]),
        ));
        shell.push(timed(Command::new("bash").arg(&script)));
        xargs.push(timed(Command::new("bash").arg("-c").arg(format!(
            "xargs -P {cores} -I CMD bash -c 'CMD >/dev/null' < {}",
            list.display()
        ))));
    }
    let rate = |v: &[f64]| cases as f64 / median(v.to_vec());
    let (a, o, s, x) = (rate(&all), rate(&one), rate(&shell), rate(&xargs));
    println!(
        "{cases} cases of {duration} s simulated (hydraulic, REC comfort, REC harvest on B and C), median of {ROUNDS} interleaved rounds, {cores} cores:"
    );
    println!("  recd sweep, all cores ({cores} threads): {a:8.1} cases/s");
    println!(
        "  recd sweep --jobs 1:                  {o:8.1} cases/s   (all cores: {:.2}x)",
        a / o
    );
    println!(
        "  shell loop of recd sim:               {s:8.1} cases/s   (sweep on all cores: {:.2}x)",
        a / s
    );
    println!("  xargs -P {cores} of recd sim:              {x:8.1} cases/s   (sweep on all cores: {:.2}x)", a / x);
    let _ = std::fs::remove_dir_all(&dir);
}
