//! The sweep's table: one CSV row per case, shard files, and their merge.
//!
//! Columns: `case` (index), `case_id`, `replicate`, `seed`, the setting columns (one per key the
//! axes set, as written in the sweep file; a zipped axis's column holds its label), `error`
//! (empty for a case that ran), then every docs/contract.md §5.3 summary key that a setting column
//! does not already hold. A row is a function of the sweep file and the recd build alone: the
//! wall-clock keys (`wall_time_s`, `realtime_factor`, `realtime_setup`) are left out, so a case
//! gives the same cells on a laptop, on any shard of a cluster, and in a re-run (the lateness
//! histogram of a real-time run is wall-clock too, and a sweep runs none); lists and objects
//! (`failsafe_events`, `loop_lateness_us`) are compact JSON in their cell, null is empty, and
//! numbers are written in the shortest form that reads back to the same f64.
//!
//! A shard file `shard-I-of-N.csv` starts with one comment line,
//! `# recd-sweep shard=I/N hash=H cases=K total=T name=NAME`, then the header and the rows of
//! its cases; `results.csv` is plain CSV. Both are written to a temporary file in the same
//! folder and renamed over the old one, so a run killed midway leaves the old file (or none),
//! never half of one.

use super::file::{Case, CaseKind, CasePlan, Sweep};
use crate::error::CampaignError;
use recd_engine::summary::SimSummary;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use recd_engine::spec::sweep::Shard;
pub use recd_engine::summary::{summary_columns, WALL_CLOCK_KEYS};

/// The leading columns of every row.
const CASE_COLUMNS: &[&str] = &["case", "case_id", "replicate", "seed"];

/// The leading columns of an FE sweep's rows (no road, so no seed and no replicates).
const FE_CASE_COLUMNS: &[&str] = &["case", "case_id"];

/// What a case that ran gives.
#[derive(Debug, Clone)]
pub enum CaseResult {
    /// A `recd sim` case: its summary.
    Sim(Box<SimSummary>),
    /// An FE case: `recd fe`'s report.
    Fe(Box<recd_fe::run::FeReport>),
}

impl CaseResult {
    /// The summary of a sim case.
    pub fn sim(&self) -> Option<&SimSummary> {
        match self {
            CaseResult::Sim(s) => Some(s),
            CaseResult::Fe(_) => None,
        }
    }
}

/// A case's outcome: what it gave, or why it failed.
pub type Outcome = Result<CaseResult, String>;

fn case_columns(sweep: &Sweep) -> &'static [&'static str] {
    match sweep.kind {
        CaseKind::Sim => CASE_COLUMNS,
        CaseKind::Fe => FE_CASE_COLUMNS,
    }
}

/// The header of the sweep's table.
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut h: Vec<String> = case_columns(sweep).iter().map(|c| c.to_string()).collect();
    h.extend(sweep.axis_columns.iter().cloned());
    h.push("error".into());
    h.extend(result_columns(sweep).into_iter().map(|c| c.to_string()));
    h
}

/// The summary's columns ([`summary_columns`]) that the case columns and the axes do not
/// already hold.
fn result_columns(sweep: &Sweep) -> Vec<&'static str> {
    let all = match sweep.kind {
        CaseKind::Sim => summary_columns(),
        CaseKind::Fe => super::fe_case::FE_COLUMNS,
    };
    all.iter()
        .copied()
        .filter(|c| !sweep.axis_columns.iter().any(|a| a == c) && !CASE_COLUMNS.contains(c))
        .collect()
}

/// One JSON value as a cell.
fn json_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A case's row.
pub fn row(sweep: &Sweep, case: &Case, outcome: &Outcome) -> Vec<String> {
    let mut r = vec![case.index.to_string(), case.id.clone()];
    if sweep.kind == CaseKind::Sim {
        r.extend([case.replicate.to_string(), case.seed.to_string()]);
    }
    r.extend(case.axis_cells.iter().cloned());
    let columns = result_columns(sweep);
    match (outcome, &case.plan) {
        (Ok(CaseResult::Fe(report)), CasePlan::Fe(fe)) => {
            r.push(String::new());
            let all = super::fe_case::cells(fe, report);
            r.extend(
                super::fe_case::FE_COLUMNS
                    .iter()
                    .zip(all)
                    .filter(|(c, _)| columns.contains(c))
                    .map(|(_, v)| v),
            );
        }
        (Ok(CaseResult::Fe(_)), CasePlan::Sim(_)) => {
            r.push("an FE result for a sim case".into());
            r.extend(columns.iter().map(|_| String::new()));
        }
        (Ok(CaseResult::Sim(summary)), _) => {
            let value = serde_json::to_value(summary).unwrap_or_default();
            r.push(String::new());
            r.extend(
                columns
                    .iter()
                    .map(|c| value.get(*c).map(json_cell).unwrap_or_default()),
            );
        }
        (Err(why), _) => {
            r.push(why.clone());
            r.extend(columns.iter().map(|_| String::new()));
        }
    }
    r
}

