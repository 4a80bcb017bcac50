//! `recd sweep`: a grid of `recd sim` runs on all cores, one table out; sharded for a cluster.
//!
//! The sweep file ([`file`](mod@file)) defines the cases; this module picks the process's shard, runs its
//! cases on worker threads and writes the table ([`table`]). Each case is the same lockstep
//! closed loop as `recd sim` ([`recd_engine::runs::sim::run`]) on its own thread, so the
//! per-tick path is the one `recd sim` has (no allocation, no I/O); the threads share nothing
//! but a case counter and a channel for the finished rows.
//!
//! Choices:
//! - **Shard**: `--shard I/N` wins; without it, a Slurm array task takes
//!   `I = (SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP` and
//!   `N = SLURM_ARRAY_TASK_COUNT` (so `--array=1-4` works as well as `0-3`), and a Kubernetes
//!   Indexed Job takes `I = JOB_COMPLETION_INDEX` with `N` from `RECD_SHARDS` (Kubernetes does
//!   not put the completion count in the environment; the shipped manifest sets it). With none of
//!   them, the process runs every case and writes `results.csv`.
//! - **Re-submitting one task**: `sbatch --array=2` is an array of one task (count 1), so with
//!   `RECD_SHARDS=N` in its environment a Slurm task is shard `SLURM_ARRAY_TASK_ID` of N as
//!   numbered: `sbatch --array=2 --export=ALL,RECD_SHARDS=4 …` re-runs shard 2 of 4.
//! - **Threads**: `--jobs`, else `SLURM_CPUS_PER_TASK` inside a Slurm job (the CPUs it was
//!   given), else every core the process may use.
//! - **A failed case** (a diverged simulation) fills its row's `error` cell and the sweep goes
//!   on; the table is written and the exit status is 1.
//! - **SIGINT/SIGTERM** stop the cases in flight and write nothing: a table holds only whole
//!   cases, and a shard's file is either the old one or the new one.

mod axes;
mod base;
pub mod fe_case;
pub mod file;
pub mod table;

pub use recd_engine::spec::sweep::DEFAULT_MAX_CASES;

/// The largest shard file `recd sweep merge` reads (a shard of a million cases is a few hundred
/// MiB).
pub const MAX_SHARD_BYTES: u64 = 512 << 20;

use crate::error::CampaignError;
use recd_engine::error::HostError;
use recd_engine::progress::Progress;
use recd_engine::spec::{SweepMergeSpec, SweepSpec};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;
use table::{Outcome, Shard};

/// What `recd sweep` did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepReport {
    /// The sweep's name.
    pub name: String,
    /// The sweep hash.
    pub hash: String,
    /// The shard run (`I/N`), or null for the whole sweep.
    pub shard: Option<String>,
    /// Cases in the sweep.
    pub total_cases: usize,
    /// Cases this process ran.
    pub cases: usize,
    /// Of those, cases that failed.
    pub failed: usize,
    /// Worker threads.
    pub jobs: usize,
    /// Wall time of the cases, s.
    pub wall_time_s: f64,
    /// `cases / wall_time_s`.
    pub cases_per_s: f64,
    /// Simulated time of all cases, s.
    pub sim_time_s: f64,
    /// The table written.
    pub table: PathBuf,
    /// The first failed case, by index, and why (the summary's `failed` counts them all).
    #[serde(skip)]
    pub first_failure: Option<(usize, String)>,
}

impl std::fmt::Display for SweepReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let shard = self
            .shard
            .as_ref()
            .map_or_else(String::new, |s| format!(", shard {s}"));
        writeln!(
            f,
            "sweep {} (hash {}): {} of {} cases{shard} on {} threads in {:.2} s ({:.1} cases/s, {:.0} s simulated), {} failed\ntable: {}",
            self.name,
            self.hash,
            self.cases,
            self.total_cases,
            self.jobs,
            self.wall_time_s,
            self.cases_per_s,
            self.sim_time_s,
            self.failed,
            self.table.display()
        )
    }
}

