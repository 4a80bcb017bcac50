//! The firmware's Cortex-M4F build in an emulator: the host's side of `firmware/cortex-m4`.
//!
//! [`rerun`] makes a tape of the inbound frames of a logged run (the format is documented in
//! `firmware/cortex-m4/src/lib.rs`), boots the harness's `replay` binary in
//! `qemu-system-arm -M mps2-an386` (a Cortex-M4 with FPU) with `-icount shift=0` (one virtual
//! nanosecond per instruction, which its SysTick counts), and reads back what the firmware sent
//! each tick and the run's resource figures. [`elf_sizes`] reads the binary's flash and RAM from
//! its section headers.
//!
//! The emulated microcontroller has no path to the host but its UART: qemu runs with
//! semihosting off (an ELF that tries a semihosting call, which could open host files or run a
//! host command through `SYS_SYSTEM`, only faults), no network (`-nodefaults -nic none`: the
//! board's LAN9118 has no backend) and no monitor. The tape goes into the board's PSRAM at
//! [`TAPE_ADDR`] with qemu's `-device loader` (at most [`TAPE_MAX_BYTES`]), from a temporary
//! file made with exclusive creation at a random name and removed after the run; the results
//! come back as checked text lines on UART0 (`-serial stdio`, read from qemu's stdout), each
//! with its CRC-32, and an end marker that counts them. Once the end marker arrives the host
//! stops qemu (the harness also asks for a system reset, which ends qemu run with
//! `-no-reboot`).
//!
//! What it must never do: trust the ELF. The run has a wall time limit (10 s plus 2 ms per
//! tick: TCG runs the firmware at tens of times real time), so a firmware stuck in a loop is
//! reported, not waited for; the output is bounded (in bytes, and per line), so one that floods
//! the UART is stopped; and a damaged, forged or missing line is an error, never a result.
//!
//! The emulator binary is `qemu-system-arm` on the PATH, or [`QEMU_ENV`].

mod qemu;
mod uart;

use crate::error::HostError;
use firmware::{CanId, Config, Frame};
use qemu::{boot, Finished};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Duration;

/// Environment variable naming the qemu binary (default `qemu-system-arm`).
pub const QEMU_ENV: &str = "RECD_QEMU_ARM";

/// Where the tape goes in the emulated board's memory: its PSRAM (`firmware/cortex-m4`'s
/// `memory.x`, region `TAPE`), outside the firmware's RAM.
pub const TAPE_ADDR: u32 = 0x2100_0000;
/// The most bytes a tape may have, its header included: the PSRAM's 16 MiB (a closed-loop log
/// takes 43 bytes a tick, some three inbound frames: about six and a half minutes fit).
pub const TAPE_MAX_BYTES: usize = 16 * 1024 * 1024;
/// Bytes of a tape's header: magic, body length (u32), body CRC-32 (u32).
pub const TAPE_HEADER_BYTES: usize = 16;
/// The `replay` tape's first bytes (`firmware/cortex-m4`'s `TAPE_MAGIC`).
pub const TAPE_MAGIC: &[u8; 8] = b"RECDM4T2";
/// The `codec` tape's.
const CODEC_MAGIC: &[u8; 8] = b"RECDM4C2";
/// Bytes of a frame on a tape.
const FRAME_BYTES: usize = 11;
/// UART output allowed besides what the ticks or records need.
const OUTPUT_SLACK_BYTES: usize = 64 * 1024;
/// UART output allowed per tick (an `O` line with two frames is 58 bytes).
const OUTPUT_BYTES_PER_TICK: usize = 64;
/// UART output allowed per codec record (a described frame and its hex, some 200 bytes).
const OUTPUT_BYTES_PER_RECORD: usize = 512;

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