/// The first line of a shard file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardMeta {
    /// Which shard.
    pub shard: Shard,
    /// The sweep hash.
    pub hash: String,
    /// Rows in this shard.
    pub cases: usize,
    /// Cases in the whole sweep.
    pub total: usize,
    /// The sweep's name.
    pub name: String,
}

impl ShardMeta {
    fn line(&self) -> String {
        // One line: a name with line breaks (a TOML string may hold them) gets spaces.
        let name: String = self
            .name
            .chars()
            .map(|c| if c.is_control() { ' ' } else { c })
            .collect();
        format!(
            "# recd-sweep shard={} hash={} cases={} total={} name={name}\n",
            self.shard, self.hash, self.cases, self.total
        )
    }

    fn parse(line: &str) -> Option<Self> {
        let rest = line.trim_end().strip_prefix("# recd-sweep ")?;
        let mut fields: BTreeMap<&str, &str> = BTreeMap::new();
        // The name is last and may hold spaces.
        let (head, name) = rest.split_once(" name=")?;
        for kv in head.split(' ') {
            let (k, v) = kv.split_once('=')?;
            fields.insert(k, v);
        }
        Some(Self {
            shard: fields.get("shard")?.parse().ok()?,
            hash: fields.get("hash")?.to_string(),
            cases: fields.get("cases")?.parse().ok()?,
            total: fields.get("total")?.parse().ok()?,
            name: name.to_string(),
        })
    }
}

/// The CSV text of a header and rows.
pub fn csv_text(header: &[String], rows: &[Vec<String>]) -> Result<Vec<u8>, CampaignError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let fail = |e: csv::Error| CampaignError::Table(e.to_string());
    w.write_record(header).map_err(fail)?;
    for r in rows {
        w.write_record(r).map_err(fail)?;
    }
    w.into_inner()
        .map_err(|e| CampaignError::Table(e.to_string()))
}

/// Writes one shard's file.
pub fn write_shard(
    dir: &Path,
    sweep: &Sweep,
    shard: Shard,
    rows: &[Vec<String>],
) -> Result<PathBuf, CampaignError> {
    let meta = ShardMeta {
        shard,
        hash: sweep.hash.clone(),
        cases: rows.len(),
        total: sweep.cases.len(),
        name: sweep.name.clone(),
    };
    let mut bytes = meta.line().into_bytes();
    bytes.extend(csv_text(&header(sweep), rows)?);
    let path = dir.join(shard.file_name());
    recd_engine::files::write_atomically(&path, &bytes)?;
    Ok(path)
}

/// What `recd sweep merge` did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MergeReport {
    /// The merged table.
    pub table: PathBuf,
    /// The sweep's name.
    pub name: String,
    /// The sweep hash.
    pub hash: String,
    /// Shards merged.
    pub shards: usize,
    /// Rows written.
    pub cases: usize,
    /// Rows whose case failed (non-empty `error`).
    pub failed: usize,
}

impl std::fmt::Display for MergeReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "sweep {} (hash {}): merged {} shards, {} cases ({} failed) into {}",
            self.name,
            self.hash,
            self.shards,
            self.cases,
            self.failed,
            self.table.display()
        )
    }
}

fn refuse(dir: &Path, why: String) -> CampaignError {
    CampaignError::Merge {
        dir: dir.to_path_buf(),
        why,
    }
}

