//! Drive cycles: the NEDC (UN ECE R83/R101), the WLTC classes 1, 2, 3a and 3b (UN GTR No. 15,
//! the tables of `models/data/wltc-class*.csv`, from the `wltp` package), the EPA's UDDS,
//! FTP-75 and HWFET (40 CFR 86 and 600, `models/data/epa-*.csv`, from the `fastsim` package),
//! and user speed traces from CSV.
//!
//! A cycle is a piecewise-linear speed trace `v(t)` with an optional road class per segment.
//! Lookup is by a forward cursor, so the 1 kHz path is O(1) and allocation-free.

use crate::road::RoadClass;
use thiserror::Error;

/// One breakpoint of a speed trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CyclePoint {
    /// Time from the start of the cycle, s.
    pub time_s: f64,
    /// Vehicle speed, km/h.
    pub speed_kmh: f64,
    /// Road class from this point on (None: the run's class).
    pub road_class: Option<RoadClass>,
}

/// A speed trace.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveCycle {
    name: String,
    points: Vec<CyclePoint>,
}

/// Why a drive-cycle CSV was rejected. Rows are 1-based line numbers of the file.
#[derive(Debug, Error, PartialEq)]
pub enum CycleError {
    /// No header line.
    #[error("drive cycle is empty: expected a header `time_s,speed_kmh[,road_class]`")]
    Empty,
    /// A required column is absent from the header.
    #[error("drive cycle header (line {line}) has no `{column}` column")]
    MissingColumn {
        /// Header line.
        line: usize,
        /// Missing column name.
        column: &'static str,
    },
    /// A cell is not a number.
    #[error("line {line}, column `{column}`: `{text}` is not a number")]
    NotANumber {
        /// Line.
        line: usize,
        /// Column.
        column: &'static str,
        /// The cell.
        text: String,
    },
    /// A row has fewer cells than the header requires.
    #[error("line {line}: expected {expected} cells, found {found}")]
    ShortRow {
        /// Line.
        line: usize,
        /// Cells needed.
        expected: usize,
        /// Cells found.
        found: usize,
    },
    /// A road class cell is not A..H.
    #[error("line {line}, column `road_class`: `{text}` is not an ISO 8608 class A..H")]
    BadRoadClass {
        /// Line.
        line: usize,
        /// The cell.
        text: String,
    },
    /// Time does not increase.
    #[error(
        "line {line}, column `time_s`: time {time_s} s does not increase (previous {previous_s} s)"
    )]
    NonMonotonicTime {
        /// Line.
        line: usize,
        /// Time on this line.
        time_s: f64,
        /// Time on the previous row.
        previous_s: f64,
    },
    /// A negative, infinite or NaN speed.
    #[error("line {line}, column `speed_kmh`: speed {speed_kmh} km/h must be finite and ≥ 0")]
    BadSpeed {
        /// Line.
        line: usize,
        /// The value.
        speed_kmh: f64,
    },
    /// A negative or non-finite time.
    #[error("line {line}, column `time_s`: time {time_s} s must be finite and ≥ 0")]
    BadTime {
        /// Line.
        line: usize,
        /// The value.
        time_s: f64,
    },
    /// Fewer than two rows.
    #[error("drive cycle needs at least two rows, found {found}")]
    TooShort {
        /// Rows found.
        found: usize,
    },
    /// A breakpoint handed to [`DriveCycle::from_points`] is not one.
    #[error("breakpoint {index}: {time_s} s, {speed_kmh} km/h (times must increase, speeds be finite and ≥ 0)")]
    BadPoint {
        /// 0-based index.
        index: usize,
        /// Its time.
        time_s: f64,
        /// Its speed.
        speed_kmh: f64,
    },
}

const ECE15: [(f64, f64); 26] = [
    (0.0, 0.0),
    (11.0, 0.0),
    (15.0, 15.0),
    (23.0, 15.0),
    (25.0, 10.0),
    (28.0, 0.0),
    (49.0, 0.0),
    (54.0, 15.0),
    (56.0, 15.0),
    (61.0, 32.0),
    (85.0, 32.0),
    (93.0, 10.0),
    (96.0, 0.0),
    (117.0, 0.0),
    (122.0, 15.0),
    (124.0, 15.0),
    (133.0, 35.0),
    (135.0, 35.0),
    (143.0, 50.0),
    (155.0, 50.0),
    (163.0, 35.0),
    (176.0, 35.0),
    (178.0, 35.0),
    (185.0, 10.0),
    (188.0, 0.0),
    (195.0, 0.0),
];

