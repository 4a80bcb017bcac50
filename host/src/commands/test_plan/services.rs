//! A step's services: `recd firmware …` and `recd rig-sim …` processes beside the step, each
//! started once it says it is ready (its `…: ready` line on stderr) and stopped after the step.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The longest a service may take to be ready (only a broken build or machine takes this long).
const READY_WITHIN: Duration = Duration::from_secs(60);

/// The longest a service may take to stop after SIGTERM before it is killed.
const STOP_WITHIN: Duration = Duration::from_secs(10);

/// Starts the services in order, then SIGKILLs those of `kill` (a dead firmware); on failure,
/// stops those already running and says why.
pub fn start(exe: &Path, services: &[Vec<String>], kill: &[usize]) -> Result<Vec<Child>, String> {
    let mut running = Vec::new();
    for args in services {
        match start_one(exe, args) {
            Ok(child) => running.push(child),
            Err(why) => {
                stop(running);
                return Err(why);
            }
        }
    }
    // Killed and reaped here, so that `stop` never signals a pid that is no longer ours.
    let mut alive = Vec::new();
    for (i, mut child) in running.into_iter().enumerate() {
        if kill.contains(&i) {
            let _ = child.kill();
            let _ = child.wait();
        } else {
            alive.push(child);
        }
    }
    Ok(alive)
}

fn start_one(exe: &Path, args: &[String]) -> Result<Child, String> {
    let name = format!("recd {}", args.join(" "));
    let mut child = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("service `{name}` did not start: {e}"))?;
    let stderr = child.stderr.take().ok_or("no stderr")?;
    let (tx, rx) = std::sync::mpsc::channel::<Result<(), String>>();
    // Reads the service's stderr to its end (so it never blocks on a full pipe), passing its
    // lines on as diagnostics; a service that ends before it is ready sends its last line.
    std::thread::spawn(move || {
        let mut ready = Some(tx);
        let mut last = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            tracing::debug!(service = %line);
            if line.ends_with(": ready") {
                if let Some(tx) = ready.take() {
                    let _ = tx.send(Ok(()));
                }
            }
            last = line;
        }
        if let Some(tx) = ready {
            let _ = tx.send(Err(last));
        }
    });
    let outcome = rx.recv_timeout(READY_WITHIN);
    if let Ok(Ok(())) = outcome {
        return Ok(child);
    }
    let _ = child.kill();
    let status = child.wait();
    Err(match (outcome, status) {
        (Ok(Err(last)), Ok(s)) => {
            format!("service `{name}` exited ({s}) before it was ready: {last}")
        }
        _ => format!("service `{name}` was not ready within {READY_WITHIN:?}"),
    })
}

/// Stops the services: SIGTERM, then SIGKILL for one still running after [`STOP_WITHIN`].
pub fn stop(services: Vec<Child>) {
    for child in &services {
        if let Ok(pid) = i32::try_from(child.id()) {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(pid),
                nix::sys::signal::Signal::SIGTERM,
            );
        }
    }
    let deadline = Instant::now() + STOP_WITHIN;
    for mut child in services {
        while child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
}
