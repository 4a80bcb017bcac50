//! [`SweepSpec`]: a study of many `recd sim` cases from a sweep file into one table
//! (`recd sweep`), or a [`Shard`] of it; and [`SweepMergeSpec`], the join of a sweep's shard
//! files (`recd sweep merge`).
//!
//! ```
//! use recd_engine::spec::{SweepMergeSpec, SweepSpec};
//! use recd_engine::spec::sweep::Shard;
//!
//! let spec: SweepSpec =
//!     toml::from_str("file = \"smoke.toml\"\nout = \"results\"\nshard = \"1/4\"\njobs = 2").unwrap();
//! assert_eq!(spec.shard, Shard::new(1, 4));
//! assert_eq!(spec.max_cases, recd_engine::spec::sweep::DEFAULT_MAX_CASES);
//! assert!(spec.check().is_ok());
//! assert!(toml::from_str::<SweepSpec>("file = \"smoke.toml\"\nout = \"r\"\nshard = \"4/4\"").is_err());
//! let merge: SweepMergeSpec = toml::from_str("dir = \"results\"").unwrap();
//! assert_eq!(merge, SweepMergeSpec::new("results"));
//! ```
//!
//! The sweep file itself (its axes and cases) is read by `recd_campaigns::sweep`, which runs the spec.

use super::{text, SpecError};
use serde::{Deserialize, Serialize};
use std::num::NonZeroUsize;
use std::path::PathBuf;

/// The most cases a sweep file may make unless `max-cases` says otherwise: counted from the
/// axes before any case is built (each case holds its command line and parameters, about a
/// kilobyte, so a million is a gigabyte).
pub const DEFAULT_MAX_CASES: usize = 1_000_000;

/// A `recd sweep` run: the options of the command line under its flags' names (the sweep file
/// is `file`), with the command line's defaults ([`SweepSpec::new`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SweepSpec {
    /// The sweep file (TOML: `[sweep]`, `[fixed]`, `[axes]`; see docs/campaigns.md).
    pub file: PathBuf,
    /// The folder for the table (`results.csv`, or `shard-I-of-N.csv` for a shard).
    pub out: PathBuf,
    /// Run only the cases whose index is I modulo N, `I/N` (default: from a Slurm array's or a
    /// Kubernetes Indexed Job's environment; else every case).
    #[serde(
        default,
        deserialize_with = "text::opt_de",
        serialize_with = "text::opt_ser"
    )]
    pub shard: Option<Shard>,
    /// Worker threads (default: `SLURM_CPUS_PER_TASK` in a Slurm job, else every core).
    #[serde(default, deserialize_with = "text::opt_number")]
    pub jobs: Option<NonZeroUsize>,
    /// Refuse a sweep file that makes more cases than this (counted before any is built).
    #[serde(default = "max_cases", deserialize_with = "text::number")]
    pub max_cases: usize,
}

fn max_cases() -> usize {
    DEFAULT_MAX_CASES
}

impl SweepSpec {
    /// The sweep of `file` into the folder `out`, with the command line's defaults: every case
    /// (or the cluster's shard), threads from the machine, at most [`DEFAULT_MAX_CASES`].
    pub fn new(file: impl Into<PathBuf>, out: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            out: out.into(),
            shard: None,
            jobs: None,
            max_cases: DEFAULT_MAX_CASES,
        }
    }

    /// Checks what a program can set but the command line's parser refuses: a shard whose
    /// index is not below its count (its fields are public; its parser and
    /// [`Shard::new`] refuse such a one).
    pub fn check(&self) -> Result<(), SpecError> {
        match self.shard {
            Some(s) if Shard::new(s.index, s.count).is_none() => Err(SpecError::new(
                "shard",
                format!("`{s}`: needs N ≥ 1 and 0 ≤ I < N"),
            )),
            _ => Ok(()),
        }
    }
}

/// A `recd sweep merge` run: the shard files of one sweep joined into `results.csv` in their
/// folder; the options under the flags' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SweepMergeSpec {
    /// The folder holding `shard-I-of-N.csv` (and where `results.csv` goes).
    pub dir: PathBuf,
    /// The sweep file the shards must have been made from (default: the shards must agree).
    #[serde(default)]
    pub sweep: Option<PathBuf>,
    /// Refuse a `sweep` file that makes more cases than this.
    #[serde(default = "max_cases", deserialize_with = "text::number")]
    pub max_cases: usize,
}

