//! `firmware::protocol::decode` on any frame, for every corner: no panic, and a frame that
//! decodes is the one encoding of its message (re-encoding the message gives the same frame,
//! which decodes to the same message and counter).
#![no_main]

use firmware::protocol::{decode, encode, Described, Kind};
use firmware::{CanId, Corner, Frame};
use libfuzzer_sys::{arbitrary, fuzz_target};

#[derive(Debug, arbitrary::Arbitrary)]
struct Input {
    id: u16,
    /// The length field as a driver may set it: any value, not only 0–8.
    len: u8,
    data: [u8; 8],
}

fuzz_target!(|input: Input| {
    assert_eq!(CanId::new(input.id).is_some(), input.id <= 0x7FF);
    let Some(id) = CanId::new(input.id & 0x7FF) else {
        unreachable!("11 bits")
    };
    // The frame as `Frame::new` makes it (0–8 bytes, the rest zero), and with the raw fields.
    let len = usize::from(input.len % 9);
    let made = Frame::new(id, &input.data[..len]).expect("at most 8 bytes");
    let raw = Frame {
        id,
        len: input.len,
        data: input.data,
    };
    assert!(raw.payload().len() <= 8);
    for frame in [made, raw] {
        for c in 0..4 {
            let corner = Corner::new(c).expect("corner");
            let kind = Kind::from_id(frame.id, corner);
            let Ok(decoded) = decode(&frame, corner) else {
                continue;
            };
            let kind = kind.expect("a frame that decodes has a kind");
            assert_eq!(decoded.message.kind(), kind);
            assert!(decoded.counter < 16);
            let again = encode(&decoded.message, corner, decoded.counter);
            assert_eq!(again, frame, "a decoded frame re-encodes to itself");
            assert_eq!(decode(&again, corner), Ok(decoded));
            let _ = format!(
                "{}",
                Described {
                    decoded: &decoded,
                    corner
                }
            );
        }
    }
});
