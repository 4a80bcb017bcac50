//! Golden candump vectors (made by `golden/gen_vectors.py` from docs/contract.md §3 alone, with an
//! independent bit-wise CRC): every frame decodes to the expected fields and re-encodes to the
//! same bytes.

use firmware::protocol::{decode, encode, CanId, Described, Frame};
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
        assert_eq!(
            Described {
                decoded: &d,
                corner: corner_id
            }
            .to_string(),
            want,
            "{line}"
        );
        assert_eq!(encode(&d.message, corner_id, d.counter), frame, "{line}");
        n += 1;
    }
    assert_eq!(n, log.lines().count());
    assert!(n >= 15);
}
