//! The firmware's clock when it runs on a bus: the stage's samples, or a lockstep simulation clock.
//!
//! A [`Node`] keeps the frames it receives and steps the core once per tick, on everything
//! received since its previous tick, all stamped with that tick's time (the in-process loop
//! does the same: `Firmware::step(t_k, frames)`). Where the ticks come from is fixed when the
//! node is made ([`ClockMode`]: `recd firmware --lockstep` or not) and no frame changes it: a
//! safety core whose time base a frame on the bus could switch would be one stray frame away
//! from a power cycle.
//!
//! - **Samples** (real time: a bench, `recd sim --realtime`; the only mode of a build without
//!   the `sim-clock` feature). On the damper's controller the control tick is the ADC sample
//!   interrupt; on the bus, the stage's PHASE_CURRENT (the last frame of its part of the tick)
//!   marks a sample, and the node steps at `previous tick + 1 ms`. Without a sample for
//!   `fallback_us` of wall time it steps on its own clock, at `previous tick + elapsed wall
//!   time`, so silences are detected as on hardware. A SIM_CLOCK is an unexpected frame here:
//!   counted ([`crate::Counters::unexpected_frames`]) and ignored. The node never power-cycles
//!   its core: latched faults leave only by the docs/contract.md §4.3 fault reset.
//! - **Simulation** (feature `sim-clock`; a lockstep host: `recd sim`, `recd replay --bus`,
//!   `recd rig-sim` under a lockstep bench). The host ends its part of every tick with a
//!   SIM_CLOCK frame carrying the simulation time (see [`crate::protocol`]); the node steps the
//!   core at that time, on the frames kept since the last tick. Every timeout of the core
//!   (sensor, host, watchdog, E2E) therefore counts simulation time: a host that stalls in wall
//!   time pauses the firmware with it, and a run gives the same frames on a slow machine as on a
//!   fast one. Wall time is read for one thing only: a host that sends no SIM_CLOCK for
//!   `host_lost_us` is gone for good; the core then faults ([`crate::Faults::CLOCK_LOST`], short
//!   circuit) and the simulation ends ([`Ending::ClockLost`]).
//!
//! A simulation's clock is supervised as any input is ([`crate::e2e::ClockChannel`]): a clock
//! whose alive counter is out of sequence, or whose time is not after the last tick's, is an
//! E2E error, counted by the core (it goes in with the next tick's inputs), and is no tick. The
//! one exception is the host's re-sent tick (a host waiting for its firmware to come up sends
//! its first tick again, same counter, same time): that repeat and the frames kept with it are
//! dropped, so no tick is stepped twice. A clock far ahead is a tick, which the watchdog then
//! faults.
//!
//! A simulation is a power cycle of the virtual ECU, and its life is `Idle → Running →
//! Ended`: it starts with a clock at time 0 (a host's first tick), and ends with SIM_CLOCK's end
//! flag in sequence ([`Ending::EndOfSimulation`]; not a tick), or when its clock is lost. The
//! node keeps the ended run's core for its report; only then does the next clock at time 0
//! start a new simulation, on a fresh core. Inside a run nothing but the fault reset clears a
//! latched fault: not a clock back in time, not a clock at time 0, not a repeated or stale
//! frame.
//!
//! Both wall time and firmware time are arguments: still no clock is read here.

use crate::core::{Firmware, Outbox};
#[cfg(feature = "sim-clock")]
use crate::e2e::{ClockChannel, Verdict};
#[cfg(feature = "sim-clock")]
use crate::protocol::{decode, Decoded, Message, SimClock};
use crate::protocol::{Frame, Kind};

/// Frames one tick can take in (a tick has at most five: HOST_CONTROL, STAGE_STATUS,
/// PHASE_VOLTAGE, PHASE_CURRENT, SIM_CLOCK). Beyond it, a running node hands what it kept to
/// the core at once, in order of arrival (counted as usual, only not stamped with their tick);
/// a node between runs keeps the newest.
pub const INBOX_LEN: usize = 16;

