//! `recd test PLAN.toml [--out DIR]`: the steps of a test plan in order, each a `recd` run of
//! its own (this binary, as a child process: the run is exactly what the command line does), its
//! checks judged on its JSON summary, a table on the terminal as it goes, and `DIR/junit.xml`,
//! `DIR/results.json` and every step's MCAP log in DIR.
//!
//! What it must never do: write outside DIR (the plan's owned options are refused in
//! [`plan`]; a step's log is a plain file directly in DIR, whatever was planted there before),
//! or wait without end (every step and service is bounded in time, and SIGINT/SIGTERM stop it).
//!
//! Choices:
//! - A step that fails to run (exit 1 or 2 without a summary) fails every check that needs its
//!   summary, naming its error; the plan goes on with the next step. A `replay` of a log that a
//!   failed step did not write fails the same way (the log's path is emptied before each step,
//!   so a log of an earlier run is never taken for this one's).
//! - Each step and service runs in a process group of its own, and is stopped with its group
//!   (SIGTERM, then SIGKILL after 5 s): nothing it started outlives it.
//! - A step that runs past its timeout (see [`plan`]: `timeout_s`, by default from the step's
//!   duration) is stopped; it is an *error*, not a failure: each of its checks is a JUnit
//!   `<error>` and has `"verdict": "error"` in results.json, and the plan goes on.
//! - A step's services are started in order, each awaited (60 s at most) until it prints its
//!   `…: ready` line, and stopped after the step; a service that exits before it is ready fails
//!   the step's checks, naming it; one not ready in time is an error as a timeout is.
//! - SIGINT/SIGTERM (through [`recd_engine::realtime::runner::stop_on_signals`], the one handler of
//!   `recd`): the running step's group and its services are stopped, the step is an error
//!   (`"end": "interrupted"`), the steps after it are skipped (JUnit `<skipped>`), junit.xml and
//!   results.json are written, and `recd test` exits 1.
//! - The output folder defaults to `test-results/<plan name>`; files already there are
//!   replaced.
//! - Exit status: 0 when every check passes, 1 when any fails or is an error, or the run was
//!   interrupted, 2 for a malformed plan (before any step runs).

pub mod check;
mod child;
pub mod junit;
pub mod options;
pub mod plan;
mod services;

use crate::error::CampaignError;
use check::Outcome;
use plan::{Step, StepLog};
use recd_engine::spec::TestSpec;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A step's stdout kept at most (its JSON summary is a few kB; the rest is read and dropped).
const MAX_STDOUT_BYTES: usize = 16 << 20;

/// What a check came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// It holds.
    Passed,
    /// It does not hold (or the step gave no summary).
    Failed,
    /// Its step did not end by itself: it timed out, a service was not ready in time, or the
    /// plan was interrupted.
    Error,
    /// Its step did not run (the plan was interrupted before it).
    Skipped,
}

/// One check's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CheckResult {
    /// The check as written.
    pub check: String,
    /// Measured, limit, whether it holds.
    #[serde(flatten)]
    pub outcome: Outcome,
    /// Passed, failed, error or skipped.
    pub verdict: Verdict,
}

/// How a step's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StepEnd {
    /// Its process ran and exited by itself (whatever its exit status).
    Ran,
    /// It or one of its services could not start (its checks fail).
    DidNotStart,
    /// It ran past its timeout, or a service was not ready within its bound: stopped.
    TimedOut,
    /// SIGINT/SIGTERM reached `recd test` while it ran: stopped.
    Interrupted,
    /// Not run: the plan was interrupted before it.
    Skipped,
}

/// One step's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepResult {
    /// The step's name.
    pub name: String,
    /// `sim`, `replay` or `bench`.
    pub run: String,
    /// The command line after `recd`.
    pub command: Vec<String>,
    /// How its run ended.
    pub end: StepEnd,
    /// Its timeout, s.
    pub timeout_s: f64,
    /// The exit status, or null for a run killed by a signal or not run.
    pub exit_status: Option<i32>,
    /// Why the run gave no summary (its last line on stderr), or why it was stopped; or null.
    pub error: Option<String>,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
    /// The log the step wrote (`sim`, `bench`) or re-ran (`replay`).
    pub log: Option<PathBuf>,
    /// The run's JSON summary (with `exit_status`).
    pub summary: serde_json::Value,
    /// Its checks.
    pub checks: Vec<CheckResult>,
}

