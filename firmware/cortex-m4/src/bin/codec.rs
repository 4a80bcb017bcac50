//! The codec on the Cortex-M4: decodes each frame of a tape and encodes the result again, so the
//! host can compare both with the golden candump vectors (`firmware/tests/golden/`).
//!
//! Tape (see the crate docs for the header): magic [`CODEC_MAGIC`], then records of the corner
//! (u8) and a frame in tape form. Output: one `C` line per record, `C DESCRIPTION|RE-ENCODED`
//! where DESCRIPTION is `firmware::protocol::Described` (the `.expect` file's form) and
//! RE-ENCODED the frame's bytes in hex as candump writes them (`ID#DATA`), or `C error=…` for a
//! frame that does not decode. Report line: `CODEC records=… errors=…` (or `CODEC error=…` for
//! a refused tape), then the end marker.

#![no_std]
#![no_main]

use core::fmt::Write as _;
use cortex_m_rt::entry;
use firmware::protocol::{decode, encode, Described};
use firmware::Corner;
use firmware_cortex_m4 as m4;
use m4::{Line, Tape, FRAME_BYTES};

/// The codec tape's first 8 bytes.
const CODEC_MAGIC: [u8; 8] = *b"RECDM4C2";

#[entry]
fn main() -> ! {
    let mut tape = match Tape::load(&CODEC_MAGIC) {
        Ok(tape) => tape,
        Err(e) => {
            Line::new("CODEC").kv("error", e.name()).end();
            m4::finish(false)
        }
    };
    let mut records: u32 = 0;
    let mut errors: u32 = 0;
    while let (Some(corner), Some(raw)) = (tape.take_array::<1>(), tape.take_array::<FRAME_BYTES>())
    {
        records += 1;
        let mut line = Line::new("C ");
        let decoded = match (Corner::new(corner[0]), m4::frame_from_tape(&raw)) {
            (Some(c), Some(frame)) => decode(&frame, c).map(|d| (c, d)).map_err(|e| {
                let _ = write!(line, "error={e:?}");
            }),
            _ => {
                let _ = write!(line, "error=BadRecord");
                Err(())
            }
        };
        match decoded {
            Ok((corner, d)) => {
                let again = encode(&d.message, corner, d.counter);
                let _ = write!(
                    line,
                    "{}|{:03X}#",
                    Described {
                        decoded: &d,
                        corner
                    },
                    again.id.raw()
                );
                line.hex(again.payload());
            }
            Err(()) => errors += 1,
        }
        line.end();
    }
    Line::new("CODEC")
        .kv("records", records)
        .kv("errors", errors)
        .end();
    m4::finish(true)
}
