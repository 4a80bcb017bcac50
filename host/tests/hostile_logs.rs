//! Logs are untrusted input (issue 21): the real `recd replay` and `recd report` on hostile files
//! built here (damaged, hand-made, decompression bombs, sparse files of gigabytes that take no
//! disk): exit status 2 with the reason in the message and never a panic, the input never
//! overwritten, and the peak memory of every run under 512 MB.
//!
//! The MCAP files are made by the small writer below, an implementation of the record layout
//! of <https://mcap.dev/spec> of its own (not `recd-log`'s), so it can write what `recd` never
//! would.

mod common;

use common::{assert_bad_input, recd, s, stderr, temp_dir};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The memory every replay and report of any file stays under (issue 21).
const BOUND_BYTES: u64 = 512 << 20;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Appends a record: opcode, length, body.
fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// Channels of the hand-made logs.
const TO_FW: u16 = 1;
const FROM_FW: u16 = 2;
const PLANT: u16 = 3;

/// Magic, Header, the channels (frames both ways and the plant, as `recd` names them).
fn head() -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    let mut h = Vec::new();
    put_str(&mut h, "");
    put_str(&mut h, "hostile");
    record(&mut b, 0x01, &h);
    for (id, topic) in [
        (TO_FW, recd_engine::log::topics::HOST_TO_FIRMWARE.name),
        (FROM_FW, recd_engine::log::topics::FIRMWARE_TO_HOST.name),
        (PLANT, recd_engine::log::topics::PLANT.name),
    ] {
        let mut c = Vec::new();
        c.extend_from_slice(&id.to_le_bytes());
        c.extend_from_slice(&0u16.to_le_bytes());
        put_str(&mut c, topic);
        put_str(&mut c, "ros1");
        c.extend_from_slice(&0u32.to_le_bytes());
        record(&mut b, 0x04, &c);
    }
    b
}

/// DataEnd, Footer (no summary), magic.
fn tail(b: &mut Vec<u8>) {
    record(b, 0x0F, &0u32.to_le_bytes());
    record(b, 0x02, &[0; 20]);
    b.extend_from_slice(MAGIC);
}

/// A Message record.
fn message(out: &mut Vec<u8>, channel: u16, t_ns: u64, data: &[u8]) {
    let mut m = Vec::with_capacity(22 + data.len());
    m.extend_from_slice(&channel.to_le_bytes());
    m.extend_from_slice(&0u32.to_le_bytes());
    m.extend_from_slice(&t_ns.to_le_bytes());
    m.extend_from_slice(&t_ns.to_le_bytes());
    m.extend_from_slice(data);
    record(out, 0x05, &m);
}

/// A `recd/CanFrame` payload: identifier, DLC, eight data bytes.
fn can_frame(id: u16, dlc: u8) -> [u8; 11] {
    let mut f = [0u8; 11];
    f[..2].copy_from_slice(&id.to_le_bytes());
    f[2] = dlc;
    f
}

/// A Chunk record declaring `size` bytes of records (CRC 0: not computed), holding `data`.
fn chunk(out: &mut Vec<u8>, size: u64, compression: &str, data: &[u8]) {
    let mut c = Vec::with_capacity(40 + data.len());
    c.extend_from_slice(&[0; 16]);
    c.extend_from_slice(&size.to_le_bytes());
    c.extend_from_slice(&0u32.to_le_bytes());
    put_str(&mut c, compression);
    c.extend_from_slice(&(data.len() as u64).to_le_bytes());
    c.extend_from_slice(data);
    record(out, 0x06, &c);
}

/// `n` bytes of zeros as one zstd frame, compressed a MiB at a time: 8 GiB are a few hundred
/// kB.
fn zstd_zeros(n: u64) -> Vec<u8> {
    use std::io::Write as _;
    let mut e = zstd::stream::write::Encoder::new(Vec::new(), 1).expect("encoder");
    let mib = vec![0u8; 1 << 20];
    let mut left = n;
    while left > 0 {
        let k = left.min(1 << 20);
        e.write_all(&mib[..k as usize]).expect("compress");
        left -= k;
    }
    e.finish().expect("finish")
}

/// A file of `head()`, what `body` adds, and `tail`.
fn mcap_file(dir: &Path, name: &str, body: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let mut b = head();
    body(&mut b);
    tail(&mut b);
    let path = dir.join(name);
    std::fs::write(&path, b).expect("write");
    path
}

