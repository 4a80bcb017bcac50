//! The bench's test rig, as `recd bench` commands it: the kinematic profiles (sine, triangle)
//! with their ramps, the quarter car of a HIL run, and the rig limits every command is checked
//! against. Below the specs and the bench, so that a [`crate::spec::BenchSpec`] holds its
//! profile as a checked [`ProfileSpec`] and the command line parses it the same way.

use models::RoadClass;

/// A rig motion profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// `z = A·sin(2πft)`.
    Sine {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
    },
    /// Triangle wave of amplitude A (constant speed 4·A·f between the turns).
    Triangle {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
    },
    /// True HIL: the host integrates the quarter car (paper Table 1) on an ISO 8608 road with
    /// the damper force measured by the rig, and commands the rig with the resulting piston
    /// displacement. The limits are checked every tick (the motion is not known in advance).
    QuarterCar {
        /// Road class.
        road: RoadClass,
        /// Vehicle speed, km/h.
        speed_kmh: f64,
    },
}

/// Rig limits (a typical small damper dyno; configurable later).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigLimits {
    /// Stroke either side, m.
    pub displacement_m: f64,
    /// Velocity, m/s.
    pub velocity_mps: f64,
    /// Acceleration, m/s².
    pub acceleration_mps2: f64,
}

impl Default for RigLimits {
    fn default() -> Self {
        Self {
            displacement_m: 0.05,
            velocity_mps: 2.5,
            acceleration_mps2: 400.0,
        }
    }
}

/// Ramp in and out, s.
pub const RAMP_S: f64 = 0.5;

impl Profile {
    /// Parses `sine:AMP_MM:FREQ_HZ`, `triangle:AMP_MM:FREQ_HZ` or `quarter-car[:CLASS[:KMH]]`
    /// and checks the kinematic profiles' peaks against the rig limits; the error says what is
    /// wrong with the text.
    pub fn parse(text: &str, limits: &RigLimits) -> Result<Self, String> {
        let parts: Vec<&str> = text.split(':').collect();
        let (kind, amp, freq) = match parts.as_slice() {
            ["quarter-car", rest @ ..] if rest.len() <= 2 => {
                let road = match rest.first() {
                    None => RoadClass::C,
                    Some(c) => RoadClass::parse(c)
                        .ok_or_else(|| format!("road class `{c}` is not A..H"))?,
                };
                let speed_kmh = match rest.get(1) {
                    None => 35.0,
                    Some(v) => v
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite() && *v > 0.0 && *v <= 250.0)
                        .ok_or_else(|| format!("speed `{v}` km/h is not in (0, 250]"))?,
                };
                return Ok(Profile::QuarterCar { road, speed_kmh });
            }
            [k, a, f] => (*k, *a, *f),
            _ => return Err(format!("`{text}`: expected sine:AMP_MM:FREQ_HZ, triangle:AMP_MM:FREQ_HZ or quarter-car[:CLASS[:KMH]]")),
        };
        let num = |s: &str, what: &str| -> Result<f64, String> {
            let v: f64 = s
                .parse()
                .map_err(|_| format!("{what} `{s}` is not a number"))?;
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(format!("{what} {v} must be positive"))
            }
        };
        let amplitude_m = num(amp, "amplitude (mm)")? * 1e-3;
        let frequency_hz = num(freq, "frequency (Hz)")?;
        let w = 2.0 * core::f64::consts::PI * frequency_hz;
        let (profile, v_peak, a_peak) = match kind {
            "sine" => (
                Profile::Sine {
                    amplitude_m,
                    frequency_hz,
                },
                amplitude_m * w,
                amplitude_m * w * w,
            ),
            "triangle" => (
                Profile::Triangle {
                    amplitude_m,
                    frequency_hz,
                },
                4.0 * amplitude_m * frequency_hz,
                0.0,
            ),
            other => return Err(format!("unknown profile `{other}`")),
        };
        // The peaks of the whole profile, checked before anything moves.
        if let Some(why) = limits.violation(amplitude_m, v_peak, a_peak) {
            return Err(format!("the profile's peak {why}"));
        }
        Ok(profile)
    }

    /// Position and velocity at `t_s` of a run of `duration_s` (ramped in and out); at rest for
    /// [`Profile::QuarterCar`], whose motion comes from the quarter car.
    pub fn motion(&self, t_s: f64, duration_s: f64) -> (f64, f64) {
        let (z, v) = match *self {
            Profile::QuarterCar { .. } => (0.0, 0.0),
            Profile::Sine {
                amplitude_m,
                frequency_hz,
            } => {
                let w = 2.0 * core::f64::consts::PI * frequency_hz;
                (
                    amplitude_m * (w * t_s).sin(),
                    amplitude_m * w * (w * t_s).cos(),
                )
            }
            Profile::Triangle {
                amplitude_m,
                frequency_hz,
            } => {
                let phase = (t_s * frequency_hz + 0.25).rem_euclid(1.0);
                let (z, dir) = if phase < 0.5 {
                    (-1.0 + 4.0 * phase, 1.0)
                } else {
                    (3.0 - 4.0 * phase, -1.0)
                };
                (amplitude_m * z, dir * 4.0 * amplitude_m * frequency_hz)
            }
        };
        // Smooth envelope e(t) (cosine ramps): z·e, and v·e + z·de/dt.
        let (e, de) = envelope(t_s, duration_s);
        (z * e, v * e + z * de)
    }
}