const EUDC: [(f64, f64); 22] = [
    (0.0, 0.0),
    (20.0, 0.0),
    (25.0, 15.0),
    (27.0, 15.0),
    (36.0, 35.0),
    (38.0, 35.0),
    (46.0, 50.0),
    (48.0, 50.0),
    (61.0, 70.0),
    (111.0, 70.0),
    (119.0, 50.0),
    (188.0, 50.0),
    (201.0, 70.0),
    (251.0, 70.0),
    (286.0, 100.0),
    (316.0, 100.0),
    (336.0, 120.0),
    (346.0, 120.0),
    (362.0, 80.0),
    (370.0, 50.0),
    (380.0, 0.0),
    (400.0, 0.0),
];

/// The WLTC tables (1 Hz), by name.
const WLTC: [(&str, &str); 4] = [
    ("wltc3b", include_str!("../data/wltc-class3b.csv")),
    ("wltc3a", include_str!("../data/wltc-class3a.csv")),
    ("wltc2", include_str!("../data/wltc-class2.csv")),
    ("wltc1", include_str!("../data/wltc-class1.csv")),
];

/// The EPA tables (1 Hz), by name.
const EPA: [(&str, &str); 2] = [
    ("udds", include_str!("../data/epa-udds.csv")),
    ("hwfet", include_str!("../data/epa-hwfet.csv")),
];

/// FTP-75's soak between the cold-start UDDS and the hot start, s (40 CFR 86.137: 10 min,
/// engine off: the car stands).
pub const FTP75_SOAK_S: f64 = 600.0;
/// FTP-75's hot-start phase: the UDDS's first 505 s (its first "bag").
pub const FTP75_HOT_START_S: f64 = 505.0;

/// The names [`DriveCycle::built_in`] knows.
pub const BUILT_IN: [&str; 9] = [
    "nedc", "wltc", "wltc3b", "wltc3a", "wltc2", "wltc1", "udds", "ftp75", "hwfet",
];

/// Whether `name` is a built-in cycle rather than a file (case-insensitive).
pub fn is_built_in(name: &str) -> bool {
    BUILT_IN.iter().any(|b| b.eq_ignore_ascii_case(name))
}

impl DriveCycle {
    /// The New European Driving Cycle: 4 × ECE-15 (195 s each) + EUDC (400 s) = 1180 s
    /// (docs/contract.md §2.7).
    pub fn nedc() -> Self {
        let mut points = Vec::with_capacity(4 * ECE15.len() + EUDC.len());
        let mut push = |offset: f64, table: &[(f64, f64)]| {
            for &(t, v) in table {
                let time_s = offset + t;
                // Segments join at equal times (195 s end = next start): keep one point.
                if points
                    .last()
                    .is_some_and(|p: &CyclePoint| p.time_s == time_s)
                {
                    continue;
                }
                points.push(CyclePoint {
                    time_s,
                    speed_kmh: v,
                    road_class: None,
                });
            }
        };
        for k in 0..4 {
            push(195.0 * f64::from(k), &ECE15);
        }
        push(780.0, &EUDC);
        Self {
            name: "nedc".to_string(),
            points,
        }
    }

    /// A built-in cycle by name (case-insensitive): `nedc`; `wltc` (class 3b, the cycle of
    /// cars with more than 34 W/kg and a top speed of 120 km/h or more: most cars), `wltc3b`,
    /// `wltc3a`, `wltc2`, `wltc1`; `udds`, `ftp75` (the UDDS cold start, the 600 s soak
    /// standing, the UDDS's first 505 s hot: 2474 s), `hwfet`.
    pub fn built_in(name: &str) -> Option<Self> {
        let lower = name.to_ascii_lowercase();
        if lower == "nedc" {
            return Some(Self::nedc());
        }
        if lower == "ftp75" {
            return Some(Self::ftp75());
        }
        let (canonical, table) = WLTC
            .iter()
            .chain(&EPA)
            .find(|(n, _)| *n == lower || (lower == "wltc" && *n == "wltc3b"))?;
        // The shipped tables are part of the build and checked by the tests below.
        let mut c = Self::from_csv(canonical, table).ok()?;
        c.name = (*canonical).to_string();
        Some(c)
    }

