//! Typed run specs: what a run is asked to do, as a value a program builds, a file
//! deserializes, or the command line fills in, before anything runs.
//!
//! A spec holds the run's options under the names of `recd`'s flags (`road`, `command-wait-ms`,
//! …), so a sweep or plan file that names an option as its flag deserializes into the spec
//! directly, and unknown names are refused ([`serde`]'s `deny_unknown_fields`). A spec is checked
//! and resolved once into a complete plan ([`sim::SimSpec::plan`], [`replay::ReplaySpec::plan`]);
//! the run reads only the plan. Every `recd` command has one: the runs (sim, replay, bench,
//! calibrate, firmware, rig-sim) and the campaigns ([`SweepSpec`] and [`SweepMergeSpec`],
//! [`TestSpec`], [`ReportSpec`]: what to run and where its results go; their sweep file and plan
//! are read by the command, whose cases and steps are specs or `recd` command lines of their
//! own).
//!
//! Errors name the spec's field ([`SpecError`]); each front end says it in its own terms: the
//! command line as `--field` (the flag of each field is its name, but for the replay's `out-log`,
//! the flag `--log`), a sweep file as the key on its line.
//!
//! What this module must never do: read a clap type, or read a file other than the ones a
//! spec names (its parameter file and drive cycle; a replay's log is read by the replay, and
//! only looked at here so that its re-run's log does not overwrite it).

pub mod bench;
pub mod calibrate;
pub mod convert;
pub mod firmware;
pub mod replay;
pub mod report;
pub mod rig_sim;
pub mod sim;
pub mod sweep;
pub mod test_plan;

pub use bench::BenchSpec;
pub use calibrate::CalibrateSpec;
pub use convert::ConvertSpec;
pub use firmware::FirmwareSpec;
pub use replay::{ReplayPlan, ReplaySpec};
pub use report::ReportSpec;
pub use rig_sim::RigSimSpec;
pub use sim::{SimPlan, SimSpec};
pub use sweep::{SweepMergeSpec, SweepSpec};
pub use test_plan::TestSpec;

pub use crate::error::SpecError;

/// A table of a spec's fields (a sweep case, a plan step) that the spec refuses: the key at
/// fault and why.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRefused {
    /// The key at fault; `None` when no one key is (a required field is missing, or only a
    /// combination is refused).
    pub key: Option<String>,
    /// The deserializer's message.
    pub why: String,
}

/// Deserializes a spec from a table of its fields under their names. On an error the key at
/// fault is the first one without which the spec is accepted or refused for another reason
/// (the deserializer reports one error, the first it meets); a missing required field is no
/// key's fault.
pub fn from_table<T: serde::de::DeserializeOwned>(table: &toml::Table) -> Result<T, TableRefused> {
    let refusal = |t: &toml::Table| {
        toml::Value::Table(t.clone())
            .try_into::<T>()
            .map_err(|e: toml::de::Error| e.message().to_string())
    };
    let why = match refusal(table) {
        Ok(spec) => return Ok(spec),
        Err(why) => why,
    };
    // A missing field is no present key's fault (and without any required key present, the
    // message would change to its own absence).
    if why.starts_with("missing field") {
        return Err(TableRefused { key: None, why });
    }
    let key = table
        .keys()
        .find(|k| {
            let mut without = table.clone();
            without.remove(k.as_str());
            refusal(&without).err().as_ref() != Some(&why)
        })
        .cloned();
    Err(TableRefused { key, why })
}

