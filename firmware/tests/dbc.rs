//! `rec_damper.dbc` against the codec: every message and signal, start bit, length, scale and
//! sign, and the codec's actual bit placement.

use firmware::protocol::*;
use firmware::Corner;

#[test]
fn dbc_matches_the_codec() {
    let text =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/rec_damper.dbc")).expect("dbc file");
    let dbc = can_dbc::DBC::from_slice(&text).expect("DBC parses");
    assert_eq!(dbc.messages().len(), Kind::ALL.len());
    for kind in Kind::ALL {
        let msg = dbc
            .messages()
            .iter()
            .find(|m| m.message_name() == kind.name())
            .unwrap_or_else(|| panic!("{} missing from the DBC", kind.name()));
        let id = match msg.message_id() {
            can_dbc::MessageId::Standard(id) => u32::from(*id),
            can_dbc::MessageId::Extended(id) => panic!("{}: extended id {id}", kind.name()),
        };
        assert_eq!(id, u32::from(kind.base_id()), "{}", kind.name());
        assert_eq!(*msg.message_size(), 8);
        let specs = kind.signals();
        assert_eq!(msg.signals().len(), specs.len(), "{}", kind.name());
        for spec in specs {
            let s = msg
                .signals()
                .iter()
                .find(|s| s.name() == spec.name)
                .unwrap_or_else(|| panic!("{}.{} missing", kind.name(), spec.name));
            let tag = format!("{}.{}", kind.name(), spec.name);
            assert_eq!(*s.start_bit(), u64::from(spec.start_bit), "{tag} start bit");
            assert_eq!(*s.signal_size(), u64::from(spec.len), "{tag} length");
            assert!(
                (s.factor() - spec.factor).abs() <= 1e-12 * spec.factor.abs(),
                "{tag} factor"
            );
            assert_eq!(*s.offset(), 0.0, "{tag} offset");
            assert_eq!(
                *s.byte_order(),
                can_dbc::ByteOrder::LittleEndian,
                "{tag} byte order"
            );
            let signed = matches!(s.value_type(), can_dbc::ValueType::Signed);
            assert_eq!(signed, spec.signed, "{tag} sign");
            assert_eq!(s.unit(), spec.unit, "{tag} unit");
        }
    }
}

/// The signal table describes where the codec really puts each field.
#[test]
fn signal_table_matches_bit_placement() {
    let c = Corner::default();
    let m = Message::HostControl(HostControl {
        mode: WireMode::Blend,
        blend_weight: 200,
        body_velocity_mmps: -1234,
        enable: true,
        fault_reset: false,
    });
    let f = encode(&m, c, 9);
    let get = |name: &str| {
        Kind::HostControl
            .signals()
            .iter()
            .find(|s| s.name == name)
            .expect("signal")
            .raw(&f.data)
    };
    assert_eq!(get("Mode"), 3);
    assert_eq!(get("BlendWeight"), 200);
    assert_eq!(get("BodyVelocity"), -1234);
    assert_eq!(get("Enable"), 1);
    assert_eq!(get("FaultReset"), 0);
    assert_eq!(get("AliveCounter"), 9);
    assert_eq!(get("Crc"), i64::from(f.data[7]));
    // Every other kind: the physical values survive the table.
    let cases: [(Message, &[(&str, i64)]); 4] = [
        (
            Message::PhaseVoltage(PhaseVoltage {
                raw: [-5, 300, -32768],
                saturated: true,
            }),
            &[
                ("VoltageA", -5),
                ("VoltageB", 300),
                ("VoltageC", -32768),
                ("AdcSaturated", 1),
            ],
        ),
        (
            Message::FwStatus(FwStatus {
                state: WireState::Fault,
                faults: 0x0104,
                velocity_mmps: -77,
                load_power_half_w: 31,
            }),
            &[
                ("State", 3),
                ("FaultFlags", 0x0104),
                ("EstPistonVelocity", -77),
                ("EstLoadPower", 31),
            ],
        ),
        (
            Message::RigFeedback(RigFeedback {
                force_n: -2000,
                displacement_um: -123456,
            }),
            &[("Force", -2000), ("Displacement", -123456)],
        ),
        (
            Message::LoadCommand(LoadCommand {
                load: [
                    LoadResistance::from_raw(1),
                    LoadResistance::OPEN,
                    LoadResistance::SHORT,
                ],
                state: WireState::Active,
            }),
            &[("LoadA", 1), ("LoadB", 65535), ("LoadC", 0), ("FwState", 2)],
        ),
    ];
    for (msg, expect) in cases {
        let f = encode(&msg, c, 0);
        for (name, want) in expect {
            let spec = msg
                .kind()
                .signals()
                .iter()
                .find(|s| s.name == *name)
                .expect("signal");
            assert_eq!(spec.raw(&f.data), *want, "{:?}.{name}", msg.kind());
        }
    }
}
