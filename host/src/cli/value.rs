//! clap value parsers for the checks that `FromStr` of a plain number does not make: each says
//! why a value is refused, and clap's message names the option (exit 2).

use recd_engine::spec::check;

/// A damper corner 0–3.
pub fn corner(text: &str) -> Result<firmware::Corner, String> {
    let n: i64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a corner 0–3"))?;
    check::corner(n)
}

/// `internal` or `external`.
pub fn firmware_side(text: &str) -> Result<recd_engine::spec::sim::FirmwareSide, String> {
    text.parse()
}

/// A finite number.
fn number(text: &str) -> Result<f64, String> {
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("`{text}` is not a finite number"))
}

/// A finite positive number (a timeout, a wait, a frequency).
pub fn positive(text: &str) -> Result<f64, String> {
    check::positive(number(text)?)
}

/// An ISO 8608 road class A..H.
pub fn road(text: &str) -> Result<models::RoadClass, String> {
    models::RoadClass::parse(text).ok_or_else(|| format!("`{text}` is not an ISO 8608 class A..H"))
}

/// A vehicle speed of 0–300 km/h.
pub fn speed_kmh(text: &str) -> Result<f64, String> {
    check::speed_kmh(number(text)?)
}

/// A simulated duration: positive, at most 1e7 s.
pub fn duration_s(text: &str) -> Result<f64, String> {
    check::duration_s(number(text)?)
}

/// A duration given in ms (already checked by one of the parsers above).
pub fn ms(ms: f64) -> std::time::Duration {
    check::ms(ms)
}

/// An FMI major version, 2 or 3.
pub fn fmi_version(text: &str) -> Result<recd_fmu::description::FmiVersion, String> {
    text.parse::<u8>()
        .ok()
        .and_then(recd_fmu::description::FmiVersion::new)
        .ok_or_else(|| format!("`{text}` is not an FMI version this FMU is built for (2 or 3)"))
}

/// A wait of 0–100 ms.
pub fn wait_0_100_ms(text: &str) -> Result<f64, String> {
    check::wait_0_100_ms(number(text)?)
}