impl Finished {
    /// The report line's `key=value` pairs, once the harness neither refused its tape nor
    /// reported a failure.
    fn report(&self, tag: &str) -> Result<Vec<(&str, &str)>, HostError> {
        let pairs = report_line(&self.lines, tag);
        if let Some((_, why)) = pairs.iter().flatten().find(|(k, _)| *k == "error") {
            return Err(emulator_error(format!(
                "the emulated firmware refused the tape: {why}"
            )));
        }
        if !self.ok {
            let last = self.lines.last().map(|l| String::from_utf8_lossy(l));
            return Err(emulator_error(format!(
                "the emulated run reports a failure: {}",
                last.unwrap_or_default()
            )));
        }
        pairs.ok_or_else(|| {
            emulator_error(format!(
                "no report line ({}…) from the emulated firmware",
                tag
            ))
        })
    }
}

/// The `key=value` pairs of the text line starting with `tag`.
fn report_line<'a>(lines: &'a [Vec<u8>], tag: &str) -> Option<Vec<(&'a str, &'a str)>> {
    let line = lines
        .iter()
        .filter_map(|l| std::str::from_utf8(l).ok())
        .find(|l| l.starts_with(tag))?;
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

fn put_frame(tape: &mut Vec<u8>, f: &Frame) {
    tape.extend_from_slice(&f.id.raw().to_le_bytes());
    tape.push(f.len);
    tape.extend_from_slice(&f.data);
}

/// A tape image as the loader puts it into the board's memory: `magic`, the body's length and
/// CRC-32, the body.
pub fn tape_image(magic: &[u8; 8], body: &[u8]) -> Vec<u8> {
    let mut image = Vec::with_capacity(TAPE_HEADER_BYTES + body.len());
    image.extend_from_slice(magic);
    // A body past u32 is past TAPE_MAX_BYTES too, which `boot` refuses before this matters.
    image.extend_from_slice(&u32::try_from(body.len()).unwrap_or(u32::MAX).to_le_bytes());
    image.extend_from_slice(&crc32fast::hash(body).to_le_bytes());
    image.extend_from_slice(body);
    image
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

/// The body of the `replay` tape for `cfg` and `ticks` (its header is [`tape_image`]'s), and its
/// number of ticks.
pub fn tape<'a>(cfg: &Config, ticks: impl Iterator<Item = (u64, &'a [Frame])>) -> (Vec<u8>, u64) {
    let mut tape = cfg.to_image().to_vec();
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

/// The wall time limit of a run of `n_ticks`.
pub fn time_limit(n_ticks: u64) -> Duration {
    Duration::from_secs(10) + Duration::from_millis(2 * n_ticks)
}

/// [`rerun`] on a tape body made already (also a corrupted one: the tests feed it garbage). A
/// tape that ends inside a tick is not an error: the ticks before it are returned, and
/// `tape_truncated` says so.
pub fn rerun_tape(
    elf: &Path,
    body: &[u8],
    n_ticks: u64,
) -> Result<(Vec<Vec<Frame>>, M4Report), HostError> {
    rerun_image(
        elf,
        &tape_image(TAPE_MAGIC, body),
        n_ticks,
        time_limit(n_ticks),
    )
}

/// [`rerun_tape`] on a whole tape image, its header as given (the tests corrupt it too), within
/// `limit`; `n_ticks` bounds the output accepted.
pub fn rerun_image(
    elf: &Path,
    image: &[u8],
    n_ticks: u64,
    limit: Duration,
) -> Result<(Vec<Vec<Frame>>, M4Report), HostError> {
    let (sizes_flash, sizes_ram) = elf_sizes(elf)?;
    let max_bytes =
        OUTPUT_SLACK_BYTES.saturating_add(OUTPUT_BYTES_PER_TICK.saturating_mul(n_ticks as usize));
    let run = boot(elf, image, limit, max_bytes)?;
    let pairs = run.report("M4 ")?;
    let out = parse_out_lines(&run.lines)?;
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
            "the UART brought {} ticks, the report says {ticks}",
            out.len()
        )));
    }
    Ok((out, report))
}

fn parse_frame(b: &[u8]) -> Option<Frame> {
    let id = CanId::new(u16::from_le_bytes([*b.first()?, *b.get(1)?]))?;
    let len = usize::from(*b.get(2)?);
    Frame::new(id, b.get(3..3 + len)?)
}