/// What `recd test` did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TestReport {
    /// The plan's name.
    pub plan: String,
    /// The plan file.
    pub file: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// Checks in the plan.
    pub checks: usize,
    /// Checks that failed.
    pub failed: usize,
    /// Checks of steps that timed out or were interrupted.
    pub errors: usize,
    /// Checks of steps not run.
    pub skipped: usize,
    /// Whether SIGINT/SIGTERM stopped the plan.
    pub interrupted: bool,
    /// Wall time of the plan, s.
    pub wall_time_s: f64,
    /// The steps.
    pub steps: Vec<StepResult>,
}

impl std::fmt::Display for TestReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let passed = self.checks - self.failed - self.errors - self.skipped;
        write!(
            f,
            "plan {}: {passed} of {} checks passed in {} steps ({:.1} s)",
            self.plan,
            self.checks,
            self.steps.len(),
            self.wall_time_s,
        )?;
        if self.errors > 0 {
            write!(f, ", {} errors", self.errors)?;
        }
        if self.interrupted {
            write!(f, ", interrupted ({} skipped)", self.skipped)?;
        }
        writeln!(
            f,
            "; junit.xml, results.json and the logs in {}",
            self.out.display()
        )
    }
}

/// Runs a plan spec (`recd test`): every step, then junit.xml and results.json.
///
/// Each step is a process of the `recd` binary at `recd`, in a process group of its own (so
/// that a step past its timeout is stopped with whatever it started): `recd test` passes
/// itself, a program that embeds this crate its installed `recd`, a test of the workspace
/// `env!("CARGO_BIN_EXE_recd")`. `on_step` sees each step's result as it ends, with its index
/// and the number of steps (`recd test` prints its table row there).
pub fn run(
    spec: &TestSpec,
    recd: &Path,
    on_step: &mut dyn FnMut(usize, usize, &StepResult),
) -> Result<TestReport, CampaignError> {
    let plan = plan::load(&spec.plan)?;
    let stop = recd_engine::realtime::runner::stop_on_signals()?;
    let out = spec.out.clone().unwrap_or_else(|| {
        let slug = plan::slug(&plan.name);
        PathBuf::from("test-results").join(if slug.is_empty() { "plan".into() } else { slug })
    });
    std::fs::create_dir_all(&out).map_err(|source| CampaignError::Io {
        path: out.clone(),
        source,
    })?;
    // Absolute, so that a path handed to a step never starts with `-` (never read as an option).
    let out = std::path::absolute(&out).map_err(|source| CampaignError::Io {
        path: out.clone(),
        source,
    })?;
    let _span = tracing::info_span!("test", plan = %plan.name).entered();
    let started = Instant::now();
    let mut steps: Vec<StepResult> = Vec::new();
    for (i, step) in plan.steps.iter().enumerate() {
        let result = if stop.load(Ordering::Relaxed) {
            skipped(&out, step, &steps)
        } else {
            run_step(recd, &out, step, &steps, &stop)
        };
        on_step(i, plan.steps.len(), &result);
        steps.push(result);
    }
    let count = |v: Verdict| {
        steps
            .iter()
            .flat_map(|s| &s.checks)
            .filter(|c| c.verdict == v)
            .count()
    };
    let report = TestReport {
        plan: plan.name.clone(),
        file: plan.path.clone(),
        out: out.clone(),
        checks: steps.iter().map(|s| s.checks.len()).sum(),
        failed: count(Verdict::Failed),
        errors: count(Verdict::Error),
        skipped: count(Verdict::Skipped),
        interrupted: stop.load(Ordering::Relaxed),
        wall_time_s: started.elapsed().as_secs_f64(),
        steps,
    };
    write(&out.join("junit.xml"), junit::document(&report).as_bytes())?;
    let json = serde_json::to_string_pretty(&report).unwrap_or_default() + "\n";
    write(&out.join("results.json"), json.as_bytes())?;
    Ok(report)
}

