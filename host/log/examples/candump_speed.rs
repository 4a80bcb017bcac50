//! Side-by-side: reading a candump log with [`recd_log::candump::Reader`] and with the
//! `socketcan` crate's `dump::Reader`, on the same text, in one run: the median of interleaved
//! rounds; both from the text in memory, and both from the file, line by line (as `recd replay`
//! reads it).
//!
//!     cargo run --release -p recd-log --example candump_speed -- LOG.candump [ROUNDS]
//!
//! (a log from `recd sim --cycle nedc --candump LOG.candump`). Both readers start from the bytes
//! in memory and end with every frame as a `firmware::Frame` and its time in µs, as
//! `recd replay` needs them; both check each line's UTF-8 themselves.

use firmware::{CanId, Frame};
use socketcan::dump::Reader;
use socketcan::{CanAnyFrame, EmbeddedFrame as _, Frame as _};
use std::path::Path;
use std::time::Instant;

/// `recd_log`'s own reader (what `recd replay` reads a candump log with) on `src`.
fn own(path: &Path, src: impl std::io::BufRead) -> Vec<(u64, Frame)> {
    recd_log::candump::Reader::new(path, src)
        .collect::<Result<_, _>>()
        .expect("own parser reads the log")
}

/// [`own`] straight from the file, as `recd replay` reads it.
fn own_from_file(path: &Path) -> Vec<(u64, Frame)> {
    let file = std::fs::File::open(path).expect("open");
    own(path, std::io::BufReader::with_capacity(64 << 10, file))
}

/// `socketcan::dump::Reader` on `src`, each record turned into the same `(µs, Frame)`.
fn library(src: impl std::io::Read, capacity: usize) -> Vec<(u64, Frame)> {
    let mut out = Vec::with_capacity(capacity);
    for (i, rec) in Reader::from_reader(src).enumerate() {
        let rec = rec.unwrap_or_else(|e| panic!("line {}: {e}", i + 1));
        let CanAnyFrame::Normal(f) = rec.frame else {
            panic!("line {}: not a classical data frame", i + 1);
        };
        let id = u16::try_from(f.raw_id())
            .ok()
            .filter(|_| !f.is_extended())
            .and_then(CanId::new)
            .unwrap_or_else(|| panic!("line {}: not an 11-bit identifier", i + 1));
        out.push((rec.t_us, Frame::new(id, f.data()).expect("at most 8 bytes")));
    }
    out
}

/// [`library`] straight from the file (its natural use: no copy of the whole text).
fn library_from_file(path: &Path) -> Vec<(u64, Frame)> {
    library(std::fs::File::open(path).expect("open"), 0)
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: candump_speed LOG.candump [ROUNDS]");
    let rounds: usize = args.next().map_or(7, |r| r.parse().expect("ROUNDS"));
    let path = Path::new(&path);
    let bytes = std::fs::read(path).expect("read the log");
    let reference = own(path, &bytes[..]);
    assert_eq!(
        library(&bytes[..], bytes.len() / 36),
        reference,
        "both readers give the same frames"
    );
    let mut t: [Vec<f64>; 4] = Default::default();
    for round in 0..rounds {
        // Rotate which goes first, so none always gets the warmer cache.
        for k in 0..4 {
            let which = (round + k) % 4;
            let started = Instant::now();
            let n = match which {
                0 => own(path, &bytes[..]).len(),
                1 => library(&bytes[..], bytes.len() / 36).len(),
                2 => own_from_file(path).len(),
                _ => library_from_file(path).len(),
            };
            t[which].push(started.elapsed().as_secs_f64());
            assert_eq!(n, reference.len());
        }
    }
    let [own_s, lib_s, own_file_s, lib_file_s] = t.map(|mut x| median(&mut x));
    println!(
        "{}: {} MB, {} lines, {rounds} rounds: own {:.3} s ({:.0} ns/line), socketcan::dump {:.3} s ({:.0} ns/line): the library takes {:+.1}%",
        path.display(),
        bytes.len() / 1_000_000,
        reference.len(),
        own_s,
        own_s * 1e9 / reference.len() as f64,
        lib_s,
        lib_s * 1e9 / reference.len() as f64,
        (lib_s / own_s - 1.0) * 100.0
    );
    println!(
        "  from the file: own {own_file_s:.3} s, socketcan::dump {lib_file_s:.3} s: the library takes {:+.1}%",
        (lib_file_s / own_file_s - 1.0) * 100.0
    );
}
