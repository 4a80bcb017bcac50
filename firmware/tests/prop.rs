//! Property tests: the codec and the fail-safe invariant under arbitrary input.

mod common;
use common::honest_host::HonestHost;
use common::*;
use firmware::driver::{ClockMode, Node};
use firmware::protocol::*;
use firmware::{Corner, Firmware, State};
use proptest::prelude::*;

fn arb_frame() -> impl Strategy<Value = Frame> {
    (0u16..0x800, 0u8..=8, any::<[u8; 8]>()).prop_map(|(id, len, data)| {
        let id = CanId::new(id).expect("11-bit");
        Frame::new(id, &data[..usize::from(len)]).expect("≤ 8")
    })
}

/// A frame on one of the firmware's own identifiers with valid CRC but arbitrary fields.
fn arb_valid_frame() -> impl Strategy<Value = Frame> {
    (
        prop::sample::select(vec![0x110u16, 0x120, 0x200, 0x220, 0x230]),
        any::<[u8; 7]>(),
    )
        .prop_map(|(id, first7)| {
            let id = CanId::new(id).expect("id");
            let mut d = [0u8; 8];
            d[..7].copy_from_slice(&first7);
            let mut c =
                firmware::crc::update(0xFF, &[(id.raw() & 0xFF) as u8, (id.raw() >> 8) as u8]);
            c = firmware::crc::update(c, &first7) ^ 0xFF;
            d[7] = c;
            Frame::new(id, &d).expect("frame")
        })
}

#[derive(Debug, Clone)]
enum Input {
    Nominal(f32),
    Frames(Vec<Frame>),
    Gap(u64),
    BusError,
}

fn arb_input() -> impl Strategy<Value = Input> {
    prop_oneof![
        4 => (-3.0f32..3.0).prop_map(Input::Nominal),
        3 => prop::collection::vec(prop_oneof![arb_frame(), arb_valid_frame()], 0..6).prop_map(Input::Frames),
        1 => (0u64..20_000).prop_map(Input::Gap),
        1 => Just(Input::BusError),
    ]
}

/// What happens on the bus of a node under test: an honest host's ticks among anything else.
#[derive(Debug, Clone)]
enum BusEvent {
    /// The honest host's next tick (lockstep: HOST_CONTROL every 10 ms, the sample, the clock;
    /// real time: the same without the clock), a fault reset in its HOST_CONTROL if `reset`.
    Tick { v_mps: f32, reset: bool },
    /// The honest host's next tick without the sample (the stage silent).
    NoSample,
    /// Any frame at all.
    Frame(Frame),
    /// A SIM_CLOCK with any time, flag and counter.
    Clock {
        time_us: u64,
        end: bool,
        counter: u8,
    },
    /// A SIM_CLOCK `back_us` before the host's time (stale, replayed), any counter.
    Stale { back_us: u64, counter: u8 },
    /// A CAN controller error.
    BusError,
    /// Wall time passes with no frame (the own clock, or the host lost).
    Silence { wall_us: u64 },
    /// The honest host starts a new run from time 0 (after its last ended, or not).
    Restart,
    /// `ticks` honest ticks in a row, HOST_CONTROL asking for a fault reset every 10th from the
    /// 400th on: long enough for the quiet time.
    Calm { ticks: u16 },
}

fn arb_bus_event() -> impl Strategy<Value = BusEvent> {
    prop_oneof![
        24 => (-1.5f32..1.5, prop::bool::weighted(0.05)).prop_map(|(v_mps, reset)| BusEvent::Tick { v_mps, reset }),
        2 => Just(BusEvent::NoSample),
        2 => prop_oneof![arb_frame(), arb_valid_frame()].prop_map(BusEvent::Frame),
        2 => (prop_oneof![Just(0u64), 0u64..2_000_000], any::<bool>(), 0u8..16)
            .prop_map(|(time_us, end, counter)| BusEvent::Clock { time_us, end, counter }),
        2 => (0u64..100_000, 0u8..16).prop_map(|(back_us, counter)| BusEvent::Stale { back_us, counter }),
        1 => Just(BusEvent::BusError),
        1 => prop_oneof![0u64..10_000, 40_000u64..200_000].prop_map(|wall_us| BusEvent::Silence { wall_us }),
        1 => Just(BusEvent::Restart),
        1 => (400u16..700).prop_map(|ticks| BusEvent::Calm { ticks }),
    ]
}

