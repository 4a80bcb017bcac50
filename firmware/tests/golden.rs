//! Golden candump vectors (made by `golden/gen_vectors.py` from SPEC §3 alone, with an
//! independent bit-wise CRC): every frame decodes to the expected fields and re-encodes to the
//! same bytes.

use firmware::protocol::{decode, encode, CanId, Frame, Message};
use firmware::Corner;

fn parse_candump(line: &str) -> Frame {
    let mut parts = line.split_whitespace();
    let _ts = parts.next().expect("timestamp");
    let _iface = parts.next().expect("interface");
    let (id, data) = parts
        .next()
        .expect("frame")
        .split_once('#')
        .expect("id#data");
    let id = CanId::new(u16::from_str_radix(id, 16).expect("hex id")).expect("11-bit");
    let bytes: Vec<u8> = (0..data.len() / 2)
        .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).expect("hex byte"))
        .collect();
    Frame::new(id, &bytes).expect("≤ 8 bytes")
}

fn describe(m: &Message, corner: u8, counter: u8) -> String {
    let b = |x: bool| u8::from(x);
    let body = match m {
        Message::LoadCommand(c) => format!(
            "LOAD_COMMAND load_raw={:?} state={}",
            c.load.map(|r| r.raw()),
            c.state as u8
        ),
        Message::PhaseVoltage(v) => {
            format!("PHASE_VOLTAGE raw={:?} saturated={}", v.raw, b(v.saturated))
        }
        Message::PhaseCurrent(i) => {
            format!("PHASE_CURRENT raw={:?} saturated={}", i.raw, b(i.saturated))
        }
        Message::HostControl(h) => format!(
            "HOST_CONTROL mode={} blend_weight={} body_velocity_mmps={} enable={} fault_reset={}",
            h.mode as u8,
            h.blend_weight,
            h.body_velocity_mmps,
            b(h.enable),
            b(h.fault_reset)
        ),
        Message::FwStatus(s) => format!(
            "FW_STATUS state={} faults={} velocity_mmps={} load_power_half_w={}",
            s.state as u8, s.faults, s.velocity_mmps, s.load_power_half_w
        ),
        Message::StageStatus(s) => format!(
            "STAGE_STATUS coil_temp_decidegc={} dc_link_decivolt={} hardware_short={}",
            s.coil_temp_decidegc,
            s.dc_link_decivolt,
            b(s.hardware_short)
        ),
        Message::RigSetpoint(r) => format!(
            "RIG_SETPOINT displacement_um={} velocity_mmps={}",
            r.displacement_um, r.velocity_mmps
        ),
        Message::RigFeedback(r) => format!(
            "RIG_FEEDBACK force_n={} displacement_um={}",
            r.force_n, r.displacement_um
        ),
        Message::SimClock(c) => format!("SIM_CLOCK time_us={} end={}", c.time_us, b(c.end)),
    };
    format!("corner={corner} {body} counter={counter}")
}

#[test]
fn golden_vectors_decode_and_reencode() {
    let log = include_str!("golden/vectors.log");
    let expect = include_str!("golden/vectors.expect");
    let mut n = 0;
    for (line, want) in log.lines().zip(expect.lines()) {
        let frame = parse_candump(line);
        let corner: u8 = want
            .strip_prefix("corner=")
            .and_then(|r| r.split(' ').next())
            .and_then(|c| c.parse().ok())
            .expect("corner");
        let corner_id = Corner::new(corner).expect("corner");
        let d = decode(&frame, corner_id).unwrap_or_else(|e| panic!("{line}: {e:?}"));
        assert_eq!(describe(&d.message, corner, d.counter), want, "{line}");
        assert_eq!(encode(&d.message, corner_id, d.counter), frame, "{line}");
        n += 1;
    }
    assert_eq!(n, log.lines().count());
    assert!(n >= 15);
}