/// A bench's `profile` (`--profile`), as clap and a spec's text parse it: the profile, and the
/// text it was given as (the report and the log name the profile as given).
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileSpec {
    /// The motion.
    pub profile: Profile,
    text: String,
}

impl core::str::FromStr for ProfileSpec {
    type Err = String;

    /// [`Profile::parse`] against the default [`RigLimits`].
    fn from_str(text: &str) -> Result<Self, String> {
        Profile::parse(text, &RigLimits::default()).map(|profile| Self {
            profile,
            text: text.to_string(),
        })
    }
}

impl core::fmt::Display for ProfileSpec {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.text)
    }
}

impl RigLimits {
    /// The first limit a commanded motion breaks, if any (`accel` from the last two commands).
    pub fn violation(&self, z_m: f64, v_mps: f64, accel_mps2: f64) -> Option<String> {
        if !(z_m.is_finite() && v_mps.is_finite() && accel_mps2.is_finite()) {
            return Some("non-finite command".into());
        }
        if z_m.abs() > self.displacement_m {
            return Some(format!(
                "displacement {:.1} mm beyond the rig stroke ±{:.0} mm",
                z_m * 1e3,
                self.displacement_m * 1e3
            ));
        }
        if v_mps.abs() > self.velocity_mps {
            return Some(format!(
                "velocity {v_mps:.2} m/s beyond the rig limit {} m/s",
                self.velocity_mps
            ));
        }
        if accel_mps2.abs() > self.acceleration_mps2 {
            return Some(format!(
                "acceleration {accel_mps2:.0} m/s² beyond the rig limit {} m/s²",
                self.acceleration_mps2
            ));
        }
        None
    }
}

fn envelope(t: f64, d: f64) -> (f64, f64) {
    let r = RAMP_S.min(d / 2.0);
    let pi = core::f64::consts::PI;
    if t <= 0.0 || t >= d {
        (0.0, 0.0)
    } else if t < r {
        (
            0.5 - 0.5 * (pi * t / r).cos(),
            0.5 * pi / r * (pi * t / r).sin(),
        )
    } else if t > d - r {
        let u = d - t;
        (
            0.5 - 0.5 * (pi * u / r).cos(),
            -0.5 * pi / r * (pi * u / r).sin(),
        )
    } else {
        (1.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_parse_check_limits_and_ramp() {
        let l = RigLimits::default();
        let p = Profile::parse("sine:4.5:15", &l).expect("paper's thermal test");
        // Between the ramps the motion is the sine; rms of v over whole periods is Aω/√2.
        let w = 2.0 * core::f64::consts::PI * 15.0;
        let (z, v) = p.motion(1.0 + 0.25 / 15.0, 3.0);
        assert!((z - 0.0045).abs() < 1e-9 && v.abs() < 1e-9);
        let n = 15_000;
        let rms = ((0..n)
            .map(|i| p.motion(1.0 + i as f64 * 1e-4 / 1.5, 3.0).1.powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        assert!(
            (rms / (0.0045 * w / 2f64.sqrt()) - 1.0).abs() < 0.01,
            "{rms}"
        );
        // Ramps: at rest at both ends.
        assert_eq!(p.motion(0.0, 3.0), (0.0, 0.0));
        assert_eq!(p.motion(3.0, 3.0), (0.0, 0.0));
        assert!(p.motion(0.1, 3.0).0.abs() < 0.0045 * 0.5);
        let t = Profile::parse("triangle:10:2", &l).expect("triangle");
        assert!((t.motion(1.0 + 0.1 / 2.0, 3.0).1.abs() - 0.08).abs() < 1e-9);
        for bad in [
            "sine:60:1",
            "sine:20:30",
            "sine:4.5:60",
            "square:1:1",
            "sine:x:1",
            "sine:-1:2",
            "quarter-car:X",
            "quarter-car:C:0",
            "quarter-car:C:fast",
            "quarter-car:C:35:1",
        ] {
            assert!(Profile::parse(bad, &l).is_err(), "{bad}");
        }
        assert_eq!(
            Profile::parse("quarter-car", &l).expect("defaults"),
            Profile::QuarterCar {
                road: RoadClass::C,
                speed_kmh: 35.0
            }
        );
        assert_eq!(
            Profile::parse("quarter-car:B:100", &l).expect("given"),
            Profile::QuarterCar {
                road: RoadClass::B,
                speed_kmh: 100.0
            }
        );
    }

    /// Each rig limit is enforced on its own, at its value.
    #[test]
    fn rig_limits_name_the_limit_broken() {
        let l = RigLimits::default();
        assert_eq!(l.violation(0.049, 2.4, 399.0), None);
        assert!(l
            .violation(0.051, 0.0, 0.0)
            .expect("stroke")
            .contains("stroke"));
        assert!(l
            .violation(0.0, -2.6, 0.0)
            .expect("velocity")
            .contains("velocity"));
        assert!(l
            .violation(0.0, 0.0, 401.0)
            .expect("accel")
            .contains("acceleration"));
        assert!(l.violation(f64::NAN, 0.0, 0.0).is_some());
    }
}
