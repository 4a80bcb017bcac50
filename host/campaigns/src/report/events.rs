//! The ticks around each fail-safe event at full resolution. An event is a status (FW_STATUS,
//! as logged on `/firmware/status`) in the Fault state after one that was not (or as the first
//! status), or the power stage's own short engaging (a STAGE_STATUS on `/can/host_to_firmware`
//! with `hardware_short` set after one without it: no valid LOAD_COMMAND for the stage's command
//! timeout, as when the firmware goes silent and sends no Fault status at all) outside every
//! window found so far. Its window is every plant tick within [`HALF_WINDOW_NS`] of it, each
//! with the firmware state of the last status at or before it (unknown where that is older than
//! [`STATUS_STALE_NS`]).
//!
//! A log holds the plant ticks in chunks of their own (`recd_log`'s bulk channels), so in the
//! file the statuses and the ticks of the same second may lie seconds apart. Each stream is in
//! time order by itself, so the events are found in the report's reading of the log
//! ([`Events`], from the statuses), and where there are any the log is read again for its plant
//! ticks, which go to the windows whose times are then known ([`FaultWindows`]); a run without
//! an event (the usual case) is read once. Memory is bounded whatever the log: the first [`MAX_EVENTS`] events of a
//! run (later ones are counted), each window at most [`MAX_WINDOW_TICKS`] ticks and as many
//! statuses, a ring of the last [`RING_STATUSES`] statuses for the second before an event.

use std::collections::VecDeque;

/// Statuses kept before an event (1.1 s at 1 kHz: more than the 1 s before it at 100 Hz).
pub const RING_STATUSES: usize = 1100;

/// Plant ticks (and statuses) a window holds at most (2.2 s at 1 kHz).
pub const MAX_WINDOW_TICKS: usize = 2200;

/// A window reaches this far each side of its event, ns (1 s).
pub const HALF_WINDOW_NS: u64 = 1_000_000_000;

/// Events drawn per run.
pub const MAX_EVENTS: usize = 8;

/// A status older than this says nothing of the state at a tick (5 periods of the default 10 ms
/// status): past it the state is drawn as unknown, as after a firmware went silent, not as the
/// last state it reported.
pub const STATUS_STALE_NS: u64 = 50_000_000;

/// The FW_STATUS code of the Fault state.
const FAULT_STATE: u8 = 3;

/// One plant tick as drawn: its time (ns), piston speed (m/s), R_L of phases a, b, c (Ω, an
/// open phase as drawn), and the firmware state (NaN where no status came within
/// [`STATUS_STALE_NS`] before it).
pub type Tick = (u64, [f64; 5]);

/// The ticks around one event.
#[derive(Debug, Clone)]
pub struct Window {
    /// The event's status time, ns.
    pub t_ns: u64,
    /// The faults it reported (FW_STATUS bytes 1–2; none for the stage's own short).
    pub faults: u16,
    /// Whether the event is the stage's own short (not a firmware status).
    pub stage_short: bool,
    /// The statuses (time, state) from the last one before the window to its end.
    states: Vec<(u64, u8)>,
    /// Every plant tick within [`HALF_WINDOW_NS`] of it, in time order.
    pub ticks: Vec<Tick>,
    /// Whether ticks or statuses past [`MAX_WINDOW_TICKS`] were left out.
    pub cut: bool,
}

impl Window {
    fn reaches(&self, t_ns: u64) -> bool {
        t_ns.abs_diff(self.t_ns) <= HALF_WINDOW_NS
    }

    /// The state of the last status at or before `t_ns`, if it is at most [`STATUS_STALE_NS`]
    /// old (NaN otherwise).
    fn state_at(&self, t_ns: u64) -> f64 {
        let k = self.states.partition_point(|s| s.0 <= t_ns);
        k.checked_sub(1)
            .and_then(|k| self.states.get(k))
            .filter(|s| t_ns - s.0 <= STATUS_STALE_NS)
            .map_or(f64::NAN, |s| f64::from(s.1))
    }
}

/// A run's fail-safe events, from its statuses (the report's reading of the log).
#[derive(Debug, Default)]
pub struct Events {
    ring: VecDeque<(u64, u8)>,
    /// The last STAGE_STATUS's `hardware_short`.
    stage_short: Option<bool>,
    windows: Vec<Window>,
    /// Events past [`MAX_EVENTS`].
    more: usize,
}

