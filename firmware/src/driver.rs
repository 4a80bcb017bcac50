//! The firmware's clock when it runs on a bus: the lockstep simulation clock, or the samples.
//!
//! A [`Node`] keeps the frames it receives and steps the core once per tick, on everything
//! received since its previous tick, all stamped with that tick's time (the in-process loop
//! does the same: `Firmware::step(t_k, frames)`). Where the ticks come from is learnt from the
//! traffic ([`ClockSource`]), so one `recd firmware` serves a lockstep host and a real-time stage
//! alike, with no flag:
//!
//! - **Simulation** (a lockstep host: `recd sim`, `recd replay --bus`, `recd rig-sim` under a
//!   lockstep bench). The host ends its part of every tick with a SIM_CLOCK frame carrying the
//!   simulation time (see [`crate::protocol`]); the node steps the core at that time. Every
//!   timeout of the core (sensor, host, watchdog, E2E) therefore counts simulation time: a host
//!   that stalls in wall time pauses the firmware with it, and a run gives the same frames on a
//!   slow machine as on a fast one. Wall time is read for one thing only: a host that sends no
//!   SIM_CLOCK for `host_lost_us` is gone for good; the core then faults
//!   ([`crate::Faults::CLOCK_LOST`], short circuit) and the simulation ends
//!   ([`Ending::ClockLost`]).
//! - **Samples** (a real-time stage: a bench, `recd sim --realtime`). On the damper's controller
//!   the control tick is the ADC sample interrupt; on the bus, the stage's PHASE_CURRENT (the
//!   last frame of its part of the tick) marks a sample, and the node steps at
//!   `previous tick + 1 ms`. Without a sample for `fallback_us` of wall time it steps on its own
//!   clock, at `previous tick + elapsed wall time`, so silences are detected as on hardware
//!   (from the second sample on: see below).
//! - **Idle**: before any traffic, and after a simulation ended. The node does not tick (the power
//!   stage powers up shorted, so a silent firmware is safe); it keeps what arrives. A SIM_CLOCK
//!   starts a simulation; a PHASE_CURRENT starts sample mode and is its first tick.
//!
//! So the first tick of a lockstep run is stepped on its PHASE_CURRENT, before the node has seen
//! a clock: that tick's inputs are all in by then (the sample is the last of them but the clock),
//! so it is the tick the clock would have stepped. The clock that follows, at the time of that
//! tick, then only switches the node to simulation mode; until a second sample the own clock
//! does not run, so that a host stalled between its sample and its clock is not taken for a
//! silent stage. In general a SIM_CLOCK at the time of
//! the last tick repeats that tick (also: a host re-sending its first tick until a firmware
//! answers): it and the frames kept since are dropped, so no tick is stepped twice.
//!
//! A SIM_CLOCK with the end flag ends the simulation ([`Ending::EndOfSimulation`]; not a tick).
//! The node keeps the ended run's core for its report until the next simulation starts, which
//! starts with a fresh core: a new run is a power cycle of the virtual ECU. So does a clock that
//! goes back in time (a new host after one that died).
//!
//! Both wall time and firmware time are arguments: still no clock is read here.

use crate::core::{Firmware, Outbox};
use crate::protocol::{decode, Decoded, Frame, Kind, Message, SimClock};

/// Frames one tick can take in (a tick has at most five: HOST_CONTROL, STAGE_STATUS,
/// PHASE_VOLTAGE, PHASE_CURRENT, SIM_CLOCK). Beyond it, inputs go to the core at once (counted
/// as usual, only not stamped with their tick).
pub const INBOX_LEN: usize = 16;

/// The inputs of one tick with the stamp each was received with (the driver's choice: a kernel
/// receive time, say), in order of arrival.
pub type Inbox = heapless::Vec<(Frame, u64), INBOX_LEN>;

