//! What a run's envelopes cannot show, streamed beside them: the ticks around each firmware
//! fail-safe event (`super::events`), and the distributions of R_L per phase, load power and
//! piston speed (`super::distributions`), each drawn as charts with units on their axes.

use super::distributions::{Histogram, Occupancy, RL_CLASSES};
use super::events::{Events, FaultWindows, Window, MAX_EVENTS};
use super::figures::{Chart, Series, Style};

/// The first bin width of the piston-speed histogram, 2^-10 m/s (about 1 mm/s).
const SPEED_BIN_LOG2: i32 = -10;
/// The first bin width of the load-power histogram, 2^-7 W (about 8 mW).
const POWER_BIN_LOG2: i32 = -7;

/// The detail of one run, built message by message in constant memory.
#[derive(Debug)]
pub struct Detail {
    events: Events,
    occupancy: Occupancy,
    power_w: Histogram,
    speed_mps: Histogram,
}

impl Default for Detail {
    fn default() -> Self {
        Self {
            events: Events::default(),
            occupancy: Occupancy::default(),
            power_w: Histogram::new(POWER_BIN_LOG2, false),
            speed_mps: Histogram::new(SPEED_BIN_LOG2, true),
        }
    }
}

impl Detail {
    /// Takes in a plant tick: piston speed (m/s), R_L of phases a, b, c as logged (∞ for an
    /// open phase), load power (W).
    pub fn plant(&mut self, speed_mps: f64, ohm: [f64; 3], power_w: f64) {
        self.occupancy.push(ohm);
        self.power_w.push(power_w);
        self.speed_mps.push(speed_mps);
    }

    /// Takes in a firmware status.
    pub fn status(&mut self, t_ns: u64, state: u8, faults: u16) {
        self.events.status(t_ns, state, faults);
    }

    /// Takes in a STAGE_STATUS's `hardware_short`.
    pub fn stage(&mut self, t_ns: u64, hardware_short: bool) {
        self.events.stage(t_ns, hardware_short);
    }

    /// The charts (fault windows first, then the distributions; none for a log without plant
    /// ticks) and the sentence saying what they show. The windows' ticks come from `ticks`, a
    /// second reading of the log's plant ticks, asked for only where the run had an event.
    pub fn finish<E>(
        self,
        ticks: impl FnOnce(FaultWindows) -> Result<FaultWindows, E>,
    ) -> Result<(Vec<Chart>, String), E> {
        let windows = FaultWindows::new(self.events);
        let windows = if windows.is_empty() {
            windows
        } else {
            ticks(windows)?
        };
        let (windows, more) = windows.finish();
        let mut charts = Vec::new();
        // A window without ticks to draw (a log of frames only) is said, not drawn empty.
        let mut empty = 0;
        for (k, w) in windows.iter().enumerate() {
            if w.ticks.len() >= 2 {
                charts.extend(window_charts(k + 1, w));
            } else {
                empty += 1;
            }
        }
        let mut note = match windows.len() {
            0 => " No fail-safe event (no firmware status turning to Fault, no short by the stage itself).".to_string(),
            n => format!(
                " {n} fail-safe event{} (a firmware status turning to Fault, or the stage shorting by itself) drawn at every tick from 1 s before to 1 s after{}.",
                if n == 1 { "" } else { "s" },
                if more > 0 {
                    format!("; {more} more not drawn (the first {MAX_EVENTS} are)")
                } else {
                    String::new()
                }
            ),
        };
        if empty > 0 {
            note.push_str(&format!(
                " {empty} of them without plant ticks around it, not drawn."
            ));
        }
        if windows.iter().any(|w| w.cut) {
            note.push_str(" A window's ticks were cut at its bound.");
        }
        if self.speed_mps.total() == 0 {
            return Ok((charts, note));
        }
        let left_out =
            self.occupancy.left_out() + self.power_w.left_out() + self.speed_mps.left_out();
        if left_out > 0 {
            note.push_str(&format!(
                " {left_out} values (NaN, infinite, negative power or R_L) are in no distribution."
            ));
        }
        charts.push(occupancy_chart(&self.occupancy));
        charts.push(histogram_chart(
            "Load power distribution",
            "load power (W)",
            &self.power_w,
            "W",
        ));
        charts.push(histogram_chart(
            "Piston speed distribution",
            "piston velocity (m/s)",
            &self.speed_mps,
            "m/s",
        ));
        Ok((charts, note))
    }
}

fn line(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points,
        style: Style::Line,
    }
}

fn chart(title: String, x: &str, y: &str, series: Vec<Series>) -> Chart {
    Chart {
        title,
        x_label: x.into(),
        y_label: y.into(),
        log_x: false,
        y_names: &[],
        series,
    }
}

