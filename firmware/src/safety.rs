//! Fault flags, the firmware state machine and its transition trace (docs/contract.md §4).
//!
//! One `match` on (state, event) defines every transition; each one is recorded with its time and
//! reason in a fixed ring buffer (no allocation), oldest overwritten first.

use heapless::HistoryBuffer;

/// Latched fault conditions, as named bit flags (carried in FW_STATUS bytes 1–2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Faults(u16);

impl Faults {
    /// No valid PHASE_VOLTAGE + PHASE_CURRENT for longer than the sensor timeout.
    pub const SENSOR_TIMEOUT: Faults = Faults(1 << 0);
    /// No valid HOST_CONTROL for longer than the host timeout.
    pub const HOST_TIMEOUT: Faults = Faults(1 << 1);
    /// An identifier's E2E error count reached the threshold.
    pub const E2E: Faults = Faults(1 << 2);
    /// A measurement outside what the hardware can produce (current, velocity).
    pub const IMPLAUSIBLE: Faults = Faults(1 << 3);
    /// An ADC reported saturation.
    pub const SATURATED: Faults = Faults(1 << 4);
    /// A terminal voltage above the overvoltage limit.
    pub const OVERVOLTAGE: Faults = Faults(1 << 5);
    /// Coil temperature above the limit.
    pub const OVERTEMP: Faults = Faults(1 << 6);
    /// CAN controller bus-off or error-passive.
    pub const BUS: Faults = Faults(1 << 7);
    /// The step loop missed its deadline by more than the watchdog time.
    pub const WATCHDOG: Faults = Faults(1 << 8);
    /// A lockstep host stopped announcing the simulation time (SIM_CLOCK) for longer than the
    /// driver's wall-clock bound: the simulation is gone (raised by [`crate::driver`]).
    pub const CLOCK_LOST: Faults = Faults(1 << 9);
    /// Warning only (never a fault): coil temperature above the warning level.
    pub const OVERTEMP_WARNING: Faults = Faults(1 << 15);

    /// Flags that are faults (everything but warnings).
    pub const ALL_FAULTS: Faults = Faults(0x03FF);

    /// No flag.
    pub const NONE: Faults = Faults(0);

    /// Named flags, in bit order.
    pub const NAMES: [(Faults, &'static str); 11] = [
        (Faults::SENSOR_TIMEOUT, "sensor_timeout"),
        (Faults::HOST_TIMEOUT, "host_timeout"),
        (Faults::E2E, "e2e"),
        (Faults::IMPLAUSIBLE, "implausible"),
        (Faults::SATURATED, "saturated"),
        (Faults::OVERVOLTAGE, "overvoltage"),
        (Faults::OVERTEMP, "overtemp"),
        (Faults::BUS, "bus"),
        (Faults::WATCHDOG, "watchdog"),
        (Faults::CLOCK_LOST, "clock_lost"),
        (Faults::OVERTEMP_WARNING, "overtemp_warning"),
    ];

    /// From raw bits (unknown bits are kept: they come from another firmware version).
    pub const fn from_bits(bits: u16) -> Self {
        Faults(bits)
    }

    /// Raw bits.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Whether no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether every flag of `other` is set.
    pub const fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0
    }

    /// Union.
    pub const fn union(self, other: Faults) -> Faults {
        Faults(self.0 | other.0)
    }

    /// Intersection.
    pub const fn intersection(self, other: Faults) -> Faults {
        Faults(self.0 & other.0)
    }

    /// Sets `other`'s flags.
    pub fn insert(&mut self, other: Faults) {
        self.0 |= other.0;
    }

    /// The faults only (warnings removed).
    pub const fn faults_only(self) -> Faults {
        self.intersection(Faults::ALL_FAULTS)
    }

    /// Name of the lowest set flag ("none" if empty).
    pub fn first_name(self) -> &'static str {
        self.names().next().unwrap_or("none")
    }

    /// The names of the set flags, in bit order (bits without a name, from another firmware
    /// version, are not listed).
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Faults::NAMES
            .into_iter()
            .filter(move |(f, _)| self.contains(*f) && !f.is_empty())
            .map(|(_, n)| n)
    }
}

