//! `recd test PLAN.toml [--out DIR]`: the steps of a test plan in order, each a `recd` run of
//! its own (this binary, as a child process: the run is exactly what the command line does), its
//! checks judged on its JSON summary, a table on the terminal as it goes, and `DIR/junit.xml`,
//! `DIR/results.json` and every step's MCAP log in DIR.
//!
//! Choices:
//! - A step that fails to run (exit 1 or 2 without a summary) fails every check that needs its
//!   summary, naming its error; the plan goes on with the next step. A `replay` of a log that a
//!   failed step did not write fails the same way.
//! - A step's services are started in order, each awaited (60 s at most) until it prints its
//!   `…: ready` line, and stopped after the step (SIGTERM, then SIGKILL after 10 s); a service
//!   that never gets ready fails the step's checks, naming it.
//! - The output folder defaults to `test-results/<plan name>`; files already there are
//!   replaced.
//! - Exit status: 0 when every check passes, 1 when any fails, 2 for a malformed plan (before
//!   any step runs).

pub mod check;
pub mod junit;
pub mod plan;
mod services;

use crate::cli::TestArgs;
use crate::error::HostError;
use check::Outcome;
use plan::{Step, StepLog};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One check's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CheckResult {
    /// The check as written.
    pub check: String,
    /// Measured, limit, verdict.
    #[serde(flatten)]
    pub outcome: Outcome,
}

/// One step's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepResult {
    /// The step's name.
    pub name: String,
    /// `sim` or `replay`.
    pub run: String,
    /// The command line after `recd`.
    pub command: Vec<String>,
    /// The exit status, or null for a run killed by a signal.
    pub exit_status: Option<i32>,
    /// Why the run gave no summary (its last line on stderr), or null.
    pub error: Option<String>,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
    /// The log the step wrote (`sim`) or re-ran (`replay`).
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
    /// Wall time of the plan, s.
    pub wall_time_s: f64,
    /// The steps.
    pub steps: Vec<StepResult>,
}

impl std::fmt::Display for TestReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "plan {}: {} of {} checks passed in {} steps ({:.1} s); junit.xml, results.json and the logs in {}",
            self.plan,
            self.checks - self.failed,
            self.checks,
            self.steps.len(),
            self.wall_time_s,
            self.out.display()
        )
    }
}

/// Runs `recd test`.
pub fn run(args: &TestArgs) -> Result<TestReport, HostError> {
    let plan = plan::load(&args.plan)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("test-results").join(plan::slug(&plan.name)));
    std::fs::create_dir_all(&out).map_err(|source| HostError::Io {
        path: out.clone(),
        source,
    })?;
    let exe = std::env::current_exe()
        .map_err(|e| HostError::RunFailed(format!("cannot find the recd binary: {e}")))?;
    let _span = tracing::info_span!("test", plan = %plan.name).entered();
    let started = Instant::now();
    let mut steps: Vec<StepResult> = Vec::new();
    for (i, step) in plan.steps.iter().enumerate() {
        let result = run_step(&exe, &out, step, &steps);
        if !args.json {
            print_step(i, plan.steps.len(), &result);
        }
        steps.push(result);
    }
    let checks = steps.iter().map(|s| s.checks.len()).sum();
    let failed = steps
        .iter()
        .flat_map(|s| &s.checks)
        .filter(|c| !c.outcome.passed)
        .count();
    let report = TestReport {
        plan: plan.name.clone(),
        file: plan.path.clone(),
        out: out.clone(),
        checks,
        failed,
        wall_time_s: started.elapsed().as_secs_f64(),
        steps,
    };
    write(&out.join("junit.xml"), junit::document(&report).as_bytes())?;
    let json = serde_json::to_string_pretty(&report).unwrap_or_default() + "\n";
    write(&out.join("results.json"), json.as_bytes())?;
    Ok(report)
}

/// `recd test`: what to print on stdout; exit 1 with the report when a check failed.
pub fn command(args: &TestArgs) -> Result<String, HostError> {
    let report = run(args)?;
    let first = report
        .steps
        .iter()
        .find_map(|s| s.checks.iter().find(|c| !c.outcome.passed).map(|c| (s, c)));
    let failure = first.map(|(s, c)| {
        format!(
            "recd test {}: {} of {} checks failed; first: step `{}`, check `{}`: measured {}, limit {}",
            report.plan, report.failed, report.checks, s.name, c.check, c.outcome.measured, c.outcome.limit
        )
    });
    super::output(&report, args.json, failure)
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), HostError> {
    crate::files::write_atomically(path, bytes)
}

/// Runs one step as `recd ARGS` and judges its checks.
fn run_step(exe: &Path, out: &Path, step: &Step, earlier: &[StepResult]) -> StepResult {
    let mut command = step.args.clone();
    let log = match &step.log {
        StepLog::Writes(name) => {
            let path = out.join(name);
            command.extend(["--log".into(), path.display().to_string()]);
            Some(path)
        }
        StepLog::OfStep(i) => earlier[*i].log.clone(),
        StepLog::File(p) => Some(p.clone()),
    };
    if step.kind == "replay" {
        let log = log
            .as_ref()
            .map_or_else(String::new, |p| p.display().to_string());
        command.insert(1, log);
        command.push("--verify".into());
    }
    command.push("--json".into());
    let _span = tracing::info_span!("step", name = %step.name).entered();
    let t = Instant::now();
    let services = services::start(exe, &step.services, &step.kill);
    let output = match &services {
        Ok(_) => std::process::Command::new(exe).args(&command).output(),
        Err(why) => Err(std::io::Error::other(why.clone())),
    };
    if let Ok(running) = services {
        services::stop(running);
    }
    let wall_time_s = t.elapsed().as_secs_f64();
    let (exit_status, stdout, stderr) = match output {
        Ok(o) => (
            o.status.code(),
            o.stdout,
            String::from_utf8_lossy(&o.stderr).into_owned(),
        ),
        Err(e) => (None, Vec::new(), format!("the step did not run: {e}")),
    };
    let mut summary: serde_json::Value = serde_json::from_slice(&stdout)
        .ok()
        .filter(serde_json::Value::is_object)
        .unwrap_or_else(|| serde_json::json!({}));
    let error = (summary.as_object().is_some_and(|o| o.is_empty()))
        .then(|| stderr.lines().last().unwrap_or("no output").to_string());
    summary["exit_status"] = exit_status.map_or(serde_json::Value::Null, Into::into);
    let checks = step
        .checks
        .iter()
        .map(|(text, c)| CheckResult {
            check: text.clone(),
            outcome: c.evaluate(&summary),
        })
        .collect();
    StepResult {
        name: step.name.clone(),
        run: step.kind.clone(),
        command,
        exit_status,
        error,
        wall_time_s,
        log,
        summary,
        checks,
    }
}

/// The step's rows of the terminal table, printed as the step ends.
fn print_step(i: usize, n: usize, s: &StepResult) {
    let passed = s.checks.iter().filter(|c| c.outcome.passed).count();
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
        let _ = writeln!(out, "          the step failed: {e}");
    }
    for c in &s.checks {
        let _ = writeln!(
            out,
            "          {:<4}  {:<44} measured {:<24} limit {}",
            if c.outcome.passed { "ok" } else { "FAIL" },
            c.check,
            c.outcome.measured,
            c.outcome.limit
        );
    }
    let _ = out.flush();
}
