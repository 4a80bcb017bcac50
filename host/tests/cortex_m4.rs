//! The firmware on a microcontroller's instruction set (issue 14): `firmware/cortex-m4` built for
//! `thumbv7em-none-eabihf` and run in qemu's `mps2-an386` (Cortex-M4 with FPU).
//!
//! - the golden candump vectors decode to the `.expect` file's fields and re-encode to the same
//!   bytes on the emulated Cortex-M4, as on the host;
//! - a 20 s closed-loop log (C@35, comfort) and a log with injected faults re-run there give every
//!   logged outbound frame bit for bit (`recd replay --m4`);
//! - corrupted tapes do not crash it (no panic, no HardFault), and what it sends on them is what
//!   the host build sends on the same frames;
//! - flash, RAM, stack and instructions per tick stay within the targets;
//! - a tape with a hostile header (magic, length, checksum) is refused by the harness, and one
//!   too large for the board's memory by the host;
//! - an ELF cannot reach the host (issue 21): semihosting calls (`SYS_SYSTEM`, `SYS_OPEN`) fault
//!   and leave no trace on the host, and an ELF that hangs or floods the UART is stopped.
//!
//! What the tests need comes from `cargo xtask setup`: the `thumbv7em-none-eabihf` target
//! (rustup) and Debian's `qemu-system-arm`. Where either is missing the tests fail with one line
//! naming it and that command (`hil_tests::cortex_m4_elf`).