/// One shard file read back.
struct ShardFile {
    name: String,
    meta: ShardMeta,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn read_shard(dir: &Path, name: &str) -> Result<ShardFile, CampaignError> {
    let path = dir.join(name);
    // A shard of a million cases is some hundreds of MiB: the bound is the memory bound.
    let text = recd_engine::files::read_text_bounded(&path, super::MAX_SHARD_BYTES)?;
    let (first, body) = text.split_once('\n').unwrap_or((&text, ""));
    let meta = ShardMeta::parse(first).ok_or_else(|| {
        refuse(
            dir,
            format!("{name}: the first line is not a `# recd-sweep` shard line"),
        )
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(body.as_bytes());
    let bad = |e: csv::Error| refuse(dir, format!("{name}: {e}"));
    let header: Vec<String> = reader
        .headers()
        .map_err(bad)?
        .iter()
        .map(str::to_string)
        .collect();
    let rows = reader
        .records()
        .map(|r| r.map(|r| r.iter().map(str::to_string).collect::<Vec<_>>()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(bad)?;
    Ok(ShardFile {
        name: name.to_string(),
        meta,
        header,
        rows,
    })
}

/// Joins the shard files in `dir` into `dir/results.csv`. Refuses (exit 2, naming them) shards
/// that are missing, made from another sweep (`expect_hash`, when the sweep file is given, or
/// each other's), or whose rows are not exactly their cases; never drops or doubles a case.
pub fn merge(dir: &Path, expect_hash: Option<&str>) -> Result<MergeReport, CampaignError> {
    let entries = std::fs::read_dir(dir).map_err(|source| CampaignError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut names: Vec<(Shard, String)> = entries
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            Shard::from_file_name(&name).map(|s| (s, name))
        })
        .collect();
    names.sort_by_key(|(s, _)| (s.count, s.index));
    let Some(&(first, _)) = names.first() else {
        return Err(refuse(
            dir,
            "no shard files (shard-I-of-N.csv) in it".into(),
        ));
    };
    if let Some((other, name)) = names.iter().find(|(s, _)| s.count != first.count) {
        return Err(refuse(
            dir,
            format!(
                "shards of different splits: {} is one of {}, {name} one of {}",
                names[0].1, first.count, other.count
            ),
        ));
    }
    let n = first.count;
    let missing: Vec<String> = (0..n)
        .filter(|i| !names.iter().any(|(s, _)| s.index == *i))
        .map(|i| Shard { index: i, count: n }.file_name())
        .collect();
    if !missing.is_empty() {
        return Err(refuse(
            dir,
            format!(
                "missing {} of {n} shards: {}",
                missing.len(),
                missing.join(", ")
            ),
        ));
    }
    let shards: Vec<ShardFile> = names
        .iter()
        .map(|(_, name)| read_shard(dir, name))
        .collect::<Result<_, _>>()?;
    check_same_sweep(dir, &shards, expect_hash)?;
    let rows = check_rows(dir, &shards)?;
    let failed = rows
        .iter()
        .filter(|r| !error_cell(&shards[0].header, r).is_empty())
        .count();
    let table = dir.join("results.csv");
    recd_engine::files::write_atomically(&table, &csv_text(&shards[0].header, &rows)?)?;
    Ok(MergeReport {
        table,
        name: shards[0].meta.name.clone(),
        hash: shards[0].meta.hash.clone(),
        shards: n,
        cases: rows.len(),
        failed,
    })
}

fn error_cell<'a>(header: &[String], row: &'a [String]) -> &'a str {
    header
        .iter()
        .position(|h| h == "error")
        .and_then(|i| row.get(i))
        .map_or("", String::as_str)
}

/// All shards carry one hash (the sweep file's, when given), one header and one total.
fn check_same_sweep(
    dir: &Path,
    shards: &[ShardFile],
    expect_hash: Option<&str>,
) -> Result<(), CampaignError> {
    let reference = expect_hash.unwrap_or(&shards[0].meta.hash);
    let foreign: Vec<String> = shards
        .iter()
        .filter(|s| s.meta.hash != reference)
        .map(|s| format!("{} (hash {}, sweep {})", s.name, s.meta.hash, s.meta.name))
        .collect();
    if !foreign.is_empty() {
        let whose = if expect_hash.is_some() {
            "the sweep file's"
        } else {
            "the first shard's"
        };
        return Err(refuse(
            dir,
            format!(
                "made from another sweep than {whose} (hash {reference}): {}",
                foreign.join(", ")
            ),
        ));
    }
    for s in &shards[1..] {
        if s.header != shards[0].header || s.meta.total != shards[0].meta.total {
            return Err(refuse(
                dir,
                format!(
                    "{}: its columns or case count differ from {}'s under the same hash",
                    s.name, shards[0].name
                ),
            ));
        }
    }
    Ok(())
}

/// Every shard holds exactly its cases, and together they hold each case once.
fn check_rows(dir: &Path, shards: &[ShardFile]) -> Result<Vec<Vec<String>>, CampaignError> {
    let total = shards[0].meta.total;
    let mut by_index: Vec<Option<Vec<String>>> = vec![None; total];
    for s in shards {
        if s.rows.len() != s.meta.cases {
            return Err(refuse(
                dir,
                format!(
                    "{}: {} rows where its first line promises {} (a truncated or edited file)",
                    s.name,
                    s.rows.len(),
                    s.meta.cases
                ),
            ));
        }
        for r in &s.rows {
            let index: usize = r
                .first()
                .and_then(|c| c.parse().ok())
                .filter(|&i| i < total)
                .ok_or_else(|| {
                    refuse(
                        dir,
                        format!("{}: a row with no case index below {total}", s.name),
                    )
                })?;
            if !s.meta.shard.holds(index) {
                return Err(refuse(
                    dir,
                    format!("{}: holds case {index}, which is not its own", s.name),
                ));
            }
            if by_index[index].replace(r.clone()).is_some() {
                return Err(refuse(dir, format!("{}: case {index} twice", s.name)));
            }
        }
    }
    let absent: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_none())
        .map(|(i, _)| i.to_string())
        .take(20)
        .collect();
    if !absent.is_empty() {
        return Err(refuse(
            dir,
            format!("cases missing from every shard: {}", absent.join(", ")),
        ));
    }
    Ok(by_index.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::file;

    /// Every key of the JSON summary is a column or a wall-clock key, so a new summary key
    /// cannot be left out of the table unnoticed.
    #[test]
    fn the_columns_cover_every_summary_key() {
        let s = file::parse(
            Path::new("t.toml"),
            "[fixed]\nduration = 0.2\n[axes]\nroad = [\"B\"]\n",
            super::super::DEFAULT_MAX_CASES,
        )
        .expect("sweep");
        let summary = recd_engine::runs::sim::run(
            s.cases[0].sim().expect("a sim case").clone(),
            &Default::default(),
        )
        .expect("run");
        let value = serde_json::to_value(&summary).expect("json");
        let keys: Vec<&str> = value
            .as_object()
            .expect("object")
            .keys()
            .map(String::as_str)
            .collect();
        for k in &keys {
            assert!(
                summary_columns().contains(k) || WALL_CLOCK_KEYS.contains(k) || *k == "seed",
                "summary key `{k}` is not a column"
            );
        }
        for c in summary_columns() {
            assert!(keys.contains(c), "column `{c}` is not a summary key");
        }
        let h = header(&s);
        let r = row(
            &s,
            &s.cases[0],
            &Ok(CaseResult::Sim(Box::new(summary.clone()))),
        );
        assert_eq!(h.len(), r.len());
        let cell = |name: &str| r[h.iter().position(|c| c == name).expect(name)].clone();
        assert_eq!(cell("road"), "B");
        assert_eq!(cell("seed"), "1");
        assert_eq!(cell("error"), "");
        assert_eq!(cell("failsafe_events"), "[]");
        assert_eq!(cell("loop_lateness_us"), "");
        // Shortest round-trip form: the cell reads back to the same f64.
        assert_eq!(
            cell("rms_road_holding").parse::<f64>().ok(),
            Some(summary.ride.rms_road_holding)
        );
        let failed = row(&s, &s.cases[0], &Err("diverged".into()));
        assert_eq!(failed.len(), h.len());
        assert_eq!(
            failed[h.iter().position(|c| c == "error").expect("error")],
            "diverged"
        );
    }

    #[test]
    fn shards_split_the_cases_by_index_modulo_n() {
        let s: Shard = "2/4".parse().expect("shard");
        assert_eq!(s, Shard { index: 2, count: 4 });
        assert_eq!(
            (0..12).filter(|&i| s.holds(i)).collect::<Vec<_>>(),
            [2, 6, 10]
        );
        assert_eq!(s.file_name(), "shard-2-of-4.csv");
        assert_eq!(Shard::from_file_name("shard-2-of-4.csv"), Some(s));
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let m = ShardMeta {
            shard: s,
            hash: "00ff".into(),
            cases: 3,
            total: 12,
            name: "a b".into(),
        };
        assert_eq!(ShardMeta::parse(&m.line()), Some(m));
    }

    fn write_fake_shards(dir: &Path, n: usize, total: usize, hash: &str) {
        for i in 0..n {
            let shard = Shard { index: i, count: n };
            let rows: Vec<Vec<String>> = (0..total)
                .filter(|k| shard.holds(*k))
                .map(|k| vec![k.to_string(), format!("id{k}"), String::new()])
                .collect();
            write_fake(dir, shard, hash, total, &rows);
        }
    }

    fn write_fake(dir: &Path, shard: Shard, hash: &str, total: usize, rows: &[Vec<String>]) {
        let meta = ShardMeta {
            shard,
            hash: hash.into(),
            cases: rows.len(),
            total,
            name: "t".into(),
        };
        let header = vec!["case".to_string(), "case_id".into(), "error".into()];
        let mut bytes = meta.line().into_bytes();
        bytes.extend(csv_text(&header, rows).expect("csv"));
        std::fs::write(dir.join(shard.file_name()), bytes).expect("write");
    }

    fn refusal(dir: &Path, hash: Option<&str>) -> String {
        match merge(dir, hash) {
            Err(e @ CampaignError::Merge { .. }) => {
                assert!(e.is_bad_input());
                e.to_string()
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn merge_joins_whole_shards_in_case_order_and_refuses_anything_else() {
        let tmp = std::env::temp_dir().join(format!("recd-merge-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).expect("dir");
        write_fake_shards(&tmp, 3, 10, "aa");
        let r = merge(&tmp, None).expect("merge");
        assert_eq!((r.shards, r.cases, r.failed), (3, 10, 0));
        let text = std::fs::read_to_string(tmp.join("results.csv")).expect("table");
        let first: Vec<&str> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap_or_default())
            .collect();
        assert_eq!(first, (0..10).map(|k| k.to_string()).collect::<Vec<_>>());
        // The sweep file's hash, when given, must match.
        assert!(refusal(&tmp, Some("bb")).contains("shard-0-of-3.csv"));
        // A missing shard is named.
        std::fs::remove_file(tmp.join("shard-1-of-3.csv")).expect("rm");
        let why = refusal(&tmp, None);
        assert!(
            why.contains("missing 1 of 3 shards: shard-1-of-3.csv"),
            "{why}"
        );
        // A shard from another sweep is named.
        write_fake(
            &tmp,
            Shard { index: 1, count: 3 },
            "cc",
            10,
            &[
                vec!["1".into(), "x".into(), String::new()],
                vec!["4".into(), "x".into(), String::new()],
                vec!["7".into(), "x".into(), String::new()],
            ],
        );
        let why = refusal(&tmp, None);
        assert!(why.contains("shard-1-of-3.csv (hash cc"), "{why}");
        // A shard with a case twice, or another shard's case, or fewer rows than promised.
        let row = |k: usize| vec![k.to_string(), "x".into(), String::new()];
        write_fake(
            &tmp,
            Shard { index: 1, count: 3 },
            "aa",
            10,
            &[row(1), row(4), row(4)],
        );
        assert!(refusal(&tmp, None).contains("case 4 twice"));
        write_fake(
            &tmp,
            Shard { index: 1, count: 3 },
            "aa",
            10,
            &[row(1), row(4), row(5)],
        );
        assert!(refusal(&tmp, None).contains("case 5, which is not its own"));
        write_fake(
            &tmp,
            Shard { index: 1, count: 3 },
            "aa",
            10,
            &[row(1), row(4)],
        );
        assert!(refusal(&tmp, None).contains("cases missing from every shard: 7"));
        let path = tmp.join("shard-1-of-3.csv");
        let mut text = std::fs::read_to_string(&path).expect("read");
        text = text.replacen("cases=2", "cases=3", 1);
        std::fs::write(&path, text).expect("write");
        assert!(refusal(&tmp, None).contains("2 rows where its first line promises 3"));
        // Shards of two splits, and no shards at all.
        write_fake_shards(&tmp, 3, 10, "aa");
        write_fake_shards(&tmp, 2, 10, "aa");
        assert!(refusal(&tmp, None).contains("different splits"));
        let empty = tmp.join("empty");
        std::fs::create_dir_all(&empty).expect("dir");
        assert!(refusal(&empty, None).contains("no shard files"));
        let _ = std::fs::remove_dir_all(&tmp);
    }
}