impl Events {
    /// Takes in a firmware status: its time, state and faults.
    pub fn status(&mut self, t_ns: u64, state: u8, faults: u16) {
        let before = self.ring.back().map(|s| s.1);
        if self.ring.len() == RING_STATUSES {
            self.ring.pop_front();
        }
        self.ring.push_back((t_ns, state));
        for w in &mut self.windows {
            if t_ns > w.t_ns && w.reaches(t_ns) {
                if w.states.len() < MAX_WINDOW_TICKS {
                    w.states.push((t_ns, state));
                } else {
                    w.cut = true;
                }
            }
        }
        if state != FAULT_STATE || before == Some(FAULT_STATE) {
            return;
        }
        if self.windows.len() == MAX_EVENTS {
            self.more += 1;
            return;
        }
        self.open(t_ns, faults, false);
    }

    /// Takes in a STAGE_STATUS: its time and whether the stage's own short is engaged. The
    /// short at power-up (before the first valid command) is no event: only an engagement after
    /// a report without it is, and only outside the windows found so far (a firmware fault that
    /// the stage also saw is one event).
    pub fn stage(&mut self, t_ns: u64, hardware_short: bool) {
        let engaged = hardware_short && self.stage_short == Some(false);
        self.stage_short = Some(hardware_short);
        if !engaged || self.windows.iter().any(|w| w.reaches(t_ns)) {
            return;
        }
        if self.windows.len() == MAX_EVENTS {
            self.more += 1;
            return;
        }
        self.open(t_ns, 0, true);
    }

    /// A window for an event at `t_ns`, with the statuses from the last one before it on (a
    /// status event's own is the last of them).
    fn open(&mut self, t_ns: u64, faults: u16, stage_short: bool) {
        let from = t_ns.saturating_sub(HALF_WINDOW_NS);
        let first = self.ring.partition_point(|s| s.0 < from).saturating_sub(1);
        self.windows.push(Window {
            t_ns,
            faults,
            stage_short,
            states: self.ring.iter().skip(first).copied().collect(),
            ticks: Vec::new(),
            cut: false,
        });
    }

    /// Events seen.
    #[cfg(test)]
    fn count(&self) -> usize {
        self.windows.len() + self.more
    }
}

/// The windows of a run's events, taking the plant ticks (the second reading).
#[derive(Debug, Default)]
pub struct FaultWindows {
    windows: Vec<Window>,
    more: usize,
}

impl FaultWindows {
    /// Windows for the events found in the first reading.
    pub fn new(events: Events) -> Self {
        Self {
            windows: events.windows,
            more: events.more,
        }
    }

    /// Takes in a plant tick: its time and piston speed and R_L per phase (as drawn).
    pub fn plant(&mut self, t_ns: u64, values: [f64; 4]) {
        for w in self.windows.iter_mut().filter(|w| w.reaches(t_ns)) {
            if w.ticks.len() < MAX_WINDOW_TICKS {
                let [v, a, b, c] = values;
                w.ticks.push((t_ns, [v, a, b, c, w.state_at(t_ns)]));
            } else {
                w.cut = true;
            }
        }
    }

    /// Whether the run had no event (its ticks need not be read).
    pub fn is_empty(&self) -> bool {
        self.windows.is_empty() && self.more == 0
    }