/// Runs a sweep spec (`recd sweep FILE --out DIR`): its shard of the cases, into its table.
/// `json`: the report is printed as JSON (no progress bar). A sweep with failed cases returns its
/// report, the first failure in [`SweepReport::first_failure`].
pub fn run(spec: &SweepSpec, json: bool) -> Result<SweepReport, CampaignError> {
    spec.check().map_err(HostError::from)?;
    let out = &spec.out;
    let sweep = file::load(&spec.file, spec.max_cases)?;
    let shard = match spec.shard {
        Some(s) => Some(s),
        None => shard_from_env(&|k| std::env::var(k).ok())?,
    };
    let mine: Vec<&file::Case> = sweep
        .cases
        .iter()
        .filter(|c| shard.is_none_or(|s| s.holds(c.index)))
        .collect();
    let jobs = jobs(spec.jobs, &|k| std::env::var(k).ok())?.min(mine.len().max(1));
    let _span = tracing::info_span!("sweep", name = %sweep.name, shard = ?shard.map(|s| s.to_string()), jobs).entered();
    std::fs::create_dir_all(out).map_err(|source| CampaignError::Io {
        path: out.clone(),
        source,
    })?;
    let stop = recd_engine::realtime::runner::stop_on_signals()?;
    let started = Instant::now();
    let outcomes = run_cases_in(&mine, jobs, &stop, json, Some(out));
    let wall_time_s = started.elapsed().as_secs_f64();
    if stop.load(Ordering::Relaxed) {
        return Err(CampaignError::SweepInterrupted);
    }
    let rows: Vec<Vec<String>> = mine
        .iter()
        .zip(&outcomes)
        .map(|(c, o)| table::row(&sweep, c, o))
        .collect();
    let table_path = match shard {
        Some(s) => table::write_shard(out, &sweep, s, &rows)?,
        None => {
            let p = out.join("results.csv");
            recd_engine::files::write_atomically(
                &p,
                &table::csv_text(&table::header(&sweep), &rows)?,
            )?;
            p
        }
    };
    let failed: Vec<(usize, &String)> = mine
        .iter()
        .zip(&outcomes)
        .filter_map(|(c, o)| o.as_ref().err().map(|e| (c.index, e)))
        .collect();
    let report = SweepReport {
        name: sweep.name.clone(),
        hash: sweep.hash.clone(),
        shard: shard.map(|s| s.to_string()),
        total_cases: sweep.cases.len(),
        cases: mine.len(),
        failed: failed.len(),
        jobs,
        wall_time_s,
        cases_per_s: mine.len() as f64 / wall_time_s.max(1e-9),
        sim_time_s: outcomes
            .iter()
            .flatten()
            .filter_map(table::CaseResult::sim)
            // A fold from +0: an FE sweep simulates no time (an empty f64 sum is −0).
            .fold(0.0, |t, s| t + s.sim_time_s),
        table: table_path,
        first_failure: failed.first().map(|(i, why)| (*i, (*why).clone())),
    };
    Ok(report)
}

/// `recd sweep …`: what to print on stdout (exit 1 with the report when a case failed).
pub fn command(spec: &SweepSpec, json: bool) -> Result<recd_engine::render::Output, CampaignError> {
    let report = run(spec, json)?;
    let failure = report.first_failure.as_ref().map(|(index, why)| {
        format!(
            "sweep: {} of {} cases failed (first: case {index}: {why}); their rows carry the error",
            report.failed, report.cases
        )
    });
    Ok(recd_engine::runs::output(&report, json, failure))
}

/// `recd sweep merge …`: what to print on stdout.
pub fn merge_command(
    spec: &SweepMergeSpec,
    json: bool,
) -> Result<recd_engine::render::Output, CampaignError> {
    Ok(recd_engine::runs::output(&merge(spec)?, json, None))
}

/// Runs a merge spec (`recd sweep merge DIR`): the shards in its folder joined, checked against
/// its sweep file's hash when it names one.
pub fn merge(spec: &SweepMergeSpec) -> Result<table::MergeReport, CampaignError> {
    let expect = match &spec.sweep {
        Some(p) => Some(file::load(p, spec.max_cases)?.hash),
        None => None,
    };
    table::merge(&spec.dir, expect.as_deref())
}

