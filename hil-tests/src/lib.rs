//! Helpers for the whole-system tests over vcan: locating the `recd` binary, running it as a
//! process (waiting for its `ready` line, not for a guess of time), reading its JSON, and a raw
//! socket to watch and put frames on the bus; and for all the workspace's tests, the machine's
//! tools found through the set-up list ([`tools`]), the one retry of real-time runs
//! ([`retry`]), and a viewer of `recd --live` ([`live_viewer`]).
//!
//! What it must never do: pass a test that did not run, or install anything. Without vcan the
//! tests re-run themselves inside the qemu guest (`hil-tests/guest-run`); if that cannot boot,
//! they fail; a missing tool fails a test with one line naming `cargo xtask setup`.

pub mod cortex_m4;
pub mod live_viewer;
pub mod log_read;
pub mod retry;
pub mod tools;

pub use cortex_m4::cortex_m4_elf;

use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The `recd` binary of the same build (`target/<profile>/recd`, next to `deps/`).
pub fn recd_path() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let dir = exe
        .parent()
        .and_then(|p| p.parent())
        .expect("target/<profile>");
    let path = dir.join("recd");
    assert!(
        path.exists(),
        "{} not found: build it first (`cargo build --release -p host`, or run the whole `cargo xtask test`)",
        path.display()
    );
    path
}

/// Runs `recd ARGS` to completion.
pub fn recd(args: &[&str]) -> Output {
    Command::new(recd_path())
        .args(args)
        .output()
        .expect("recd runs")
}

/// Starts `recd ARGS` in the background (stdout piped for its JSON).
pub fn spawn_recd(args: &[&str]) -> Server {
    Server(Some(
        Command::new(recd_path())
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("recd starts"),
    ))
}

/// A `recd` process a test started in the background (a server such as `firmware` or `rig-sim`, or
/// a run): killed when dropped, so that a test that fails half-way leaves no process behind on
/// the bus for the next one.
#[derive(Debug)]
pub struct Server(Option<Child>);

impl Server {
    /// Its pid.
    pub fn id(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }

    /// Sends it `sig` (e.g. "-KILL", "-STOP").
    pub fn signal(&self, sig: &str) {
        signal(self.id(), sig);
    }

    /// Waits for it to end; its output.
    pub fn wait(mut self) -> Output {
        self.0
            .take()
            .expect("running")
            .wait_with_output()
            .expect("output")
    }

    /// Stops it with SIGTERM; its output.
    pub fn terminate(mut self) -> Output {
        terminate(self.0.take().expect("running"))
    }

    /// Waits for it to end by itself (a `--once` firmware after its run), at most `bound`; kills
    /// it and fails after that.
    pub fn wait_exit(mut self, bound: Duration) -> Output {
        wait_exit(self.0.take().expect("running"), bound)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Starts `command` (a server) and returns once it has printed a `…: ready` line on stderr (its
/// sockets are open); the rest of its stderr is passed on.
pub fn spawn_ready_command(command: &mut Command) -> Server {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the server starts");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut ready = Some(tx);
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            eprintln!("{line}");
            if line.ends_with(": ready") {
                if let Some(tx) = ready.take() {
                    let _ = tx.send(());
                }
            }
        }
    });
    let server = Server(Some(child));
    // A generous bound: only a broken build or machine takes this long.
    assert!(
        rx.recv_timeout(Duration::from_secs(60)).is_ok(),
        "{command:?} never said it was ready"
    );
    server
}

/// Starts `recd ARGS` (a server: `firmware`, `rig-sim`) once it is ready (see
/// [`spawn_ready_command`]).
pub fn spawn_ready(args: &[&str]) -> Server {
    let mut c = Command::new(recd_path());
    c.args(args);
    spawn_ready_command(&mut c)
}

/// Starts `recd firmware` on `iface` for `corner` with `extra` options, once it listens.
pub fn start_firmware_with(iface: &str, corner: u8, extra: &[&str]) -> Server {
    let c = corner.to_string();
    let mut args = vec!["firmware", "--bus", iface, "--corner", &c, "--json"];
    args.extend_from_slice(extra);
    spawn_ready(&args)
}

/// Starts `recd firmware --lockstep --once` on `iface` for `corner` (default flags otherwise),
/// once it listens: it serves one lockstep run and exits when that run ends.
pub fn start_firmware(iface: &str, corner: u8) -> Server {
    start_firmware_with(iface, corner, &["--lockstep", "--once"])
}

/// Parses a successful run's JSON.
pub fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "recd failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

/// Sends `signal` (e.g. "-TERM") to a process.
pub fn signal(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status();
}

/// Sends SIGTERM to a child and returns its output.
pub fn terminate(child: Child) -> Output {
    signal(child.id(), "-TERM");
    child.wait_with_output().expect("child exits")
}

