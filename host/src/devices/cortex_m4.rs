//! The firmware's Cortex-M4F build in an emulator: the host's side of `firmware/cortex-m4`.
//!
//! [`rerun`] writes the inbound frames of a logged run as a tape (the format is documented in
//! `firmware/cortex-m4/src/lib.rs`), boots the harness's `replay` binary in
//! `qemu-system-arm -M mps2-an386` (a Cortex-M4 with FPU) with semihosting for the tape files
//! and `-icount shift=0` (one virtual nanosecond per instruction, which its SysTick counts), and
//! reads back what the firmware sent each tick and the run's resource figures. [`elf_sizes`]
//! reads the binary's flash and RAM from its section headers.
//!
//! The emulator binary is `qemu-system-arm` on the PATH, or [`QEMU_ENV`]. The run has a wall
//! time limit (10 s plus 2 ms per tick: TCG runs the firmware at tens of times real time), so a
//! firmware stuck in a loop is reported, not waited for.

use crate::error::HostError;
use firmware::{CanId, Config, Frame};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Environment variable naming the qemu binary (default `qemu-system-arm`).
pub const QEMU_ENV: &str = "RECD_QEMU_ARM";

/// The input tape's first bytes (`firmware/cortex-m4`'s `TAPE_MAGIC`).
const TAPE_MAGIC: &[u8; 8] = b"RECDM4T1";
/// The codec tape's (`firmware/cortex-m4`'s `codec` binary).
const CODEC_MAGIC: &[u8; 8] = b"RECDM4C1";
/// Bytes of a frame on a tape.
const FRAME_BYTES: usize = 11;

/// Memory, stack and time of one emulated run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct M4Report {
    /// The ELF that ran.
    pub elf: String,
    /// Flash: vector table, code, read-only data and the initial values of `.data`, bytes.
    pub flash_bytes: u64,
    /// Static RAM: `.data`, `.bss` and `.uninit`, bytes.
    pub static_ram_bytes: u64,
    /// Deepest the stack went during the run (painted stack read back), bytes.
    pub stack_high_water_bytes: u64,
    /// RAM left to the stack by the memory layout (`memory.x`'s RAM less static RAM), bytes.
    pub stack_limit_bytes: u64,
    /// Static RAM and the stack's high-water mark, bytes.
    pub ram_bytes: u64,
    /// Ticks the emulated firmware stepped.
    pub ticks: u64,
    /// Frames it was given.
    pub frames_in: u64,
    /// Frames it sent.
    pub frames_out: u64,
    /// Tape frames it refused (identifier past 11 bits, length past 8).
    pub bad_frames: u64,
    /// Tape frames past the 16 a tick takes.
    pub dropped_frames: u64,
    /// The tape ended inside a tick (only a corrupted tape does).
    pub tape_truncated: bool,
    /// Instructions per `Firmware::step`, mean over the run (SysTick under `-icount`, calibrated
    /// on a loop of known length in the same run).
    pub instructions_per_tick_mean: f64,
    /// The largest single tick, instructions (to within one SysTick count).
    pub instructions_per_tick_max: f64,
    /// Instructions per SysTick count, measured on the calibration loop (40 on mps2-an386's
    /// 25 MHz clock with one instruction per ns).
    pub instructions_per_count: f64,
    /// Wall time of the emulator, s.
    pub emulator_wall_s: f64,
}

impl std::fmt::Display for M4Report {
    /// One line: flash, RAM (static + stack), instructions per tick, emulator time.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Cortex-M4F ({}, qemu mps2-an386): flash {} B, RAM {} B ({} static + stack \
             high-water {} of {} B); {:.0} instructions per tick (max {:.0}); emulator {:.2} s",
            self.elf,
            self.flash_bytes,
            self.ram_bytes,
            self.static_ram_bytes,
            self.stack_high_water_bytes,
            self.stack_limit_bytes,
            self.instructions_per_tick_mean,
            self.instructions_per_tick_max,
            self.emulator_wall_s
        )
    }
}