/// Runs the cases on `jobs` threads; outcomes in the cases' order (also the report's sweep). An
/// FE case fails here: it writes its tables, so it runs only with a folder ([`run_cases_in`]).
pub fn run_cases(
    cases: &[&file::Case],
    jobs: usize,
    stop: &AtomicBool,
    quiet: bool,
) -> Vec<Outcome> {
    run_cases_in(cases, jobs, stop, quiet, None)
}

/// One case: a sim case's closed loop, or an FE case's `recd fe` into `fe/<case id>/` under
/// `out`.
fn run_case(case: &file::Case, stop: &AtomicBool, out: Option<&Path>) -> Outcome {
    match &case.plan {
        file::CasePlan::Sim(plan) => {
            let options = recd_engine::runs::sim::RunOptions {
                progress: false,
                stop: Some(stop),
            };
            recd_engine::runs::sim::run((**plan).clone(), &options)
                .map(|s| table::CaseResult::Sim(Box::new(s)))
                .map_err(|e| e.to_string())
        }
        file::CasePlan::Fe(fe) => match out {
            Some(out) => fe_case::run(fe, &out.join("fe").join(&case.id))
                .map(|r| table::CaseResult::Fe(Box::new(r))),
            None => {
                Err("an FE case writes its tables: run it with run_cases_in and a folder".into())
            }
        },
    }
}

/// [`run_cases`], an FE case's files kept in `fe/<case id>/` under `out`.
pub fn run_cases_in(
    cases: &[&file::Case],
    jobs: usize,
    stop: &AtomicBool,
    quiet: bool,
    out: Option<&Path>,
) -> Vec<Outcome> {
    let next = AtomicUsize::new(0);
    let mut outcomes: Vec<Option<Outcome>> = vec![None; cases.len()];
    let mut progress = Progress::new(cases.len() as u64, "cases", quiet);
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::channel::<(usize, Outcome)>();
        for _ in 0..jobs {
            let tx = tx.clone();
            let next = &next;
            s.spawn(move || loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= cases.len() || stop.load(Ordering::Relaxed) {
                    break;
                }
                let case = cases[k];
                let outcome = run_case(case, stop, out);
                tracing::debug!(case = case.index, id = %case.id, ok = outcome.is_ok(), "case done");
                if tx.send((k, outcome)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for (done, (k, outcome)) in rx.into_iter().enumerate() {
            outcomes[k] = Some(outcome);
            progress.update(done as u64 + 1);
        }
    });
    progress.finish();
    outcomes
        .into_iter()
        .map(|o| o.unwrap_or_else(|| Err("not run (interrupted)".into())))
        .collect()
}

/// The shard a cluster's environment gives this process, if any (see the module docs).
pub fn shard_from_env(
    get: &dyn Fn(&str) -> Option<String>,
) -> Result<Option<Shard>, CampaignError> {
    let num = |k: &'static str, v: String| -> Result<usize, CampaignError> {
        Ok(v.trim().parse().map_err(|_| HostError::BadValue {
            option: k,
            why: format!("`{v}` is not a whole number"),
        })?)
    };
    let shard = |index: usize, count: usize, from: &'static str| {
        Shard::new(index, count).ok_or(HostError::BadValue {
            option: from,
            why: format!("task {index} of {count}: not a shard (needs 0 ≤ I < N)"),
        })
    };
    if let Some(id) = get("SLURM_ARRAY_TASK_ID") {
        let id = num("SLURM_ARRAY_TASK_ID", id)?;
        if let Some(n) = get("RECD_SHARDS") {
            return Ok(shard(id, num("RECD_SHARDS", n)?, "SLURM_ARRAY_TASK_ID").map(Some)?);
        }
        let count = get("SLURM_ARRAY_TASK_COUNT").ok_or(HostError::BadValue {
            option: "SLURM_ARRAY_TASK_COUNT",
            why: "not set beside SLURM_ARRAY_TASK_ID (give --shard I/N)".into(),
        })?;
        let count = num("SLURM_ARRAY_TASK_COUNT", count)?;
        let min = get("SLURM_ARRAY_TASK_MIN").map_or(Ok(0), |v| num("SLURM_ARRAY_TASK_MIN", v))?;
        let step =
            get("SLURM_ARRAY_TASK_STEP").map_or(Ok(1), |v| num("SLURM_ARRAY_TASK_STEP", v))?;
        let offset = id.checked_sub(min).filter(|o| step > 0 && o % step == 0);
        let Some(offset) = offset else {
            return Err(CampaignError::from(HostError::BadValue {
                option: "SLURM_ARRAY_TASK_ID",
                why: format!("task {id} is not on the array's grid (min {min}, step {step})"),
            }));
        };
        return Ok(shard(offset / step, count, "SLURM_ARRAY_TASK_ID").map(Some)?);
    }
    if let Some(index) = get("JOB_COMPLETION_INDEX") {
        let index = num("JOB_COMPLETION_INDEX", index)?;
        let count = get("RECD_SHARDS").ok_or(HostError::BadValue {
            option: "RECD_SHARDS",
            why: "JOB_COMPLETION_INDEX is set but not RECD_SHARDS, the job's completion count (or give --shard I/N)".into(),
        })?;
        let count = num("RECD_SHARDS", count)?;
        return Ok(shard(index, count, "JOB_COMPLETION_INDEX").map(Some)?);
    }
    Ok(None)
}