/// Where the node's ticks come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockSource {
    /// No tick: no traffic yet, or the last simulation ended.
    Idle,
    /// The stage's samples (PHASE_CURRENT), with the own-clock fallback: real time.
    Samples,
    /// A lockstep host's SIM_CLOCK: simulation time.
    Simulation,
}

/// How the last simulation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// The host sent SIM_CLOCK with the end flag.
    EndOfSimulation,
    /// No SIM_CLOCK within the wall-clock bound: the core faulted.
    ClockLost,
}

/// One tick the node stepped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tick {
    /// Firmware time of the tick, µs.
    pub now_us: u64,
    /// The inputs it took in.
    pub inbound: Inbox,
    /// What it sends (FW_STATUS when due, then LOAD_COMMAND).
    pub out: Outbox,
}

/// A firmware core with its bus clock.
#[derive(Debug, Clone)]
pub struct Node {
    fw: Firmware,
    tick_us: u64,
    fallback_us: u64,
    host_lost_us: u64,
    clock: ClockSource,
    /// Firmware time and wall time of the last tick.
    last: Option<(u64, u64)>,
    inbox: Inbox,
    /// Ticks stepped on samples since the node left idle (the own clock runs from the second).
    sample_ticks: u32,
    last_clock_wall: u64,
    ending: Option<Ending>,
    simulations: u32,
}

impl Node {
    /// `tick_us`: the sample period (1000); `fallback_us`: wall time without a sample after which
    /// the node ticks on its own (sample mode); `host_lost_us`: wall time without SIM_CLOCK after
    /// which a lockstep host is gone (simulation mode).
    pub fn new(fw: Firmware, tick_us: u64, fallback_us: u64, host_lost_us: u64) -> Self {
        Self {
            fw,
            tick_us,
            fallback_us: fallback_us.max(1),
            host_lost_us: host_lost_us.max(1),
            clock: ClockSource::Idle,
            last: None,
            inbox: Inbox::new(),
            sample_ticks: 0,
            last_clock_wall: 0,
            ending: None,
            simulations: 0,
        }
    }

    /// The core.
    pub fn firmware(&self) -> &Firmware {
        &self.fw
    }

    /// The core, mutably (bus errors).
    pub fn firmware_mut(&mut self) -> &mut Firmware {
        &mut self.fw
    }

    /// Where the ticks come from now.
    pub fn clock(&self) -> ClockSource {
        self.clock
    }

    /// How the last simulation ended (None while one runs, or before the first).
    pub fn ending(&self) -> Option<Ending> {
        self.ending
    }

    /// Simulations started (each with a fresh core but the first).
    pub fn simulations(&self) -> u32 {
        self.simulations
    }

    /// Firmware time of the last tick, µs (None before the first).
    pub fn last_tick_us(&self) -> Option<u64> {
        self.last.map(|(now, _)| now)
    }

    /// Firmware time of the next sample tick, µs.
    fn next_now(&self) -> u64 {
        self.last.map_or(0, |(now, _)| now + self.tick_us)
    }

    /// A received frame at wall time `wall_us`, with the driver's `stamp` for it; returns the
    /// tick it completed, if any.
    pub fn on_frame(&mut self, wall_us: u64, frame: &Frame, stamp: u64) -> Option<Tick> {
        let corner = self.fw.config().corner;
        let kind = Kind::from_id(frame.id, corner);
        if !kind.is_some_and(Kind::firmware_input) {
            // Not an input of this firmware: counted by the core at once, never a tick.
            let now = self.next_now();
            self.fw.on_frame(now, frame);
            return None;
        }
        if kind == Some(Kind::SimClock) {
            if let Ok(Decoded {
                message: Message::SimClock(clock),
                ..
            }) = decode(frame, corner)
            {
                return self.on_clock(wall_us, frame, stamp, clock);
            }
            // A corrupted clock carries no time: the core counts it with the tick's inputs.
        }
        self.keep(frame, stamp);
        if kind == Some(Kind::PhaseCurrent) {
            match self.clock {
                ClockSource::Samples => {
                    self.sample_ticks = self.sample_ticks.saturating_add(1);
                    let now = self.next_now();
                    return Some(self.step(now, wall_us));
                }
                ClockSource::Idle => return Some(self.start_samples(wall_us)),
                ClockSource::Simulation => {}
            }
        }
        None
    }