/// The set flags' names joined with `+` (`sensor_timeout+e2e`), or `none`: the one spelling of
/// a fault set in reports and logs.
impl core::fmt::Display for Faults {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut any = false;
        for name in self.names() {
            if any {
                f.write_str("+")?;
            }
            f.write_str(name)?;
            any = true;
        }
        if !any {
            f.write_str("none")?;
        }
        Ok(())
    }
}

/// Firmware state (docs/contract.md §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum State {
    /// Waiting for the first valid sensor frames. Commands short circuit.
    #[default]
    Boot,
    /// Sensors valid, not enabled. Commands short circuit.
    Standby,
    /// Scheduling R_L. The only state that may command anything but short circuit.
    Active,
    /// A fault was detected. Commands short circuit until reset.
    Fault,
}

impl State {
    /// The wire value.
    pub const fn wire(self) -> crate::protocol::WireState {
        use crate::protocol::WireState;
        match self {
            State::Boot => WireState::Boot,
            State::Standby => WireState::Standby,
            State::Active => WireState::Active,
            State::Fault => WireState::Fault,
        }
    }
}

/// What can move the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Event {
    /// A valid PHASE_VOLTAGE + PHASE_CURRENT pair arrived.
    SensorsValid,
    /// HOST_CONTROL with enable and a mode other than standby.
    Enable,
    /// HOST_CONTROL without enable, or with mode standby.
    Disable,
    /// A fault condition (the flags that were new).
    Fault(Faults),
    /// HOST_CONTROL fault reset, with no fault condition for the quiet time.
    Reset,
}

/// The transition function: `None` means the event does not change the state.
pub const fn next_state(state: State, event: Event) -> Option<State> {
    match (state, event) {
        (State::Boot | State::Standby | State::Active, Event::Fault(_)) => Some(State::Fault),
        (State::Boot, Event::SensorsValid) => Some(State::Standby),
        (State::Standby, Event::Enable) => Some(State::Active),
        (State::Active, Event::Disable) => Some(State::Standby),
        (State::Fault, Event::Reset) => Some(State::Standby),
        (State::Boot, _) | (State::Standby, _) | (State::Active, _) | (State::Fault, _) => None,
    }
}

/// One recorded transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Transition {
    /// Firmware time, µs.
    pub time_us: u64,
    /// Before.
    pub from: State,
    /// After.
    pub to: State,
    /// Why.
    pub reason: Event,
}

/// Capacity of the transition trace.
pub const TRACE_LEN: usize = 32;

/// The state machine with its trace.
#[derive(Debug, Clone)]
pub struct StateMachine {
    state: State,
    trace: HistoryBuffer<Transition, TRACE_LEN>,
    total_transitions: u32,
}

impl Default for StateMachine {
    fn default() -> Self {
        Self::new()
    }
}

impl StateMachine {
    /// In Boot, with an empty trace.
    pub const fn new() -> Self {
        Self {
            state: State::Boot,
            trace: HistoryBuffer::new(),
            total_transitions: 0,
        }
    }

    /// The current state.
    pub const fn state(&self) -> State {
        self.state
    }

    /// Applies `event` at `time_us`; returns the transition if the state changed.
    pub fn handle(&mut self, time_us: u64, event: Event) -> Option<Transition> {
        let to = next_state(self.state, event)?;
        let t = Transition {
            time_us,
            from: self.state,
            to,
            reason: event,
        };
        self.state = to;
        self.trace.write(t);
        self.total_transitions = self.total_transitions.wrapping_add(1);
        Some(t)
    }

    /// The recorded transitions, oldest first (at most [`TRACE_LEN`]).
    pub fn trace(&self) -> impl Iterator<Item = &Transition> {
        self.trace.oldest_ordered()
    }

