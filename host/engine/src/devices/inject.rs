//! `--inject FAULT@SECONDS` (docs/contract.md §5.1).

use crate::error::HostError;

/// The injectable faults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// The firmware stops running (sends nothing).
    FirmwareSilent,
    /// The stage stops sending PHASE_VOLTAGE / PHASE_CURRENT.
    SensorSilent,
    /// The host stops sending HOST_CONTROL.
    HostSilent,
    /// Sensor frames with a wrong CRC.
    Crc,
    /// Sensor frames with a repeated alive counter.
    Counter,
    /// A phase voltage reading above the overvoltage limit.
    Overvoltage,
    /// A coil temperature reading above the limit.
    Overtemp,
    /// ADC saturation flags set.
    Saturated,
    /// The firmware's CAN controller reports bus-off.
    BusOff,
}

impl FaultKind {
    /// All kinds, with their command-line names.
    pub const ALL: [(FaultKind, &'static str); 9] = [
        (FaultKind::FirmwareSilent, "firmware-silent"),
        (FaultKind::SensorSilent, "sensor-silent"),
        (FaultKind::HostSilent, "host-silent"),
        (FaultKind::Crc, "crc"),
        (FaultKind::Counter, "counter"),
        (FaultKind::Overvoltage, "overvoltage"),
        (FaultKind::Overtemp, "overtemp"),
        (FaultKind::Saturated, "saturated"),
        (FaultKind::BusOff, "bus-off"),
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(k, _)| *k == self)
            .map_or("unknown", |(_, n)| n)
    }
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// What.
    pub kind: FaultKind,
    /// Onset, s of simulated time.
    pub at_s: f64,
}

impl core::str::FromStr for Injection {
    type Err = String;

    /// Parses `FAULT@SECONDS` (what clap calls for `--inject`); the error says what is wrong.
    fn from_str(text: &str) -> Result<Self, String> {
        let (name, at) = text
            .split_once('@')
            .ok_or_else(|| format!("`{text}`: expected FAULT@SECONDS, e.g. crc@10"))?;
        let kind = FaultKind::ALL
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(k, _)| *k)
            .ok_or_else(|| {
                let names: Vec<&str> = FaultKind::ALL.iter().map(|(_, n)| *n).collect();
                format!("unknown fault `{name}` (one of: {})", names.join(", "))
            })?;
        let at_s: f64 = at
            .parse()
            .map_err(|_| format!("`{at}` in `{text}` is not a number of seconds"))?;
        if !(at_s.is_finite() && at_s >= 0.0) {
            return Err(format!("onset {at_s} s must be ≥ 0"));
        }
        Ok(Self { kind, at_s })
    }
}

impl core::fmt::Display for Injection {
    /// `FAULT@SECONDS`, as on the command line.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}@{}", self.kind.name(), self.at_s)
    }
}

impl Injection {
    /// Parses `FAULT@SECONDS` (the error names `--inject`).
    pub fn parse(text: &str) -> Result<Self, HostError> {
        text.parse().map_err(|why| HostError::BadValue {
            option: "--inject",
            why,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_kind_and_rejects_garbage() {
        for (kind, name) in FaultKind::ALL {
            let i = Injection::parse(&format!("{name}@2.5")).expect("valid");
            assert_eq!((i.kind, i.at_s), (kind, 2.5));
        }
        for bad in ["crc", "crc@", "crc@-1", "melt@3", "crc@x", "crc@inf"] {
            assert!(Injection::parse(bad).is_err(), "{bad}");
        }
        // Written back as given.
        for text in ["crc@10", "sensor-silent@2.5", "bus-off@0"] {
            assert_eq!(Injection::parse(text).expect("valid").to_string(), text);
        }
    }
}