/// Worker threads: `--jobs`, else the CPUs of a Slurm task, else the available cores.
fn jobs(
    flag: Option<std::num::NonZeroUsize>,
    get: &dyn Fn(&str) -> Option<String>,
) -> Result<usize, CampaignError> {
    if let Some(j) = flag {
        return Ok(j.get());
    }
    if let Some(v) = get("SLURM_CPUS_PER_TASK") {
        return v
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or(CampaignError::from(HostError::BadValue {
                option: "SLURM_CPUS_PER_TASK",
                why: format!("`{v}` is not a positive number"),
            }));
    }
    Ok(std::thread::available_parallelism().map_or(1, |n| n.get()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn the_shard_comes_from_slurm_or_kubernetes() {
        assert_eq!(shard_from_env(&env(&[])).expect("none"), None);
        let slurm = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            shard_from_env(&env(&slurm)).expect("slurm"),
            Shard::new(3, 4)
        );
        // `--array=1-4`: ids 1..4 are shards 0..3; `--array=0-6:2`: ids 0,2,4,6.
        let one_based = [
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ];
        assert_eq!(
            shard_from_env(&env(&one_based)).expect("slurm"),
            Shard::new(3, 4)
        );
        let stepped = [
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ];
        assert_eq!(
            shard_from_env(&env(&stepped)).expect("slurm"),
            Shard::new(2, 4)
        );
        // One task re-submitted (`--array=2`, a count of 1) with the sweep's shard count.
        let again = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "1"),
            ("SLURM_ARRAY_TASK_MIN", "2"),
            ("RECD_SHARDS", "4"),
        ];
        assert_eq!(
            shard_from_env(&env(&again)).expect("slurm"),
            Shard::new(2, 4)
        );
        let k8s = [("JOB_COMPLETION_INDEX", "1"), ("RECD_SHARDS", "5")];
        assert_eq!(shard_from_env(&env(&k8s)).expect("k8s"), Shard::new(1, 5));
        for (vars, names) in [
            (
                &[("SLURM_ARRAY_TASK_ID", "3")][..],
                "SLURM_ARRAY_TASK_COUNT",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "4"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ][..],
                "SLURM_ARRAY_TASK_ID",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "x"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ][..],
                "SLURM_ARRAY_TASK_ID",
            ),
            (&[("JOB_COMPLETION_INDEX", "0")][..], "RECD_SHARDS"),
        ] {
            let e = shard_from_env(&env(vars)).expect_err("refused");
            assert!(e.to_string().contains(names), "{e}");
            assert!(e.is_bad_input());
        }
    }

    #[test]
    fn threads_follow_the_flag_then_slurm_then_the_cores() {
        let two = std::num::NonZeroUsize::new(2);
        assert_eq!(
            jobs(two, &env(&[("SLURM_CPUS_PER_TASK", "8")])).expect("jobs"),
            2
        );
        assert_eq!(
            jobs(None, &env(&[("SLURM_CPUS_PER_TASK", "8")])).expect("jobs"),
            8
        );
        assert!(jobs(None, &env(&[("SLURM_CPUS_PER_TASK", "0")])).is_err());
        assert!(jobs(None, &env(&[])).expect("jobs") >= 1);
    }
}
