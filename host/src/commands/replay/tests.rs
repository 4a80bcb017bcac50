//! The replay's unit tests: reading logs (whole or cut), candump, the streamed verification.
use super::*;

/// A log with ticks out of time order (not one `recd` wrote: its ticks only go forward)
/// cannot be verified in one pass: it is read whole and sorted, and verifies the same as
/// the same ticks in order.
#[test]
fn logs_out_of_time_order_are_read_whole() {
    use firmware::protocol::{encode, HostControl, Message, WireMode};
    use std::path::PathBuf;
    let dir = std::env::temp_dir().join(format!("recd-replay-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let corner = Corner::default();
    // HOST_CONTROL every 10 ms for 50 ms; the firmware answers with its own frames.
    let frames: Vec<(u64, Frame)> = (0..5u8)
        .map(|k| {
            let hc = Message::HostControl(HostControl {
                mode: WireMode::Comfort,
                blend_weight: 128,
                body_velocity_mmps: 0,
                enable: true,
                fault_reset: false,
            });
            (u64::from(k) * 10_000, encode(&hc, corner, k))
        })
        .collect();
    let mut fw = Firmware::new(RunParams::default().firmware_config(corner));
    let mut ticks: Vec<(u64, Vec<Frame>, Vec<Frame>)> = Vec::new();
    for t_us in (0..50_000u64).step_by(1000) {
        let inbound: Vec<Frame> = frames
            .iter()
            .filter(|(t, _)| *t == t_us)
            .map(|(_, f)| *f)
            .collect();
        let out = fw.step(t_us, &inbound);
        ticks.push((t_us, inbound, out.to_vec()));
    }
    let write = |name: &str, order: &[usize]| {
        let path = dir.join(name);
        let file = std::fs::File::create(&path).expect("create");
        let mut w = crate::log::mcap_stream::McapStream::new(file, "test", 1 << 20).expect("new");
        let schema = w
            .add_schema("recd/CanFrame", "ros1msg", b"")
            .expect("schema");
        let inb = w
            .add_channel(schema, "/can/host_to_firmware", "ros1")
            .expect("ch");
        let outb = w
            .add_channel(schema, "/can/firmware_to_host", "ros1")
            .expect("ch");
        for &k in order {
            let (t_us, inbound, outbound) = &ticks[k];
            for (ch, fs) in [(inb, inbound), (outb, outbound)] {
                for f in fs {
                    w.message(ch, 0, t_us * 1000, t_us * 1000, |b| ros1::can_frame(b, f))
                        .expect("message");
                }
            }
        }
        w.finish().expect("finish");
        path
    };
    let forward: Vec<usize> = (0..ticks.len()).collect();
    let mut shuffled = forward.clone();
    shuffled.swap(10, 30);
    shuffled.swap(3, 44);
    let args = |log: PathBuf| ReplayArgs::verify_json(&log, &[]).expect("arguments");
    let in_order = run(&args(write("forward.mcap", &forward))).expect("replays");
    let out_of_order = run(&args(write("shuffled.mcap", &shuffled))).expect("replays");
    assert!(in_order.streamed && !out_of_order.streamed);
    assert_eq!(in_order.ticks, 50);
    assert!(in_order.frames_compared > 0);
    assert_eq!((in_order.mismatches, out_of_order.mismatches), (0, 0));
    assert_eq!(in_order.frames_compared, out_of_order.frames_compared);
}
