//! The sweep file: which `recd sim` runs a study is made of.
//!
//! ```toml
//! [sweep]
//! name = "fig11"          # optional; default: the file's stem
//! params = "base.toml"    # optional base parameter file (any subset of `recd params`),
//!                         # relative to this file
//! replicates = 3          # optional: each case on this many roads (seeds), default 1
//! seed = 1                # optional: the first replicate's road seed, default 1
//!
//! [fixed]                 # options every case gets
//! duration = 20
//!
//! [axes]                  # the cases are the product of the axes
//! road = ["B", "C"]
//! speed = { from = 10, to = 130, step = 10 }     # inclusive; or { from, to, count }
//! "rec.r_i_ohm" = [12.0, 16.67, 21.0]           # a key of `recd params` (section.key)
//! setup = [                                     # a zipped axis: several options per value
//!     { label = "hydraulic", damper = "hydraulic" },
//!     { label = "comfort", damper = "rec", controller = "comfort" },
//! ]
//! ```
//!
//! Keys in `[fixed]`, `[axes]` and zipped values are `recd sim` options named as the flag
//! (`road`, `speed`, `cycle`, `duration`, `damper`, `controller`, `corner`, `seed`, `inject`)
//! or `recd params` keys (`section.key`). A sweep runs every case in this process on the
//! loopback bus, lockstep, without logs, so the bus, real-time and log options are refused.
//!
//! Choices, for a study that must give the same table on a laptop and on a cluster:
//! - **Order**: axes in key order (TOML tables are sorted), the first axis outermost, then the
//!   replicate; a case's index is its place in that product, and `--shard I/N` runs the cases
//!   whose index is I modulo N.
//! - **Case id**: 16 hex digits of FNV-1a (with a 64-bit finaliser) over the case's settings as `key=value` lines in key
//!   order (with its seed): the same case gets the same id whatever the axes' order or shape.
//! - **Seeds**: without a `seed` option, replicate r runs with road seed `seed + r`. All cases of
//!   one replicate drive the same road realisation (common random numbers), so two dampers or
//!   speeds are compared on the same road, and a row is reproduced by `recd sim` with the row's
//!   options and its `seed`. A `seed` axis or fixed value is used as given.
//! - **Sweep hash**: FNV-1a over the recd version, the resolved base parameters and every
//!   case's settings: a shard made from another sweep file, other base parameters or another
//!   recd version carries another hash, and `recd sweep merge` refuses it.
//! - A relative `cycle` file is read from the sweep file's folder.

use super::axes::{
    axis_columns, axis_levels, cell, for_each_combination, setting, At, Level, Setting,
};
pub(crate) use super::base::Base;
pub use super::base::CaseKind;
use super::base::{base_of, kind_of, Fnv};
use super::fe_case::FeCase;
use crate::error::CampaignError;
use recd_engine::params::RunParams;
use recd_engine::spec::{SimPlan, SimSpec};
use recd_engine::{error::HostError, files};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

pub use super::axes::SIM_OPTIONS;

/// A parsed sweep file with every case checked.
#[derive(Debug)]
pub struct Sweep {
    /// The file.
    pub path: PathBuf,
    /// The study's name.
    pub name: String,
    /// The cases, in index order.
    pub cases: Vec<Case>,
    /// The setting columns of the table: every key an axis sets, in axis order.
    pub axis_columns: Vec<String>,
    /// The sweep hash (16 hex digits).
    pub hash: String,
    /// What its cases run.
    pub kind: CaseKind,
}

/// What one case runs.
#[derive(Debug, Clone)]
pub enum CasePlan {
    /// A `recd sim` run, checked and resolved.
    Sim(Box<SimPlan>),
    /// A `recd fe` run on its geometry.
    Fe(Box<FeCase>),
}

