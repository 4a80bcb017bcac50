//! The plan runner's child processes (steps and services): each spawned in a process group of
//! its own, waited for with a deadline and the stop flag of SIGINT/SIGTERM, and stopped with its
//! whole group, so that nothing it started outlives it.
//!
//! A child is never reaped before its group is killed: [`exited`] asks with `WNOWAIT`, so the
//! group's id (the child's pid) stays ours, not reusable, until [`reap`] has signalled it.

use nix::sys::signal::{killpg, Signal};
use nix::sys::wait::{waitid, Id, WaitPidFlag, WaitStatus};
use nix::unistd::Pid;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often a wait looks at the child, the clock and the stop flag.
const POLL: Duration = Duration::from_millis(10);

/// The longest a child may take to end after SIGTERM (a `recd` run stops at its next tick and
/// prints its summary) before its group is SIGKILLed.
pub const STOP_GRACE: Duration = Duration::from_secs(5);

/// Spawns `command` as the leader of a new process group.
pub fn spawn(command: &mut Command) -> std::io::Result<Child> {
    command.process_group(0).spawn()
}

/// How a wait ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waited {
    /// The child exited by itself (not yet reaped).
    Exited,
    /// The deadline passed first.
    TimedOut,
    /// SIGINT or SIGTERM reached `recd test` first.
    Interrupted,
}

/// The child's process group (its pid: it leads the group it was spawned in).
fn group(child: &Child) -> Option<Pid> {
    i32::try_from(child.id()).ok().map(Pid::from_raw)
}

/// Whether the child has ended, without reaping it.
pub fn exited(child: &Child) -> bool {
    let Some(pid) = group(child) else {
        return true;
    };
    let flags = WaitPidFlag::WEXITED | WaitPidFlag::WNOHANG | WaitPidFlag::WNOWAIT;
    !matches!(waitid(Id::Pid(pid), flags), Ok(WaitStatus::StillAlive))
}

/// Waits until the child exits, `deadline` passes, or `stop` is set (whichever comes first).
pub fn wait(child: &Child, deadline: Option<Instant>, stop: &AtomicBool) -> Waited {
    loop {
        if exited(child) {
            return Waited::Exited;
        }
        if stop.load(Ordering::Relaxed) {
            return Waited::Interrupted;
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return Waited::TimedOut;
        }
        std::thread::sleep(POLL);
    }
}

/// Signals the child's whole group (an empty group is no error).
pub fn signal(child: &Child, sig: Signal) {
    if let Some(pgid) = group(child) {
        let _ = killpg(pgid, sig);
    }
}

/// Ends the child and everything in its group, and reaps it: SIGTERM to the group, up to
/// `grace` for the child to exit, then SIGKILL to the group (whatever is left of it).
pub fn stop(child: &mut Child, grace: Duration) -> Option<ExitStatus> {
    if !exited(child) {
        signal(child, Signal::SIGTERM);
        let until = Instant::now() + grace;
        while !exited(child) && Instant::now() < until {
            std::thread::sleep(POLL);
        }
    }
    reap(child)
}

/// SIGKILLs what is left of the child's group (the child itself too if it still runs) and
/// reaps the child.
pub fn reap(child: &mut Child) -> Option<ExitStatus> {
    signal(child, Signal::SIGKILL);
    child.wait().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alive(pid: u32) -> bool {
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            !s.rsplit_once(')')
                .is_some_and(|(_, r)| r.trim_start().starts_with('Z'))
        })
    }

    /// A child that outlives its deadline is reported, and stopping it ends its whole group:
    /// here a shell and the `sleep` it started in the background.
    #[test]
    fn a_timed_out_child_is_stopped_with_its_group() {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "sleep 300 & echo $!; wait"])
            .stdout(std::process::Stdio::piped());
        let mut child = spawn(&mut cmd).expect("sh");
        let mut line = String::new();
        use std::io::BufRead;
        std::io::BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut line)
            .expect("the background pid");
        let grandchild: u32 = line.trim().parse().expect("pid");
        let flag = AtomicBool::new(false);
        let deadline = Instant::now() + Duration::from_millis(50);
        assert_eq!(wait(&child, Some(deadline), &flag), Waited::TimedOut);
        assert!(alive(grandchild));
        let status = stop(&mut child, STOP_GRACE);
        assert!(status.is_some_and(|s| !s.success()));
        assert!(!alive(child.id()));
        // SIGKILL is delivered asynchronously: the grandchild is gone within moments.
        let until = Instant::now() + Duration::from_secs(5);
        while alive(grandchild) && Instant::now() < until {
            std::thread::sleep(POLL);
        }
        assert!(!alive(grandchild), "the group's other process outlived it");
    }

    /// The stop flag ends a wait; a child that exits by itself is waited for until it does.
    #[test]
    fn the_stop_flag_ends_a_wait_and_an_exit_is_seen() {
        let child = spawn(Command::new("sleep").arg("300")).expect("sleep");
        let flag = AtomicBool::new(true);
        assert_eq!(wait(&child, None, &flag), Waited::Interrupted);
        let mut child = child;
        let _ = stop(&mut child, STOP_GRACE);
        let mut quick = spawn(&mut Command::new("true")).expect("true");
        let flag = AtomicBool::new(false);
        assert_eq!(wait(&quick, None, &flag), Waited::Exited);
        assert!(reap(&mut quick).is_some_and(|s| s.success()));
    }
}
