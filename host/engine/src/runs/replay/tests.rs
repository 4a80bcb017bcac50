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
    let verify = |log: PathBuf| {
        let spec = crate::spec::ReplaySpec {
            log,
            verify: true,
            ..Default::default()
        };
        run(&spec.plan().expect("plan"), &ReplayOptions::default()).expect("replays")
    };
    let in_order = verify(write("forward.mcap", &forward));
    let out_of_order = verify(write("shuffled.mcap", &shuffled));
    assert!(in_order.streamed && !out_of_order.streamed);
    assert_eq!(in_order.ticks, 50);
    assert!(in_order.frames_compared > 0);
    assert_eq!((in_order.mismatches, out_of_order.mismatches), (0, 0));
    assert_eq!(in_order.frames_compared, out_of_order.frames_compared);
}

/// Ticks out of order are sorted in place, stable, those that share a time merged, their frames
/// in file order within each direction.
#[test]
fn ticks_sort_and_merge_in_place() {
    let frame = |b: u8| Frame::new(firmware::CanId::new(0x110).expect("id"), &[b]).expect("frame");
    let mut t = Ticks::default();
    for (time, dir, b) in [
        (3, Dir::HostToFirmware, 1),
        (3, Dir::FirmwareToHost, 2),
        (1, Dir::HostToFirmware, 3),
        (3, Dir::HostToFirmware, 4),
        (2, Dir::FirmwareToHost, 5),
        (1, Dir::FirmwareToHost, 6),
    ] {
        t.push(time, dir, frame(b));
    }
    t.finish();
    let got: Vec<(u64, Vec<u8>, Vec<u8>)> = t
        .iter()
        .map(|(time, i, o)| {
            let bytes = |fs: &[Frame]| fs.iter().map(|f| f.data[0]).collect::<Vec<u8>>();
            (time, bytes(i), bytes(o))
        })
        .collect();
    assert_eq!(
        got,
        [
            (1, vec![3], vec![6]),
            (2, vec![], vec![5]),
            (3, vec![1, 4], vec![2])
        ]
    );
    assert_eq!((t.len(), t.inbound_count(), t.outbound_count()), (3, 3, 3));
}

/// Past the limits a frame is refused and the ticks say so: a single tick of more than
/// `MAX_HELD_FRAMES` frames (a hostile log's), more than `MAX_HELD_TICKS` ticks.
#[test]
fn held_ticks_are_bounded() {
    let f = Frame::new(firmware::CanId::new(0x110).expect("id"), &[]).expect("frame");
    let mut one = Ticks::default();
    for _ in 0..MAX_HELD_FRAMES {
        one.push(7, Dir::HostToFirmware, f);
    }
    assert!(!one.full());
    one.push(7, Dir::FirmwareToHost, f);
    assert!(one.full() && one.inbound_count() + one.outbound_count() == MAX_HELD_FRAMES);
    let mut many = Ticks::default();
    for t in 0..MAX_HELD_TICKS as u64 {
        many.push(t, Dir::HostToFirmware, f);
    }
    assert!(!many.full());
    many.push(0, Dir::HostToFirmware, f);
    assert!(many.full() && many.len() == MAX_HELD_TICKS);
    // Appending (the streamed pass) keeps to them too.
    let mut joined = Ticks::default();
    let mut part = Ticks::default();
    for t in 0..1000u64 {
        part.push(t, Dir::HostToFirmware, f);
    }
    for _ in 0..MAX_HELD_TICKS / 1000 {
        joined.append(&part);
    }
    assert!(!joined.full());
    joined.append(&part);
    assert!(joined.full());
}

/// A real-time replay waits out the log's gaps: one over a minute (a clock jumped by a broken
/// or hostile timestamp) is refused before anything is sent; the first tick's time is not a
/// wait.
#[test]
fn realtime_replays_refuse_long_silences() {
    let f = Frame::new(firmware::CanId::new(0x110).expect("id"), &[]).expect("frame");
    let ticks = |times: &[u64]| {
        let mut t = Ticks::default();
        for &time in times {
            t.push(time, Dir::HostToFirmware, f);
        }
        t
    };
    let gap = bus::MAX_REALTIME_GAP_US;
    assert_eq!(
        bus::realtime_schedule(&ticks(&[u64::MAX / 2, u64::MAX / 2 + gap])),
        Ok(())
    );
    let e = bus::realtime_schedule(&ticks(&[0, 1000, 1000 + gap + 1])).expect_err("a jump");
    assert!(e.contains("jumps from 0.001000 s to 60.001001 s"), "{e}");
    assert!(bus::realtime_schedule(&ticks(&[0, u64::MAX])).is_err());
}