/// One run of the sweep.
#[derive(Debug)]
pub struct Case {
    /// Place in the product of the axes.
    pub index: usize,
    /// Stable id (16 hex digits).
    pub id: String,
    /// Replicate, from 0.
    pub replicate: u32,
    /// The road seed the case runs with.
    pub seed: u64,
    /// The value of each of [`Sweep::axis_columns`] ("" where the case does not set it).
    pub axis_cells: Vec<String>,
    /// The case's run, checked and resolved (its parameters, or its geometry, with the sweep's
    /// overrides).
    pub plan: CasePlan,
}

impl Case {
    /// The `recd sim` run of a sim case (`None` for an FE case).
    pub fn sim(&self) -> Option<&SimPlan> {
        match &self.plan {
            CasePlan::Sim(p) => Some(p),
            CasePlan::Fe(_) => None,
        }
    }
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    sweep: Header,
    #[serde(default)]
    fixed: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
    axes: Option<Spanned<BTreeMap<Spanned<String>, Spanned<toml::Value>>>>,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Header {
    pub(super) name: Option<String>,
    pub(super) case: Option<Spanned<String>>,
    pub(super) geometry: Option<Spanned<PathBuf>>,
    pub(super) params: Option<Spanned<PathBuf>>,
    pub(super) replicates: Option<Spanned<u32>>,
    pub(super) seed: Option<u64>,
}

/// Reads and checks a sweep file: every case is built and checked as `recd sim` would check it,
/// before any runs; a file that makes more than `max_cases` cases is refused before any case is
/// built.
pub fn load(path: &Path, max_cases: usize) -> Result<Sweep, CampaignError> {
    let text = files::read_text(path)?;
    parse(path, &text, max_cases)
}

/// [`load`] on a file's text.
pub fn parse(path: &Path, text: &str, max_cases: usize) -> Result<Sweep, CampaignError> {
    let at = At::new(path, text, crate::toml_file::Kind::Sweep);
    let raw: RawFile = at.parse()?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let kind = kind_of(&at, &raw.sweep)?;
    let (base_text, base_table) = base_of(&raw.sweep, kind, dir)?;
    let base_table = Base {
        table: base_table,
        kind,
    };
    let fixed: Vec<Setting> = raw
        .fixed
        .iter()
        .map(|(k, v)| setting(&at, k, v, &base_table, dir))
        .collect::<Result<_, _>>()?;
    let levels = levels_of(&at, &raw, &base_table, dir)?;
    let replicates = replicates_of(&at, &raw, &fixed, &levels)?;
    let axes_line = raw.axes.as_ref().map_or(1, |a| at.line(a.span().start));
    check_case_count(
        |k, why| at.err(axes_line, k, why),
        &levels,
        replicates,
        max_cases,
    )?;
    let axis_columns = axis_columns(&levels);
    let axis_names: Vec<String> = levels.iter().map(|(k, _)| k.clone()).collect();
    let mut cases = Vec::new();
    let mut hasher = Fnv::new();
    hasher.write(concat!("recd ", env!("CARGO_PKG_VERSION"), "\n").as_bytes());
    if kind == CaseKind::Fe {
        hasher.write(b"fe\n");
    }
    hasher.write(base_text.as_bytes());
    hash_cycle_files(&fixed, &levels, &mut hasher);
    for_each_combination(
        &levels,
        &mut |chosen: &[&Level]| -> Result<(), CampaignError> {
            for replicate in 0..replicates {
                let case = build_case(
                    &at,
                    CaseSpec {
                        index: cases.len(),
                        replicate,
                        base_seed: raw.sweep.seed.unwrap_or(1),
                        fixed: &fixed,
                        chosen,
                        axis_columns: &axis_columns,
                        axis_names: &axis_names,
                        base_table: &base_table,
                    },
                )?;
                hasher.write(case_key(&case, chosen).as_bytes());
                cases.push(case);
            }
            Ok(())
        },
    )?;
    refuse_repeated_cases(|k, why| at.err(axes_line, k, why), &cases)?;
    let name = raw.sweep.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned())
    });
    Ok(Sweep {
        path: path.to_path_buf(),
        name,
        cases,
        axis_columns,
        hash: format!("{:016x}", hasher.finish()),
        kind,
    })
}