/// The commands that read a log, each with what it should do with a hostile one.
fn readers(log: &Path, page: &Path) -> Vec<Vec<String>> {
    let log = s(log).to_string();
    vec![
        vec!["replay".into(), log.clone()],
        vec!["replay".into(), log.clone(), "--verify".into()],
        // Reads the log whole (then fails at the bus, which does not exist).
        vec![
            "replay".into(),
            log.clone(),
            "--bus".into(),
            "recd-none0".into(),
        ],
        vec!["report".into(), log, "--out".into(), s(page).into()],
    ]
}

fn run(args: &[String]) -> Output {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    recd(&args)
}

/// Every reader of a damaged or hostile MCAP log exits 2 naming the file and the reason,
/// without a panic and without writing a page: a recd log with a byte flipped inside a chunk
/// (it was reported as cut short, exit 0 or 1), a record claiming 2^63 bytes, decompression
/// bombs (8 GiB of zeros declared as such, or as a 1 MiB chunk), an lz4 chunk (handed to a
/// fallback reader without lz4), a frame with a DLC of 9 (was cut to 8), a Message too short
/// for its header (was skipped).
#[test]
fn malformed_mcap_logs_exit_2_naming_the_reason() {
    let dir = temp_dir("hostile", "mcap");
    let good = dir.join("good.mcap");
    let o = recd(&["sim", "--duration", "2", "--log", s(&good), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut bytes = std::fs::read(&good).expect("read");
    // A byte of the compressed data of every chunk (its first block: the frames chunks and the
    // plant chunks a --verify does not decompress, but peeks into, alike).
    let mut at = MAGIC.len();
    let mut chunks = 0;
    while at + 9 <= bytes.len() && bytes[at] != 0x0F {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8 bytes"));
        if bytes[at] == 0x06 {
            // 9 of record header, 44 of chunk header ("zstd"), then into the zstd frame.
            bytes[at + 9 + 44 + 24] ^= 0x5A;
            chunks += 1;
        }
        at += 9 + usize::try_from(len).expect("length");
    }
    assert!(chunks >= 2, "{chunks} chunks");
    let damaged = dir.join("damaged.mcap");
    std::fs::write(&damaged, &bytes).expect("write");

    let bomb = zstd_zeros(8 << 30);
    assert!(bomb.len() < 1 << 20, "the bomb is {} bytes", bomb.len());
    let huge = mcap_file(&dir, "huge-length.mcap", |b| {
        b.push(0x06);
        b.extend_from_slice(&(1u64 << 63).to_le_bytes());
        b.extend_from_slice(&[0; 100]);
    });
    let bomb_declared = mcap_file(&dir, "bomb-declared.mcap", |b| {
        chunk(b, 8 << 30, "zstd", &bomb)
    });
    let bomb_hidden = mcap_file(&dir, "bomb-hidden.mcap", |b| {
        chunk(b, 1 << 20, "zstd", &bomb)
    });
    let lz4 = mcap_file(&dir, "lz4.mcap", |b| {
        let mut records = Vec::new();
        message(&mut records, TO_FW, 0, &can_frame(0x110, 2));
        chunk(b, records.len() as u64, "lz4", &records)
    });
    let dlc = mcap_file(&dir, "dlc9.mcap", |b| {
        message(b, FROM_FW, 1_000_000, &can_frame(0x100, 9))
    });
    let short = mcap_file(&dir, "short.mcap", |b| record(b, 0x05, &[1, 0, 0, 0]));

    let page = dir.join("page.html");
    for (log, reason) in [
        (&damaged, "the chunk at byte"),
        (&huge, "claims 9223372036854775808 bytes"),
        (
            &bomb_declared,
            "declares 8589934592 bytes of records, more than the 16777216",
        ),
        (
            &bomb_hidden,
            "does not decompress to the 1048576 bytes it declares",
        ),
        (&lz4, "chunk compression \"lz4\" is not supported"),
        (&dlc, "is not a CAN frame"),
        (&short, "a Message record of 4 bytes"),
    ] {
        for args in readers(log, &page) {
            if args[0] == "report" && log == &dlc {
                continue; // the report does not read frames
            }
            let o = run(&args);
            assert_bad_input(&o, &[s(log), reason]);
            assert!(!page.exists(), "{args:?} wrote a page");
        }
    }
}

/// Hostile candump logs: multi-byte characters in the data (sliced by bytes, a panic), a
/// timestamp that overflows the µs clock (silently wrapped), binary bytes, a gigabyte without a
/// newline (a sparse file: read whole, over a gigabyte of memory): exit 2 naming the line.
#[test]
fn hostile_candump_logs_exit_2_naming_the_line() {
    let dir = temp_dir("hostile", "candump");
    let good = "(1.000000) vcan0 110#0102\n";
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).expect("write");
        p
    };
    let multibyte = write(
        "multibyte.log",
        format!("{good}(1.001000) vcan0 110#0é0\n").as_bytes(),
    );
    let overflow = write(
        "overflow.log",
        format!("{good}(18446744073710.000000) vcan0 100#01\n").as_bytes(),
    );
    let binary = write("binary.log", b"(1.000000) vcan0 110#01\n\xff\xfe\x00\x01\n");
    let endless = dir.join("no-newline.log");
    std::fs::File::create(&endless)
        .and_then(|f| f.set_len(1 << 30))
        .expect("a sparse gigabyte");
    for (log, needles) in [
        (&multibyte, ["line 2", "data `0é0` is not hex"]),
        (
            &overflow,
            [
                "line 2",
                "timestamp `18446744073710.000000` is out of range",
            ],
        ),
        (&binary, ["line 2", "not text"]),
        (&endless, ["line 1", "longer than 1024 bytes"]),
    ] {
        for verify in [false, true] {
            let mut args = vec!["replay", s(log)];
            if verify {
                args.push("--verify");
            }
            let o = recd(&args);
            assert_bad_input(&o, &[&[s(log)][..], &needles[..]].concat());
        }
    }
}

