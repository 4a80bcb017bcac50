//! [`ReplaySpec`]: a replay of a run log (`recd replay`), and [`ReplayPlan`], the spec checked
//! and resolved (a parameter file loaded, the re-run chosen) into everything the replay needs
//! before it opens the log.
//!
//! ```
//! use recd_engine::runs::{replay, sim};
//! use recd_engine::spec::{ReplaySpec, SimSpec};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let log = dir.path().join("run.mcap");
//! // A short logged run (`recd sim --duration 0.2 --log run.mcap`)…
//! let run = SimSpec {
//!     duration: Some(0.2),
//!     log: Some(log.clone()),
//!     ..SimSpec::default()
//! };
//! sim::run(run.plan().unwrap(), &Default::default()).unwrap();
//! // …replayed with the firmware re-run on it (`recd replay run.mcap --verify`).
//! let spec = ReplaySpec {
//!     log,
//!     verify: true,
//!     ..ReplaySpec::default()
//! };
//! let report = replay::run(&spec.plan().unwrap(), &Default::default()).unwrap();
//! assert!(report.verified && report.ticks >= 200);
//! assert!(report.frames_compared > 0);
//! assert_eq!(report.mismatches, 0);
//! ```

use super::{check, text, SpecError};
use crate::closed_loop::LOCKSTEP_COMMAND_WAIT_MS;
use crate::error::HostError;
use crate::params::RunParams;
use firmware::Corner;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;

/// A `recd replay` run: the options of the command line, each under its flag's name (kebab-case
/// in a file), with the command line's defaults ([`ReplaySpec::default`]).
///
/// `log` is the log to read (the command line's positional `LOG`); the re-run's own log, the
/// flag `--log`, is `out-log`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct ReplaySpec {
    /// The log: an MCAP file from `--log` (complete or cut short) or a `candump -l` file
    /// (required: [`ReplaySpec::check`] refuses an empty path).
    pub log: PathBuf,
    /// Re-run the firmware core on the logged inbound frames with the logged clock and compare
    /// its outbound frames bit for bit with the log.
    pub verify: bool,
    /// Firmware parameters for the re-run (default: those the log carries, else the defaults).
    pub params: Option<PathBuf>,
    /// Play the logged inbound frames onto this CAN interface (to a `recd firmware` there) and
    /// compare what comes back (not with `m4`).
    pub bus: Option<String>,
    /// Re-run on the firmware's Cortex-M4F build in qemu: its `replay` ELF (implies `verify`;
    /// not with `bus`).
    pub m4: Option<PathBuf>,
    /// With `bus`: play at the log's original timing instead of lockstep (without `bus` it
    /// changes nothing, as on the command line).
    pub realtime: bool,
    /// With `bus`, lockstep: the wait for a tick's frames, ms (positive).
    #[serde(deserialize_with = "text::number")]
    pub wait_ms: f64,
    /// Corner of the log (default: a candump log's LOAD_COMMAND identifiers, an MCAP log's
    /// `/run/params`, else 0).
    #[serde(deserialize_with = "opt_corner_de", serialize_with = "opt_corner_ser")]
    pub corner: Option<Corner>,
    /// The re-run's own MCAP log (the flag `--log`): frames in and out, parameters, report. It
    /// may not be the log being replayed.
    pub out_log: Option<PathBuf>,
    /// Mismatches kept in the report.
    #[serde(deserialize_with = "text::number")]
    pub show: usize,
    /// With `bus`: serve the re-run live over the Foxglove WebSocket protocol on this address
    /// ([`crate::live`]).
    pub live: Option<std::net::SocketAddr>,
}

impl Default for ReplaySpec {
    /// The command line's defaults: no log named, the log read and reported but nothing re-run,
    /// a lockstep wait of [`LOCKSTEP_COMMAND_WAIT_MS`], 10 mismatches shown.
    fn default() -> Self {
        Self {
            log: PathBuf::new(),
            verify: false,
            params: None,
            bus: None,
            m4: None,
            realtime: false,
            wait_ms: LOCKSTEP_COMMAND_WAIT_MS,
            corner: None,
            out_log: None,
            show: 10,
            live: None,
        }
    }
}

