//! Properties of the readers and writers: any frame written as candump or ASC reads back as
//! itself, and no bytes at all, however hostile, make a reader panic or read past its bounds.

use proptest::prelude::*;
use recd_vehicle::write::{asc_header, asc_line, candump_line, ASC_FOOTER};
use recd_vehicle::{asc, blf, candump, BusFrame, LogError};
use std::path::Path;

fn frame() -> impl Strategy<Value = BusFrame> {
    (
        0u64..4_000_000_000_000_000_000,
        any::<bool>(),
        any::<u32>(),
        prop_oneof![
            0usize..=8,
            Just(12),
            Just(16),
            Just(20),
            Just(24),
            Just(32),
            Just(48),
            Just(64)
        ],
        proptest::collection::vec(any::<u8>(), 64),
    )
        .prop_map(|(t_ns, extended, id, len, data)| {
            let id = if extended {
                id & 0x1FFF_FFFF
            } else {
                id & 0x7FF
            };
            // Whole microseconds: what candump and ASC hold.
            BusFrame::new(t_ns / 1000 * 1000, id, extended, &data[..len])
        })
}

fn collect(
    read: impl FnOnce(&mut dyn FnMut(&BusFrame) -> Result<(), LogError>) -> Result<u64, LogError>,
) -> Result<Vec<BusFrame>, LogError> {
    let mut out = Vec::new();
    read(&mut |f| {
        out.push(*f);
        Ok(())
    })?;
    Ok(out)
}

proptest! {
    #[test]
    fn candump_lines_read_back_as_the_frames(frames in proptest::collection::vec(frame(), 1..20)) {
        let mut text = String::new();
        for f in &frames {
            candump_line(&mut text, f, "can0");
        }
        let back = collect(|each| candump::for_each(Path::new("p.log"), text.as_bytes(), each))
            .expect("reads");
        prop_assert_eq!(back, frames);
    }

    #[test]
    fn asc_lines_read_back_as_the_frames(mut frames in proptest::collection::vec(frame(), 1..20)) {
        frames.sort_by_key(|f| f.time_ns);
        let start = frames[0].time_ns;
        let mut text = asc_header(start);
        for f in &frames {
            asc_line(&mut text, f, start);
        }
        text.push_str(ASC_FOOTER);
        let back = collect(|each| asc::for_each(Path::new("p.asc"), text.as_bytes(), each))
            .expect("reads");
        prop_assert_eq!(back.len(), frames.len());
        for (a, b) in frames.iter().zip(&back) {
            prop_assert_eq!(a.time_ns - start, b.time_ns);
            prop_assert_eq!((a.id, a.extended, a.fd, a.payload()), (b.id, b.extended, b.fd, b.payload()));
        }
    }

    #[test]
    fn no_bytes_make_a_reader_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let _ = collect(|each| candump::for_each(Path::new("x"), bytes.as_slice(), each));
        let _ = collect(|each| asc::for_each(Path::new("x"), bytes.as_slice(), each));
        let mut blf_bytes = b"LOGG\x90\x00\x00\x00".to_vec();
        blf_bytes.resize(144, 0);
        blf_bytes.extend_from_slice(&bytes);
        let _ = collect(|each| blf::for_each(Path::new("x"), blf_bytes.as_slice(), each));
    }

    #[test]
    fn damaged_blf_objects_are_errors_not_panics(
        size in 16u32..4096,
        kind in prop_oneof![Just(1u32), Just(10), Just(86), Just(100), Just(101)],
        version in 0u16..4,
        header in 0u16..64,
        body in proptest::collection::vec(any::<u8>(), 0..256),
    ) {
        let mut f = b"LOGG\x90\x00\x00\x00".to_vec();
        f.resize(144, 0);
        f.extend_from_slice(b"LOBJ");
        f.extend_from_slice(&header.to_le_bytes());
        f.extend_from_slice(&version.to_le_bytes());
        f.extend_from_slice(&size.to_le_bytes());
        f.extend_from_slice(&kind.to_le_bytes());
        f.extend_from_slice(&body);
        let _ = collect(|each| blf::for_each(Path::new("x"), f.as_slice(), each));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// An MF4 file of any bytes after a valid identification block, written by the MF4 writer
    /// and then damaged at any byte, reads to frames or an error, never a panic.
    #[test]
    fn damaged_mf4_files_are_errors_not_panics(at in 0usize..4096, value in any::<u8>(), cut in 64usize..8192) {
        use recd_vehicle::mf4::Mf4Writer;
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("t.mf4");
        let mut w = Mf4Writer::create(&path, 0, true, None).expect("create");
        for k in 0..20u64 {
            w.frame(&BusFrame::new(k * 1000, 0x100 + k as u32, k % 2 == 0, &[k as u8; 12]), false).expect("frame");
        }
        w.finish().expect("finish");
        let mut bytes = std::fs::read(&path).expect("read");
        if at < bytes.len() {
            bytes[at] = value;
        }
        bytes.truncate(cut.min(bytes.len()));
        std::fs::write(&path, &bytes).expect("write");
        let file = std::fs::File::open(&path).expect("open");
        let _ = recd_vehicle::mf4_read::for_each(&path, file, &mut |f| {
            assert!(usize::from(f.len) <= 64 && (f.extended || f.id <= 0x7FF), "{f:?}");
            Ok(())
        });
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A DBC of any text, or a real one cut anywhere or with a byte changed, parses or is an
    /// error naming the file, never a panic; a signal looked up in what parses is found or
    /// refused by name.
    #[test]
    fn hostile_dbcs_are_errors_not_panics(
        junk in proptest::collection::vec(any::<u8>(), 0..512),
        cut in 0usize..600,
        at in 0usize..600,
        value in any::<u8>(),
    ) {
        let dir = tempfile::tempdir().expect("dir");
        let real = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: ESP\n\nBO_ 416 ESP_Speed: 8 ESP\n SG_ Page M : 0|4@1+ (1,0) [0|15] \"\" ESP\n SG_ VehicleSpeed m0 : 15|16@0+ (0.01,0) [0|655.35] \"km/h\" ESP\n";
        let mut damaged = real.as_bytes().to_vec();
        if at < damaged.len() {
            damaged[at] = value;
        }
        damaged.truncate(cut);
        for (name, bytes) in [("junk.dbc", junk), ("damaged.dbc", damaged)] {
            let path = dir.path().join(name);
            std::fs::write(&path, &bytes).expect("write");
            match recd_vehicle::dbc::parse(&path) {
                Ok(dbc) => {
                    let _ = recd_vehicle::dbc::SignalDecoder::new(&dbc, &path, "ESP_Speed.VehicleSpeed");
                }
                Err(e) => prop_assert!(e.to_string().contains(name), "{e}"),
            }
        }
    }
}
