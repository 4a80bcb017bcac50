//! The fail-safe invariants of docs/contract.md §4 on a `driver::Node`, checked step by step against the
//! rule, not against the core's own bookkeeping: shared by the property tests (`tests/prop.rs`)
//! and the fuzz target `fuzz/fuzz_targets/node_sequence.rs` (which includes this file by path,
//! so it uses nothing but the `firmware` crate).

use firmware::driver::{ClockMode, Node, Tick};
use firmware::protocol::{decode, Decoded, HostControl, LoadResistance, Message};
use firmware::{Faults, State};

/// A tick's output: its last frame is a LOAD_COMMAND that decodes, carries the core's state
/// after the tick, and is short circuit on all phases outside Active.
pub fn check_tick_output(node: &Node, tick: &Tick) -> Result<(), String> {
    let corner = node.firmware().config().corner;
    let Some(last) = tick.out.last() else {
        return Err(format!("the tick at {} µs sent nothing", tick.now_us));
    };
    let Ok(Decoded {
        message: Message::LoadCommand(cmd),
        ..
    }) = decode(last, corner)
    else {
        return Err(format!(
            "the last frame of the tick at {} µs is not a LOAD_COMMAND that decodes: {last:?}",
            tick.now_us
        ));
    };
    let state = node.firmware().state();
    if cmd.state != state.wire() {
        return Err(format!(
            "the LOAD_COMMAND at {} µs carries {:?}, the core is {state:?}",
            tick.now_us, cmd.state
        ));
    }
    if state != State::Active && cmd.load != [LoadResistance::SHORT; 3] {
        return Err(format!(
            "the LOAD_COMMAND at {} µs is {:?} in {state:?}, not short circuit",
            tick.now_us, cmd.load
        ));
    }
    Ok(())
}

/// Whether `tick` took in a HOST_CONTROL with the fault reset (valid CRC and fields).
pub fn took_a_reset(node: &Node, tick: &Tick) -> bool {
    let corner = node.firmware().config().corner;
    tick.inbound.iter().any(|(f, _)| {
        matches!(
            decode(f, corner),
            Ok(Decoded {
                message: Message::HostControl(HostControl {
                    fault_reset: true,
                    ..
                }),
                ..
            })
        )
    })
}

/// What [`LatchedFaults::check`] compares with: the node before a step.
#[derive(Debug, Clone, Copy)]
pub struct Before {
    faults: Faults,
    ended: bool,
    simulations: u32,
}

impl Before {
    /// The node as it is now.
    pub fn of(node: &Node) -> Self {
        Self {
            faults: node.firmware().faults().faults_only(),
            ended: node.ending().is_some(),
            simulations: node.simulations(),
        }
    }
}

/// The latched-fault rule: a latched fault leaves only by a fault reset that arrived with the
/// tick that clears it, at least the quiet time after the fault set grew last, recorded as a
/// Reset transition; in simulation, also by a new simulation (a power cycle of the virtual
/// ECU), and that only after the last one ended.
#[derive(Debug)]
pub struct LatchedFaults {
    quiet_us: u64,
    grew_at_us: Option<u64>,
    /// Steps in which faults were latched from none.
    pub latches: u32,
    /// Steps in which latched faults were cleared.
    pub clears: u32,
}

impl LatchedFaults {
    /// The rule for `node`'s configuration.
    pub fn new(node: &Node) -> Self {
        Self {
            quiet_us: u64::from(node.firmware().config().limits.reset_quiet_ms) * 1000,
            grew_at_us: None,
            latches: 0,
            clears: 0,
        }
    }

    /// One step of the node (any number of frames, polls and bus errors) that began at
    /// `before` and stepped `ticks`; `what` names the step in the error.
    pub fn check(
        &mut self,
        before: Before,
        node: &Node,
        ticks: &[Tick],
        what: &dyn core::fmt::Debug,
    ) -> Result<(), String> {
        let after = node.firmware().faults().faults_only();
        let power_cycled = node.simulations() > before.simulations;
        if power_cycled {
            // A fresh core on a clock that starts again at 0: its faults, if any, grew in its
            // first tick, whatever the last simulation's did.
            self.grew_at_us = ticks.last().filter(|_| !after.is_empty()).map(|t| t.now_us);
        } else if !before.faults.contains(after) {
            // New flags: the quiet time starts again at least there.
            self.grew_at_us = ticks.last().map(|t| t.now_us).or(self.grew_at_us);
        }
        if before.faults.is_empty() && !after.is_empty() {
            self.latches += 1;
        }
        let left = before.faults.intersection(Faults::from_bits(!after.bits()));
        if left.is_empty() {
            return Ok(());
        }
        self.clears += 1;
        if power_cycled {
            if node.mode() != ClockMode::Simulation {
                return Err(format!("a real-time node started a simulation ({what:?})"));
            }
            if !before.ended {
                return Err(format!(
                    "{left} cleared by a new simulation while one ran ({what:?})"
                ));
            }
            return Ok(());
        }
        let [tick] = ticks else {
            return Err(format!(
                "{left} cleared in a step of {} ticks ({what:?})",
                ticks.len()
            ));
        };
        if !took_a_reset(node, tick) {
            return Err(format!(
                "{left} cleared at {} µs without a fault reset ({what:?})",
                tick.now_us
            ));
        }
        let since = self
            .grew_at_us
            .map_or(u64::MAX, |t| tick.now_us.saturating_sub(t));
        if since < self.quiet_us {
            return Err(format!(
                "{left} cleared {since} µs after the faults grew ({} → {after}), quiet time {} µs \
                 ({what:?})",
                before.faults, self.quiet_us
            ));
        }
        let reset = node.firmware().transitions().any(|t| {
            t.time_us == tick.now_us
                && t.from == State::Fault
                && t.reason == firmware::safety::Event::Reset
        });
        if !reset {
            return Err(format!(
                "the clearing at {} µs is not a recorded Reset transition ({what:?})",
                tick.now_us
            ));
        }
        Ok(())
    }
}