/// The events with each [`BusEvent::Calm`] spelt out as its ticks.
fn expand(events: &[(BusEvent, u64)]) -> Vec<(BusEvent, u64)> {
    let mut out = Vec::new();
    for (e, dt) in events {
        match e {
            BusEvent::Calm { ticks } => {
                for n in 0..*ticks {
                    let reset = n >= 400 && n % 10 == 5;
                    out.push((BusEvent::Tick { v_mps: 0.3, reset }, 500));
                }
            }
            other => out.push((other.clone(), *dt)),
        }
    }
    out
}

/// The fail-safe invariant of docs/contract.md §4.3 on a node fed `events`
/// ([`invariants::LatchedFaults`]: a latched fault leaves only by the fault reset and its quiet
/// time, or in simulation by a new simulation after the last one ended). Returns how often
/// faults were latched and cleared, for the caller's coverage check.
fn check_latched_faults(
    mode: ClockMode,
    events: &[(BusEvent, u64)],
) -> Result<(u32, u32), TestCaseError> {
    let mut node = Node::new(Firmware::new(config()), mode, 1000, 2_000, 50_000);
    let sim = mode == ClockMode::Simulation;
    let mut host = HonestHost::default();
    let mut wall = 0u64;
    let mut rule = invariants::LatchedFaults::new(&node);
    for (event, dt) in &expand(events) {
        wall += dt;
        let before = invariants::Before::of(&node);
        let mut frames = Vec::new();
        let mut poll = false;
        match event {
            BusEvent::Tick { v_mps, reset } => {
                frames = host.tick(Corner::default(), *v_mps, *reset, true, sim)
            }
            BusEvent::NoSample => frames = host.tick(Corner::default(), 0.0, false, false, sim),
            BusEvent::Frame(f) => frames.push(*f),
            BusEvent::Clock {
                time_us,
                end,
                counter,
            } => frames.push(encode(
                &Message::SimClock(SimClock {
                    time_us: *time_us,
                    end: *end,
                }),
                Corner::default(),
                *counter,
            )),
            BusEvent::Stale { back_us, counter } => frames.push(encode(
                &Message::SimClock(SimClock {
                    time_us: (host.k * 1000).saturating_sub(*back_us),
                    end: false,
                }),
                Corner::default(),
                *counter,
            )),
            BusEvent::BusError => {
                node.firmware_mut()
                    .on_bus_error(wall, firmware::BusError::BusOff);
                poll = true;
            }
            BusEvent::Silence { wall_us } => {
                wall += wall_us;
                poll = true;
            }
            BusEvent::Restart => host = HonestHost::default(),
            BusEvent::Calm { .. } => unreachable!("expanded"),
        }
        let mut ticks = Vec::new();
        for f in &frames {
            ticks.extend(node.on_frame(wall, f, 0));
        }
        if poll {
            ticks.extend(node.poll(wall));
        }
        rule.check(before, &node, &ticks, event)
            .map_err(TestCaseError::fail)?;
    }
    Ok((rule.latches, rule.clears))
}

/// The rule itself, on a history the fuzz target `node_sequence` found: a simulation that
/// latched faults late (E2E at 1.2 s, then its clock lost) is followed by one whose fresh core
/// latches a subset of them in its first tick (E2E, from corrupted frames kept between runs)
/// and takes a fault reset the quiet time later on its own clock, which starts again at 0. The
/// quiet time counts from that first tick, not from the last simulation's faults.
#[test]
fn the_quiet_time_starts_again_with_a_new_simulation() {
    let corrupted = Frame::new(CanId::new(0x110).expect("id"), &[0; 8]).expect("frame");
    assert!(decode(&corrupted, Corner::default()).is_err());
    let five_corrupted = (0..5).map(|_| (BusEvent::Frame(corrupted), 100));
    let mut events = vec![
        (BusEvent::Calm { ticks: 600 }, 0),
        (BusEvent::Calm { ticks: 600 }, 0),
    ];
    // E2E latched at 1.2 s; then the host goes silent: 50 ms of wall time lose the clock, the
    // simulation ends.
    events.extend(five_corrupted.clone());
    events.push((
        BusEvent::Tick {
            v_mps: 0.3,
            reset: false,
        },
        500,
    ));
    events.push((BusEvent::Silence { wall_us: 100_000 }, 0));
    // The next simulation's first tick takes in the corrupted frames kept between runs.
    events.push((BusEvent::Restart, 0));
    events.extend(five_corrupted);
    events.push((BusEvent::Calm { ticks: 600 }, 0));
    let (latches, clears) =
        check_latched_faults(ClockMode::Simulation, &events).expect("the rule holds");
    // Cleared twice: by the new simulation, then by the reset in it.
    assert!(
        latches >= 1 && clears >= 2,
        "{latches} latched, {clears} cleared"
    );
}