fn opt_corner_de<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Corner>, D::Error> {
    text::corner(d).map(Some)
}

fn opt_corner_ser<S: serde::Serializer>(c: &Option<Corner>, s: S) -> Result<S::Ok, S::Error> {
    match c {
        Some(c) => s.serialize_some(&c.raw()),
        None => s.serialize_none(),
    }
}

/// A [`ReplaySpec`] checked and resolved: what to read, what to re-run and compare it with, and
/// where to log. Nothing reads the spec after it.
#[derive(Debug, Clone)]
pub struct ReplayPlan {
    /// The log to read.
    pub log: PathBuf,
    /// What the log's outbound frames are compared with; `None`: the log is only read and
    /// reported.
    pub rerun: Option<Rerun>,
    /// The re-run's firmware configuration, where the spec names a file (`params`); else the
    /// log's own `/run/params`, else the defaults (read with the log).
    pub params: Option<ParamsFile>,
    /// The log's corner, where the spec gives one; else the log's own.
    pub corner: Option<Corner>,
    /// Mismatches kept in the report.
    pub show: usize,
    /// The re-run's own MCAP log.
    pub out_log: Option<PathBuf>,
    /// The live server's address (with a bus only).
    pub live: Option<std::net::SocketAddr>,
}

impl ReplayPlan {
    /// The CAN interface the log is played onto (`bus`), if it is.
    pub fn bus(&self) -> Option<&str> {
        match &self.rerun {
            Some(Rerun::Bus { iface, .. }) => Some(iface),
            _ => None,
        }
    }
}

/// What runs on the logged inbound frames, to compare what it sends with the log.
#[derive(Debug, Clone, PartialEq)]
pub enum Rerun {
    /// `verify`: the firmware core in this process, on the logged clock.
    InProcess,
    /// `m4`: the Cortex-M4F build of the firmware in qemu, this `replay` ELF.
    M4 {
        /// The ELF.
        elf: PathBuf,
    },
    /// `bus`: a `recd firmware` on this CAN interface.
    Bus {
        /// The interface.
        iface: String,
        /// How the frames are played.
        pacing: BusPacing,
    },
}

/// How `bus` plays the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BusPacing {
    /// The replay is the firmware's host: each tick's frames, then SIM_CLOCK, then this wait at
    /// most for the tick's replies.
    Lockstep {
        /// The wait for a tick's frames.
        wait: Duration,
    },
    /// `realtime`: the log's original timing on the wall clock.
    Realtime,
}

/// `params`: a parameter file, loaded when the spec was planned.
#[derive(Debug, Clone)]
pub struct ParamsFile {
    /// The file (the report's `params_source`).
    pub path: PathBuf,
    /// Its parameters.
    pub params: RunParams,
}

impl ReplaySpec {
    /// Checks each value the command line's parsers check and the conflicts it refuses (a
    /// program or a file can set any).
    pub fn check(&self) -> Result<(), SpecError> {
        if self.log.as_os_str().is_empty() {
            return Err(SpecError::new("log", "no log named: the log to replay"));
        }
        check::positive(self.wait_ms).map_err(|why| SpecError::new("wait-ms", why))?;
        if self.m4.is_some() && self.bus.is_some() {
            return Err(SpecError::new(
                "m4",
                "the Cortex-M4 build in qemu and a firmware on a bus (`bus`) exclude each other",
            ));
        }
        if self.live.is_some() && self.bus.is_none() {
            return Err(SpecError::new(
                "live",
                "the live view serves a replay played onto a bus (`bus`)",
            ));
        }
        Ok(())
    }

