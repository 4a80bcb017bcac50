//! A `firmware::driver::Node`, in either clock mode, fed any sequence of frames (any identifier,
//! length and data; frames with a valid CRC and arbitrary fields; an honest host's ticks), wall
//! time, polls and bus errors. After every call: the tick's last frame is a LOAD_COMMAND that
//! decodes, carries the core's state and is short circuit outside Active; and a latched fault
//! leaves only by a fault reset taken in with the clearing tick, the quiet time after the faults
//! last grew, or (simulation) by a new simulation after the last one ended. The rules are
//! `firmware/tests/common/invariants.rs`, which the property tests use too.
#![no_main]

#[path = "../../firmware/tests/common/honest_host.rs"]
mod honest_host;
#[path = "../../firmware/tests/common/invariants.rs"]
mod invariants;

use honest_host::HonestHost;

use firmware::driver::{ClockMode, Node};
use firmware::protocol::{encode, Message, SimClock};
use firmware::{BusError, CanId, Config, Corner, Firmware, Frame};
use libfuzzer_sys::{arbitrary, fuzz_target};

#[derive(Debug, arbitrary::Arbitrary)]
struct Input {
    simulation: bool,
    steps: Vec<Step>,
}

#[derive(Debug, arbitrary::Arbitrary)]
struct Step {
    /// Wall time that passes before the event, µs.
    dt_us: u16,
    event: Event,
}

#[derive(Debug, Clone, Copy, arbitrary::Arbitrary)]
enum Event {
    /// Any frame at all: an 11-bit identifier, any length field, any data.
    Frame { id: u16, len: u8, data: [u8; 8] },
    /// A frame on one of the firmware's input identifiers with a valid CRC and any fields.
    Valid { which: u8, first7: [u8; 7] },
    /// The honest host's next tick (lockstep: with its clock), a fault reset if `reset`.
    Tick { v_cmps: i8, reset: bool },
    /// The honest host's next tick without the stage's sample.
    NoSample,
    /// A SIM_CLOCK with any time, flag and counter.
    Clock {
        time_us: u32,
        end: bool,
        counter: u8,
    },
    /// A SIM_CLOCK `back_us` before the honest host's time.
    Stale { back_us: u16, counter: u8 },
    /// A CAN controller error, then a poll.
    BusError,
    /// Wall time passes with no frame, then a poll.
    Silence { wall_us: u32 },
    /// A poll now.
    Poll,
    /// The honest host starts again from time 0.
    Restart,
    /// 400 + `extra` honest ticks, 0.5 ms of wall time apart, a fault reset every 10th from the
    /// 400th: long enough for the quiet time.
    Calm { extra: u8 },
}

/// A frame on an input identifier of corner `c` with its CRC right.
fn valid(c: Corner, which: u8, first7: [u8; 7]) -> Frame {
    let base = [0x110u16, 0x120, 0x200, 0x220, 0x230][usize::from(which % 5)];
    let id = CanId::new(base + u16::from(c.raw())).expect("11-bit");
    let mut d = [0u8; 8];
    d[..7].copy_from_slice(&first7);
    let crc = firmware::crc::update(0xFF, &[(id.raw() & 0xFF) as u8, (id.raw() >> 8) as u8]);
    d[7] = firmware::crc::update(crc, &first7) ^ 0xFF;
    Frame::new(id, &d).expect("8 bytes")
}

struct Run {
    node: Node,
    rule: invariants::LatchedFaults,
    host: HonestHost,
    wall_us: u64,
}

impl Run {
    /// One call of the node (a frame, or a poll) and the checks after it.
    fn call(&mut self, frame: Option<&Frame>, event: &Event) {
        let before = invariants::Before::of(&self.node);
        let tick = match frame {
            Some(f) => self.node.on_frame(self.wall_us, f, self.wall_us),
            None => self.node.poll(self.wall_us),
        };
        if let Some(t) = &tick {
            if let Err(why) = invariants::check_tick_output(&self.node, t) {
                panic!("{why}");
            }
        }
        if let Err(why) = self.rule.check(before, &self.node, tick.as_slice(), event) {
            panic!("{why}");
        }
    }

    fn event(&mut self, event: Event) {
        let c = self.node.firmware().config().corner;
        let sim = self.node.mode() == ClockMode::Simulation;
        let frames = match event {
            Event::Frame { id, len, data } => {
                let id = CanId::new(id & 0x7FF).expect("11-bit");
                vec![Frame { id, len, data }]
            }
            Event::Valid { which, first7 } => vec![valid(c, which, first7)],
            Event::Tick { v_cmps, reset } => {
                self.host
                    .tick(c, f32::from(v_cmps) * 0.02, reset, true, sim)
            }
            Event::NoSample => self.host.tick(c, 0.0, false, false, sim),
            Event::Clock {
                time_us,
                end,
                counter,
            } => {
                let m = Message::SimClock(SimClock {
                    time_us: u64::from(time_us),
                    end,
                });
                vec![encode(&m, c, counter)]
            }
            Event::Stale { back_us, counter } => {
                let m = Message::SimClock(SimClock {
                    time_us: (self.host.k * 1000).saturating_sub(u64::from(back_us)),
                    end: false,
                });
                vec![encode(&m, c, counter)]
            }
            Event::BusError => {
                self.node
                    .firmware_mut()
                    .on_bus_error(self.wall_us, BusError::BusOff);
                return self.call(None, &event);
            }
            Event::Silence { wall_us } => {
                self.wall_us += u64::from(wall_us);
                return self.call(None, &event);
            }
            Event::Poll => return self.call(None, &event),
            Event::Restart => {
                self.host = HonestHost::default();
                return;
            }
            Event::Calm { extra } => {
                for n in 0..400 + u32::from(extra) {
                    self.wall_us += 500;
                    let reset = n >= 400 && n % 10 == 5;
                    self.event(Event::Tick { v_cmps: 15, reset });
                }
                return;
            }
        };
        for f in &frames {
            self.call(Some(f), &event);
        }
    }
}

fuzz_target!(|input: Input| {
    let mode = if input.simulation {
        ClockMode::Simulation
    } else {
        ClockMode::Samples
    };
    let node = Node::new(Firmware::new(Config::example()), mode, 1000, 2_000, 50_000);
    let mut run = Run {
        rule: invariants::LatchedFaults::new(&node),
        node,
        host: HonestHost::default(),
        wall_us: 0,
    };
    for step in input.steps {
        run.wall_us += u64::from(step.dt_us);
        run.event(step.event);
    }
});