/// The inputs of one tick with the stamp each was received with (the driver's choice: a kernel
/// receive time, say), in order of arrival.
pub type Inbox = heapless::Vec<(Frame, u64), INBOX_LEN>;

/// Where a node's ticks come from: fixed when it is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The stage's samples (PHASE_CURRENT), with the own-clock fallback: real time.
    Samples,
    /// A lockstep host's SIM_CLOCK: simulation time.
    #[cfg(feature = "sim-clock")]
    Simulation,
}

/// Where a node is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No tick yet: before the first sample, or (simulation) before the first clock at time 0.
    Idle,
    /// Ticking.
    Running,
    /// (Simulation) the last simulation ended; the next clock at time 0 starts a new one.
    Ended(Ending),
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
    mode: ClockMode,
    phase: Phase,
    tick_us: u64,
    fallback_us: u64,
    #[cfg(feature = "sim-clock")]
    host_lost_us: u64,
    /// Firmware time and wall time of the last tick.
    last: Option<(u64, u64)>,
    inbox: Inbox,
    /// Wall time of the last clock in sequence (simulation).
    #[cfg(feature = "sim-clock")]
    last_clock_wall: u64,
    /// The node's own view of the clock's supervision: the core's, one tick ahead (the core
    /// takes the clock frames in at its tick, in the same order).
    #[cfg(feature = "sim-clock")]
    clock_view: ClockChannel,
    simulations: u32,
}