    /// The windows (the first [`MAX_EVENTS`] events, in the order they came) and the count of
    /// events not drawn.
    pub fn finish(self) -> (Vec<Window>, usize) {
        (self.windows, self.more)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Statuses every 10 ms, plant ticks every 1 ms; the firmware faults at 2.5 s, recovers at
    /// 3 s and faults again at 3.2 s (two windows that overlap in time), and then ten more times:
    /// every window holds exactly the ticks within 1 s of its event, each with the state of the
    /// last status at or before it, and the events past eight are counted.
    #[test]
    fn each_event_gets_the_ticks_within_a_second() {
        let mut e = Events::default();
        let ms = 1_000_000u64;
        let faulty = |k: u64| {
            (2500..3000).contains(&k) || (3200..3300).contains(&k) || (k >= 4000 && k % 200 < 100)
        };
        for k in (0..8000u64).step_by(10) {
            let s = if faulty(k) { 3 } else { 2 };
            e.status(k * ms, s, if s == 3 { 4 } else { 0 });
        }
        // Events at 2.5 s, 3.2 s, then every 0.2 s from 4 s: 2 + 20 in all.
        assert_eq!(e.count(), 22);
        let mut w = FaultWindows::new(e);
        for k in 0..8000u64 {
            w.plant(k * ms, [k as f64, 0.0, 1.0, 2.0]);
        }
        let (windows, more) = w.finish();
        assert_eq!((windows.len(), more), (MAX_EVENTS, 22 - MAX_EVENTS));
        assert_eq!((windows[0].t_ns, windows[1].t_ns), (2500 * ms, 3200 * ms));
        for win in &windows {
            let want: Vec<u64> = (0..8000u64)
                .map(|k| k * ms)
                .filter(|t| t.abs_diff(win.t_ns) <= HALF_WINDOW_NS)
                .collect();
            let got: Vec<u64> = win.ticks.iter().map(|t| t.0).collect();
            assert_eq!(got, want, "the window at {} ns", win.t_ns);
            assert_eq!(win.faults, 4);
            assert!(!win.cut);
            for (t, v) in &win.ticks {
                let k = t / ms;
                let want = if faulty(k - k % 10) { 3.0 } else { 2.0 };
                assert_eq!(v[4], want, "state at {k} ms");
                assert_eq!(v[0], k as f64);
            }
        }
    }

    /// A silent firmware: Active statuses every 10 ms until 2 s, then none; the stage reports no
    /// short from 0.1 s (after its power-up short) and its own short at 2.005 s. That is one
    /// event, with no faults, whose window holds the ticks within 1 s of 2.005 s, Active until
    /// 50 ms after the last status (1.99 s) and unknown after. A stage short within a firmware
    /// fault's window is not another event.
    #[test]
    fn the_stages_own_short_is_an_event_when_no_fault_status_came() {
        let ms = 1_000_000u64;
        let mut e = Events::default();
        e.stage(0, true);
        for k in (0..2000u64).step_by(10) {
            e.status(k * ms, 2, 0);
            e.stage(k * ms, k < 100);
        }
        e.stage(2005 * ms, true);
        e.stage(2100 * ms, true);
        assert_eq!(
            e.count(),
            1,
            "the power-up short is no event, a held short is one"
        );
        let mut w = FaultWindows::new(e);
        for k in 0..4000u64 {
            w.plant(k * ms, [0.0; 4]);
        }
        let (windows, _) = w.finish();
        let win = &windows[0];
        assert!(win.stage_short);
        assert_eq!((win.t_ns, win.faults), (2005 * ms, 0));
        assert_eq!(win.ticks.len(), 2001);
        assert_eq!(win.ticks[0].0, 1005 * ms);
        for (t, v) in &win.ticks {
            if *t <= (1990 + 50) * ms {
                assert_eq!(v[4], 2.0, "Active at {t} ns");
            } else {
                assert!(v[4].is_nan(), "unknown at {t} ns");
            }
        }

        let mut both = Events::default();
        both.stage(0, false);
        both.status(1000 * ms, 3, 4);
        both.stage(1003 * ms, true);
        both.stage(1500 * ms, false);
        both.stage(2500 * ms, true);
        assert_eq!(
            both.count(),
            2,
            "the short 3 ms after the fault is the same event"
        );
        assert!(!both.windows[0].stage_short && both.windows[1].stage_short);
    }

    /// A first status in Fault is an event, and ticks before any status have no state; a run
    /// that never faults has no window; ticks far denser than 1 kHz are bounded per window.
    #[test]
    fn windows_are_bounded() {
        let mut e = Events::default();
        e.status(5_000_000, 3, 1);
        let mut w = FaultWindows::new(e);
        for k in 0..20_000u64 {
            w.plant(k * 1000, [0.0; 4]);
        }
        let (windows, more) = w.finish();
        assert_eq!((windows.len(), more), (1, 0));
        assert_eq!(windows[0].ticks.len(), MAX_WINDOW_TICKS);
        assert!(windows[0].cut);
        assert!(windows[0].ticks[0].1[4].is_nan());
        let mut quiet = Events::default();
        quiet.status(0, 2, 0);
        let mut w = FaultWindows::new(quiet);
        w.plant(1, [0.0; 4]);
        assert!(w.finish().0.is_empty());
    }
}