    /// Checks the spec and resolves it: the parameter file is read, and the re-run's log is
    /// refused where it is the log being replayed (by any path or link: it would truncate it).
    pub fn plan(&self) -> Result<ReplayPlan, HostError> {
        self.check()?;
        self.refuse_to_overwrite()?;
        let params = match &self.params {
            Some(path) => Some(ParamsFile {
                path: path.clone(),
                params: RunParams::load(Some(path))?,
            }),
            None => None,
        };
        let rerun = match (&self.bus, &self.m4) {
            (Some(iface), _) => Some(Rerun::Bus {
                iface: iface.clone(),
                pacing: if self.realtime {
                    BusPacing::Realtime
                } else {
                    BusPacing::Lockstep {
                        wait: check::ms(self.wait_ms),
                    }
                },
            }),
            (None, Some(elf)) => Some(Rerun::M4 { elf: elf.clone() }),
            (None, None) => self.verify.then_some(Rerun::InProcess),
        };
        Ok(ReplayPlan {
            log: self.log.clone(),
            rerun,
            params,
            corner: self.corner,
            show: self.show,
            out_log: self.out_log.clone(),
            live: self.live,
        })
    }

    /// `out-log` naming the log being replayed, by any path (`./x.mcap`, a symbolic or hard
    /// link): refused before anything is opened for writing.
    fn refuse_to_overwrite(&self) -> Result<(), SpecError> {
        use std::os::unix::fs::MetadataExt;
        let Some(out) = &self.out_log else {
            return Ok(());
        };
        // An `out-log` that does not exist yet is not the input, which does.
        let (Ok(input), Ok(output)) = (std::fs::metadata(&self.log), std::fs::metadata(out)) else {
            return Ok(());
        };
        if (input.dev(), input.ino()) == (output.dev(), output.ino()) {
            return Err(SpecError::new(
                "out-log",
                format!(
                    "{} is the log being replayed ({}): the re-run's log would overwrite it",
                    out.display(),
                    self.log.display()
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file names the options as the flags (the re-run's log as `out-log`), and a name that
    /// is not one is refused by name.
    #[test]
    fn a_table_deserializes_under_the_flag_names_and_refuses_others() {
        let spec: ReplaySpec = toml::from_str(
            "log = \"run.mcap\"\nverify = true\nwait-ms = \"2.5\"\ncorner = 3\n\
             out-log = \"rerun.mcap\"\nshow = 4\nbus = \"vcan0\"\nrealtime = true",
        )
        .expect("a spec");
        assert_eq!(spec.log, PathBuf::from("run.mcap"));
        assert!(spec.verify && spec.realtime);
        assert_eq!(spec.wait_ms, 2.5);
        assert_eq!(spec.corner.map(Corner::raw), Some(3));
        assert_eq!(spec.out_log, Some(PathBuf::from("rerun.mcap")));
        assert_eq!((spec.show, spec.bus.as_deref()), (4, Some("vcan0")));
        assert_eq!(
            (spec.params, spec.m4),
            (None, None),
            "unset fields keep the command line's defaults"
        );
        for (text, names) in [
            ("verfy = true", "verfy"),
            ("wait_ms = 5", "wait_ms"),
            ("out_log = \"x.mcap\"", "out_log"),
            ("json = true", "json"),
            ("corner = 4", "corner 0–3"),
            ("show = -1", "show"),
        ] {
            let e = toml::from_str::<ReplaySpec>(text)
                .expect_err(text)
                .to_string();
            assert!(e.contains(names), "{text}: {e}");
        }
    }

    /// Values the command line's parsers would refuse, and the conflict it refuses, are refused
    /// by the spec's check, naming the field.
    #[test]
    fn out_of_range_values_and_conflicts_name_their_field() {
        let named = ReplaySpec {
            log: "run.mcap".into(),
            ..ReplaySpec::default()
        };
        assert_eq!(named.check(), Ok(()));
        for (spec, field) in [
            (ReplaySpec::default(), "log"),
            (
                ReplaySpec {
                    wait_ms: 0.0,
                    ..named.clone()
                },
                "wait-ms",
            ),
            (
                ReplaySpec {
                    wait_ms: f64::INFINITY,
                    ..named.clone()
                },
                "wait-ms",
            ),
            (
                ReplaySpec {
                    m4: Some("replay.elf".into()),
                    bus: Some("vcan0".into()),
                    ..named.clone()
                },
                "m4",
            ),
        ] {
            assert_eq!(spec.check().expect_err(field).field, field);
            match spec.plan() {
                Err(HostError::Spec(e)) => assert_eq!(e.field, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    /// The re-run's log may not be the log being replayed, under any name: refused when
    /// planned, naming `out-log`, with the file left as it was.
    #[test]
    fn the_re_run_log_may_not_be_the_input() {
        let dir = tempfile::tempdir().expect("dir");
        let input = dir.path().join("run.mcap");
        std::fs::write(&input, b"a log").expect("write");
        let link = dir.path().join("link.mcap");
        std::os::unix::fs::symlink(&input, &link).expect("link");
        for out in [input.clone(), link, dir.path().join(".").join("run.mcap")] {
            let spec = ReplaySpec {
                log: input.clone(),
                out_log: Some(out.clone()),
                ..ReplaySpec::default()
            };
            match spec.plan() {
                Err(HostError::Spec(e)) => {
                    assert_eq!(e.field, "out-log");
                    assert!(e.why.contains("is the log being replayed"), "{}", e.why);
                }
                other => panic!("{}: {other:?}", out.display()),
            }
        }
        assert_eq!(std::fs::read(&input).expect("read"), b"a log");
        let elsewhere = ReplaySpec {
            log: input,
            out_log: Some(dir.path().join("rerun.mcap")),
            ..ReplaySpec::default()
        };
        assert!(elsewhere.plan().is_ok());
    }

    /// The plan holds the re-run the spec asks for: `bus` before `m4` before `verify`, the
    /// lockstep wait in ms, nothing re-run without any of them.
    #[test]
    fn the_plan_chooses_the_re_run() {
        let named = ReplaySpec {
            log: "run.mcap".into(),
            ..ReplaySpec::default()
        };
        let rerun = |spec: ReplaySpec| spec.plan().expect("plan").rerun;
        assert_eq!(rerun(named.clone()), None);
        assert_eq!(
            rerun(ReplaySpec {
                verify: true,
                ..named.clone()
            }),
            Some(Rerun::InProcess)
        );
        assert_eq!(
            rerun(ReplaySpec {
                m4: Some("replay.elf".into()),
                ..named.clone()
            }),
            Some(Rerun::M4 {
                elf: "replay.elf".into()
            })
        );
        let bus = ReplaySpec {
            verify: true,
            bus: Some("vcan3".into()),
            wait_ms: 2.5,
            ..named
        };
        assert_eq!(
            rerun(bus.clone()),
            Some(Rerun::Bus {
                iface: "vcan3".into(),
                pacing: BusPacing::Lockstep {
                    wait: Duration::from_micros(2500)
                }
            })
        );
        assert_eq!(
            rerun(ReplaySpec {
                realtime: true,
                ..bus
            }),
            Some(Rerun::Bus {
                iface: "vcan3".into(),
                pacing: BusPacing::Realtime
            })
        );
    }

    /// A spec written out reads back as itself.
    #[test]
    fn a_spec_round_trips_through_toml() {
        let spec = ReplaySpec {
            log: "run.mcap".into(),
            verify: true,
            params: Some("limits.toml".into()),
            bus: Some("vcan1".into()),
            realtime: true,
            wait_ms: 7.25,
            corner: Corner::new(2),
            out_log: Some("rerun.mcap".into()),
            show: 3,
            ..ReplaySpec::default()
        };
        for spec in [
            spec.clone(),
            ReplaySpec {
                m4: Some("replay.elf".into()),
                bus: None,
                corner: None,
                ..spec
            },
        ] {
            let text = toml::to_string(&spec).expect("toml");
            assert_eq!(
                toml::from_str::<ReplaySpec>(&text).expect("back"),
                spec,
                "{text}"
            );
        }
    }
}