use firmware::protocol::{decode, Kind};
use firmware::{CanId, Config, Corner, Firmware, Frame};
use recd_engine::devices::cortex_m4::{self, M4Report};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn run(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

fn elf(name: &str) -> PathBuf {
    hil_tests::cortex_m4_elf(name)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("recd-m4-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn recd(args: &[&str]) -> Output {
    run(Command::new(env!("CARGO_BIN_EXE_recd")).args(args))
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: stdout {} stderr {}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// A golden vector's frame, read with the host's candump reader (the one `recd replay` uses).
fn parse_candump(line: &str) -> Frame {
    recd_engine::log::candump::parse_line(line)
        .unwrap_or_else(|e| panic!("{line}: {e}"))
        .1
}

#[test]
fn golden_vectors_give_the_same_bytes_on_the_cortex_m4() {
    let root = workspace();
    let log = std::fs::read_to_string(root.join("firmware/tests/golden/vectors.log")).expect("log");
    let expect =
        std::fs::read_to_string(root.join("firmware/tests/golden/vectors.expect")).expect("expect");
    let mut records = Vec::new();
    let mut wanted = Vec::new();
    for (line, want) in log.lines().zip(expect.lines()) {
        let corner: u8 = want
            .strip_prefix("corner=")
            .and_then(|r| r.split(' ').next())
            .and_then(|c| c.parse().ok())
            .expect("corner");
        let frame_text = line.split_whitespace().nth(2).expect("frame");
        records.push((corner, parse_candump(line)));
        // The .expect file's fields (from docs/contract.md §3 by an independent generator) and the
        // frame's own bytes, re-encoded.
        wanted.push(format!("{want}|{frame_text}"));
    }
    assert!(records.len() >= 15, "{} vectors", records.len());
    let got = cortex_m4::codec(&elf("codec"), &records).expect("codec runs on the Cortex-M4");
    assert_eq!(got.len(), wanted.len());
    for (g, w) in got.iter().zip(&wanted) {
        assert_eq!(g, w);
    }
}

/// `recd replay LOG --m4 replay --json`, which must compare every frame and find no mismatch.
fn rerun_on_m4(log: &Path) -> serde_json::Value {
    let elf = elf("replay");
    let out = recd(&[
        "replay",
        log.to_str().expect("utf8"),
        "--m4",
        elf.to_str().expect("utf8"),
        "--json",
    ]);
    let r = json(&out);
    assert!(
        out.status.success(),
        "replay --m4 failed ({}): {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr),
        serde_json::to_string_pretty(&r["first_mismatches"]).unwrap_or_default()
    );
    assert_eq!(r["mismatches"], 0);
    assert_eq!(r["frames_compared"], r["frames_out"]);
    r
}

fn report(r: &serde_json::Value) -> M4Report {
    serde_json::from_value(r["m4"].clone()).unwrap_or_else(|e| panic!("m4 report: {e}: {r}"))
}

/// The targets: flash ≤ 32 KiB, RAM ≤ 8 KiB with the stack, ≤ 5,000 instructions a tick.
fn assert_within_targets(m: &M4Report) {
    eprintln!("cortex_m4: {m}");
    assert!(m.flash_bytes > 4096 && m.flash_bytes <= 32 * 1024, "{m:?}");
    assert!(m.ram_bytes <= 8 * 1024, "{m:?}");
    // The painted stack was really used (the firmware core lives on it) and never reached .bss.
    assert!(m.stack_high_water_bytes > 512, "{m:?}");
    assert!(m.stack_high_water_bytes < m.stack_limit_bytes, "{m:?}");
    // SysTick counts mps2-an386's 25 MHz clock; with -icount shift=0 one instruction is 1 ns,
    // so the calibration loop must find 40 instructions per count.
    assert!(
        (m.instructions_per_count - 40.0).abs() < 0.05,
        "calibration: {} instructions per count",
        m.instructions_per_count
    );
    assert!(m.instructions_per_tick_mean > 200.0, "{m:?}");
    assert!(m.instructions_per_tick_mean <= 5000.0, "{m:?}");
    assert!(!m.tape_truncated && m.bad_frames == 0 && m.dropped_frames == 0);
}

#[test]
fn closed_loop_log_reruns_bit_for_bit_on_the_cortex_m4() {
    let dir = scratch("c35");
    let log = dir.join("c35.mcap");
    let candump = dir.join("c35.log");
    let sim = recd(&[
        "sim",
        "--road",
        "C",
        "--speed",
        "35",
        "--controller",
        "comfort",
        "--duration",
        "20",
        "--log",
        log.to_str().expect("utf8"),
        "--candump",
        candump.to_str().expect("utf8"),
        "--json",
    ]);
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    // The candump log of the same run re-runs the same (its frames sorted by kind).
    let c = rerun_on_m4(&candump);
    assert_eq!(c["format"], "candump");
    assert_eq!(c["frames_compared"], 22_000);
    let r = rerun_on_m4(&log);
    // 20,000 ticks: a LOAD_COMMAND each, and a FW_STATUS every 10 ms.
    assert_eq!(r["ticks"], 20_000);
    assert_eq!(r["frames_compared"], 22_000);
    let m = report(&r);
    assert_eq!(m.ticks, 20_000);
    assert_within_targets(&m);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn fault_logs_rerun_bit_for_bit_on_the_cortex_m4() {
    let dir = scratch("faults");
    // One log per fault (a fault latches: the firmware stays shorted until a reset, so a second
    // fault in the same run would change nothing), each with the firmware's answer in it.
    for (inject, fault) in [
        ("crc@5", "e2e"),
        ("sensor-silent@5", "sensor_timeout"),
        ("overvoltage@5", "overvoltage"),
    ] {
        let log = dir.join(format!("{inject}.mcap"));
        let sim = recd(&[
            "sim",
            "--duration",
            "20",
            "--inject",
            inject,
            "--log",
            log.to_str().expect("utf8"),
            "--json",
        ]);
        assert!(
            sim.status.success(),
            "{}",
            String::from_utf8_lossy(&sim.stderr)
        );
        let events = json(&sim)["failsafe_events"].clone();
        assert!(
            events[0]["fault"]
                .as_str()
                .is_some_and(|f| f.contains(fault)),
            "{inject}: {events}"
        );
        let r = rerun_on_m4(&log);
        eprintln!("cortex_m4: {inject}: {events}");
        assert_within_targets(&report(&r));
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A small deterministic generator (xorshift64) for the corruptions.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// The inbound ticks of a short closed-loop run, from its log.
fn logged_ticks(dir: &Path) -> Vec<(u64, Vec<Frame>)> {
    let log = dir.join("short.mcap");
    let sim = recd(&[
        "sim",
        "--duration",
        "3",
        "--log",
        log.to_str().expect("utf8"),
    ]);
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let contents = recd_engine::runs::replay::read_mcap(&log, true).expect("log reads");
    contents
        .ticks
        .iter()
        .map(|(t, inbound, _)| (t, inbound.to_vec()))
        .collect()
}

/// What the host build sends on a tape, read as the harness documents it (an independent reader
/// of the tape format): bad frames skipped, 16 frames a tick at most, a cut tick dropped.
fn host_rerun(tape: &[u8], cfg: Config) -> Vec<Vec<Frame>> {
    let mut fw = Firmware::new(cfg);
    let mut at = firmware::CONFIG_IMAGE_LEN;
    let mut out = Vec::new();
    while let Some(head) = tape.get(at..at + 9) {
        let t_us = u64::from_le_bytes(head[..8].try_into().expect("8 bytes"));
        let n = usize::from(head[8]);
        at += 9;
        let Some(raw) = tape.get(at..at + 11 * n) else {
            break;
        };
        at += 11 * n;
        let frames: Vec<Frame> = raw
            .chunks(11)
            .filter_map(|b| {
                let id = CanId::new(u16::from_le_bytes([b[0], b[1]]))?;
                Frame::new(id, b.get(3..3 + usize::from(b[2]))?)
            })
            .take(16)
            .collect();
        out.push(fw.step(t_us, &frames).to_vec());
    }
    out
}

#[test]
fn corrupted_frame_streams_do_not_crash_the_cortex_m4() {
    let dir = scratch("corrupt");
    let ticks = logged_ticks(&dir);
    let cfg = Config::example();
    let refs = || ticks.iter().map(|(t, f)| (*t, f.as_slice()));
    let (clean, n) = cortex_m4::tape(&cfg, refs());
    let body = firmware::CONFIG_IMAGE_LEN;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);

    // Payload bits flipped: the structure holds, every frame still parses.
    let mut flipped = clean.clone();
    // Identifiers past 11 bits and lengths past 8 in one frame in seven.
    let mut bad_fields = clean.clone();
    let mut at = body;
    let mut k = 0u64;
    while at + 9 <= clean.len() {
        let frames = usize::from(clean[at + 8]);
        at += 9;
        for _ in 0..frames {
            k += 1;
            // One frame in ten, and every frame of a 20 ms burst (which faults the firmware).
            if k.is_multiple_of(10) || (6000..6100).contains(&k) {
                let byte = at + 3 + (rng.next() % 8) as usize;
                flipped[byte] ^= 1 << (rng.next() % 8);
            }
            if k.is_multiple_of(7) {
                if k.is_multiple_of(14) {
                    bad_fields[at..at + 2].copy_from_slice(&0xFFFFu16.to_le_bytes());
                } else {
                    bad_fields[at + 2] = 9 + (rng.next() % 200) as u8;
                }
            }
            at += 11;
        }
    }
    // Random bytes after the header: any structure at all.
    let mut garbage = clean[..body].to_vec();
    garbage.extend((0..40_000).map(|_| rng.next() as u8));
    // A tick of 40 frames (the harness takes 16), and a tape cut inside a frame.
    let mut crowded = clean[..body].to_vec();
    crowded.extend_from_slice(&0u64.to_le_bytes());
    crowded.push(40);
    for _ in 0..40 {
        crowded.extend_from_slice(&clean[body + 9..body + 20]);
    }
    let cut = clean[..clean.len() - 5].to_vec();

    for (name, tape, structured) in [
        ("flipped payload bits", &flipped, true),
        ("bad identifiers and lengths", &bad_fields, true),
        ("random bytes", &garbage, false),
        ("a tick of 40 frames", &crowded, true),
        ("a tape cut inside a frame", &cut, true),
    ] {
        let (got, m) = cortex_m4::rerun_tape(&elf("replay"), tape, n)
            .unwrap_or_else(|e| panic!("{name}: the emulated firmware failed: {e}"));
        eprintln!(
            "cortex_m4: {name}: {} ticks, {} frames refused, {} dropped, cut: {}, stack {} B",
            m.ticks, m.bad_frames, m.dropped_frames, m.tape_truncated, m.stack_high_water_bytes
        );
        assert!(m.stack_high_water_bytes < m.stack_limit_bytes, "{name}");
        if structured {
            assert_eq!(
                got,
                host_rerun(tape, cfg),
                "{name}: the host build sends otherwise"
            );
        }
    }
    // Each corruption reached the firmware: E2E errors fault it, so it commands short circuit.
    let (got, m) = cortex_m4::rerun_tape(&elf("replay"), &flipped, n).expect("runs");
    assert_eq!(m.bad_frames, 0);
    let shorted = got.iter().flatten().any(|f| {
        Kind::from_id(f.id, Corner::default()) == Some(Kind::LoadCommand)
            && decode(f, Corner::default()).is_ok_and(|d| {
                matches!(d.message, firmware::protocol::Message::LoadCommand(c)
                    if c.load.iter().all(|r| r.raw() == 0) && c.state as u8 == 3)
            })
    });
    assert!(
        shorted,
        "no short-circuit LOAD_COMMAND in the Fault state after corrupted frames"
    );
    let (_, m) = cortex_m4::rerun_tape(&elf("replay"), &bad_fields, n).expect("runs");
    assert!(m.bad_frames > 100, "{m:?}");
    let (_, m) = cortex_m4::rerun_tape(&elf("replay"), &crowded, 1).expect("runs");
    assert_eq!((m.ticks, m.dropped_frames), (1, 24));
    let (_, m) = cortex_m4::rerun_tape(&elf("replay"), &cut, n).expect("runs");
    assert!(m.tape_truncated && m.ticks == n - 1, "{m:?}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_elf_arguments_are_refused() {
    let dir = scratch("bad-elf");
    let log = dir.join("short.mcap");
    let sim = recd(&[
        "sim",
        "--duration",
        "1",
        "--log",
        log.to_str().expect("utf8"),
    ]);
    assert!(sim.status.success());
    let missing = recd(&[
        "replay",
        log.to_str().expect("utf8"),
        "--m4",
        "/nonexistent/replay",
    ]);
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("--m4") && err.contains("cargo build"), "{err}");
    // A host binary is an ELF, but not an ARM one.
    let host_elf = recd(&[
        "replay",
        log.to_str().expect("utf8"),
        "--m4",
        env!("CARGO_BIN_EXE_recd"),
    ]);
    assert_eq!(host_elf.status.code(), Some(2));
    let err = String::from_utf8_lossy(&host_elf.stderr);
    assert!(
        err.contains("not a 32-bit") || err.contains("not an ELF file for ARM"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The `replay` tape's body of a short logged run, and its ticks.
fn short_tape() -> (Vec<u8>, u64) {
    let dir = tempfile::tempdir().expect("temp dir");
    let ticks = logged_ticks(dir.path());
    cortex_m4::tape(
        &Config::example(),
        ticks.iter().map(|(t, f)| (*t, f.as_slice())),
    )
}

fn refused(image: &[u8], n_ticks: u64) -> String {
    match cortex_m4::rerun_image(
        &elf("replay"),
        image,
        n_ticks,
        cortex_m4::time_limit(n_ticks),
    ) {
        Ok((_, m)) => panic!("a hostile tape header was accepted: {m:?}"),
        Err(e) => {
            assert!(!e.is_bad_input(), "exit 1, a failed run: {e}");
            e.to_string()
        }
    }
}

#[test]
fn hostile_tape_headers_are_refused_by_the_harness() {
    let (body, n) = short_tape();
    let good = cortex_m4::tape_image(cortex_m4::TAPE_MAGIC, &body);
    let header = cortex_m4::TAPE_HEADER_BYTES;
    let with = |at: usize, bytes: &[u8]| {
        let mut image = good.clone();
        image[at..at + bytes.len()].copy_from_slice(bytes);
        image
    };
    let region = (cortex_m4::TAPE_MAX_BYTES - header) as u32;
    for (name, image, why) in [
        ("another magic", with(0, b"RECDM4C2"), "bad-tape-magic"),
        (
            "one byte short",
            good[..good.len() - 1].to_vec(),
            "bad-tape-crc",
        ),
        (
            "a flipped body bit",
            with(header + 100, &[body[100] ^ 4]),
            "bad-tape-crc",
        ),
        ("a wrong checksum", with(12, &[!good[12]]), "bad-tape-crc"),
        // The body's length as far as the region goes (its unloaded rest is zeros: the
        // checksum fails), one byte past it, and the largest length there is: the harness
        // reads nothing past the region.
        (
            "the whole region",
            with(8, &region.to_le_bytes()),
            "bad-tape-crc",
        ),
        (
            "one byte past the region",
            with(8, &(region + 1).to_le_bytes()),
            "bad-tape-length",
        ),
        (
            "a length of 4 GiB",
            with(8, &u32::MAX.to_le_bytes()),
            "bad-tape-length",
        ),
        ("a header alone", good[..header].to_vec(), "bad-tape-crc"),
        (
            "a bad config image",
            cortex_m4::tape_image(cortex_m4::TAPE_MAGIC, &[0xA5; 40]),
            "bad-config-image",
        ),
    ] {
        let err = refused(&image, n);
        eprintln!("cortex_m4: {name}: {err}");
        assert!(
            err.contains(&format!("refused the tape: {why}")),
            "{name}: {err}"
        );
    }
    // The good image runs (the refusals above are the header's, not the run's).
    let (got, m) = cortex_m4::rerun_image(&elf("replay"), &good, n, cortex_m4::time_limit(n))
        .expect("the good tape runs");
    assert_eq!((got.len() as u64, m.ticks), (n, n));
    // A tape larger than the board's PSRAM is refused by the host before qemu starts: bad
    // input, exit status 2.
    let huge = vec![0u8; cortex_m4::TAPE_MAX_BYTES + 1];
    let err = cortex_m4::rerun_image(&elf("replay"), &huge, 1, cortex_m4::time_limit(1))
        .expect_err("too large");
    assert!(err.is_bad_input(), "exit 2, refused input: {err}");
    assert!(err.to_string().contains("16777216"), "{err}");
}

/// A tape for the `escape` binary: `op` and its argument.
fn escape_tape(op: &[u8], arg: &str) -> Vec<u8> {
    let mut body = op.to_vec();
    body.extend_from_slice(arg.as_bytes());
    body.push(0);
    cortex_m4::tape_image(cortex_m4::TAPE_MAGIC, &body)
}

fn escape(image: &[u8], limit_s: u64) -> String {
    match cortex_m4::rerun_image(
        &elf("escape"),
        image,
        1,
        std::time::Duration::from_secs(limit_s),
    ) {
        Ok((_, m)) => panic!("the escape ELF ran to a report: {m:?}"),
        Err(e) => {
            assert!(!e.is_bad_input(), "exit 1, a failed run: {e}");
            e.to_string()
        }
    }
}

/// Semihosting would let the ELF run host commands and write host files; the emulator runs
/// without it, so each attempt faults, and nothing appears on the host.
#[test]
fn semihosting_calls_cannot_reach_the_host() {
    let dir = tempfile::tempdir().expect("temp dir");
    let touched = dir.path().join("touched-by-sys-system");
    let opened = dir.path().join("written-by-sys-open");
    let system = escape(
        &escape_tape(b"ESCS", &format!("touch {}", touched.display())),
        30,
    );
    let open = escape(&escape_tape(b"ESCO", opened.to_str().expect("utf8")), 30);
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert!(left.is_empty(), "the ELF reached the host: {left:?}");
    // Each call was tried, and faulted there (not refused before it).
    assert!(
        system.contains("stopped: HARDFAULT"),
        "SYS_SYSTEM: {system}"
    );
    assert!(open.contains("stopped: HARDFAULT"), "SYS_OPEN: {open}");

    // Through `recd replay --m4`: a clear error (exit 1), and nothing in the working directory
    // qemu runs in, where the ELF tries to open and `touch` files.
    let log = dir.path().join("short.mcap");
    let sim = recd(&[
        "sim",
        "--duration",
        "1",
        "--log",
        log.to_str().expect("utf8"),
    ]);
    assert!(sim.status.success());
    let out = run(Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(["replay", "short.mcap", "--m4"])
        .arg(elf("escape"))
        .current_dir(dir.path()));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("Cortex-M4 emulator: the emulated firmware stopped: HARDFAULT"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .map(|e| e.expect("entry").file_name())
        .filter(|n| n != "short.mcap")
        .collect();
    assert!(left.is_empty(), "the ELF reached the host: {left:?}");
}

/// An ELF that never finishes, or floods its UART, is stopped: by the wall time limit, by the
/// line length bound, by the output bound.
#[test]
fn an_elf_that_hangs_or_floods_is_stopped() {
    let err = escape(&escape_tape(b"ESCH", ""), 2);
    assert!(err.contains("did not finish within 2 s"), "hang: {err}");
    let err = escape(&escape_tape(b"ESCF", ""), 30);
    assert!(
        err.contains("a line of more than 1024 bytes"),
        "flood: {err}"
    );
    let err = escape(&escape_tape(b"ESCL", ""), 30);
    assert!(
        err.contains("more than") && err.contains("bytes on its UART"),
        "lines: {err}"
    );
}
