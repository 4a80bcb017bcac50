//! A step's services: `recd firmware …` and `recd rig-sim …` processes beside the step, each
//! in a process group of its own, started once it says it is ready (its `…: ready` line on
//! stderr, awaited for [`READY_WITHIN`] at most) and stopped with its group after the step.

use super::child;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

/// The longest a service may take to be ready (only a broken build or machine takes this long).
pub const READY_WITHIN: Duration = Duration::from_secs(60);

/// Why the services did not all start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NotStarted {
    /// One could not be spawned, or exited before it was ready: the step fails.
    Failed(String),
    /// One was not ready in time: the step is an error, as a step past its timeout.
    TimedOut(String),
    /// SIGINT/SIGTERM arrived while waiting.
    Interrupted,
}

/// Starts the services in order, each awaited until ready (at most `ready_within`, or until
/// `stop` is set), then SIGKILLs those of `kill` (a dead firmware) with their groups; on
/// failure, stops those already running and says why.
pub fn start(
    exe: &Path,
    services: &[Vec<String>],
    kill: &[usize],
    ready_within: Duration,
    stop: &AtomicBool,
) -> Result<Vec<Child>, NotStarted> {
    let mut running = Vec::new();
    for args in services {
        match start_one(exe, args, ready_within, stop) {
            Ok(child) => running.push(child),
            Err(why) => {
                self::stop(running);
                return Err(why);
            }
        }
    }
    let mut alive = Vec::new();
    for (i, mut child) in running.into_iter().enumerate() {
        if kill.contains(&i) {
            child::reap(&mut child);
        } else {
            alive.push(child);
        }
    }
    Ok(alive)
}

fn start_one(
    exe: &Path,
    args: &[String],
    ready_within: Duration,
    stop: &AtomicBool,
) -> Result<Child, NotStarted> {
    let name = format!("recd {}", args.join(" "));
    let mut child = child::spawn(
        Command::new(exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    )
    .map_err(|e| NotStarted::Failed(format!("service `{name}` did not start: {e}")))?;
    let Some(stderr) = child.stderr.take() else {
        child::reap(&mut child);
        return Err(NotStarted::Failed(format!("service `{name}`: no stderr")));
    };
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
    let until = Instant::now() + ready_within;
    let outcome = loop {
        if stop.load(Ordering::Relaxed) {
            break Err(NotStarted::Interrupted);
        }
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            break Err(NotStarted::TimedOut(format!(
                "service `{name}` was not ready within {} s",
                ready_within.as_secs_f64()
            )));
        }
        match rx.recv_timeout(left.min(Duration::from_millis(50))) {
            Ok(Ok(())) => break Ok(()),
            Ok(Err(last)) => break Err(NotStarted::Failed(last)),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                break Err(NotStarted::Failed("its stderr closed".into()))
            }
        }
    };
    match outcome {
        Ok(()) => Ok(child),
        Err(NotStarted::Failed(last)) => {
            let status =
                child::reap(&mut child).map_or_else(|| "status unknown".into(), |s| s.to_string());
            Err(NotStarted::Failed(format!(
                "service `{name}` exited ({status}) before it was ready: {last}"
            )))
        }
        Err(why) => {
            child::stop(&mut child, child::STOP_GRACE);
            Err(why)
        }
    }
}

/// Stops the services with their groups: SIGTERM, then SIGKILL for what is still running after
/// [`child::STOP_GRACE`].
pub fn stop(services: Vec<Child>) {
    for child in &services {
        child::signal(child, nix::sys::signal::Signal::SIGTERM);
    }
    let until = Instant::now() + child::STOP_GRACE;
    for mut child in services {
        while !child::exited(&child) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        child::reap(&mut child);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exists(pid: u32) -> bool {
        Path::new(&format!("/proc/{pid}")).exists()
    }

    /// A service that never says it is ready (here `sleep`, standing in for a hung server) is
    /// given up after its bound, and its process is gone; so is one waited for when SIGTERM
    /// arrives.
    #[test]
    fn a_service_that_is_never_ready_is_bounded_and_stopped() {
        let flag = AtomicBool::new(false);
        let t = Instant::now();
        let why = start(
            Path::new("sleep"),
            &[vec!["300".into()]],
            &[],
            Duration::from_millis(200),
            &flag,
        )
        .expect_err("never ready");
        assert!(t.elapsed() < Duration::from_secs(30));
        assert_eq!(
            why,
            NotStarted::TimedOut("service `recd 300` was not ready within 0.2 s".into())
        );
        let flag = AtomicBool::new(true);
        let why = start(
            Path::new("sleep"),
            &[vec!["300".into()]],
            &[],
            READY_WITHIN,
            &flag,
        )
        .expect_err("interrupted");
        assert_eq!(why, NotStarted::Interrupted);
    }

    /// A service that exits before it is ready names its last line.
    #[test]
    fn a_service_that_exits_names_its_last_line() {
        let flag = AtomicBool::new(false);
        let why = start(
            Path::new("sh"),
            &[vec!["-c".into(), "echo no bus >&2; exit 3".into()]],
            &[],
            READY_WITHIN,
            &flag,
        )
        .expect_err("exits");
        let NotStarted::Failed(text) = why else {
            panic!("{why:?}")
        };
        assert!(
            text.contains("exit status: 3") && text.ends_with(": no bus"),
            "{text}"
        );
    }

    /// A ready service is running until stopped, and gone after.
    #[test]
    fn a_ready_service_runs_until_stopped() {
        let flag = AtomicBool::new(false);
        let running = start(
            Path::new("sh"),
            &[vec![
                "-c".into(),
                "echo 'x: ready' >&2; exec sleep 300".into(),
            ]],
            &[],
            READY_WITHIN,
            &flag,
        )
        .expect("ready");
        let pid = running[0].id();
        assert!(exists(pid));
        stop(running);
        assert!(!exists(pid));
    }
}