/// Hashes each drive-cycle file's content, not only its name: an edited trace is another
/// sweep.
fn hash_cycle_files(fixed: &[Setting], levels: &[(String, Vec<Level>)], hasher: &mut Fnv) {
    let cycles: std::collections::BTreeSet<PathBuf> = fixed
        .iter()
        .chain(
            levels
                .iter()
                .flat_map(|(_, ls)| ls.iter().flat_map(|l| &l.settings)),
        )
        .filter(|s| s.key == "cycle" && !models::cycle::is_built_in(&s.cell))
        .map(|s| PathBuf::from(cell(&s.value)))
        .collect();
    for c in &cycles {
        hasher.write(files::read_text(c).unwrap_or_default().as_bytes());
    }
}

/// The number of cases the axes make, refused over `max_cases` before any case is built.
fn check_case_count(
    err: impl Fn(&str, String) -> CampaignError,
    levels: &[(String, Vec<Level>)],
    replicates: u32,
    max_cases: usize,
) -> Result<(), CampaignError> {
    let count = levels
        .iter()
        .try_fold(replicates as usize, |n, (_, l)| n.checked_mul(l.len()));
    if count.is_some_and(|n| n <= max_cases) {
        return Ok(());
    }
    let sizes: Vec<String> = levels
        .iter()
        .map(|(k, l)| format!("{k} {}", l.len()))
        .collect();
    let n = count.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string());
    Err(err(
        "axes",
        format!(
            "{n} cases ({} × {replicates} replicates): over the limit of {max_cases} (--max-cases raises it)",
            sizes.join(" × ")
        ),
    ))
}

