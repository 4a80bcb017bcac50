//! Numbers as the verdict table shows them: each measured value rounded to the precision its
//! check needs and given its unit, read from the summary key's name (docs/contract.md §5.3:
//! `_mps`, `_w`, `_us`, …).
//!
//! The choice: a value compared with a limit is shown with one decimal more than the limit's
//! most precise number (a check `rms_piston_speed_mps <= 0.2` shows `0.14 m/s`: enough to see
//! how far inside the limit it is), and with at least two significant digits (a value far below
//! its limit does not round to `0.00`). Integers stay integers; text (a fail-safe event, `null`)
//! is shown as it is.

/// The unit of a summary key by its name's suffix (the last segment of a dotted path, or the
/// one before it for `loop_lateness_us.p99`); `None` for a count or an index.
pub fn unit_of(key: &str) -> Option<&'static str> {
    const SUFFIXES: [(&str, &str); 17] = [
        ("_mps2", "m/s²"),
        ("_mps", "m/s"),
        ("_kmh", "km/h"),
        ("_ohm", "Ω"),
        ("_pct", "%"),
        ("_us", "µs"),
        ("_ms", "ms"),
        ("_hz", "Hz"),
        ("_kw", "kW"),
        ("_w", "W"),
        ("_j", "J"),
        ("_v", "V"),
        ("_a", "A"),
        ("_n", "N"),
        ("_km", "km"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    let mut segments = key.rsplit('.');
    let last = segments.next().unwrap_or("");
    let find = |seg: &str| {
        let seg = seg.split('[').next().unwrap_or(seg);
        SUFFIXES
            .iter()
            .find(|(suffix, _)| seg.ends_with(suffix))
            .map(|(_, unit)| *unit)
    };
    find(last).or_else(|| segments.next().and_then(find))
}

/// Decimals written in a number's text (`0.25` → 2, `1e-3` → 3, `200` → 0).
fn decimals(text: &str) -> usize {
    let t = text.trim();
    let (mantissa, exp) = match t.split_once(['e', 'E']) {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (t, 0),
    };
    let frac = mantissa.split_once('.').map_or(0, |(_, f)| f.len()) as i32;
    usize::try_from(frac - exp).unwrap_or(0)
}

/// The most decimals of the numbers in a limit's text (`<= 0.2` → 1, `0.31 ± 5% (0.29..0.33)`
/// → 2; the band's computed ends do not count).
pub fn limit_decimals(limit: &str) -> usize {
    let given = limit.split('(').next().unwrap_or(limit).replace("..", " ");
    given
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E' || c == '-'))
        .filter(|w| w.parse::<f64>().is_ok())
        .map(decimals)
        .max()
        .unwrap_or(0)
}

/// `value` with `decimals` decimals, or more to show two significant digits.
fn rounded(value: f64, decimals: usize) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let significant = (1.0 - value.abs().log10().floor()).max(0.0) as usize;
    format!("{value:.*}", decimals.max(significant).min(12))
}

/// The measured value of a check on `key` against `limit`, as the table shows it.
pub fn measured(key: &str, measured: &str, limit: &str) -> String {
    let unit = unit_of(key).map_or(String::new(), |u| format!(" {u}"));
    match measured.trim().parse::<f64>() {
        Ok(v) if v.fract() == 0.0 && !measured.contains(['.', 'e', 'E']) => format!("{v}{unit}"),
        Ok(v) => format!("{}{unit}", rounded(v, limit_decimals(limit) + 1)),
        Err(_) => measured.to_string(),
    }
}

/// A limit's text with the key's unit after it (`<= 0.2` → `<= 0.2 m/s`).
pub fn limit(key: &str, limit: &str) -> String {
    match unit_of(key) {
        Some(u)
            if limit
                .trim()
                .ends_with(|c: char| c.is_ascii_digit() || c == ')') =>
        {
            format!("{limit} {u}")
        }
        _ => limit.to_string(),
    }
}

/// The key a check's text tests (`rms_piston_speed_mps <= 0.2` → `rms_piston_speed_mps`);
/// empty for the fail-safe checks, which name no summary key.
pub fn key_of(check: &str) -> &str {
    let t = check.trim();
    if t.starts_with("failsafe") {
        return "";
    }
    let end = t
        .find(|c: char| c.is_whitespace() || "<>=!".contains(c))
        .unwrap_or(t.len());
    &t[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_follow_the_contracts_suffixes() {
        for (key, unit) in [
            ("rms_piston_speed_mps", Some("m/s")),
            ("rms_weighted_body_accel_mps2", Some("m/s²")),
            ("mean_load_power_w", Some("W")),
            ("harvested_energy_j", Some("J")),
            ("loop_lateness_us.p99", Some("µs")),
            ("failsafe_events[0].latency_ms", Some("ms")),
            ("bus_load_pct", Some("%")),
            ("distance_m", Some("m")),
            ("sim_time_s", Some("s")),
            ("e2e_errors", None),
            ("frames_sent", None),
            ("rms_road_holding", None),
        ] {
            assert_eq!(unit_of(key), unit, "{key}");
        }
    }

    /// The example: 16 digits and no unit become the digits the limit needs.
    #[test]
    fn values_get_the_digits_their_limit_needs_and_a_unit() {
        for (key, value, limit, shown) in [
            (
                "rms_piston_speed_mps",
                "0.1368756372366497",
                "<= 0.2",
                "0.14 m/s",
            ),
            (
                "rms_piston_speed_mps",
                "0.1368756372366497",
                "0.135 ± 5% (0.128..0.142)",
                "0.1369 m/s",
            ),
            ("mean_load_power_w", "0.0012345", "<= 10", "0.0012 W"),
            ("e2e_errors", "0", "== 0", "0"),
            ("loop_lateness_us.p99", "153.98765", "< 500", "154.0 µs"),
            (
                "rms_road_holding",
                "0.30012",
                "0.25..0.35 (0.25..0.35)",
                "0.300",
            ),
            ("x", "null", "<= 1", "null"),
            ("", "e2e after 12 ms", "e2e <= 20 ms", "e2e after 12 ms"),
        ] {
            assert_eq!(measured(key, value, limit), shown, "{key} {value} {limit}");
        }
        assert_eq!(limit("rms_piston_speed_mps", "<= 0.2"), "<= 0.2 m/s");
        assert_eq!(limit("", "e2e <= 20 ms"), "e2e <= 20 ms");
        assert_eq!(
            key_of("rms_piston_speed_mps <= 0.2"),
            "rms_piston_speed_mps"
        );
        assert_eq!(key_of("loop_lateness_us.p99<500"), "loop_lateness_us.p99");
        assert_eq!(key_of("failsafe e2e <= 20 ms"), "");
        assert_eq!(limit_decimals("1e-3"), 3);
    }
}