    /// FTP-75 (40 CFR 86.130): the UDDS from a cold start (1369 s), a soak of
    /// [`FTP75_SOAK_S`] standing, and the UDDS's first [`FTP75_HOT_START_S`] again.
    fn ftp75() -> Self {
        let (_, table) = EPA[0];
        // The shipped table is part of the build and checked by the tests below.
        let udds = Self::from_csv("udds", table)
            .map(|c| c.points)
            .unwrap_or_default();
        let cold_end = udds.last().map_or(0.0, |p| p.time_s);
        let mut points = udds.clone();
        let hot_start = cold_end + FTP75_SOAK_S;
        points.extend(
            udds.iter()
                .filter(|p| p.time_s <= FTP75_HOT_START_S)
                .map(|p| CyclePoint {
                    time_s: hot_start + p.time_s,
                    ..*p
                }),
        );
        Self {
            name: "ftp75".to_string(),
            points,
        }
    }

    /// Parses a `time_s, speed_kmh[, road_class]` CSV (header required, `#` comments and blank
    /// lines allowed, columns in any order). A cycle that does not start at t = 0 is shifted to
    /// start there.
    pub fn from_csv(name: &str, text: &str) -> Result<Self, CycleError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (header_line, header) = lines.next().ok_or(CycleError::Empty)?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let find = |column: &'static str| {
            names
                .iter()
                .position(|n| n.eq_ignore_ascii_case(column))
                .ok_or(CycleError::MissingColumn {
                    line: header_line,
                    column,
                })
        };
        let time_col = find("time_s")?;
        let speed_col = find("speed_kmh")?;
        let class_col = find("road_class").ok();
        let needed = 1 + time_col.max(speed_col).max(class_col.unwrap_or(0));
        let mut points: Vec<CyclePoint> = Vec::new();
        for (line, row) in lines {
            let cells: Vec<&str> = row.split(',').map(str::trim).collect();
            if cells.len() < needed {
                return Err(CycleError::ShortRow {
                    line,
                    expected: needed,
                    found: cells.len(),
                });
            }
            let number = |col: usize, column: &'static str| {
                cells[col]
                    .parse::<f64>()
                    .map_err(|_| CycleError::NotANumber {
                        line,
                        column,
                        text: cells[col].to_string(),
                    })
            };
            let time_s = number(time_col, "time_s")?;
            let speed_kmh = number(speed_col, "speed_kmh")?;
            if !time_s.is_finite() || time_s < 0.0 {
                return Err(CycleError::BadTime { line, time_s });
            }
            if !speed_kmh.is_finite() || speed_kmh < 0.0 {
                return Err(CycleError::BadSpeed { line, speed_kmh });
            }
            if let Some(prev) = points.last() {
                if time_s <= prev.time_s {
                    return Err(CycleError::NonMonotonicTime {
                        line,
                        time_s,
                        previous_s: prev.time_s,
                    });
                }
            }
            let road_class = match class_col {
                Some(col) if !cells[col].is_empty() => Some(
                    RoadClass::parse(cells[col]).ok_or_else(|| CycleError::BadRoadClass {
                        line,
                        text: cells[col].to_string(),
                    })?,
                ),
                _ => None,
            };
            points.push(CyclePoint {
                time_s,
                speed_kmh,
                road_class,
            });
        }
        if points.len() < 2 {
            return Err(CycleError::TooShort {
                found: points.len(),
            });
        }
        let t0 = points[0].time_s;
        for p in &mut points {
            p.time_s -= t0;
        }
        Ok(Self {
            name: name.to_string(),
            points,
        })
    }

    /// A cycle from breakpoints made elsewhere (a vehicle log's speed signal): at least two,
    /// times finite and increasing, speeds finite and ≥ 0; shifted to start at t = 0.
    pub fn from_points(name: &str, mut points: Vec<CyclePoint>) -> Result<Self, CycleError> {
        if points.len() < 2 {
            return Err(CycleError::TooShort {
                found: points.len(),
            });
        }
        let t0 = points[0].time_s;
        for (index, p) in points.iter().enumerate() {
            let rising = index == 0 || p.time_s > points[index - 1].time_s;
            let good_speed = p.speed_kmh.is_finite() && p.speed_kmh >= 0.0;
            if !p.time_s.is_finite() || !rising || !good_speed {
                return Err(CycleError::BadPoint {
                    index,
                    time_s: p.time_s,
                    speed_kmh: p.speed_kmh,
                });
            }
        }
        for p in &mut points {
            p.time_s -= t0;
        }
        Ok(Self {
            name: name.to_string(),
            points,
        })
    }

    /// The cycle's name (`nedc`, `wltc3b`, … or the file's name).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Breakpoints.
    pub fn points(&self) -> &[CyclePoint] {
        &self.points
    }

    /// Length of the cycle, s.
    pub fn duration_s(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time_s)
    }

    /// Distance of one pass by trapezoidal integration of the linear trace, m.
    pub fn distance_m(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| 0.5 * (w[0].speed_kmh + w[1].speed_kmh) / 3.6 * (w[1].time_s - w[0].time_s))
            .sum()
    }

    /// Highest speed, km/h.
    pub fn max_speed_kmh(&self) -> f64 {
        self.points.iter().map(|p| p.speed_kmh).fold(0.0, f64::max)
    }
}