    /// Transitions ever made (the trace keeps the last [`TRACE_LEN`]).
    pub const fn total_transitions(&self) -> u32 {
        self.total_transitions
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(f: Faults) -> heapless::String<64> {
        let mut s = heapless::String::new();
        core::fmt::write(&mut s, format_args!("{f}")).expect("fits");
        s
    }

    /// One spelling of a fault set: names in bit order joined with `+`, `none` when empty,
    /// unnamed bits left out.
    #[test]
    fn fault_sets_print_their_names() {
        assert_eq!(shown(Faults::NONE), "none");
        assert_eq!(
            shown(Faults::E2E.union(Faults::SENSOR_TIMEOUT)),
            "sensor_timeout+e2e"
        );
        let with_warning = Faults::CLOCK_LOST.union(Faults::OVERTEMP_WARNING);
        assert_eq!(shown(with_warning), "clock_lost+overtemp_warning");
        assert_eq!(shown(with_warning.faults_only()), "clock_lost");
        assert_eq!(shown(Faults::from_bits(1 << 12)), "none");
        assert_eq!(Faults::BUS.union(Faults::E2E).first_name(), "e2e");
    }

    #[test]
    fn transitions_follow_spec() {
        let f = Event::Fault(Faults::E2E);
        assert_eq!(
            next_state(State::Boot, Event::SensorsValid),
            Some(State::Standby)
        );
        assert_eq!(next_state(State::Boot, Event::Enable), None);
        assert_eq!(
            next_state(State::Standby, Event::Enable),
            Some(State::Active)
        );
        assert_eq!(
            next_state(State::Active, Event::Disable),
            Some(State::Standby)
        );
        for s in [State::Boot, State::Standby, State::Active] {
            assert_eq!(next_state(s, f), Some(State::Fault));
        }
        assert_eq!(next_state(State::Fault, f), None);
        assert_eq!(next_state(State::Fault, Event::Enable), None);
        assert_eq!(next_state(State::Fault, Event::Reset), Some(State::Standby));
        assert_eq!(next_state(State::Active, Event::Reset), None);
    }

    #[test]
    fn trace_is_a_ring() {
        let mut sm = StateMachine::new();
        sm.handle(1, Event::SensorsValid);
        for k in 0..40u64 {
            sm.handle(10 + 2 * k, Event::Enable);
            sm.handle(11 + 2 * k, Event::Disable);
        }
        assert_eq!(sm.total_transitions(), 81);
        let times: heapless::Vec<u64, 32> = sm.trace().map(|t| t.time_us).collect();
        assert_eq!(times.len(), TRACE_LEN);
        assert_eq!(*times.last().expect("non-empty"), 89);
        assert!(times.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn flag_bits_are_the_wire_values() {
        // FW_STATUS bytes 1–2 carry these bits; tools decode them by number.
        let expected: [(Faults, u16); 11] = [
            (Faults::SENSOR_TIMEOUT, 0x0001),
            (Faults::HOST_TIMEOUT, 0x0002),
            (Faults::E2E, 0x0004),
            (Faults::IMPLAUSIBLE, 0x0008),
            (Faults::SATURATED, 0x0010),
            (Faults::OVERVOLTAGE, 0x0020),
            (Faults::OVERTEMP, 0x0040),
            (Faults::BUS, 0x0080),
            (Faults::WATCHDOG, 0x0100),
            (Faults::CLOCK_LOST, 0x0200),
            (Faults::OVERTEMP_WARNING, 0x8000),
        ];
        for (f, bits) in expected {
            assert_eq!(f.bits(), bits);
            assert_eq!(Faults::from_bits(bits), f);
        }
        // Union is idempotent and keeps both sides.
        assert_eq!(Faults::E2E.union(Faults::E2E), Faults::E2E);
        assert_eq!(Faults::E2E.union(Faults::BUS).bits(), 0x0084);
        assert_eq!(Faults::ALL_FAULTS.bits(), 0x03FF);
    }

    #[test]
    fn flags() {
        let mut f = Faults::NONE;
        f.insert(Faults::E2E);
        f.insert(Faults::OVERTEMP_WARNING);
        assert!(f.contains(Faults::E2E));
        assert_eq!(f.faults_only(), Faults::E2E);
        assert_eq!(f.first_name(), "e2e");
        assert_eq!(Faults::NONE.first_name(), "none");
    }
}