/// Peak resident memory of every child reaped so far, bytes (`ru_maxrss` of
/// `RUSAGE_CHILDREN`: the largest child's, exact, taken by the kernel).
fn children_peak_bytes() -> u64 {
    let usage = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN)
        .expect("getrusage");
    u64::try_from(usage.max_rss()).expect("positive") * 1024
}

/// `n` identical frame messages (all at time `t_ns`) as one zstd chunk of at most the 16 MiB a
/// chunk may hold.
fn frames_chunk(t_ns: u64, n: usize) -> Vec<u8> {
    let mut records = Vec::with_capacity(n * 42);
    for _ in 0..n {
        message(&mut records, TO_FW, t_ns, &can_frame(0x110, 8));
    }
    let mut out = Vec::new();
    let packed = zstd::bulk::compress(&records, 1).expect("compress");
    chunk(&mut out, records.len() as u64, "zstd", &packed);
    out
}

/// The memory bound holds on the files that would take the most: bombs, a stream of chunks at
/// the size limit (1 GiB of records from a few kB), a single tick of ten million frames (past
/// what a tick may hold), 2.5 million ticks out of time order (past what a whole-file read may
/// hold), a gigabyte Attachment (skipped, never held; a sparse file), a chunk record claiming a
/// gigabyte that is there (refused, not read), a candump gigabyte without a newline. Every
/// reader of each; the peak of the largest is under 512 MB. (The report and the replay held a
/// whole MCAP or candump file: over a gigabyte on the sparse ones.)
#[test]
fn memory_stays_under_512_mb_on_any_file() {
    let dir = temp_dir("hostile", "memory");
    let bomb = zstd_zeros(8 << 30);
    let bomb = mcap_file(&dir, "bomb.mcap", |b| chunk(b, 16 << 20, "zstd", &bomb));
    let at_limit = {
        // 16 MiB of records: empty ones of an unknown opcode, the last one byte long.
        let mut records = vec![0u8; 16 << 20];
        records[(16 << 20) - 9] = 1;
        let packed = zstd::bulk::compress(&records, 1).expect("compress");
        mcap_file(&dir, "at-limit.mcap", |b| {
            for _ in 0..64 {
                chunk(b, 16 << 20, "zstd", &packed);
            }
        })
    };
    let one_tick = {
        let c = frames_chunk(1_000_000, 390_000);
        mcap_file(&dir, "one-tick.mcap", |b| {
            for _ in 0..26 {
                b.extend_from_slice(&c);
            }
        })
    };
    let backwards = mcap_file(&dir, "backwards.mcap", |b| {
        let ticks = 2_500_000u64;
        let mut records = Vec::new();
        for k in 0..ticks {
            message(
                &mut records,
                TO_FW,
                (ticks - k) * 1_000_000,
                &can_frame(0x110, 8),
            );
            if records.len() > (15 << 20) || k + 1 == ticks {
                let packed = zstd::bulk::compress(&records, 1).expect("compress");
                chunk(b, records.len() as u64, "zstd", &packed);
                records.clear();
            }
        }
    });
    // The most a whole-file read holds and sorts: 1.95 million ticks of four frames, last
    // first (the streamed --verify gives up on them and reads the log whole).
    let most = mcap_file(&dir, "most-held.mcap", |b| {
        let ticks = 1_950_000u64;
        let mut records = Vec::new();
        for k in 0..ticks {
            for _ in 0..4 {
                message(
                    &mut records,
                    TO_FW,
                    (ticks - k) * 1_000_000,
                    &can_frame(0x110, 8),
                );
            }
            if records.len() > (15 << 20) || k + 1 == ticks {
                let packed = zstd::bulk::compress(&records, 1).expect("compress");
                chunk(b, records.len() as u64, "zstd", &packed);
                records.clear();
            }
        }
    });
    let sparse = |name: &str, head_bytes: Vec<u8>, len: u64| {
        let p = dir.join(name);
        let f = std::fs::File::create(&p).expect("create");
        std::io::Write::write_all(&mut &f, &head_bytes).expect("write");
        f.set_len(len).expect("sparse");
        p
    };
    let gib = 1u64 << 30;
    let attachment = {
        let mut b = head();
        b.push(0x09);
        b.extend_from_slice(&gib.to_le_bytes());
        let start = b.len() as u64;
        sparse("attachment.mcap", b, start + gib)
    };
    let claimed = {
        let mut b = head();
        b.push(0x06);
        b.extend_from_slice(&gib.to_le_bytes());
        let start = b.len() as u64;
        sparse("claimed.mcap", b, start + gib)
    };
    let endless = sparse("endless.log", Vec::new(), gib);

    let page = dir.join("page.html");
    let mut peaks = Vec::new();
    for log in [
        &bomb,
        &at_limit,
        &one_tick,
        &backwards,
        &most,
        &attachment,
        &claimed,
        &endless,
    ] {
        for args in readers(log, &page) {
            if args[0] == "report" && log == &endless {
                continue; // the report reads MCAP logs only
            }
            let o = run(&args);
            let err = stderr(&o);
            assert!(
                matches!(o.status.code(), Some(0..=2)) && !err.contains("panicked"),
                "{args:?}: {:?} {err}",
                o.status
            );
            peaks.push((format!("{args:?}"), children_peak_bytes()));
        }
    }
    for (run, peak) in &peaks {
        eprintln!("peak so far {:>6.1} MB after {run}", *peak as f64 / 1e6);
    }
    let peak = children_peak_bytes();
    assert!(
        peak < BOUND_BYTES,
        "a reader took {:.1} MB: {peaks:#?}",
        peak as f64 / 1e6
    );
    // What the limits say, on the files that hit them.
    assert_bad_input(
        &recd(&["replay", s(&one_tick), "--verify"]),
        &["more than 8000000 frames"],
    );
    assert_bad_input(
        &recd(&["replay", s(&backwards), "--verify"]),
        &["or 2000000 ticks to hold"],
    );
    assert_bad_input(
        &recd(&["replay", s(&claimed)]),
        &["claims 1073741824 bytes"],
    );
}