/// O(1) amortised lookup into a cycle at non-decreasing times; past its end the cycle repeats.
#[derive(Debug, Clone)]
pub struct CycleCursor {
    index: usize,
    period_s: f64,
}

impl CycleCursor {
    /// A cursor at the start of `cycle`.
    pub fn new(cycle: &DriveCycle) -> Self {
        Self {
            index: 0,
            period_s: cycle.duration_s(),
        }
    }

    /// Speed (km/h) and road class at time `time_s` (non-decreasing between calls, except for
    /// the wrap-around when the cycle repeats).
    #[inline]
    pub fn at(&mut self, cycle: &DriveCycle, time_s: f64) -> (f64, Option<RoadClass>) {
        let pts = cycle.points();
        let mut t = time_s;
        if self.period_s > 0.0 && t > self.period_s {
            t %= self.period_s;
        }
        if self.index + 1 >= pts.len() || pts[self.index].time_s > t {
            self.index = 0;
        }
        while self.index + 2 < pts.len() && pts[self.index + 1].time_s <= t {
            self.index += 1;
        }
        let (a, b) = (pts[self.index], pts[self.index + 1]);
        let frac = ((t - a.time_s) / (b.time_s - a.time_s)).clamp(0.0, 1.0);
        (
            a.speed_kmh + frac * (b.speed_kmh - a.speed_kmh),
            a.road_class,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nedc_matches_the_standard() {
        let c = DriveCycle::nedc();
        assert_eq!(c.duration_s(), 1180.0);
        assert_eq!(c.max_speed_kmh(), 120.0);
        // docs/contract.md §2.7: linear interpolation gives ≈ 11.03 km (standard 11.007 km).
        let km = c.distance_m() / 1000.0;
        assert!((km - 11.03).abs() < 0.02, "{km}");
        // Mean speed 33.6 km/h (standard).
        let mean = km / (1180.0 / 3600.0);
        assert!((mean - 33.6).abs() < 0.15, "{mean}");
    }

    #[test]
    fn wltc_classes_match_the_regulation() {
        // UN GTR No. 15 Annex 1: duration, distance and top speed of each class's cycle.
        for (name, seconds, km, max) in [
            ("wltc", 1800.0, 23.266, 131.3),
            ("wltc3b", 1800.0, 23.266, 131.3),
            ("wltc2", 1800.0, 22.649, 123.1),
            ("wltc1", 1611.0, 11.428, 64.4),
        ] {
            let c = DriveCycle::built_in(name).expect(name);
            assert_eq!(c.duration_s(), seconds, "{name}");
            let d = c.distance_m() / 1000.0;
            assert!((d - km).abs() < 0.002, "{name}: {d} km");
            assert_eq!(c.max_speed_kmh(), max, "{name}");
        }
        // The `wltp` package's checksums (the sum of the speeds of each table's distinct
        // phases; class 1 repeats its first phase after them).
        for (name, points, checksum) in [
            ("wltc3b", 1801, 83758.6),
            ("wltc3a", 1801, 83496.9),
            ("wltc2", 1801, 81536.9),
            ("wltc1", 1023, 29151.2),
        ] {
            let c = DriveCycle::built_in(name).expect(name);
            let sum: f64 = c.points()[..points].iter().map(|p| p.speed_kmh).sum();
            assert!((sum - checksum).abs() < 0.05, "{name}: {sum}");
        }
        assert_eq!(
            DriveCycle::built_in("WLTC").map(|c| c.name().to_string()),
            Some("wltc3b".into())
        );
        assert!(DriveCycle::built_in("wltc4").is_none() && !is_built_in("trace.csv"));
        assert!(BUILT_IN
            .iter()
            .all(|n| DriveCycle::built_in(n).is_some() && is_built_in(n)));
    }

    /// The EPA's published figures for its schedules (EPA, "Dynamometer Drive Schedules"):
    /// UDDS 1369 s, 7.45 mi, top 56.7 mph; FTP-75 1874 s driven (plus the 10 min soak),
    /// 11.04 mi; HWFET 765 s, 10.26 mi, top 59.9 mph. The tables are 0.1 mph steps, so the top
    /// speeds are exact; distances to the published 0.01 mi.
    #[test]
    fn epa_schedules_match_the_published_figures() {
        const MI_M: f64 = 1609.344;
        const MPH_KMH: f64 = 1.609_344;
        for (name, seconds, miles, top_mph) in [
            ("udds", 1369.0, 7.45, 56.7),
            ("ftp75", 1874.0 + 600.0, 11.04, 56.7),
            ("hwfet", 765.0, 10.26, 59.9),
        ] {
            let c = DriveCycle::built_in(name).expect(name);
            assert_eq!(c.duration_s(), seconds, "{name}");
            let mi = c.distance_m() / MI_M;
            assert!((mi - miles).abs() < 0.006, "{name}: {mi} mi");
            assert!(
                (c.max_speed_kmh() / MPH_KMH - top_mph).abs() < 1e-3,
                "{name}"
            );
        }
        // The soak stands still and the hot start is the cold start's first 505 s.
        let (ftp, udds) = (
            DriveCycle::built_in("FTP75").expect("ftp75"),
            DriveCycle::built_in("udds").expect("udds"),
        );
        let mut a = CycleCursor::new(&ftp);
        let mut b = CycleCursor::new(&udds);
        for k in 0..=5050 {
            let t = f64::from(k) * 0.1;
            let (hot, cold) = (a.at(&ftp, 1369.0 + 600.0 + t).0, b.at(&udds, t).0);
            assert!((hot - cold).abs() < 1e-9, "{t}: {hot} vs {cold}");
        }
        let mut a = CycleCursor::new(&ftp);
        assert!((1369..=1969).all(|t| a.at(&ftp, f64::from(t)).0 == 0.0));
    }

    #[test]
    fn cursor_interpolates_and_repeats() {
        let c = DriveCycle::nedc();
        let mut cur = CycleCursor::new(&c);
        assert_eq!(cur.at(&c, 0.0).0, 0.0);
        assert!((cur.at(&c, 13.0).0 - 7.5).abs() < 1e-12);
        assert_eq!(cur.at(&c, 70.0).0, 32.0);
        // EUDC 120 km/h plateau at 780 + 340 s.
        assert_eq!(cur.at(&c, 1120.0).0, 120.0);
        // Repeats: 1180 + 13 s is 13 s into the first ECE-15 again.
        assert!((cur.at(&c, 1193.0).0 - 7.5).abs() < 1e-9);
    }

    #[test]
    fn csv_parses_with_classes_and_comments() {
        let text = "# logged trace\nspeed_kmh,time_s,road_class\n0,10,B\n36,20,\n36,30,D\n";
        let c = DriveCycle::from_csv("trace.csv", text).expect("valid");
        assert_eq!(c.points().len(), 3);
        assert_eq!(c.points()[0].time_s, 0.0);
        assert_eq!(c.points()[0].road_class, Some(RoadClass::B));
        assert_eq!(c.points()[1].road_class, None);
        assert!((c.distance_m() - 150.0).abs() < 1e-9);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let err = |t: &str| DriveCycle::from_csv("x", t).expect_err("must fail");
        assert_eq!(
            err("time,speed_kmh\n0,1\n"),
            CycleError::MissingColumn {
                line: 1,
                column: "time_s"
            }
        );
        assert!(matches!(
            err("time_s,speed_kmh\n0,1\n1,fast\n"),
            CycleError::NotANumber {
                line: 3,
                column: "speed_kmh",
                ..
            }
        ));
        assert!(matches!(
            err("time_s,speed_kmh\n0,1\n1,-3\n"),
            CycleError::BadSpeed { line: 3, .. }
        ));
        assert!(matches!(
            err("time_s,speed_kmh\n0,1\n2,1\n2,1\n"),
            CycleError::NonMonotonicTime { line: 4, .. }
        ));
        assert!(matches!(
            err("time_s,speed_kmh,road_class\n0,1,Q\n1,1,A\n"),
            CycleError::BadRoadClass { line: 2, .. }
        ));
        assert!(matches!(
            err("time_s,speed_kmh\n0\n"),
            CycleError::ShortRow { line: 2, .. }
        ));
        assert!(matches!(
            err("time_s,speed_kmh\n0,1\n"),
            CycleError::TooShort { found: 1 }
        ));
        assert_eq!(err("# only comments\n"), CycleError::Empty);
        let msg = err("time_s,speed_kmh\n0,1\n1,x\n").to_string();
        assert!(msg.contains("line 3") && msg.contains("speed_kmh"), "{msg}");
    }
}
