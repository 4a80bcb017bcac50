//! `recd_vehicle::mf4_read` (ASAM MDF 4 bus logging, the format of other people's loggers) on
//! any bytes: no panic, memory bounded by the reader's limits; every frame it hands over is a
//! frame (an identifier in its range, 0–8 bytes or a CAN FD length, the payload that long).
#![no_main]

use libfuzzer_sys::fuzz_target;
use recd_fuzz::check_bus_frame as check;
use recd_vehicle::mf4_read;
use std::io::{Seek, Write};

fuzz_target!(|bytes: &[u8]| {
    // The reader takes a file (it seeks by the blocks' links): the input as an unnamed
    // temporary file, rewound.
    let Ok(mut file) = tempfile::tempfile() else {
        return;
    };
    if file.write_all(bytes).is_err() || file.rewind().is_err() {
        return;
    }
    let _ = mf4_read::for_each(std::path::Path::new("fuzz.mf4"), file, &mut |f| {
        check(f);
        Ok(())
    });
});