/// `recd test` with its steps run by the binary at `recd`: the table printed as the steps end
/// (not with `json`: then the report is printed as JSON at the end), and what to print on
/// stdout; exit 1 with the report when a check failed or is an error, or the plan was
/// interrupted.
pub fn command(
    spec: &TestSpec,
    recd: &Path,
    json: bool,
) -> Result<recd_engine::render::Output, CampaignError> {
    let report = run(spec, recd, &mut |i, n, step| {
        if !json {
            print_step(i, n, step);
        }
    })?;
    Ok(recd_engine::runs::output(&report, json, failure(&report)))
}

/// Why the plan did not pass, in one line, or `None` when it passed.
fn failure(r: &TestReport) -> Option<String> {
    let counts = format!(
        "{} of {} checks failed, {} errors",
        r.failed, r.checks, r.errors
    );
    if r.interrupted {
        let during = r
            .steps
            .iter()
            .find(|s| s.end == StepEnd::Interrupted)
            .map_or_else(
                || "between steps".to_string(),
                |s| format!("during step `{}`", s.name),
            );
        return Some(format!(
            "recd test {}: interrupted {during}; {counts}, {} skipped",
            r.plan, r.skipped
        ));
    }
    if let Some(s) = r.steps.iter().find(|s| s.end == StepEnd::TimedOut) {
        return Some(format!(
            "recd test {}: step `{}` {}; {counts}",
            r.plan,
            s.name,
            s.error.as_deref().unwrap_or("timed out")
        ));
    }
    let (s, c) = r.steps.iter().find_map(|s| {
        s.checks
            .iter()
            .find(|c| c.verdict != Verdict::Passed)
            .map(|c| (s, c))
    })?;
    Some(format!(
        "recd test {}: {} of {} checks failed; first: step `{}`, check `{}`: measured {}, limit {}",
        r.plan, r.failed, r.checks, s.name, c.check, c.outcome.measured, c.outcome.limit
    ))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), CampaignError> {
    Ok(recd_engine::files::write_atomically(path, bytes)?)
}

/// The log a step writes (in `out`) or re-runs.
fn log_of(out: &Path, step: &Step, earlier: &[StepResult]) -> Option<PathBuf> {
    match &step.log {
        StepLog::Writes(name) => Some(out.join(name)),
        StepLog::OfStep(i) => earlier[*i].log.clone(),
        StepLog::File(p) => Some(p.clone()),
    }
}

/// Empties the path of a log the step is about to write: a file, or a symlink planted there
/// (removed itself, never followed), so that the step writes a new plain file and a failed step
/// leaves no log of an earlier run behind for a replay to take as its own.
fn clear_log(path: &Path) -> Result<(), String> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("cannot replace {}: {e}", path.display())),
    }
}

/// The result of a step not run.
fn skipped(out: &Path, step: &Step, earlier: &[StepResult]) -> StepResult {
    let log = log_of(out, step, earlier);
    let summary = serde_json::json!({ "exit_status": null });
    let checks = step
        .checks
        .iter()
        .map(|(text, c)| CheckResult {
            check: text.clone(),
            outcome: Outcome {
                measured: "not run".into(),
                ..c.evaluate(&summary)
            },
            verdict: Verdict::Skipped,
        })
        .collect();
    StepResult {
        name: step.name.clone(),
        run: step.kind.clone(),
        command: step.command_line(log.as_deref().unwrap_or(Path::new(""))),
        end: StepEnd::Skipped,
        timeout_s: step.timeout_s,
        exit_status: None,
        error: Some("not run: the plan was interrupted".into()),
        wall_time_s: 0.0,
        log,
        summary,
        checks,
    }
}

/// What a step's process gave.
struct Ran {
    end: StepEnd,
    exit_status: Option<i32>,
    stdout: Vec<u8>,
    /// Its last line on stderr, or why it did not run or was stopped.
    why: Option<String>,
}