impl SweepMergeSpec {
    /// The merge of the shards in `dir`, with the command line's defaults.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            sweep: None,
            max_cases: DEFAULT_MAX_CASES,
        }
    }
}

/// Which cases a process runs: those whose index is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// From 0.
    pub index: usize,
    /// At least 1.
    pub count: usize,
}

impl Shard {
    /// `index` of `count` when index < count.
    pub const fn new(index: usize, count: usize) -> Option<Self> {
        if count > 0 && index < count {
            Some(Self { index, count })
        } else {
            None
        }
    }

    /// Whether the case with this index is the shard's.
    pub fn holds(&self, case_index: usize) -> bool {
        case_index % self.count == self.index
    }

    /// `shard-I-of-N.csv`.
    pub fn file_name(&self) -> String {
        format!("shard-{}-of-{}.csv", self.index, self.count)
    }

    /// Parses a shard file's name ([`Shard::file_name`]): `None` for any other name.
    pub fn from_file_name(name: &str) -> Option<Self> {
        let rest = name.strip_prefix("shard-")?.strip_suffix(".csv")?;
        let (i, n) = rest.split_once("-of-")?;
        Self::new(i.parse().ok()?, n.parse().ok()?)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` (`--shard`, a spec's `shard`); the error says what is wrong with the text.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected I/N, e.g. 0/4"))?;
        let i: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("`{i}` in `{s}` is not a shard index"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{n}` in `{s}` is not a shard count"))?;
        Self::new(i, n).ok_or_else(|| format!("`{s}`: needs N ≥ 1 and 0 ≤ I < N"))
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_out_of_range_names_its_field() {
        let bad = SweepSpec {
            shard: Some(Shard { index: 4, count: 4 }),
            ..SweepSpec::new("s.toml", "out")
        };
        let e = bad.check().expect_err("4 of 4");
        assert_eq!(e.field, "shard");
        assert!(e.why.contains("4/4"), "{}", e.why);
        let none = SweepSpec {
            shard: Some(Shard { index: 0, count: 0 }),
            ..SweepSpec::new("s.toml", "out")
        };
        assert_eq!(none.check().expect_err("of 0").field, "shard");
        assert!(SweepSpec::new("s.toml", "out").check().is_ok());
    }

    /// A table names the options as the flags; an unknown or malformed one is refused by
    /// name, and what it gives reads back the same.
    #[test]
    fn a_table_deserializes_under_the_flag_names_and_refuses_others() {
        let spec: SweepSpec = toml::from_str(
            "file = \"s.toml\"\nout = \"o\"\nshard = \"2/3\"\njobs = \"4\"\nmax-cases = 10",
        )
        .expect("parses");
        assert_eq!(
            spec,
            SweepSpec {
                shard: Shard::new(2, 3),
                jobs: NonZeroUsize::new(4),
                max_cases: 10,
                ..SweepSpec::new("s.toml", "o")
            }
        );
        let again: SweepSpec =
            toml::from_str(&toml::to_string(&spec).expect("serializes")).expect("reads back");
        assert_eq!(again, spec);
        for (text, field) in [
            ("file = \"s.toml\"\nout = \"o\"\nthreads = 2", "threads"),
            ("file = \"s.toml\"\nout = \"o\"\nshard = \"3/3\"", "shard"),
            (
                "file = \"s.toml\"\nout = \"o\"\nmax-cases = -1",
                "max-cases",
            ),
            ("file = \"s.toml\"", "out"),
        ] {
            let e = toml::from_str::<SweepSpec>(text).expect_err(text);
            assert!(e.to_string().contains(field), "{text}: {e}");
        }
        let merge: SweepMergeSpec =
            toml::from_str("dir = \"o\"\nsweep = \"s.toml\"\nmax-cases = \"5\"").expect("parses");
        assert_eq!(
            merge,
            SweepMergeSpec {
                sweep: Some("s.toml".into()),
                max_cases: 5,
                ..SweepMergeSpec::new("o")
            }
        );
        for (text, field) in [
            ("dir = \"o\"\nshard = \"1/2\"", "shard"),
            ("sweep = \"s\"", "dir"),
        ] {
            let e = toml::from_str::<SweepMergeSpec>(text).expect_err(text);
            assert!(e.to_string().contains(field), "{text}: {e}");
        }
    }
}