/// The invariant above is not vacuous: over random bus histories, faults are latched and
/// cleared by resets often, in both modes (and the check holds on each history).
#[test]
fn the_latched_fault_property_sees_latches_and_resets() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRunner};
    for mode in [ClockMode::Samples, ClockMode::Simulation] {
        let mut runner = TestRunner::new(Config::default());
        let strategy = prop::collection::vec((arb_bus_event(), 0u64..1_500), 1000..1500);
        let (mut latched_runs, mut cleared_runs) = (0, 0);
        for _ in 0..64 {
            let events = strategy.new_tree(&mut runner).expect("tree").current();
            let (latches, clears) = check_latched_faults(mode, &events).expect("the invariant");
            latched_runs += u32::from(latches > 0);
            cleared_runs += u32::from(clears > 0);
        }
        eprintln!(
            "{mode:?}: of 64 histories, {latched_runs} latched a fault, {cleared_runs} cleared one"
        );
        assert!(latched_runs >= 48, "{mode:?}: {latched_runs} of 64 latched");
        assert!(cleared_runs >= 16, "{mode:?}: {cleared_runs} of 64 cleared");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// docs/contract.md §4.5 on a real-time node: whatever arrives (clock frames of any time and
    /// flag among it), a latched fault leaves only by the fault reset and its quiet time.
    #[test]
    fn a_latched_fault_leaves_only_by_the_reset_in_real_time(
        events in prop::collection::vec((arb_bus_event(), 0u64..1_500), 1..1500),
    ) {
        check_latched_faults(ClockMode::Samples, &events)?;
    }

    /// docs/contract.md §4.5 on a lockstep node: the same, and a new simulation only after the last
    /// ended.
    #[test]
    fn a_latched_fault_leaves_only_by_the_reset_in_simulation(
        events in prop::collection::vec((arb_bus_event(), 0u64..1_500), 1..1500),
    ) {
        check_latched_faults(ClockMode::Simulation, &events)?;
    }

    #[test]
    fn decode_never_panics(frame in arb_frame(), corner in 0u8..4) {
        let _ = decode(&frame, Corner::new(corner).expect("corner"));
    }

    #[test]
    fn load_command_round_trips(a in any::<u16>(), b in any::<u16>(), c in any::<u16>(), st in 0u8..4, ctr in 0u8..16, corner in 0u8..4) {
        let corner = Corner::new(corner).expect("corner");
        let m = Message::LoadCommand(LoadCommand {
            load: [LoadResistance::from_raw(a), LoadResistance::from_raw(b), LoadResistance::from_raw(c)],
            state: WireState::from_raw(st).expect("state"),
        });
        let d = decode(&encode(&m, corner, ctr), corner).expect("decodes");
        prop_assert_eq!(d.message, m);
        prop_assert_eq!(d.counter, ctr);
    }

    #[test]
    fn sensor_and_host_frames_round_trip(raw in any::<[i16; 3]>(), sat: bool, mode in 0u8..5, w: u8, vb: i16, en: bool, rst: bool, ctr in 0u8..16) {
        let c = Corner::default();
        for m in [
            Message::PhaseVoltage(PhaseVoltage { raw, saturated: sat }),
            Message::PhaseCurrent(PhaseCurrent { raw, saturated: sat }),
            Message::HostControl(HostControl { mode: WireMode::from_raw(mode).expect("mode"), blend_weight: w, body_velocity_mmps: vb, enable: en, fault_reset: rst }),
        ] {
            let d = decode(&encode(&m, c, ctr), c).expect("decodes");
            prop_assert_eq!(d.message, m);
        }
    }

    /// Any sequence of frames, gaps and bus errors: no panic; every tick sends a decodable
    /// LOAD_COMMAND that carries the firmware's state; outside Active it is short circuit.
    #[test]
    fn never_panics_and_never_leaves_short_outside_active(inputs in prop::collection::vec(arb_input(), 1..300)) {
        let mut b = Bench::new();
        for input in inputs {
            let cmd = match input {
                Input::Nominal(v) => b.nominal(v),
                Input::Frames(frames) => b.step(&frames),
                Input::Gap(us) => { b.now_us += us; b.step(&[]) }
                Input::BusError => { b.fw.on_bus_error(b.now_us, firmware::BusError::BusOff); b.step(&[]) }
            };
            let state = b.fw.state();
            prop_assert_eq!(cmd.state, state.wire());
            if state != State::Active {
                prop_assert_eq!(cmd.load, [LoadResistance::SHORT; 3]);
            }
        }
    }

    #[test]
    fn sim_clock_round_trips(time_us in 0u64..(1 << 48), end: bool, ctr in 0u8..16, corner in 0u8..4) {
        let corner = Corner::new(corner).expect("corner");
        let m = Message::SimClock(SimClock { time_us, end });
        let f = encode(&m, corner, ctr);
        prop_assert_eq!(f.id.raw(), 0x230 + u16::from(corner.raw()));
        let d = decode(&f, corner).expect("decodes");
        prop_assert_eq!(d.message, m);
        prop_assert_eq!(d.counter, ctr);
    }

    /// The firmware on a bus, fed any mix of frames (clock frames with any time and flag among
    /// them) and polled at any wall time: no panic, and every tick's LOAD_COMMAND (its last frame)
    /// carries the state and is short circuit outside Active, whichever clock drives it.
    #[test]
    fn the_node_never_leaves_short_outside_active(
        events in prop::collection::vec(
            prop_oneof![
                3 => prop_oneof![arb_frame(), arb_valid_frame()].prop_map(Some),
                2 => (0u64..100_000, any::<bool>(), 0u8..16).prop_map(|(t, end, k)| {
                    Some(encode(&Message::SimClock(SimClock { time_us: t, end: end && t % 7 == 0 }), Corner::default(), k))
                }),
                1 => Just(None),
            ],
            1..300,
        ),
        steps in prop::collection::vec(0u64..10_000, 300),
        sim: bool,
    ) {
        let mode = if sim { ClockMode::Simulation } else { ClockMode::Samples };
        let mut node = Node::new(Firmware::new(config()), mode, 1000, 2_000, 50_000);
        let mut wall = 0u64;
        for (event, dt) in events.into_iter().zip(steps) {
            wall += dt;
            let tick = match event {
                Some(f) => node.on_frame(wall, &f, 0),
                None => node.poll(wall),
            };
            if let Some(t) = tick {
                invariants::check_tick_output(&node, &t).map_err(TestCaseError::fail)?;
            }
        }
    }

    /// Every corrupted (one bit flipped) or replayed sensor frame is counted, and so is every
    /// skip in the alive counter that dropping them causes.
    #[test]
    fn every_corrupted_or_replayed_frame_is_counted(actions in prop::collection::vec((0u8..4, 0u32..64), 1..200)) {
        let cfg = config();
        let mut fw = Firmware::new(cfg);
        let c = Corner::default();
        let mut counter = 0u8;
        let mut last_sent: Option<Frame> = None;
        let mut last_accepted: Option<u8> = None;
        let mut expected = 0u32;
        let mut t = 0u64;
        for (action, bit) in actions {
            let fresh = encode(&Message::PhaseVoltage(PhaseVoltage::from_volts([1.0, 2.0, -3.0])), c, counter);
            let frame = match (action, last_sent) {
                (1, _) => { counter = (counter + 1) & 15; let mut f = fresh; f.data[(bit / 8) as usize] ^= 1 << (bit % 8); f }
                (2, Some(prev)) => prev,
                _ => { counter = (counter + 1) & 15; fresh }
            };
            // The rule of docs/contract.md §3.4, applied to the frame as delivered.
            match decode(&frame, c) {
                Err(_) => expected += 1,
                Ok(d) => match last_accepted {
                    Some(l) if d.counter == l => expected += 1,
                    Some(l) if d.counter != (l + 1) & 15 => { expected += 1; last_accepted = Some(d.counter) }
                    _ => last_accepted = Some(d.counter),
                },
            }
            fw.on_frame(t, &frame);
            fw.tick(t);
            t += 1000;
            last_sent = Some(frame);
            prop_assert_eq!(fw.counters().e2e_errors, expected);
        }
    }
}