fn emulator_error(why: impl Into<String>) -> HostError {
    HostError::Emulator(why.into())
}

/// The `key=value` pairs of the report line starting with `tag`.
fn report_line<'a>(stdout: &'a str, tag: &str) -> Option<Vec<(&'a str, &'a str)>> {
    let line = stdout.lines().find(|l| l.starts_with(tag))?;
    Some(
        line.split_whitespace()
            .skip(1)
            .filter_map(|kv| kv.split_once('='))
            .collect(),
    )
}

fn field(pairs: &[(&str, &str)], key: &str) -> Result<u64, HostError> {
    pairs
        .iter()
        .find(|(k, _)| *k == key)
        .and_then(|(_, v)| v.parse().ok())
        .ok_or_else(|| emulator_error(format!("the report line lacks {key}")))
}

/// A scratch directory for one emulator run, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Result<Self, HostError> {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("recd-m4-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|source| HostError::Io {
            path: dir.clone(),
            source,
        })?;
        Ok(Self(dir))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn put_frame(tape: &mut Vec<u8>, f: &Frame) {
    tape.extend_from_slice(&f.id.raw().to_le_bytes());
    tape.push(f.len);
    tape.extend_from_slice(&f.data);
}

/// What an emulator run gave back: its console and the output tape.
struct Finished {
    stdout: String,
    tape: Vec<u8>,
    wall_s: f64,
}