/// `replay X --verify --log X` (and `./X`, a symbolic link to X, a hard link to X) is refused
/// before anything is written: exit 2 naming the file, the log unchanged. The re-run's log used
/// to truncate its own input. A report's `--out` naming its input log is refused the same way.
#[test]
fn replay_refuses_to_overwrite_its_input() {
    let dir = temp_dir("hostile", "overwrite");
    let log = dir.join("x.mcap");
    let o = recd(&["sim", "--duration", "1", "--log", s(&log), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(&log).expect("read");
    let symlink = dir.join("symlink.mcap");
    std::os::unix::fs::symlink(&log, &symlink).expect("symlink");
    let hard = dir.join("hard.mcap");
    std::fs::hard_link(&log, &hard).expect("hard link");
    for out in [
        s(&log).to_string(),
        format!("{}/./x.mcap", s(&dir)),
        s(&symlink).to_string(),
        s(&hard).to_string(),
    ] {
        let o = recd(&["replay", s(&log), "--verify", "--log", &out]);
        assert_bad_input(&o, &["--log", &out, "is the log being replayed", s(&log)]);
        assert_eq!(std::fs::read(&log).expect("read"), before, "{out}");
        let o = recd(&["report", s(&log), "--out", &out]);
        assert_bad_input(&o, &["--out", &out, "is an input of the report"]);
        assert_eq!(std::fs::read(&log).expect("read"), before, "{out}");
    }
    // Relative to the working folder too.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_recd"))
        .current_dir(&dir)
        .args(["replay", "x.mcap", "--verify", "--log", "./x.mcap"])
        .output()
        .expect("runs");
    assert_bad_input(&o, &["./x.mcap", "is the log being replayed"]);
    assert_eq!(std::fs::read(&log).expect("read"), before);
    // Another file is written as before.
    let again = dir.join("again.mcap");
    let o = recd(&["replay", s(&log), "--verify", "--json", "--log", s(&again)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::metadata(&again).expect("written").len() > 0);
}
