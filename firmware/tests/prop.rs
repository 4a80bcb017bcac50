//! Property tests: the codec and the fail-safe invariant under arbitrary input.

mod common;
use common::*;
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

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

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
    ) {
        let mut node = firmware::driver::Node::new(Firmware::new(config()), 1000, 2_000, 50_000);
        let mut wall = 0u64;
        for (event, dt) in events.into_iter().zip(steps) {
            wall += dt;
            let tick = match event {
                Some(f) => node.on_frame(wall, &f, 0),
                None => node.poll(wall),
            };
            if let Some(t) = tick {
                let last = t.out.last().expect("a LOAD_COMMAND every tick");
                let Ok(Decoded { message: Message::LoadCommand(cmd), .. }) = decode(last, Corner::default()) else {
                    panic!("the last frame of a tick is its LOAD_COMMAND");
                };
                let state = node.firmware().state();
                prop_assert_eq!(cmd.state, state.wire());
                if state != State::Active {
                    prop_assert_eq!(cmd.load, [LoadResistance::SHORT; 3]);
                }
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
            // The rule of SPEC §4, applied to the frame as delivered.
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
