//! `recd_vehicle`'s readers (candump, ASC, BLF) on any bytes: no panic; every frame they hand
//! over is a frame (an identifier in its range, 0–8 bytes or a CAN FD length, the payload that
//! long); a candump frame at a whole microsecond written back by the candump writer reads back
//! as itself; a signal decoder of a fixed DBC decodes any of them without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use recd_fuzz::check_bus_frame as check;
use recd_vehicle::dbc::{Bits, SignalDecoder};
use recd_vehicle::write::candump_line;
use recd_vehicle::{asc, blf, candump, BusFrame};
use std::path::Path;

fuzz_target!(|bytes: &[u8]| {
    let decoder = SignalDecoder {
        name: "M.S".into(),
        id: 0x1A0,
        extended: false,
        bits: Bits {
            start_bit: 15,
            size: 16,
            little_endian: false,
            signed: true,
            float: false,
        },
        factor: 0.01,
        offset: 0.0,
        unit: "km/h".into(),
        multiplexor: Some((
            Bits {
                start_bit: 0,
                size: 4,
                little_endian: true,
                signed: false,
                float: false,
            },
            0,
        )),
    };
    let path = Path::new("fuzz");
    let mut frames = Vec::new();
    let _ = candump::for_each(path, bytes, &mut |f| {
        check(f);
        frames.push(*f);
        Ok(())
    });
    for f in frames.iter().filter(|f| f.time_ns % 1000 == 0) {
        let mut line = String::new();
        candump_line(&mut line, f, "can0");
        match candump::parse_line(line.trim_end()) {
            Ok(candump::Line::Frame(back)) => assert_eq!(back, *f, "{line}"),
            other => panic!("{line}: {other:?}"),
        }
    }
    let mut each = |f: &BusFrame| {
        check(f);
        let _ = decoder.decode(f);
        Ok(())
    };
    let _ = asc::for_each(path, bytes, &mut each);
    let _ = blf::for_each(path, bytes, &mut each);
});