/// Runs one step as `recd ARGS` (its services beside it) and judges its checks.
fn run_step(
    exe: &Path,
    out: &Path,
    step: &Step,
    earlier: &[StepResult],
    stop: &AtomicBool,
) -> StepResult {
    let log = log_of(out, step, earlier);
    let command = step.command_line(log.as_deref().unwrap_or(Path::new("")));
    let _span = tracing::info_span!("step", name = %step.name).entered();
    let t = Instant::now();
    let ran = match (&step.log, &log) {
        (StepLog::Writes(_), Some(path)) => clear_log(path).err(),
        _ => None,
    }
    .map_or_else(
        || run_with_services(exe, step, &command, stop),
        |why| Ran {
            end: StepEnd::DidNotStart,
            exit_status: None,
            stdout: Vec::new(),
            why: Some(why),
        },
    );
    let wall_time_s = t.elapsed().as_secs_f64();
    let mut summary: serde_json::Value = serde_json::from_slice(&ran.stdout)
        .ok()
        .filter(serde_json::Value::is_object)
        .unwrap_or_else(|| serde_json::json!({}));
    let stopped = matches!(ran.end, StepEnd::TimedOut | StepEnd::Interrupted);
    let error = if stopped || summary.as_object().is_some_and(|o| o.is_empty()) {
        Some(ran.why.unwrap_or_else(|| "no output".into()))
    } else {
        None
    };
    summary["exit_status"] = ran.exit_status.map_or(serde_json::Value::Null, Into::into);
    let checks = step
        .checks
        .iter()
        .map(|(text, c)| {
            let outcome = c.evaluate(&summary);
            let verdict = if stopped {
                Verdict::Error
            } else if outcome.passed {
                Verdict::Passed
            } else {
                Verdict::Failed
            };
            CheckResult {
                check: text.clone(),
                outcome: Outcome {
                    passed: verdict == Verdict::Passed,
                    ..outcome
                },
                verdict,
            }
        })
        .collect();
    StepResult {
        name: step.name.clone(),
        run: step.kind.clone(),
        command,
        end: ran.end,
        timeout_s: step.timeout_s,
        exit_status: ran.exit_status,
        error,
        wall_time_s,
        log,
        summary,
        checks,
    }
}

/// The step's services, then its process, each bounded in time and stopped by `stop`.
fn run_with_services(exe: &Path, step: &Step, command: &[String], stop: &AtomicBool) -> Ran {
    let not_run = |end, why: String| Ran {
        end,
        exit_status: None,
        stdout: Vec::new(),
        why: Some(why),
    };
    let running = match services::start(
        exe,
        &step.services,
        &step.kill,
        services::READY_WITHIN,
        stop,
    ) {
        Ok(running) => running,
        Err(services::NotStarted::Failed(why)) => {
            return not_run(StepEnd::DidNotStart, format!("the step did not run: {why}"))
        }
        Err(services::NotStarted::TimedOut(why)) => return not_run(StepEnd::TimedOut, why),
        Err(services::NotStarted::Interrupted) => {
            return not_run(
                StepEnd::Interrupted,
                "interrupted (SIGINT/SIGTERM) while its services started".into(),
            )
        }
    };
    let ran = run_process(exe, command, step.timeout_s, stop);
    services::stop(running);
    ran
}