/// Waits for a child that ends by itself (a `--once` firmware after its run), at most `bound`;
/// kills it and fails after that.
pub fn wait_exit(mut child: Child, bound: Duration) -> Output {
    let t = Instant::now();
    while t.elapsed() < bound {
        if child.try_wait().expect("status").is_some() {
            return child.wait_with_output().expect("output");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let out = child.wait_with_output().expect("output");
    panic!(
        "the process did not exit within {bound:?}: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

/// A raw socket on `iface` (to watch the bus, or put frames on it).
pub fn raw_socket(iface: &str) -> CanSocket {
    CanSocket::open(iface).unwrap_or_else(|e| panic!("{iface} opens: {e}"))
}

/// Waits (at most `bound`) until a data frame with identifier `id` whose bytes satisfy `pred`
/// is on the bus: the sign that a run is under way, or has reached a state.
pub fn wait_for_frame(
    sock: &CanSocket,
    id: u16,
    bound: Duration,
    pred: impl Fn(&[u8]) -> bool,
) -> Vec<u8> {
    let t = Instant::now();
    sock.set_read_timeout(Duration::from_millis(100))
        .expect("timeout");
    while t.elapsed() < bound {
        if let Ok(CanFrame::Data(d)) = sock.read_frame() {
            if d.raw_id() == u32::from(id) && pred(d.data()) {
                return d.data().to_vec();
            }
        }
    }
    panic!("no frame {id:03X} as awaited within {bound:?}");
}

/// Whether `iface` exists here.
pub fn have_iface(iface: &str) -> bool {
    std::path::Path::new("/sys/class/net").join(iface).exists()
}

/// Keys of a sim summary that depend on the machine, not on the run.
pub const MACHINE_KEYS: [&str; 5] = [
    "wall_time_s",
    "realtime_factor",
    "bus",
    "round_trip_us",
    "missed_commands",
];

/// The summary without the machine-dependent keys.
pub fn physics_of(v: &serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    let mut m = v.as_object().expect("object").clone();
    for k in MACHINE_KEYS {
        m.remove(k);
    }
    m
}

/// The keys where two summaries differ (machine keys aside), with both values: for messages.
pub fn physics_diff(a: &serde_json::Value, b: &serde_json::Value) -> Vec<String> {
    let (a, b) = (physics_of(a), physics_of(b));
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| format!("{k}: {:?} vs {:?}", a.get(k), b.get(k)))
        .collect()
}

/// One `recd` example line of the README or the manual (in an indented code block).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Example {
    /// The document, relative to the workspace root (`README.md`, `docs/usage.md`).
    pub file: &'static str,
    /// Line number in that document.
    pub line: usize,
    /// The command, without its comment and without a trailing `&`.
    pub command: String,
    /// The document starts it in the background (`… &`).
    pub background: bool,
}

/// The documents whose examples the tests run, in the order they run: the README, then the
/// manual in `docs/`. An example may use what an earlier one made or started (a log, a
/// background firmware), in its own document or an earlier one.
pub const DOCUMENTS: &[&str] = &[
    "README.md",
    "docs/usage.md",
    "docs/testing.md",
    "docs/cortex-m4.md",
    "docs/fmu.md",
    "docs/fe.md",
    "docs/vehicle-logs.md",
    "docs/live.md",
    "docs/campaigns.md",
    "docs/bench.md",
    "docs/benchmarks.md",
    "docs/contract.md",
];

/// A path relative to the workspace root.
fn workspace_path(relative: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(relative)
}

/// Every example line of [`DOCUMENTS`] that runs `recd`, in their order: a line of an indented
/// code block that starts with `recd `, or a `hil-tests/guest-run` line whose command runs
/// `recd`. Fails when `docs/` holds a Markdown file that [`DOCUMENTS`] does not list, so that no
/// document's examples escape the tests.
pub fn readme_examples() -> Vec<Example> {
    let mut in_docs: Vec<String> = std::fs::read_dir(workspace_path("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".md"))
        .map(|name| format!("docs/{name}"))
        .collect();
    in_docs.sort();
    let mut listed: Vec<String> = DOCUMENTS
        .iter()
        .filter(|d| d.starts_with("docs/"))
        .map(|d| d.to_string())
        .collect();
    listed.sort();
    assert_eq!(
        in_docs, listed,
        "the documents in docs/ and hil_tests::DOCUMENTS differ (add a new one to DOCUMENTS)"
    );
    DOCUMENTS.iter().copied().flat_map(examples_in).collect()
}

/// The `recd` example lines of one document.
fn examples_in(file: &'static str) -> Vec<Example> {
    let text = std::fs::read_to_string(workspace_path(file)).expect(file);
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.starts_with("    "))
        .filter_map(|(i, l)| {
            let code = l.trim();
            let command = code.find("  #").map_or(code, |k| &code[..k]).trim_end();
            let runs_recd = command.starts_with("recd ")
                || (command.starts_with("hil-tests/guest-run") && command.contains("recd "));
            runs_recd.then(|| {
                let background = command.ends_with(" &");
                Example {
                    file,
                    line: i + 1,
                    command: command.trim_end_matches(" &").trim_end().to_string(),
                    background,
                }
            })
        })
        .collect()
}

/// How a test runs one example of the documents: its command with the options of `extra` (a
/// shorter `--duration`, say) in place of its own or added, expecting `status`.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    /// The document's command, exactly.
    pub command: &'static str,
    /// `--option value` pairs that replace the command's, or are added.
    pub extra: &'static str,
    /// Expected exit status (foreground lines).
    pub status: i32,
}

/// `command` with each `--option value` of `extra` in place of the command's own, or appended;
/// appended inside a closing `'` (a `guest-run bash -c '…'` line), so that the options reach the
/// last command of the quoted script.
pub fn with_options(command: &str, extra: &str) -> String {
    let (body, quote) = match command.strip_suffix('\'') {
        Some(body) => (body, "'"),
        None => (command, ""),
    };
    let mut words: Vec<String> = body.split(' ').map(str::to_string).collect();
    let extra: Vec<&str> = extra.split_whitespace().collect();
    for pair in extra.chunks(2) {
        match words.iter().position(|w| w == pair[0]) {
            Some(k) if pair.len() == 2 && k + 1 < words.len() => words[k + 1] = pair[1].to_string(),
            _ => words.extend(pair.iter().map(|w| w.to_string())),
        }
    }
    words.join(" ") + quote
}

/// Runs the examples of [`DOCUMENTS`] `selected` (those `covers` says are this test's) in their
/// order in `dir`, each as its plan says, with `recd` on the PATH and `cwd` as working directory;
/// background lines are started (and awaited ready) and stopped at the end. Fails when a
/// selected example has no plan or a plan no example (the documents and the test drift apart), and
/// on any unexpected exit status. Returns the foreground runs' outputs by command.
pub fn run_readme_examples(
    plans: &[Plan],
    covers: impl Fn(&Example) -> bool,
    cwd: &std::path::Path,
) -> Vec<(String, Output)> {
    let examples: Vec<Example> = readme_examples().into_iter().filter(covers).collect();
    for e in &examples {
        assert!(
            plans.iter().any(|p| p.command == e.command),
            "{} line {}: `{}` is not run by this test (add it to its plans)",
            e.file,
            e.line,
            e.command
        );
    }
    for p in plans {
        assert!(
            examples.iter().any(|e| e.command == p.command),
            "`{}` is no longer in README.md or docs/ (remove it from the plans)",
            p.command
        );
    }
    let bin = recd_path();
    let path = format!(
        "{}:{}",
        bin.parent().expect("dir").display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let shell = |command: &str| {
        let mut c = Command::new("bash");
        c.args(["-c", command]).current_dir(cwd).env("PATH", &path);
        c
    };
    let mut background: Vec<Server> = Vec::new();
    let mut outputs = Vec::new();
    for e in &examples {
        let plan = plans
            .iter()
            .find(|p| p.command == e.command)
            .expect("checked");
        let command = with_options(plan.command, plan.extra);
        eprintln!("  {} line {}: {command}", e.file, e.line);
        if e.background {
            background.push(spawn_ready_command(&mut shell(&format!("exec {command}"))));
        } else {
            let t = Instant::now();
            let out = shell(&command).output().expect("bash runs");
            eprintln!(
                "    exit {:?} after {:.1} s",
                out.status.code(),
                t.elapsed().as_secs_f64()
            );
            assert_eq!(
                out.status.code(),
                Some(plan.status),
                "{} line {}: `{command}`: {}",
                e.file,
                e.line,
                String::from_utf8_lossy(&out.stderr)
            );
            outputs.push((plan.command.to_string(), out));
        }
    }
    for server in background {
        let out = server.terminate();
        assert!(
            out.status.success(),
            "a background example of the documents ended with {}",
            out.status
        );
    }
    outputs
}

#[cfg(test)]
mod tests {
    use super::with_options;

    #[test]
    fn options_replace_or_are_added_inside_a_closing_quote() {
        assert_eq!(
            with_options("recd sim --duration 30 --bus vcan0", "--duration 5"),
            "recd sim --duration 5 --bus vcan0"
        );
        assert_eq!(
            with_options("recd sim --bus vcan0", "--duration 5 --seed 2"),
            "recd sim --bus vcan0 --duration 5 --seed 2"
        );
        assert_eq!(
            with_options(
                "guest-run bash -c 'a & recd sim --bus vcan0'",
                "--duration 5"
            ),
            "guest-run bash -c 'a & recd sim --bus vcan0 --duration 5'"
        );
        assert_eq!(with_options("recd sim", ""), "recd sim");
    }
}