impl Node {
    /// `mode`: where the ticks come from, for good; `tick_us`: the sample period (1000);
    /// `fallback_us`: wall time without a sample after which the node ticks on its own (samples);
    /// `host_lost_us`: wall time without SIM_CLOCK after which a lockstep host is gone
    /// (simulation).
    pub fn new(
        fw: Firmware,
        mode: ClockMode,
        tick_us: u64,
        fallback_us: u64,
        host_lost_us: u64,
    ) -> Self {
        #[cfg(not(feature = "sim-clock"))]
        let _ = host_lost_us;
        Self {
            fw,
            mode,
            phase: Phase::Idle,
            tick_us,
            fallback_us: fallback_us.max(1),
            #[cfg(feature = "sim-clock")]
            host_lost_us: host_lost_us.max(1),
            last: None,
            inbox: Inbox::new(),
            #[cfg(feature = "sim-clock")]
            last_clock_wall: 0,
            #[cfg(feature = "sim-clock")]
            clock_view: ClockChannel::new(),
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

    /// Where the ticks come from.
    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// Where the node is in its life.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// How the last simulation ended (None while one runs, or before the first).
    pub fn ending(&self) -> Option<Ending> {
        match self.phase {
            Phase::Ended(e) => Some(e),
            _ => None,
        }
    }

    /// Simulations started (each with a fresh core but the first); in sample mode, 1 once the
    /// first sample came.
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
        let kind = Kind::from_id(frame.id, self.fw.config().corner);
        if !kind.is_some_and(Kind::firmware_input) {
            // Not an input of this firmware: counted by the core at once, never a tick.
            let now = self.next_now();
            self.fw.on_frame(now, frame);
            return None;
        }
        match self.mode {
            ClockMode::Samples => self.on_sample_input(wall_us, frame, stamp, kind),
            #[cfg(feature = "sim-clock")]
            ClockMode::Simulation => self.on_simulation_input(wall_us, frame, stamp, kind),
        }
    }

    /// Sample mode: a PHASE_CURRENT is a tick; a SIM_CLOCK is not for a real-time node.
    fn on_sample_input(
        &mut self,
        wall_us: u64,
        frame: &Frame,
        stamp: u64,
        kind: Option<Kind>,
    ) -> Option<Tick> {
        if kind == Some(Kind::SimClock) {
            self.fw.on_unexpected_frame();
            return None;
        }
        self.keep(frame, stamp);
        if kind != Some(Kind::PhaseCurrent) {
            return None;
        }
        if self.phase == Phase::Idle {
            self.phase = Phase::Running;
            self.simulations = 1;
        }
        let now = self.next_now();
        Some(self.step(now, wall_us))
    }

    /// Simulation mode: everything is kept for the tick its SIM_CLOCK steps.
    #[cfg(feature = "sim-clock")]
    fn on_simulation_input(
        &mut self,
        wall_us: u64,
        frame: &Frame,
        stamp: u64,
        kind: Option<Kind>,
    ) -> Option<Tick> {
        if kind == Some(Kind::SimClock) {
            if let Ok(Decoded {
                message: Message::SimClock(clock),
                counter,
            }) = decode(frame, self.fw.config().corner)
            {
                return self.on_clock(wall_us, frame, stamp, clock, counter);
            }
            // A corrupted clock carries no time: the core counts it with the next tick's inputs.
        }
        self.keep(frame, stamp);
        None
    }

    #[cfg(feature = "sim-clock")]
    fn on_clock(
        &mut self,
        wall_us: u64,
        frame: &Frame,
        stamp: u64,
        clock: SimClock,
        counter: u8,
    ) -> Option<Tick> {
        match (self.phase, clock.end, clock.time_us) {
            // A new simulation: the first clock at time 0, once the last one (if any) ended.
            (Phase::Idle | Phase::Ended(_), false, 0) => {
                if self.phase != Phase::Idle {
                    self.power_cycle();
                }
                self.phase = Phase::Running;
                self.simulations = self.simulations.saturating_add(1);
                self.clock_view.received(counter, 0, false);
                self.last_clock_wall = wall_us;
                self.keep(frame, stamp);
                Some(self.step(0, wall_us))
            }
            // Between simulations, any other clock starts nothing.
            (Phase::Idle | Phase::Ended(_), _, _) => {
                self.fw.on_unexpected_frame();
                None
            }
            // The host's repeat of the tick just stepped: dropped with its frames.
            (Phase::Running, false, t)
                if self.last_tick_us() == Some(t)
                    && self.clock_view.last_counter() == Some(counter & 0x0F) =>
            {
                self.inbox.clear();
                self.last_clock_wall = wall_us;
                None
            }
            (Phase::Running, end, t) => {
                let verdict = self.clock_view.received(counter, t, end);
                // The core sees the clock at its next tick and counts what the view counted.
                self.keep(frame, stamp);
                if !verdict.accept() {
                    return None;
                }
                self.last_clock_wall = wall_us;
                if end {
                    self.inbox.clear();
                    self.phase = Phase::Ended(Ending::EndOfSimulation);
                    return None;
                }
                debug_assert!(matches!(verdict, Verdict::Good | Verdict::Skipped));
                Some(self.step(t, wall_us))
            }
        }
    }

    /// A fresh core with the same configuration, a fresh view of the clock; the kept inputs stay
    /// for its first tick.
    #[cfg(feature = "sim-clock")]
    fn power_cycle(&mut self) {
        self.fw = Firmware::new(*self.fw.config());
        self.clock_view = ClockChannel::new();
        self.last = None;
    }

    fn keep(&mut self, frame: &Frame, stamp: u64) {
        if !self.inbox.is_full() {
            let _ = self.inbox.push((*frame, stamp));
            return;
        }
        if self.phase == Phase::Running {
            // More than a tick holds: the core takes everything at once, in order of arrival.
            let now = self.next_now();
            for (f, _) in &self.inbox {
                self.fw.on_frame(now, f);
            }
            self.inbox.clear();
            self.fw.on_frame(now, frame);
        } else {
            // Between runs only the newest frames can be the next first tick's.
            self.inbox.remove(0);
            self.fw.on_unexpected_frame();
            let _ = self.inbox.push((*frame, stamp));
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
        if self.phase != Phase::Running {
            return None;
        }
        match self.mode {
            ClockMode::Samples => Some(self.last.map_or(0, |(_, w)| w) + self.fallback_us),
            #[cfg(feature = "sim-clock")]
            ClockMode::Simulation => Some(self.last_clock_wall.saturating_add(self.host_lost_us)),
        }
    }

    /// Called when no frame arrived by the deadline: ticks on the node's own clock if it is due
    /// (samples), or ends a simulation whose host is lost.
    pub fn poll(&mut self, wall_us: u64) -> Option<Tick> {
        let deadline = self.deadline_us()?;
        if wall_us < deadline {
            return None;
        }
        match self.mode {
            ClockMode::Samples => {
                let now = match self.last {
                    Some((now, wall)) => now + wall_us.saturating_sub(wall).max(self.tick_us),
                    None => 0,
                };
                Some(self.step(now, wall_us))
            }
            #[cfg(feature = "sim-clock")]
            ClockMode::Simulation => {
                self.fw.on_clock_lost();
                let now = self.next_now();
                let tick = self.step(now, wall_us);
                self.phase = Phase::Ended(Ending::ClockLost);
                Some(tick)
            }
        }
    }
}

#[cfg(all(test, feature = "sim-clock"))]
mod tests {
    use super::*;
    use crate::core::BusError;
    use crate::protocol::{encode, HostControl, Message, PhaseCurrent, PhaseVoltage, WireMode};
    use crate::{Config, Corner, Faults, State};

    fn node(mode: ClockMode, fallback_us: u64) -> Node {
        Node::new(
            Firmware::new(Config::example()),
            mode,
            1000,
            fallback_us,
            5_000_000,
        )
    }

    fn sim_node() -> Node {
        node(ClockMode::Simulation, 2_000)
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

    fn host_with(k: u8, fault_reset: bool) -> Frame {
        let m = Message::HostControl(HostControl {
            mode: WireMode::Comfort,
            enable: true,
            fault_reset,
            ..HostControl::default()
        });
        encode(&m, Corner::default(), k)
    }

    fn host(k: u8) -> Frame {
        host_with(k, false)
    }

    fn clock(time_us: u64, end: bool, k: u8) -> Frame {
        encode(
            &Message::SimClock(SimClock { time_us, end }),
            Corner::default(),
            k,
        )
    }

    /// One lockstep tick `k` as a host sends it: HOST_CONTROL every 10 ms, the sample, the clock
    /// (counters from `k`); the tick it stepped, always on the clock.
    fn lockstep_tick(n: &mut Node, wall_us: u64, k: u64) -> Option<Tick> {
        let c = (k & 0x0F) as u8;
        if k.is_multiple_of(10) {
            assert!(n
                .on_frame(wall_us, &host(((k / 10) & 0x0F) as u8), 0)
                .is_none());
        }
        let [v, i] = pair(c);
        assert!(n.on_frame(wall_us, &v, 0).is_none());
        assert!(n.on_frame(wall_us, &i, 0).is_none(), "a sample is no tick");
        n.on_frame(wall_us, &clock(k * 1000, false, c), 0)
    }

    fn latched(n: &Node) -> Faults {
        n.firmware().faults().faults_only()
    }

    #[test]
    fn ticks_on_samples_then_falls_back_to_its_own_clock() {
        let mut n = node(ClockMode::Samples, 2_000);
        assert_eq!(n.poll(1_000_000), None, "no tick before any traffic");
        assert_eq!(n.deadline_us(), None);
        // The first sample is the first tick; the own clock runs from it.
        let [v, i] = pair(0);
        assert!(n.on_frame(0, &v, 0).is_none());
        assert_eq!(
            n.on_frame(5, &i, 0).map(|t| (t.now_us, t.inbound.len())),
            Some((0, 2))
        );
        assert_eq!(n.phase(), Phase::Running);
        assert_eq!(n.deadline_us(), Some(5 + 2_000));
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

    /// The defect of issue 21: on a real-time node a stray SIM_CLOCK (one at time 0 included)
    /// switched it to simulation, power-cycled the core and so cleared a latched bus-off fault;
    /// after the host-lost time the samples brought it back to Active. Now the clock is counted
    /// and ignored, and the fault stays until the reset.
    #[test]
    fn a_real_time_node_ignores_clock_frames_and_keeps_its_faults() {
        let mut n = node(ClockMode::Samples, 2_000);
        let mut wall = 0;
        let sample = |n: &mut Node, k: u64, wall: u64| {
            if k.is_multiple_of(10) {
                n.on_frame(wall, &host(((k / 10) & 0x0F) as u8), 0);
            }
            let [v, i] = pair((k & 0x0F) as u8);
            n.on_frame(wall, &v, 0);
            n.on_frame(wall, &i, 0).expect("a sample is a tick")
        };
        for k in 0..20 {
            sample(&mut n, k, wall);
            wall += 1000;
        }
        assert_eq!(n.firmware().state(), State::Active);
        n.firmware_mut().on_bus_error(wall, BusError::BusOff);
        for k in 20..30 {
            sample(&mut n, k, wall);
            wall += 1000;
        }
        assert_eq!(latched(&n), Faults::BUS);
        let unexpected = n.firmware().counters().unexpected_frames;
        for (t, end, c) in [
            (0, false, 0),
            (5_000, false, 1),
            (0, true, 2),
            (0, false, 3),
        ] {
            assert!(n.on_frame(wall, &clock(t, end, c), 0).is_none());
        }
        assert_eq!(n.firmware().counters().unexpected_frames, unexpected + 4);
        assert_eq!(n.firmware().counters().e2e_errors, 0, "not supervised");
        assert_eq!(n.mode(), ClockMode::Samples);
        // Long after any host-lost time, the samples go on: still faulted, never Active.
        wall += 60_000_000;
        for k in 30..700 {
            let t = sample(&mut n, k, wall);
            assert_eq!(&t.out.last().expect("load").data[..6], &[0; 6]);
            wall += 1000;
        }
        assert_eq!(n.firmware().state(), State::Fault);
        assert_eq!(latched(&n), Faults::BUS);
        assert_eq!(n.simulations(), 1);
    }

    /// A lockstep host: ticks at the clock's time only, whatever the wall clock does; a host that
    /// pauses for seconds of wall time does not fault the firmware.
    #[test]
    fn simulation_clock_ticks_at_its_time_and_pauses_with_the_host() {
        let mut n = sim_node();
        for k in 0..200u64 {
            // Wall time runs irregularly: a 3 s stall at tick 100.
            let wall = k * 400 + if k >= 100 { 3_000_000 } else { 0 };
            assert_eq!(n.poll(wall), None, "no own tick in simulation");
            let t = lockstep_tick(&mut n, wall, k).expect("the clock is a tick");
            assert_eq!(t.now_us, k * 1000);
            let inputs = if k % 10 == 0 { 4 } else { 3 };
            assert_eq!(t.inbound.len(), inputs, "tick {k}");
            assert_eq!(t.out.len(), if k % 10 == 0 { 2 } else { 1 });
        }
        assert_eq!(n.phase(), Phase::Running);
        assert_eq!(n.simulations(), 1);
        assert_eq!(n.firmware().state(), State::Active);
        assert_eq!(n.firmware().faults(), Faults::NONE);
        assert_eq!(n.firmware().counters().e2e_errors, 0);
    }

    /// Sensor silence in simulation: detected after 5 ms of simulation time (the sixth tick),
    /// even when the ticks come microseconds apart in wall time.
    #[test]
    fn simulated_sensor_silence_trips_in_simulation_time() {
        let mut n = sim_node();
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
        let mut n = sim_node();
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
        assert_eq!(n.deadline_us(), None, "nothing more until traffic");
        // The lost host's late clock starts nothing.
        assert!(n
            .on_frame(10_000_000, &clock(31_000, false, 15), 0)
            .is_none());
        assert_eq!(n.ending(), Some(Ending::ClockLost));
        // A new host starts again at 0: a new simulation, a fresh core.
        let t = lockstep_tick(&mut n, 10_000_000, 0).expect("tick");
        assert_eq!(t.now_us, 0);
        assert_eq!(n.firmware().state(), State::Active);
        assert_eq!(n.firmware().faults(), Faults::NONE, "a fresh core");
        assert_eq!(n.simulations(), 2);
        assert_eq!(n.ending(), None);
    }

    #[test]
    fn end_of_simulation_keeps_the_core_until_the_next_run() {
        let mut n = sim_node();
        for k in 0..40u64 {
            lockstep_tick(&mut n, k, k);
        }
        assert!(n.on_frame(50, &clock(40_000, true, 8), 0).is_none());
        assert_eq!(n.ending(), Some(Ending::EndOfSimulation));
        assert_eq!(n.firmware().state(), State::Active, "kept for the report");
        assert_eq!(n.poll(u64::MAX), None);
        // The next run's first tick: a fresh core at 0.
        let t = lockstep_tick(&mut n, 100, 0).expect("tick");
        assert_eq!((t.now_us, t.inbound.len()), (0, 4));
        assert_eq!(n.firmware().counters().frames_received, 4);
        assert_eq!(n.simulations(), 2);
    }

    /// An end flag out of sequence (a stale or forged one) ends nothing: counted, no tick.
    #[test]
    fn an_end_flag_out_of_sequence_is_an_error_not_an_ending() {
        let mut n = sim_node();
        for k in 0..20u64 {
            lockstep_tick(&mut n, k, k);
        }
        // Counter 3 repeats tick 19's; counter 1 is older (Δ = 14).
        assert!(n.on_frame(20, &clock(20_000, true, 3), 0).is_none());
        assert!(n.on_frame(20, &clock(20_000, true, 1), 0).is_none());
        assert_eq!(n.ending(), None);
        // Tick 20's clock (counter 4) is Δ = 3 from the stale 1 the channel followed: used.
        let t = lockstep_tick(&mut n, 21, 20).expect("tick 20");
        assert_eq!(
            t.inbound.len(),
            6,
            "the two end flags went in with the tick"
        );
        assert_eq!(n.firmware().counters().e2e_errors, 3);
        assert_eq!(n.firmware().faults(), Faults::NONE);
    }

    /// A host stalled for seconds before its first clock: nothing ticks meanwhile.
    #[test]
    fn nothing_ticks_before_the_first_clock() {
        let mut n = sim_node();
        assert!(n.on_frame(0, &host(0), 0).is_none());
        assert!(n.on_frame(0, &pair(0)[0], 0).is_none());
        assert!(n.on_frame(0, &pair(0)[1], 0).is_none());
        assert_eq!(n.deadline_us(), None);
        assert!(n.poll(3_000_000).is_none());
        let t = n
            .on_frame(3_000_000, &clock(0, false, 0), 0)
            .expect("tick 0");
        assert_eq!((t.now_us, t.inbound.len()), (0, 4));
        let t = lockstep_tick(&mut n, 3_000_100, 1).expect("tick 1");
        assert_eq!(t.now_us, 1000);
        assert_eq!(n.simulations(), 1);
        assert_eq!(n.firmware().counters().e2e_errors, 0);
    }

    /// A simulation starts at time 0 only: a clock mid-way (a host that was not there from the
    /// start) starts nothing.
    #[test]
    fn a_simulation_starts_at_time_zero_only() {
        let mut n = sim_node();
        assert!(n.on_frame(0, &clock(5_000, false, 5), 0).is_none());
        assert_eq!(n.phase(), Phase::Idle);
        assert_eq!(n.firmware().counters().unexpected_frames, 1);
        assert!(lockstep_tick(&mut n, 1, 0).is_some());
    }

    /// The first tick re-sent (a host waiting for its firmware to come up) is stepped once.
    #[test]
    fn a_repeated_tick_is_stepped_once() {
        let mut n = sim_node();
        assert!(lockstep_tick(&mut n, 0, 0).is_some());
        assert!(lockstep_tick(&mut n, 100_000, 0).is_none(), "a repeat");
        let t = lockstep_tick(&mut n, 100_100, 1).expect("tick 1");
        assert_eq!(t.inbound.len(), 3, "the repeat's frames were dropped");
        assert_eq!(n.firmware().counters().e2e_errors, 0);
    }

    /// The defect of issue 21: one SIM_CLOCK before the last tick (stale, replayed, or a second
    /// host's time 0) power-cycled the core, clearing its latched faults, and the next ticks
    /// brought it back to Active with no fault reset. Now it is a sequence error: counted, no
    /// tick, no new simulation; the fault stays until the reset and its quiet time.
    #[test]
    fn a_clock_back_in_time_is_a_counted_error_never_a_reset() {
        let mut n = sim_node();
        for k in 0..20u64 {
            lockstep_tick(&mut n, k, k);
        }
        n.firmware_mut().on_bus_error(20, BusError::BusOff);
        lockstep_tick(&mut n, 20, 20).expect("tick 20");
        assert_eq!(latched(&n), Faults::BUS);
        // Back in time, at 0 (with the next counter, so only the time is wrong), and at the time
        // of the last tick with a new counter.
        assert!(n.on_frame(21, &clock(3_000, false, 5), 0).is_none());
        assert!(n.on_frame(21, &clock(0, false, 5), 0).is_none());
        assert!(n.on_frame(21, &clock(20_000, false, 5), 0).is_none());
        assert_eq!(n.simulations(), 1);
        assert_eq!(n.phase(), Phase::Running);
        let t = lockstep_tick(&mut n, 22, 21).expect("tick 21");
        assert_eq!(t.inbound.len(), 6, "the three went in with tick 21");
        assert_eq!(n.firmware().counters().e2e_errors, 3);
        assert_eq!(n.firmware().state(), State::Fault);
        assert_eq!(latched(&n), Faults::BUS);
        // The reset clears it only after 500 ms without a condition: the three errors are not a
        // fault (below the threshold of 5), the bus error was at 20 ms.
        let mut cleared_at = None;
        for k in 22..1000u64 {
            let c = (k & 0x0F) as u8;
            let reset = k.is_multiple_of(10);
            if reset {
                n.on_frame(k, &host_with(((k / 10) & 0x0F) as u8, true), 0);
            }
            let [v, i] = pair(c);
            n.on_frame(k, &v, 0);
            n.on_frame(k, &i, 0);
            n.on_frame(k, &clock(k * 1000, false, c), 0).expect("tick");
            if latched(&n).is_empty() {
                cleared_at = Some(k);
                break;
            }
        }
        assert_eq!(
            cleared_at,
            Some(520),
            "the first reset 500 ms after the fault"
        );
    }

    /// A clock whose alive counter is out of sequence is no tick, and its time is not used.
    #[test]
    fn a_clock_out_of_sequence_is_no_tick() {
        let mut n = sim_node();
        for k in 0..10u64 {
            lockstep_tick(&mut n, k, k);
        }
        // Δ = 6 ahead of tick 9's counter, and Δ = 0.
        assert!(n.on_frame(10, &clock(10_000, false, 15), 0).is_none());
        assert!(n.on_frame(10, &clock(11_000, false, 9), 0).is_none());
        assert_eq!(n.last_tick_us(), Some(9_000));
        // The channel follows the sender after a wrong sequence (AUTOSAR's resynchronisation):
        // the next clock after it, Δ = 2 from tick 9's (counter 11), is a tick.
        let t = n.on_frame(10, &clock(10_000, false, 11), 0).expect("tick");
        assert_eq!(t.now_us, 10_000);
        assert_eq!(n.firmware().counters().e2e_errors, 3);
    }

    /// A corrupted clock carries no time: no tick, counted with the next tick.
    #[test]
    fn a_corrupted_clock_is_counted() {
        let mut n = sim_node();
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
    }

    /// More frames than a tick holds: the kept ones go to the core at once, in order; nothing is
    /// lost or stepped twice.
    #[test]
    fn a_flood_goes_to_the_core_in_order() {
        let mut n = sim_node();
        lockstep_tick(&mut n, 0, 0).expect("tick 0");
        for _ in 0..(INBOX_LEN + 3) {
            n.on_frame(1, &pair(1)[0], 0);
        }
        let t = lockstep_tick(&mut n, 2, 1).expect("tick 1");
        let c = n.firmware().counters();
        assert_eq!(c.frames_received as usize, 4 + INBOX_LEN + 3 + 3);
        assert!(t.inbound.len() <= INBOX_LEN);
    }
}