/// The checks of single values, shared by the specs and the command line's value parsers (one
/// definition of each range). Each says why a value is refused.
pub mod check {
    /// A finite number.
    pub fn finite(v: f64) -> Result<f64, String> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("`{v}` is not a finite number"))
        }
    }

    /// A finite positive number (a timeout, a wait, a frequency).
    pub fn positive(v: f64) -> Result<f64, String> {
        let v = finite(v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{v} must be positive"))
        }
    }

    /// Each of a spec's positive fields (timeouts, waits, frequencies) checked by
    /// [`positive`]; the error names the first field refused.
    pub fn positive_fields(fields: &[(&'static str, f64)]) -> Result<(), crate::error::SpecError> {
        for &(field, v) in fields {
            positive(v).map_err(|why| crate::error::SpecError::new(field, why))?;
        }
        Ok(())
    }

    /// A vehicle speed of 0–300 km/h.
    pub fn speed_kmh(v: f64) -> Result<f64, String> {
        let v = finite(v)?;
        if (0.0..=300.0).contains(&v) {
            Ok(v)
        } else {
            Err(format!("{v} km/h must be between 0 and 300"))
        }
    }

    /// A simulated duration: positive, at most 1e7 s.
    pub fn duration_s(v: f64) -> Result<f64, String> {
        let v = finite(v)?;
        if v > 0.0 && v <= 1e7 {
            Ok(v)
        } else {
            Err(format!("{v} s must be positive and at most 1e7 s"))
        }
    }

    /// A wait of 0–100 ms.
    pub fn wait_0_100_ms(v: f64) -> Result<f64, String> {
        let v = finite(v)?;
        if (0.0..=100.0).contains(&v) {
            Ok(v)
        } else {
            Err(format!("{v} must be in 0–100"))
        }
    }

    /// A duration given in ms (already checked).
    pub fn ms(ms: f64) -> std::time::Duration {
        std::time::Duration::from_secs_f64(ms * 1e-3)
    }

    /// A damper corner 0–3.
    pub fn corner(n: i64) -> Result<firmware::Corner, String> {
        u8::try_from(n)
            .ok()
            .and_then(firmware::Corner::new)
            .ok_or_else(|| format!("{n} is not a corner 0–3"))
    }
}

/// serde adapters: a field given as text and parsed by its type's [`FromStr`], as on the
/// command line, so a file spells a value as the flag takes it (`blend:0.5`, `crc@10`).
pub(crate) mod text {
    use core::str::FromStr;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    /// A value from its text.
    pub fn de<'de, D, T>(d: D) -> Result<T, D::Error>
    where
        D: Deserializer<'de>,
        T: FromStr<Err = String>,
    {
        let s = String::deserialize(d)?;
        s.parse().map_err(D::Error::custom)
    }

    /// A list of values, each from its text (one value alone is a list of one, as one flag).
    pub fn de_vec<'de, D, T>(d: D) -> Result<Vec<T>, D::Error>
    where
        D: Deserializer<'de>,
        T: FromStr<Err = String>,
    {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum OneOrMany {
            One(String),
            Many(Vec<String>),
        }
        let items = match OneOrMany::deserialize(d)? {
            OneOrMany::One(s) => vec![s],
            OneOrMany::Many(v) => v,
        };
        items
            .iter()
            .map(|s| s.parse().map_err(D::Error::custom))
            .collect()
    }

    /// A number, or a string that holds one (as the command line takes it: `speed = "80"`).
    pub fn number<'de, D, T>(d: D) -> Result<T, D::Error>
    where
        D: Deserializer<'de>,
        T: FromStr + Deserialize<'de>,
    {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum NumberOrText<T> {
            Number(T),
            Text(String),
        }
        match NumberOrText::<T>::deserialize(d)? {
            NumberOrText::Number(v) => Ok(v),
            NumberOrText::Text(s) => s
                .trim()
                .parse()
                .map_err(|_| D::Error::custom(format!("`{s}` is not a number"))),
        }
    }

    /// An optional value from its text ([`de`]).
    pub fn opt_de<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
    where
        D: Deserializer<'de>,
        T: FromStr<Err = String>,
    {
        de(d).map(Some)
    }

    /// An optional value as its text ([`ser`]), or none.
    pub fn opt_ser<S, T>(v: &Option<T>, s: S) -> Result<S::Ok, S::Error>
    where
        S: Serializer,
        T: core::fmt::Display,
    {
        match v {
            Some(v) => s.serialize_some(&v.to_string()),
            None => s.serialize_none(),
        }
    }

    /// An optional [`number`].
    pub fn opt_number<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
    where
        D: Deserializer<'de>,
        T: FromStr + Deserialize<'de>,
    {
        number(d).map(Some)
    }

    /// A damper corner 0–3, as a number (or a string holding one).
    pub fn corner<'de, D: Deserializer<'de>>(d: D) -> Result<firmware::Corner, D::Error> {
        crate::spec::check::corner(number::<D, i64>(d)?).map_err(D::Error::custom)
    }

    /// A corner as its number.
    pub fn corner_ser<S: Serializer>(c: &firmware::Corner, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(c.raw())
    }

    /// A value as its text.
    pub fn ser<S, T>(v: &T, s: S) -> Result<S::Ok, S::Error>
    where
        S: Serializer,
        T: core::fmt::Display,
    {
        s.collect_str(v)
    }

    /// A list of values, each as its text.
    pub fn ser_vec<S, T>(v: &[T], s: S) -> Result<S::Ok, S::Error>
    where
        S: Serializer,
        T: core::fmt::Display,
    {
        s.collect_seq(v.iter().map(ToString::to_string))
    }
}