/// Piston speed, R_L per phase and the firmware state at every tick around event `n`.
fn window_charts(n: usize, w: &Window) -> Vec<Chart> {
    let t_s = w.t_ns as f64 * 1e-9;
    let head = if w.stage_short {
        format!("Fail-safe {n} at {t_s:.3} s: stage short")
    } else {
        let faults = firmware::safety::Faults::from_bits(w.faults);
        format!("Fail-safe {n} at {t_s:.3} s: {faults} (0x{:04x})", w.faults)
    };
    let at = |k: usize| -> Vec<(f64, f64)> {
        w.ticks
            .iter()
            .map(|(t, v)| (*t as f64 * 1e-9, v[k]))
            .collect()
    };
    let mut state = chart(
        format!("{head}, firmware state"),
        "time (s)",
        "firmware state",
        vec![line("state", at(4))],
    );
    state.y_names = &super::runs::STATE_NAMES;
    vec![
        chart(
            format!("{head}, piston speed at every tick"),
            "time (s)",
            "piston velocity (m/s)",
            vec![line("piston velocity", at(0))],
        ),
        chart(
            format!("{head}, R_L per phase (open at 1000 Ω)"),
            "time (s)",
            "R_L (Ω)",
            vec![
                line("phase a", at(1)),
                line("phase b", at(2)),
                line("phase c", at(3)),
            ],
        ),
        state,
    ]
}

/// Each phase's share of the run in each R_L class, as dots on the named classes (phases side
/// by side, a fifth of a class apart).
fn occupancy_chart(o: &Occupancy) -> Chart {
    let shares = o.shares_percent();
    let series = ["phase a", "phase b", "phase c"]
        .iter()
        .zip(shares)
        .zip([-0.2, 0.0, 0.2])
        .map(|((name, s), offset)| Series {
            name: (*name).into(),
            points: s
                .iter()
                .enumerate()
                .map(|(k, share)| (*share, k as f64 + offset))
                .collect(),
            style: Style::Points,
        })
        .collect();
    let mut c = chart(
        "R_L occupancy per phase".into(),
        "share of time (%)",
        "R_L class (Ω)",
        series,
    );
    c.y_names = &RL_CLASSES;
    c
}

/// A histogram as bars of its share of the run per bin.
fn histogram_chart(title: &str, x: &str, h: &Histogram, unit: &str) -> Chart {
    chart(
        title.into(),
        x,
        "share of time (%)",
        vec![Series {
            name: format!("{} {unit} bins", h.width()),
            points: h.shares_percent(),
            style: Style::Bars,
        }],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log of statuses without plant ticks: its events are counted in the note, no chart is
    /// drawn empty; with ticks, each event has its three charts and the distributions follow.
    #[test]
    fn events_without_ticks_are_said_not_drawn() {
        let no_ticks = |w: FaultWindows| Ok::<_, ()>(w);
        let mut d = Detail::default();
        d.status(0, 2, 0);
        d.status(10_000_000, 3, 4);
        let (charts, note) = d.finish(no_ticks).expect("no error");
        assert!(charts.is_empty(), "{charts:?}");
        assert!(
            note.contains("1 fail-safe event") && note.contains("1 of them without plant ticks"),
            "{note}"
        );
        let mut d = Detail::default();
        d.status(0, 2, 0);
        d.status(10_000_000, 3, 4);
        for _ in 0..100 {
            d.plant(0.1, [16.667; 3], 1.0);
        }
        let ticks = |mut w: FaultWindows| {
            for k in 0..100u64 {
                w.plant(k * 1_000_000, [0.1, 16.667, 16.667, 16.667]);
            }
            Ok::<_, ()>(w)
        };
        let (charts, note) = d.finish(ticks).expect("no error");
        let titles: Vec<&str> = charts.iter().map(|c| c.title.as_str()).collect();
        assert_eq!(titles.len(), 6, "{titles:?}");
        assert!(
            titles[0].starts_with("Fail-safe 1 at 0.010 s: e2e (0x0004)"),
            "{titles:?}"
        );
        assert_eq!(
            titles[3..],
            [
                "R_L occupancy per phase",
                "Load power distribution",
                "Piston speed distribution"
            ]
        );
        assert!(!note.contains("without plant ticks"), "{note}");
        // A run without events reads no ticks a second time.
        let mut d = Detail::default();
        d.status(0, 2, 0);
        let (charts, _) = d.finish(|_| Err("read again")).expect("not read again");
        assert!(charts.is_empty());
    }
}