    fn on_clock(
        &mut self,
        wall_us: u64,
        frame: &Frame,
        stamp: u64,
        clock: SimClock,
    ) -> Option<Tick> {
        self.last_clock_wall = wall_us;
        if clock.end {
            if self.clock == ClockSource::Simulation {
                self.inbox.clear();
                self.clock = ClockSource::Idle;
                self.ending = Some(Ending::EndOfSimulation);
            }
            return None;
        }
        let back_in_time = self.last.is_some_and(|(now, _)| clock.time_us < now);
        if self.ending.is_some() || back_in_time {
            self.power_cycle();
        }
        if self.clock != ClockSource::Simulation || back_in_time {
            self.simulations = self.simulations.saturating_add(1);
        }
        self.clock = ClockSource::Simulation;
        if self.last_tick_us() == Some(clock.time_us) {
            self.inbox.clear();
            return None;
        }
        self.keep(frame, stamp);
        Some(self.step(clock.time_us, wall_us))
    }

    /// Idle to sample mode: the first tick, on everything kept.
    fn start_samples(&mut self, wall_us: u64) -> Tick {
        if self.ending.is_some() {
            self.power_cycle();
        }
        self.clock = ClockSource::Samples;
        self.sample_ticks = 1;
        let now = self.next_now();
        self.step(now, wall_us)
    }

    /// A fresh core with the same configuration; the kept inputs stay for its first tick.
    fn power_cycle(&mut self) {
        self.fw = Firmware::new(*self.fw.config());
        self.last = None;
        self.ending = None;
    }

    fn keep(&mut self, frame: &Frame, stamp: u64) {
        if self.inbox.push((*frame, stamp)).is_err() {
            let now = self.next_now();
            self.fw.on_frame(now, frame);
        }
    }

    fn step(&mut self, now_us: u64, wall_us: u64) -> Tick {
        for (f, _) in &self.inbox {
            self.fw.on_frame(now_us, f);
        }
        let out = self.fw.tick(now_us);
        self.last = Some((now_us, wall_us));
        Tick {
            now_us,
            inbound: core::mem::take(&mut self.inbox),
            out,
        }
    }

    /// Wall time at which [`Node::poll`] has something to do, µs (None: nothing until a frame).
    pub fn deadline_us(&self) -> Option<u64> {
        match self.clock {
            ClockSource::Idle => None,
            // Not after the first sample alone: it may be a lockstep run's first tick, whose clock
            // is on its way (a host stalled between the two must not see an own tick).
            ClockSource::Samples if self.sample_ticks < 2 => None,
            ClockSource::Samples => Some(self.last.map_or(0, |(_, w)| w) + self.fallback_us),
            ClockSource::Simulation => Some(self.last_clock_wall.saturating_add(self.host_lost_us)),
        }
    }