/// The ticks of the `T` lines: per tick the frame count (u8) and the frames in tape form.
fn parse_out_lines(lines: &[Vec<u8>]) -> Result<Vec<Vec<Frame>>, HostError> {
    let mut ticks = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let Some(mut rest) = line.strip_prefix(b"T") else {
            continue;
        };
        let bad = || emulator_error(format!("bad tick outputs on UART line {}", i + 1));
        while let Some((&n, after)) = rest.split_first() {
            let bytes = usize::from(n) * FRAME_BYTES;
            let frames = after.get(..bytes).ok_or_else(bad)?;
            ticks.push(
                frames
                    .chunks(FRAME_BYTES)
                    .map(parse_frame)
                    .collect::<Option<Vec<Frame>>>()
                    .ok_or_else(bad)?,
            );
            rest = &after[bytes..];
        }
    }
    Ok(ticks)
}

/// Runs the `codec` binary on `(corner, frame)` records: one line per record, as it wrote it
/// (`DESCRIPTION|ID#DATA`, or `error=…`).
pub fn codec(elf: &Path, records: &[(u8, Frame)]) -> Result<Vec<String>, HostError> {
    let mut body = Vec::new();
    for (corner, f) in records {
        body.push(*corner);
        put_frame(&mut body, f);
    }
    elf_sizes(elf)?;
    let max_bytes =
        OUTPUT_SLACK_BYTES.saturating_add(OUTPUT_BYTES_PER_RECORD.saturating_mul(records.len()));
    let run = boot(
        elf,
        &tape_image(CODEC_MAGIC, &body),
        Duration::from_secs(30),
        max_bytes,
    )?;
    run.report("CODEC ")?;
    Ok(run
        .lines
        .iter()
        .filter_map(|l| {
            l.strip_prefix(b"C ")
                .map(|t| String::from_utf8_lossy(t).into_owned())
        })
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

#[cfg(test)]
mod tests {
    use super::*;
    use qemu::loader_arg;

    #[test]
    fn tick_lines_give_their_frames_in_order() {
        let f =
            |id: u16, data: &[u8]| Frame::new(CanId::new(id).expect("id"), data).expect("frame");
        let (a, b) = (f(0x123, &[1, 2, 3]), f(0x7FF, &[9; 8]));
        let mut line = vec![b'T', 0, 2];
        line.extend([0x23, 0x01, 3, 1, 2, 3, 0, 0, 0, 0, 0]);
        line.extend([0xFF, 0x07, 8, 9, 9, 9, 9, 9, 9, 9, 9]);
        line.push(1);
        line.extend([0xFF, 0x07, 8, 9, 9, 9, 9, 9, 9, 9, 9]);
        let ticks = parse_out_lines(&[line.clone(), b"M4 ticks=3".to_vec()]).expect("ticks");
        assert_eq!(ticks, [vec![], vec![a, b], vec![b]]);
        // A tick cut short, an identifier past 11 bits.
        assert!(parse_out_lines(&[line[..line.len() - 1].to_vec()]).is_err());
        line[3..5].copy_from_slice(&[0x00, 0x08]);
        assert!(parse_out_lines(&[line]).is_err());
    }

    #[test]
    fn tape_images_have_their_length_and_crc() {
        let image = tape_image(TAPE_MAGIC, b"123456789");
        assert_eq!(&image[..8], b"RECDM4T2");
        assert_eq!(image[8..12], 9u32.to_le_bytes());
        assert_eq!(image[12..16], 0xCBF4_3926u32.to_le_bytes());
        assert_eq!(&image[16..], b"123456789");
    }

    #[test]
    fn loader_paths_with_commas_are_escaped() {
        let arg = loader_arg(Path::new("/tmp/a,b/tape.bin"));
        assert_eq!(
            arg.to_str().expect("utf8"),
            "loader,file=/tmp/a,,b/tape.bin,addr=0x21000000,force-raw=on"
        );
    }
}