/// Runs `recd COMMAND` in a process group of its own until it exits, its timeout passes or
/// `stop` is set; the last two stop its group.
fn run_process(exe: &Path, command: &[String], timeout_s: f64, stop: &AtomicBool) -> Ran {
    let spawned = child::spawn(
        Command::new(exe)
            .args(command)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    );
    let mut process = match spawned {
        Ok(p) => p,
        Err(e) => {
            return Ran {
                end: StepEnd::DidNotStart,
                exit_status: None,
                stdout: Vec::new(),
                why: Some(format!("the step did not run: {e}")),
            }
        }
    };
    let rx = read_pipes(&mut process);
    let deadline =
        Instant::now() + Duration::try_from_secs_f64(timeout_s).unwrap_or(Duration::from_secs(60));
    let waited = child::wait(&process, Some(deadline), stop);
    let status = match waited {
        child::Waited::Exited => child::reap(&mut process),
        _ => child::stop(&mut process, child::STOP_GRACE),
    };
    // The group is gone, so the pipes are closed: the readers end at once.
    let (mut stdout, mut last_line) = (Vec::new(), None);
    while let Ok((is_stdout, bytes)) = rx.recv_timeout(child::STOP_GRACE) {
        if is_stdout {
            stdout = bytes;
        } else {
            last_line = Some(String::from_utf8_lossy(&bytes).into_owned());
        }
    }
    let exit_status = status.and_then(|s| s.code());
    let (end, why) = match waited {
        child::Waited::Exited => (StepEnd::Ran, last_line.filter(|l| !l.is_empty())),
        child::Waited::TimedOut => (
            StepEnd::TimedOut,
            Some(format!(
                "timed out after {} s (timeout_s = {timeout_s}): its process group was stopped",
                short(timeout_s)
            )),
        ),
        child::Waited::Interrupted => (
            StepEnd::Interrupted,
            Some("interrupted (SIGINT/SIGTERM): its process group was stopped".into()),
        ),
    };
    Ran {
        end,
        exit_status,
        stdout,
        why,
    }
}

/// The pipes are read to their ends on threads of their own, so that the step never blocks on
/// a full pipe; what they kept (stdout up to its bound; the last line of stderr) comes back on
/// the channel: `(true, stdout)`, `(false, last stderr line)`.
fn read_pipes(process: &mut std::process::Child) -> std::sync::mpsc::Receiver<(bool, Vec<u8>)> {
    let (tx, rx) = std::sync::mpsc::channel::<(bool, Vec<u8>)>();
    if let Some(mut pipe) = process.stdout.take() {
        let tx = tx.clone();
        std::thread::spawn(move || {
            let mut kept = Vec::new();
            let _ = (&mut pipe)
                .take(MAX_STDOUT_BYTES as u64)
                .read_to_end(&mut kept);
            let _ = std::io::copy(&mut pipe, &mut std::io::sink());
            let _ = tx.send((true, kept));
        });
    }
    if let Some(pipe) = process.stderr.take() {
        let tx = tx.clone();
        std::thread::spawn(move || {
            use std::io::BufRead;
            let mut last = String::new();
            for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                tracing::debug!(step = %line);
                if !line.trim().is_empty() {
                    last = line;
                }
            }
            let _ = tx.send((false, last.into_bytes()));
        });
    }
    drop(tx);
    rx
}

/// A number of seconds as a short text (1, 2.5).
fn short(s: f64) -> String {
    let t = format!("{s:.3}");
    t.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The step's rows of the terminal table, printed as the step ends.
fn print_step(i: usize, n: usize, s: &StepResult) {
    let passed = s
        .checks
        .iter()
        .filter(|c| c.verdict == Verdict::Passed)
        .count();
    let mut out = std::io::stdout().lock();
    let _ = writeln!(
        out,
        "step {:>2}/{n}  {:<40} {:<6} {:>6.1} s  {passed}/{} passed",
        i + 1,
        s.name,
        s.run,
        s.wall_time_s,
        s.checks.len()
    );
    if let Some(e) = &s.error {
        let what = match s.end {
            StepEnd::Skipped => "",
            StepEnd::TimedOut | StepEnd::Interrupted => "the step was stopped: ",
            _ => "the step failed: ",
        };
        let _ = writeln!(out, "          {what}{e}");
    }
    for c in &s.checks {
        let _ = writeln!(
            out,
            "          {:<4}  {:<44} measured {:<24} limit {}",
            match c.verdict {
                Verdict::Passed => "ok",
                Verdict::Failed => "FAIL",
                Verdict::Error => "ERR",
                Verdict::Skipped => "skip",
            },
            c.check,
            c.outcome.measured,
            c.outcome.limit
        );
    }
    let _ = out.flush();
}