    /// Called when no frame arrived by the deadline: ticks on the node's own clock if it is due
    /// (sample mode), or ends a simulation whose host is lost.
    pub fn poll(&mut self, wall_us: u64) -> Option<Tick> {
        let deadline = self.deadline_us()?;
        if wall_us < deadline {
            return None;
        }
        match self.clock {
            ClockSource::Idle => None,
            ClockSource::Samples => {
                let now = match self.last {
                    Some((now, wall)) => now + wall_us.saturating_sub(wall).max(self.tick_us),
                    None => 0,
                };
                Some(self.step(now, wall_us))
            }
            ClockSource::Simulation => {
                self.fw.on_clock_lost();
                let now = self.next_now();
                let tick = self.step(now, wall_us);
                self.clock = ClockSource::Idle;
                self.ending = Some(Ending::ClockLost);
                Some(tick)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{encode, HostControl, PhaseCurrent, PhaseVoltage, WireMode};
    use crate::{Config, Corner, Faults, State};

    fn node(fallback_us: u64) -> Node {
        Node::new(
            Firmware::new(Config::example()),
            1000,
            fallback_us,
            5_000_000,
        )
    }

    fn pair(k: u8) -> [Frame; 2] {
        [
            encode(
                &Message::PhaseVoltage(PhaseVoltage::default()),
                Corner::default(),
                k,
            ),
            encode(
                &Message::PhaseCurrent(PhaseCurrent::default()),
                Corner::default(),
                k,
            ),
        ]
    }

    fn host(k: u8) -> Frame {
        let m = Message::HostControl(HostControl {
            mode: WireMode::Comfort,
            enable: true,
            ..HostControl::default()
        });
        encode(&m, Corner::default(), k)
    }

    fn clock(time_us: u64, end: bool, k: u8) -> Frame {
        encode(
            &Message::SimClock(SimClock { time_us, end }),
            Corner::default(),
            k,
        )
    }

    /// One lockstep tick `k` as a host sends it: HOST_CONTROL every 10 ms, the sample, the clock;
    /// the tick it stepped (on the sample for the first tick of a run, else on the clock).
    fn lockstep_tick(n: &mut Node, wall_us: u64, k: u64) -> Option<Tick> {
        let c = (k & 0x0F) as u8;
        if k.is_multiple_of(10) {
            assert!(n
                .on_frame(wall_us, &host(((k / 10) & 0x0F) as u8), 0)
                .is_none());
        }
        let [v, i] = pair(c);
        assert!(n.on_frame(wall_us, &v, 0).is_none());
        let on_sample = n.on_frame(wall_us, &i, 0);
        let on_clock = n.on_frame(wall_us, &clock(k * 1000, false, c), 0);
        match (on_sample, on_clock) {
            (Some(t), None) => Some(t),
            (None, t) => t,
            (Some(_), Some(_)) => panic!("tick {k} stepped twice"),
        }
    }

    #[test]
    fn ticks_on_samples_then_falls_back_to_its_own_clock() {
        let mut n = node(2_000);
        assert_eq!(n.poll(1_000_000), None, "no tick before any traffic");
        // The first sample is the first tick, in sample mode.
        let [v, i] = pair(0);
        assert!(n.on_frame(0, &v, 0).is_none());
        assert_eq!(
            n.on_frame(5, &i, 0).map(|t| (t.now_us, t.inbound.len())),
            Some((0, 2))
        );
        assert_eq!(n.clock(), ClockSource::Samples);
        assert_eq!(n.deadline_us(), None, "no own clock after one sample");
        // From the second sample on the own clock runs: due `fallback` after the last sample.
        let [v, i] = pair(1);
        n.on_frame(10, &v, 0);
        assert_eq!(n.on_frame(15, &i, 0).map(|t| t.now_us), Some(1000));
        assert_eq!(n.deadline_us(), Some(15 + 2_000));
        let mut n = node(2_000);
        let [v, i] = pair(0);
        n.on_frame(0, &v, 0);
        n.on_frame(5, &i, 0);
        // Fast samples: one tick per PHASE_CURRENT, 1 ms apart in firmware time.
        for k in 1..10u8 {
            let [v, i] = pair(k);
            let wall = 5 + u64::from(k) * 10;
            assert!(n.on_frame(wall, &v, 0).is_none());
            let t = n.on_frame(wall + 5, &i, 7).expect("a sample is a tick");
            assert_eq!(t.now_us, u64::from(k) * 1000);
            assert_eq!(t.inbound.len(), 2);
            assert_eq!(t.inbound[1], (i, 7), "inputs keep their stamps");
        }
        assert_eq!(n.firmware().state(), State::Standby);
        // Silence: own ticks every 2 ms of wall time; the sensor timeout (> 5 ms) trips.
        let mut tripped = None;
        for _ in 0..10 {
            let wall = n.deadline_us().expect("deadline");
            let t = n.poll(wall).expect("own tick");
            if n.firmware().state() == State::Fault {
                tripped = Some(t.now_us);
                break;
            }
        }
        // Last sample at 9 ms; own ticks at 11, 13, 15 ms: 15 − 9 > 5.
        assert_eq!(tripped, Some(15_000));
        assert!(n.firmware().faults().contains(Faults::SENSOR_TIMEOUT));
    }

    /// A lockstep host: ticks at the clock's time only, whatever the wall clock does; a host that
    /// pauses for seconds of wall time does not fault the firmware.
    #[test]
    fn simulation_clock_ticks_at_its_time_and_pauses_with_the_host() {
        let mut n = node(2_000);
        for k in 0..200u64 {
            // Wall time runs irregularly: a 3 s stall at tick 100.
            let wall = k * 400 + if k >= 100 { 3_000_000 } else { 0 };
            assert_eq!(n.poll(wall), None, "no own tick in simulation");
            let t = lockstep_tick(&mut n, wall, k).expect("the clock is a tick");
            assert_eq!(t.now_us, k * 1000);
            // Tick 0 was stepped on its sample, without the clock that followed.
            let inputs = match k {
                0 => 3,
                _ if k % 10 == 0 => 4,
                _ => 3,
            };
            assert_eq!(t.inbound.len(), inputs, "tick {k}");
            assert_eq!(t.out.len(), if k % 10 == 0 { 2 } else { 1 });
        }
        assert_eq!(n.clock(), ClockSource::Simulation);
        assert_eq!(n.simulations(), 1);
        assert_eq!(n.firmware().state(), State::Active);
        assert_eq!(n.firmware().faults(), Faults::NONE);
    }

    /// Sensor silence in simulation: detected after 5 ms of simulation time (the sixth tick),
    /// even when the ticks come microseconds apart in wall time.
    #[test]
    fn simulated_sensor_silence_trips_in_simulation_time() {
        let mut n = node(2_000);
        for k in 0..50u64 {
            lockstep_tick(&mut n, k, k);
        }
        let mut tripped = None;
        for k in 50..70u64 {
            let c = (k & 0x0F) as u8;
            if k % 10 == 0 {
                n.on_frame(k, &host(((k / 10) & 0x0F) as u8), 0);
            }
            n.on_frame(k, &clock(k * 1000, false, c), 0);
            if tripped.is_none() && n.firmware().state() == State::Fault {
                tripped = Some(k);
            }
        }
        // Last sample at 49 ms: 55 − 49 > 5.
        assert_eq!(tripped, Some(55));
        assert!(n.firmware().faults().contains(Faults::SENSOR_TIMEOUT));
    }

    #[test]
    fn a_lost_host_faults_the_core_and_ends_the_simulation() {
        let mut n = node(2_000);
        for k in 0..30u64 {
            lockstep_tick(&mut n, k * 100, k);
        }
        let last_clock = 29 * 100;
        assert_eq!(n.deadline_us(), Some(last_clock + 5_000_000));
        assert!(n.poll(last_clock + 4_999_999).is_none());
        let t = n.poll(last_clock + 5_000_000).expect("the fault tick");
        assert_eq!(t.now_us, 30_000);
        assert_eq!(n.firmware().state(), State::Fault);
        assert!(n.firmware().faults().contains(Faults::CLOCK_LOST));
        let load = t.out.last().expect("LOAD_COMMAND");
        assert_eq!(&load.data[..6], &[0; 6], "short circuit on all phases");
        assert_eq!(n.ending(), Some(Ending::ClockLost));
        assert_eq!(n.clock(), ClockSource::Idle);
        assert_eq!(n.deadline_us(), None, "nothing more until traffic");
        // A new host starts again at 0: a fresh core.
        let t = lockstep_tick(&mut n, 10_000_000, 0).expect("tick");
        assert_eq!(t.now_us, 0);
        assert_eq!(n.firmware().state(), State::Active);
        assert_eq!(n.firmware().faults(), Faults::NONE, "a fresh core");
        assert_eq!(n.simulations(), 2);
        assert_eq!(n.ending(), None);
    }

    #[test]
    fn end_of_simulation_keeps_the_core_until_the_next_run() {
        let mut n = node(2_000);
        for k in 0..40u64 {
            lockstep_tick(&mut n, k, k);
        }
        assert!(n.on_frame(50, &clock(40_000, true, 8), 0).is_none());
        assert_eq!(n.ending(), Some(Ending::EndOfSimulation));
        assert_eq!(n.firmware().state(), State::Active, "kept for the report");
        assert_eq!(n.poll(u64::MAX), None);
        // The next run's first tick: a fresh core at 0.
        let t = lockstep_tick(&mut n, 100, 0).expect("tick");
        assert_eq!((t.now_us, t.inbound.len()), (0, 3));
        assert_eq!(n.firmware().counters().frames_received, 3);
        assert_eq!(n.simulations(), 2);
    }

    /// A host stalled for seconds between the first tick's sample and its clock: no own tick
    /// meanwhile; the clock then only switches to simulation.
    #[test]
    fn a_host_stalled_before_its_first_clock_gets_no_own_tick() {
        let mut n = node(2_000);
        assert!(n.on_frame(0, &host(0), 0).is_none());
        assert!(n.on_frame(0, &pair(0)[0], 0).is_none());
        assert!(n.on_frame(0, &pair(0)[1], 0).is_some());
        assert_eq!(n.deadline_us(), None);
        assert!(n.poll(3_000_000).is_none());
        assert!(n.on_frame(3_000_000, &clock(0, false, 0), 0).is_none());
        assert_eq!(n.clock(), ClockSource::Simulation);
        let t = lockstep_tick(&mut n, 3_000_100, 1).expect("tick 1");
        assert_eq!(t.now_us, 1000);
        assert_eq!(n.simulations(), 1);
        assert_eq!(n.firmware().counters().e2e_errors, 0);
    }

    /// The first tick re-sent (a host waiting for its firmware to come up) is stepped once.
    #[test]
    fn a_repeated_tick_is_stepped_once() {
        let mut n = node(2_000);
        assert!(lockstep_tick(&mut n, 0, 0).is_some());
        assert_eq!(n.clock(), ClockSource::Simulation);
        assert!(lockstep_tick(&mut n, 100_000, 0).is_none(), "a repeat");
        let t = lockstep_tick(&mut n, 100_100, 1).expect("tick 1");
        assert_eq!(t.inbound.len(), 3, "the repeat's frames were dropped");
        assert_eq!(n.firmware().counters().e2e_errors, 0);
    }

    /// A clock going back in time is a new run; a corrupted clock is no tick but is counted.
    #[test]
    fn a_clock_back_in_time_restarts_and_a_bad_clock_is_counted() {
        let mut n = node(2_000);
        for k in 0..20u64 {
            lockstep_tick(&mut n, k, k);
        }
        let mut bad = clock(20_000, false, 4);
        bad.data[7] ^= 1;
        assert!(n.on_frame(20, &bad, 0).is_none());
        let t = n.on_frame(21, &clock(21_000, false, 5), 0).expect("tick");
        assert_eq!(
            t.inbound.len(),
            2,
            "the bad clock went in with the next tick"
        );
        // The bad CRC, and the counter skipped past it.
        assert_eq!(n.firmware().counters().e2e_errors, 2);
        let t = lockstep_tick(&mut n, 30, 0).expect("tick 0 again");
        assert_eq!(t.now_us, 0);
        assert_eq!(n.simulations(), 2);
        assert_eq!(n.firmware().counters().e2e_errors, 0, "a fresh core");
    }
}