/// Two cases with the same settings (an axis value given twice) would be one row twice: a shard
/// could not tell them apart, and a merge would count one of them as missing.
fn refuse_repeated_cases(
    err: impl Fn(&str, String) -> CampaignError,
    cases: &[Case],
) -> Result<(), CampaignError> {
    let mut seen: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    for c in cases {
        if let Some(first) = seen.insert(&c.id, c.index) {
            return Err(err(
                "axes",
                format!(
                    "cases {} and {} are the same run (id {}: {}): give each axis value once",
                    first + 1,
                    c.index + 1,
                    c.id,
                    c.axis_cells.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// The `[axes]` table's axes, each with its values.
fn levels_of(
    at: &At<'_>,
    raw: &RawFile,
    base_table: &Base,
    dir: &Path,
) -> Result<Vec<(String, Vec<Level>)>, CampaignError> {
    let Some(axes) = &raw.axes else {
        return Err(at.err(1, "axes", "the sweep has no [axes] table"));
    };
    if axes.get_ref().is_empty() {
        return Err(at.err(
            at.line(axes.span().start),
            "axes",
            "[axes] is empty: a sweep needs at least one axis",
        ));
    }
    axes.get_ref()
        .iter()
        .map(|(key, value)| {
            axis_levels(at, key, value, base_table, dir).map(|l| (key.get_ref().clone(), l))
        })
        .collect()
}

/// `replicates`, checked: at least 1, and only where the sweep leaves the seed to it.
fn replicates_of(
    at: &At<'_>,
    raw: &RawFile,
    fixed: &[Setting],
    levels: &[(String, Vec<Level>)],
) -> Result<u32, CampaignError> {
    let Some(r) = &raw.sweep.replicates else {
        return Ok(1);
    };
    let (replicates, line) = (*r.get_ref(), at.line(r.span().start));
    if replicates == 0 {
        return Err(at.err(line, "replicates", "must be at least 1"));
    }
    let sets_seed = |s: &[Setting]| s.iter().any(|s| s.key == "seed");
    let seed_given = sets_seed(fixed)
        || levels
            .iter()
            .any(|(_, ls)| ls.iter().any(|l| sets_seed(&l.settings)));
    if seed_given && replicates > 1 {
        return Err(at.err(
            line,
            "replicates",
            "the sweep sets `seed` itself: replicates would run the same road again",
        ));
    }
    Ok(replicates)
}

struct CaseSpec<'a> {
    index: usize,
    replicate: u32,
    base_seed: u64,
    fixed: &'a [Setting],
    chosen: &'a [&'a Level],
    axis_columns: &'a [String],
    axis_names: &'a [String],
    base_table: &'a Base,
}

/// Builds a case's command line and parameters and checks them as `recd sim` does.
fn build_case(at: &At<'_>, spec: CaseSpec<'_>) -> Result<Case, CampaignError> {
    // Axes override fixed settings of the same key.
    let mut settings: Settings<'_> = BTreeMap::new();
    for s in spec
        .fixed
        .iter()
        .chain(spec.chosen.iter().flat_map(|l| &l.settings))
    {
        settings.insert(&s.key, s);
    }
    if spec.base_table.kind == CaseKind::Fe {
        let fe = super::fe_case::build(at, &settings, &spec.base_table.table, spec.index)?;
        let mut id = Fnv::new();
        for (k, s) in &settings {
            id.write(format!("{k}={}\n", s.cell).as_bytes());
        }
        return Ok(Case {
            index: spec.index,
            id: format!("{:016x}", id.finish()),
            replicate: 0,
            seed: 0,
            axis_cells: axis_cells(&spec),
            plan: CasePlan::Fe(Box::new(fe)),
        });
    }
    let seed = match settings.get("seed").map(|s| (&s.value, s.line)) {
        Some((toml::Value::Integer(i), _)) if *i >= 0 => *i as u64,
        Some((v, line)) => {
            return Err(at.err(line, "seed", format!("`{v}` is not a seed (0 or more)")));
        }
        None => spec.base_seed.wrapping_add(u64::from(spec.replicate)),
    };
    let (sim_spec, overrides) = case_spec(at, &settings, seed, &spec.base_table.table, spec.index)?;
    let params_text =
        toml::to_string(&overrides).map_err(|e| CampaignError::Parameters(e.to_string()))?;
    let params = RunParams::from_toml(at.path, &params_text).map_err(|e| {
        let keys: Vec<&str> = settings
            .keys()
            .copied()
            .filter(|k| k.contains('.'))
            .collect();
        let (key, line) = first_line(&settings, &keys);
        at.err(line, &key, format!("case {}: {e}", spec.index))
    })?;
    let plan = sim_spec.plan_with(params).map_err(|e| {
        let option = match &e {
            HostError::Spec(e) => e.field.to_string(),
            HostError::Cycle { .. } | HostError::Io { .. } => "cycle".into(),
            _ => String::new(),
        };
        let (key, line) = first_line(&settings, &[option.as_str()]);
        at.err(line, &key, format!("case {}: {e}", spec.index))
    })?;
    let mut id = Fnv::new();
    for (k, s) in settings.iter().filter(|(k, _)| **k != "seed") {
        id.write(format!("{k}={}\n", s.cell).as_bytes());
    }
    id.write(format!("seed={seed}\n").as_bytes());
    Ok(Case {
        index: spec.index,
        id: format!("{:016x}", id.finish()),
        replicate: spec.replicate,
        seed,
        axis_cells: axis_cells(&spec),
        plan: CasePlan::Sim(Box::new(plan)),
    })
}

/// A case's settings by key.
type Settings<'a> = BTreeMap<&'a str, &'a Setting>;

/// The earliest line among the settings of `keys` (the case's keys at fault), with its key.
fn first_line(settings: &Settings<'_>, keys: &[&str]) -> (String, usize) {
    keys.iter()
        .filter_map(|k| settings.get(k).map(|s| (k.to_string(), s.line)))
        .min_by_key(|(_, l)| *l)
        .unwrap_or_default()
}

/// The case as a `recd sim` spec (its settings under the flags' names, and its seed), and its
/// parameters with the overrides applied. A setting the spec refuses is named with its line.
fn case_spec(
    at: &At<'_>,
    settings: &Settings<'_>,
    seed: u64,
    base: &toml::Table,
    index: usize,
) -> Result<(SimSpec, toml::Table), CampaignError> {
    let mut table = toml::Table::new();
    let mut overrides = base.clone();
    for (key, s) in settings {
        if let Some((section, field)) = key.split_once('.') {
            if let Some(t) = overrides
                .get_mut(section)
                .and_then(toml::Value::as_table_mut)
            {
                t.insert(field.to_string(), s.value.clone());
            }
        } else if *key != "seed" {
            table.insert(key.to_string(), s.value.clone());
        }
    }
    let mut spec: SimSpec = recd_engine::spec::from_table(&table).map_err(|e| {
        let (key, line) = first_line(settings, &[e.key.as_deref().unwrap_or_default()]);
        at.err(
            line,
            &key,
            format!("case {index}: invalid value for `{key}`: {}", e.why),
        )
    })?;
    spec.seed = seed;
    Ok((spec, overrides))
}

/// The case's setting cells: a zipped axis's column holds its label; every key a level sets
/// has its own column.
fn axis_cells(spec: &CaseSpec<'_>) -> Vec<String> {
    let mut cells: BTreeMap<&str, String> = BTreeMap::new();
    for (name, level) in spec.axis_names.iter().zip(spec.chosen) {
        cells.insert(name, level.label.clone());
        for s in &level.settings {
            cells.insert(&s.key, s.cell.clone());
        }
    }
    spec.axis_columns
        .iter()
        .map(|c| cells.get(c.as_str()).cloned().unwrap_or_default())
        .collect()
}

/// What the sweep hash covers for one case.
fn case_key(case: &Case, chosen: &[&Level]) -> String {
    let labels: Vec<&str> = chosen.iter().map(|l| l.label.as_str()).collect();
    format!("{} {} {}\n", case.index, case.id, labels.join("|"))
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    fn plan(c: &Case) -> &SimPlan {
        c.sim().expect("a sim case")
    }

    /// A sweep file's text parsed (as `test.toml`), panicking with the error.
    pub(in crate::sweep) fn sweep(text: &str) -> Sweep {
        parse(
            Path::new("test.toml"),
            text,
            super::super::DEFAULT_MAX_CASES,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }

    /// The line, key and reason of a sweep file's error.
    pub(in crate::sweep) fn error(text: &str) -> (usize, String, String) {
        match parse(
            Path::new("test.toml"),
            text,
            super::super::DEFAULT_MAX_CASES,
        ) {
            Err(CampaignError::Sweep { line, key, why, .. }) => (line, key, why),
            other => panic!("expected a sweep error, got {other:?}"),
        }
    }

    fn values(s: &Sweep, column: &str) -> Vec<String> {
        let i = s
            .axis_columns
            .iter()
            .position(|c| c == column)
            .expect(column);
        s.cases.iter().map(|c| c.axis_cells[i].clone()).collect()
    }

    #[test]
    fn the_cases_are_the_product_of_the_axes_first_axis_outermost() {
        let s = sweep("[axes]\nroad = [\"B\", \"C\"]\nspeed = [10, 20, 30]\n");
        assert_eq!(s.cases.len(), 6);
        assert_eq!(values(&s, "road"), ["B", "B", "B", "C", "C", "C"]);
        assert_eq!(values(&s, "speed"), ["10", "20", "30", "10", "20", "30"]);
        let indexes: Vec<usize> = s.cases.iter().map(|c| c.index).collect();
        assert_eq!(indexes, [0, 1, 2, 3, 4, 5]);
        // The options reach `recd sim` as given.
        assert_eq!(plan(&s.cases[4]).config.road_class, models::RoadClass::C);
        assert_eq!(
            plan(&s.cases[4]).config.speed,
            models::SpeedProfile::Constant { speed_kmh: 20.0 }
        );
    }

    #[test]
    fn ranges_include_both_ends_without_float_noise() {
        let s = sweep("[axes]\nspeed = { from = 10, to = 130, step = 10 }\n");
        let v: Vec<f64> = s
            .cases
            .iter()
            .map(|c| match plan(c).config.speed {
                models::SpeedProfile::Constant { speed_kmh } => speed_kmh,
                models::SpeedProfile::Cycle(_) => panic!("a constant speed"),
            })
            .collect();
        assert_eq!(v, (1..=13).map(|k| f64::from(k) * 10.0).collect::<Vec<_>>());
        let s = sweep("[axes]\nduration = { from = 0.1, to = 0.7, step = 0.2 }\n");
        assert_eq!(values(&s, "duration"), ["0.1", "0.3", "0.5", "0.7"]);
        let s = sweep("[axes]\nspeed = { from = 0, to = 100, count = 5 }\n");
        assert_eq!(values(&s, "speed"), ["0", "25", "50", "75", "100"]);
    }

    #[test]
    fn replicates_take_successive_seeds_shared_by_every_case() {
        let s = sweep("[sweep]\nreplicates = 3\nseed = 7\n[axes]\nroad = [\"B\", \"C\"]\n");
        let seeds: Vec<u64> = s.cases.iter().map(|c| c.seed).collect();
        assert_eq!(seeds, [7, 8, 9, 7, 8, 9]);
        let args: Vec<u64> = s.cases.iter().map(|c| plan(c).config.seed).collect();
        assert_eq!(args, seeds);
        assert_eq!(s.cases[5].replicate, 2);
        // Without `seed`, the first replicate is `recd sim`'s default seed.
        assert_eq!(sweep("[axes]\nroad = [\"B\"]\n").cases[0].seed, 1);
        // A seed axis is used as given.
        let s = sweep("[axes]\nseed = [5, 50]\n");
        assert_eq!(s.cases.iter().map(|c| c.seed).collect::<Vec<_>>(), [5, 50]);
        let (line, key, _) = error("[sweep]\nreplicates = 2\n[axes]\nseed = [5, 50]\n");
        assert_eq!((line, key.as_str()), (2, "replicates"));
    }

    #[test]
    fn a_case_id_depends_on_its_settings_not_on_the_file_s_shape() {
        let a = sweep("[fixed]\nduration = 2\n[axes]\nroad = [\"B\", \"C\"]\ndamper = [\"rec\", \"hydraulic\"]\n");
        let b = sweep("[axes]\nsetup = [{ damper = \"hydraulic\", road = \"C\" }, { damper = \"rec\", road = \"B\" }]\n[fixed]\nduration = 2\n");
        let id = |s: &Sweep, road: &str, damper: &str| {
            s.cases
                .iter()
                .find(|c| {
                    plan(c).config.road_class.letter().to_string() == road
                        && plan(c).damper_name == damper
                })
                .map(|c| c.id.clone())
                .expect("case")
        };
        assert_eq!(id(&a, "C", "hydraulic"), id(&b, "C", "hydraulic"));
        assert_eq!(id(&a, "B", "rec"), id(&b, "B", "rec"));
        assert_ne!(id(&a, "B", "rec"), id(&a, "C", "rec"));
        // Ids are distinct within a sweep, and differ in most digits between neighbours.
        let r = sweep("[sweep]\nreplicates = 4\n[axes]\nroad = [\"B\", \"C\"]\n");
        let ids: std::collections::BTreeSet<&str> = r.cases.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids.len(), 8);
        let same = r.cases[0]
            .id
            .bytes()
            .zip(r.cases[1].id.bytes())
            .filter(|(x, y)| x == y)
            .count();
        assert!(same < 8, "{} {}", r.cases[0].id, r.cases[1].id);
        // The sweep hash follows the cases, not comments or layout.
        let c = sweep("# a comment\n[fixed]\nduration = 2\n\n[axes]\nroad = [\"B\", \"C\"]\ndamper = [\"rec\", \"hydraulic\"]\n");
        assert_eq!(a.hash, c.hash);
        let d = sweep("[fixed]\nduration = 3\n[axes]\nroad = [\"B\", \"C\"]\ndamper = [\"rec\", \"hydraulic\"]\n");
        assert_ne!(a.hash, d.hash);
    }

    /// A relative cycle file is read from the sweep's folder; the case id does not depend on the
    /// path the sweep was named by, and the sweep hash follows the file's content.
    #[test]
    fn cycle_files_are_found_beside_the_sweep_and_hashed_by_content() {
        let dir = std::env::temp_dir().join(format!("recd-sweep-cycle-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).expect("dir");
        let trace = dir.join("sub/trace.csv");
        std::fs::write(&trace, "time_s,speed_kmh\n0,0\n10,50\n20,0\n").expect("trace");
        let text = "[axes]\ncycle = [\"trace.csv\", \"nedc\"]\n";
        let sweep = dir.join("sub/s.toml");
        let a = parse(&sweep, text, 99).expect("sweep");
        let b = parse(&dir.join("sub/../sub/s.toml"), text, 99).expect("sweep");
        assert_eq!(a.cases[0].id, b.cases[0].id);
        assert_eq!(a.hash, b.hash);
        assert_eq!(values(&a, "cycle"), ["trace.csv", "nedc"]);
        // The case ran the file's cycle (its name is the file's), the other NEDC.
        assert_eq!(plan(&a.cases[0]).cycle_name.as_deref(), Some("trace.csv"));
        assert_eq!(plan(&a.cases[0]).config.duration_s, 20.0);
        std::fs::write(&trace, "time_s,speed_kmh\n0,0\n10,60\n20,0\n").expect("trace");
        let c = parse(&sweep, text, 99).expect("sweep");
        assert_ne!(a.hash, c.hash);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn zipped_axes_set_several_options_and_label_their_column() {
        let s = sweep("[axes]\nsetup = [\n  { label = \"hyd\", damper = \"hydraulic\" },\n  { damper = \"rec\", controller = \"harvest\" },\n]\n");
        assert_eq!(s.axis_columns, ["setup", "damper", "controller"]);
        assert_eq!(
            values(&s, "setup"),
            ["hyd", "controller=harvest damper=rec"]
        );
        assert_eq!(values(&s, "controller"), ["", "harvest"]);
        assert_eq!(plan(&s.cases[1]).controller.name(), "harvest");
    }

    #[test]
    fn parameter_overrides_reach_the_case_and_nothing_else() {
        let s = sweep("[axes]\n\"rec.r_i_ohm\" = [12, 21.5]\n");
        assert_eq!(plan(&s.cases[0]).run_params.models.rec.r_i_ohm, 12.0);
        assert_eq!(plan(&s.cases[1]).run_params.models.rec.r_i_ohm, 21.5);
        let d = RunParams::default();
        assert_eq!(
            plan(&s.cases[1]).run_params.models.rec.k_e_vs_per_m,
            d.models.rec.k_e_vs_per_m
        );
        assert_eq!(plan(&s.cases[1]).run_params.firmware, d.firmware);
    }

    #[test]
    fn malformed_files_name_the_line_and_the_key() {
        let cases: &[(&str, usize, &str, &str)] = &[
            ("[axes]\nroad = [\"B\"]\nspeed = []\n", 3, "speed", "empty"),
            ("[axes]\nroad = [\"B\", \"Z\"]\n", 2, "road", "ISO 8608"),
            (
                "[axes]\nroad = [\"B\"]\n\n[fixed]\nspeed = 301\n",
                5,
                "speed",
                "between 0 and 300",
            ),
            ("[axes]\nwheels = [4]\n", 2, "wheels", "neither"),
            ("[axes]\n\"rec.nope\" = [1]\n", 2, "rec.nope", "not a key"),
            (
                "[axes]\n\"rec.r_i_ohm\" = [\"x\"]\n",
                2,
                "rec.r_i_ohm",
                "string",
            ),
            (
                "[axes]\n\"rec.r_i_ohm\" = [0]\n",
                2,
                "rec.r_i_ohm",
                "positive",
            ),
            ("[axes]\nbus = [\"vcan0\"]\n", 2, "bus", "loopback"),
            ("[axes]\nlog = [\"a.mcap\"]\n", 2, "log", "not in a sweep"),
            (
                "[axes]\ncontroller = [\"blend:2\"]\n",
                2,
                "controller",
                "between 0 and 1",
            ),
            ("[axes]\ninject = [\"crc@x\"]\n", 2, "inject", "inject"),
            (
                "[axes]\nspeed = { from = 5, to = 1, step = 1 }\n",
                2,
                "speed",
                "from ≤ to",
            ),
            (
                "[axes]\nspeed = { from = 1, to = 5 }\n",
                2,
                "speed",
                "either",
            ),
            (
                "[axes]\nspeed = { from = 1, to = 5, by = 1 }\n",
                2,
                "speed",
                "by",
            ),
            (
                "[axes]\nsetup = [{ damper = \"rec\" }, { nope = 1 }]\n",
                2,
                "setup[2].nope",
                "neither",
            ),
            (
                "[sweep]\nreplicates = 0\n[axes]\nroad = [\"B\"]\n",
                2,
                "replicates",
                "at least 1",
            ),
            ("[axes]\n", 1, "axes", "empty"),
            ("[fixed]\nroad = \"B\"\n", 1, "axes", "no [axes]"),
        ];
        for (text, line, key, why) in cases {
            let (l, k, w) = error(text);
            assert_eq!((l, k.as_str()), (*line, *key), "{text:?}: {w}");
            assert!(w.contains(why), "{text:?}: `{w}` lacks `{why}`");
        }
        // Hostile sizes, refused before any case is built (issue 21): a range whose count is
        // infinite or enormous (`inf as usize + 1` used to wrap to 0 values), a product of axes
        // over the case limit, the same case twice.
        let huge: &[(&str, usize, &str, &str)] = &[
            (
                "[axes]\nspeed = { from = -1e308, to = 1e308, step = 1 }\n",
                2,
                "speed",
                "at most 100000 per axis",
            ),
            (
                "[axes]\nspeed = { from = 0, to = 1, step = 1e-320 }\n",
                2,
                "speed",
                "at most 100000 per axis",
            ),
            (
                "[axes]\nspeed = { from = -1e308, to = 1e308, count = 3 }\n",
                2,
                "speed",
                "finite span",
            ),
            (
                "[axes]\nspeed = { from = 0, to = inf, step = 1 }\n",
                2,
                "speed",
                "not a finite number",
            ),
            (
                "[axes]\n\"rec.r_i_ohm\" = { from = 1, to = 2, count = 100000 }\n\"rec.c_iron_ns_per_m\" = { from = 1, to = 2, count = 100000 }\n",
                1,
                "axes",
                "10000000000 cases",
            ),
            (
                "[sweep]\nreplicates = 4000000000\n[axes]\nroad = [\"B\", \"C\"]\n",
                3,
                "axes",
                "over the limit of 1000000",
            ),
            (
                "[axes]\nroad = [\"B\", \"C\", \"B\"]\n",
                1,
                "axes",
                "cases 1 and 3 are the same run",
            ),
        ];
        for (text, line, key, why) in huge {
            let (l, k, w) = error(text);
            assert_eq!((l, k.as_str()), (*line, *key), "{text:?}: {w}");
            assert!(w.contains(why), "{text:?}: `{w}` lacks `{why}`");
        }
        // The limit is the caller's: one case more than it is refused, as many are not.
        let two = "[axes]\nroad = [\"B\", \"C\"]\n";
        assert!(parse(Path::new("t.toml"), two, 2).is_ok());
        assert!(matches!(
            parse(Path::new("t.toml"), two, 1),
            Err(CampaignError::Sweep { .. })
        ));
        // Syntax errors and unknown sections carry the line too.
        let (l, _, w) = error("[axes]\nroad = [\"B\"]\nspeed == 3\n");
        assert_eq!(l, 3, "{w}");
        let (l, _, w) = error("[axes]\nroad = [\"B\"]\n[sweeep]\nname = \"x\"\n");
        assert_eq!(l, 3, "{w}");
        assert!(w.contains("sweeep"), "{w}");
    }
}
