//! The codec on the Cortex-M4: decodes each frame of a tape and encodes the result again, so the
//! host can compare both with the golden candump vectors (`firmware/tests/golden/`).
//!
//! Input tape: [`CODEC_MAGIC`], then records of the corner (u8) and a frame in tape form (see the
//! crate docs). Output: one text line per record, `DESCRIPTION|RE-ENCODED` where DESCRIPTION is
//! `firmware::protocol::Described` (the `.expect` file's form) and RE-ENCODED the frame's bytes
//! in hex as candump writes them (`ID#DATA`), or `error=…` for a frame that does not decode.
//! Report line: `CODEC records=… errors=… ok=…`.

#![no_std]
#![no_main]

use core::fmt::Write as _;
use cortex_m_rt::entry;
use firmware::protocol::{decode, encode, Described};
use firmware::Corner;
use firmware_cortex_m4 as m4;
use m4::{HostFile, Line, Mode, Reader, Writer, FRAME_BYTES};

/// The codec tape's first 8 bytes.
const CODEC_MAGIC: [u8; 8] = *b"RECDM4C1";

#[entry]
fn main() -> ! {
    let (Some(input), Some(output)) = (
        HostFile::open(m4::TAPE_IN, Mode::Read),
        HostFile::open(m4::TAPE_OUT, Mode::Write),
    ) else {
        m4::report!("CODEC error=cannot-open-tapes");
        m4::exit(false)
    };
    let mut input = Reader::new(input);
    let mut output = Writer::new(output);
    let mut magic = [0u8; 8];
    if !input.read_exact(&mut magic) || magic != CODEC_MAGIC {
        m4::report!("CODEC error=bad-tape-header");
        m4::exit(false)
    }
    let mut records: u32 = 0;
    let mut errors: u32 = 0;
    loop {
        let mut corner = [0u8; 1];
        let mut raw = [0u8; FRAME_BYTES];
        if !input.read_exact(&mut corner) || !input.read_exact(&mut raw) {
            break;
        }
        records += 1;
        let mut line: heapless::String<256> = heapless::String::new();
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
                for b in again.payload() {
                    let _ = write!(line, "{b:02X}");
                }
            }
            Err(()) => errors += 1,
        }
        output.put(line.as_bytes());
        output.put(b"\n");
    }
    output.flush();
    let ok = output.ok;
    Line::new("CODEC")
        .kv("records", records)
        .kv("errors", errors)
        .kv("ok", u8::from(ok))
        .print();
    m4::exit(ok)
}