/// Boots `elf` with `tape` as its input, within `limit`.
fn boot(elf: &Path, tape: &[u8], limit: Duration) -> Result<Finished, HostError> {
    let elf = std::fs::canonicalize(elf).map_err(|source| HostError::Io {
        path: elf.to_path_buf(),
        source,
    })?;
    let scratch = Scratch::new()?;
    let input = scratch.0.join("m4-in.bin");
    std::fs::write(&input, tape).map_err(|source| HostError::Io {
        path: input.clone(),
        source,
    })?;
    let qemu = std::env::var_os(QEMU_ENV).unwrap_or_else(|| "qemu-system-arm".into());
    let started = Instant::now();
    let mut child = Command::new(&qemu)
        .args(["-cpu", "cortex-m4", "-M", "mps2-an386", "-nographic"])
        .args(["-monitor", "none", "-serial", "null", "-icount", "shift=0"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(&elf)
        .current_dir(&scratch.0)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            emulator_error(format!(
                "cannot start {} ({e}): install Debian's qemu-system-arm, or name the binary in {QEMU_ENV}",
                qemu.to_string_lossy()
            ))
        })?;
    // The console is small (a report line); reading it after the exit cannot block qemu.
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if started.elapsed() > limit => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(emulator_error(format!(
                    "the emulated firmware did not finish within {:.0} s",
                    limit.as_secs_f64()
                )));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(emulator_error(format!("waiting for qemu: {e}"))),
        }
    }
    let out = child
        .wait_with_output()
        .map_err(|e| emulator_error(format!("reading qemu's output: {e}")))?;
    let wall_s = started.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    for bad in ["PANIC", "HARDFAULT", "UNEXPECTED EXCEPTION"] {
        if let Some(line) = stdout.lines().find(|l| l.starts_with(bad)) {
            return Err(emulator_error(format!(
                "the emulated firmware stopped: {line}"
            )));
        }
    }
    if !out.status.success() {
        return Err(emulator_error(format!(
            "qemu exited with {}: {}{}",
            out.status,
            stdout.trim(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let output = scratch.0.join("m4-out.bin");
    let tape = std::fs::read(&output).map_err(|source| HostError::Io {
        path: output,
        source,
    })?;
    Ok(Finished {
        stdout,
        tape,
        wall_s,
    })
}

/// Re-runs the firmware configured with `cfg` on `ticks` (time µs, inbound frames) on the
/// emulated Cortex-M4: what it sent each tick, and the run's figures.
pub fn rerun<'a>(
    elf: &Path,
    cfg: &Config,
    ticks: impl Iterator<Item = (u64, &'a [Frame])>,
) -> Result<(Vec<Vec<Frame>>, M4Report), HostError> {
    let (tape, n_ticks) = tape(cfg, ticks);
    rerun_tape(elf, &tape, n_ticks)
}

/// The input tape for `cfg` and `ticks`, and its number of ticks.
pub fn tape<'a>(cfg: &Config, ticks: impl Iterator<Item = (u64, &'a [Frame])>) -> (Vec<u8>, u64) {
    let mut tape = TAPE_MAGIC.to_vec();
    tape.extend_from_slice(&cfg.to_image());
    let mut n_ticks = 0u64;
    for (t_us, inbound) in ticks {
        tape.extend_from_slice(&t_us.to_le_bytes());
        // The harness takes 16 a tick (more are counted as dropped); a logged tick has five.
        let n = inbound.len().min(usize::from(u8::MAX));
        tape.push(n as u8);
        for f in &inbound[..n] {
            put_frame(&mut tape, f);
        }
        n_ticks += 1;
    }
    (tape, n_ticks)
}

/// [`rerun`] on a tape made already (also a corrupted one: the tests feed it garbage). A tape
/// that ends inside a tick is not an error: the ticks before it are returned, and
/// `tape_truncated` says so.
pub fn rerun_tape(
    elf: &Path,
    tape: &[u8],
    n_ticks: u64,
) -> Result<(Vec<Vec<Frame>>, M4Report), HostError> {
    let limit = Duration::from_secs(10) + Duration::from_millis(2 * n_ticks);
    let (sizes_flash, sizes_ram) = elf_sizes(elf)?;
    let run = boot(elf, tape, limit)?;
    let pairs = report_line(&run.stdout, "M4 ")
        .ok_or_else(|| emulator_error(format!("no report line: {}", run.stdout.trim())))?;
    let out = parse_out_tape(&run.tape)?;
    let calib_counts = field(&pairs, "calib_counts")?.max(1) as f64;
    let per_count = field(&pairs, "calib_insns")? as f64 / calib_counts;
    let ticks = field(&pairs, "ticks")?;
    let stack = field(&pairs, "stack_bytes")?;
    let report = M4Report {
        elf: elf.display().to_string(),
        flash_bytes: sizes_flash,
        static_ram_bytes: sizes_ram,
        stack_high_water_bytes: stack,
        stack_limit_bytes: field(&pairs, "stack_limit")?,
        ram_bytes: sizes_ram + stack,
        ticks,
        frames_in: field(&pairs, "frames_in")?,
        frames_out: field(&pairs, "frames_out")?,
        bad_frames: field(&pairs, "bad_frames")?,
        dropped_frames: field(&pairs, "dropped_frames")?,
        tape_truncated: field(&pairs, "truncated")? != 0,
        instructions_per_tick_mean: field(&pairs, "step_counts")? as f64 * per_count
            / ticks.max(1) as f64,
        instructions_per_tick_max: field(&pairs, "step_counts_max")? as f64 * per_count,
        instructions_per_count: per_count,
        emulator_wall_s: run.wall_s,
    };
    if out.len() as u64 != ticks {
        return Err(emulator_error(format!(
            "the output tape holds {} ticks, the report says {ticks}",
            out.len()
        )));
    }
    if field(&pairs, "ok")? != 1 {
        return Err(emulator_error(format!(
            "the emulated run reports a failure: {}",
            run.stdout.trim()
        )));
    }
    Ok((out, report))
}

fn parse_frame(b: &[u8]) -> Option<Frame> {
    let id = CanId::new(u16::from_le_bytes([*b.first()?, *b.get(1)?]))?;
    let len = usize::from(*b.get(2)?);
    Frame::new(id, b.get(3..3 + len)?)
}

fn parse_out_tape(tape: &[u8]) -> Result<Vec<Vec<Frame>>, HostError> {
    let mut ticks = Vec::new();
    let mut at = 0;
    while at < tape.len() {
        let n = usize::from(tape[at]);
        at += 1;
        let mut frames = Vec::with_capacity(n);
        for _ in 0..n {
            let f = tape
                .get(at..at + FRAME_BYTES)
                .and_then(parse_frame)
                .ok_or_else(|| emulator_error(format!("bad frame in the output tape at {at}")))?;
            frames.push(f);
            at += FRAME_BYTES;
        }
        ticks.push(frames);
    }
    Ok(ticks)
}

/// Runs the `codec` binary on `(corner, frame)` records: one line per record, as it wrote it
/// (`DESCRIPTION|ID#DATA`, or `error=…`).
pub fn codec(elf: &Path, records: &[(u8, Frame)]) -> Result<Vec<String>, HostError> {
    let mut tape = CODEC_MAGIC.to_vec();
    for (corner, f) in records {
        tape.push(*corner);
        put_frame(&mut tape, f);
    }
    elf_sizes(elf)?;
    let run = boot(elf, &tape, Duration::from_secs(30))?;
    let pairs = report_line(&run.stdout, "CODEC ")
        .ok_or_else(|| emulator_error(format!("no report line: {}", run.stdout.trim())))?;
    if field(&pairs, "ok")? != 1 {
        return Err(emulator_error(run.stdout.trim().to_string()));
    }
    Ok(String::from_utf8_lossy(&run.tape)
        .lines()
        .map(str::to_string)
        .collect())
}

/// Flash and static RAM of an ELF32 (little-endian) image, bytes, from its section headers:
/// flash is every allocated section with contents (`SHT_PROGBITS`: the vector table, code,
/// read-only data and `.data`'s initial values); RAM every allocated section at or above
/// `0x2000_0000` (`.data`, `.bss`, `.uninit`).
pub fn elf_sizes(elf: &Path) -> Result<(u64, u64), HostError> {
    if !elf.is_file() {
        return Err(HostError::BadValue {
            option: "--m4",
            why: format!(
                "{} is not a file: build it with `cargo build --release --features sim-clock \
                 --target thumbv7em-none-eabihf --manifest-path firmware/cortex-m4/Cargo.toml`",
                elf.display()
            ),
        });
    }
    let bytes = std::fs::read(elf).map_err(|source| HostError::Io {
        path: elf.to_path_buf(),
        source,
    })?;
    let bad = |why: &str| HostError::BadValue {
        option: "--m4",
        why: format!("{}: {why}", elf.display()),
    };
    if bytes.get(..6) != Some(&[0x7F, b'E', b'L', b'F', 1, 1][..]) {
        return Err(bad("not a 32-bit little-endian ELF file"));
    }
    const EM_ARM: u16 = 40;
    if bytes.get(0x12..0x14) != Some(&EM_ARM.to_le_bytes()[..]) {
        return Err(bad("not an ELF file for ARM"));
    }
    let u16_at = |at: usize| {
        bytes
            .get(at..at + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
    };
    let u32_at = |at: usize| {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let header = (|| Some((u32_at(0x20)?, u16_at(0x2E)?, u16_at(0x30)?)))();
    let (shoff, shentsize, shnum) = header.ok_or_else(|| bad("ELF header cut short"))?;
    const SHT_PROGBITS: u32 = 1;
    const SHF_ALLOC: u32 = 2;
    const RAM_START: u32 = 0x2000_0000;
    let (mut flash, mut ram) = (0u64, 0u64);
    for i in 0..usize::from(shnum) {
        let at = shoff as usize + i * usize::from(shentsize);
        let section = (|| {
            Some((
                u32_at(at + 4)?,
                u32_at(at + 8)?,
                u32_at(at + 12)?,
                u32_at(at + 20)?,
            ))
        })();
        let (kind, flags, addr, size) = section.ok_or_else(|| bad("section header cut short"))?;
        if flags & SHF_ALLOC == 0 {
            continue;
        }
        if kind == SHT_PROGBITS {
            flash += u64::from(size);
        }
        if addr >= RAM_START {
            ram += u64::from(size);
        }
    }
    Ok((flash, ram))
}
