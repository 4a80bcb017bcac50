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

use crate::error::HostError;
use firmware::{CanId, Config, Frame};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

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
/// The longest UART line accepted (the longest the harness sends is a panic's, some 200 bytes).
const MAX_LINE_BYTES: usize = 1024;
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

/// The UART's lines as the harness frames them (see `firmware/cortex-m4/src/lib.rs`), checked
/// as they arrive: each line's CRC-32, the end marker's count, the bounds.
struct UartLines {
    /// Bytes of an unfinished line.
    partial: Vec<u8>,
    /// The checked lines' payloads, unescaped, less their CRCs.
    lines: Vec<Vec<u8>>,
    /// Bytes received.
    total_bytes: usize,
    /// The most bytes accepted.
    max_bytes: usize,
    /// The end marker arrived, and said the run succeeded.
    ended: Option<bool>,
    /// The first damaged line (kept, not returned at once: a fault line may follow the line
    /// the fault cut short, and says more).
    damaged: Option<String>,
}

/// What a fault handler's line starts with.
const FAULT_TAGS: [&str; 3] = ["PANIC", "HARDFAULT", "UNEXPECTED EXCEPTION"];

impl UartLines {
    fn new(max_bytes: usize) -> Self {
        Self {
            partial: Vec::new(),
            lines: Vec::new(),
            total_bytes: 0,
            max_bytes,
            ended: None,
            damaged: None,
        }
    }

    /// Takes bytes from the UART; `Ok(true)` once the end marker has arrived (what follows it
    /// is not read).
    fn feed(&mut self, mut bytes: &[u8]) -> Result<bool, HostError> {
        self.total_bytes += bytes.len();
        if self.total_bytes > self.max_bytes {
            return Err(emulator_error(format!(
                "the emulated firmware sent more than {} bytes on its UART",
                self.max_bytes
            )));
        }
        while let Some(n) = bytes.iter().position(|&b| b == b'\n') {
            self.partial.extend_from_slice(&bytes[..n]);
            bytes = &bytes[n + 1..];
            let raw = std::mem::take(&mut self.partial);
            if self.line(&raw)? {
                return Ok(true);
            }
        }
        self.partial.extend_from_slice(bytes);
        if self.partial.len() > MAX_LINE_BYTES {
            return Err(emulator_error(format!(
                "the emulated firmware sent a line of more than {MAX_LINE_BYTES} bytes on its UART"
            )));
        }
        Ok(false)
    }

    /// One line; `Ok(true)` for the end marker.
    fn line(&mut self, raw: &[u8]) -> Result<bool, HostError> {
        if raw.len() > MAX_LINE_BYTES {
            return Err(emulator_error(format!(
                "the emulated firmware sent a line of more than {MAX_LINE_BYTES} bytes on its UART"
            )));
        }
        if raw.is_empty() {
            // A fault handler starts its line on a fresh one.
            return Ok(false);
        }
        let n = self.lines.len() + 1;
        // A fault stops the run whatever else the line holds.
        if FAULT_TAGS.iter().any(|t| raw.starts_with(t.as_bytes())) {
            let text = String::from_utf8_lossy(raw);
            let shown = text.rsplit_once(' ').map_or(&*text, |(payload, _)| payload);
            return Err(emulator_error(format!(
                "the emulated firmware stopped: {shown}"
            )));
        }
        let checked = unescape(raw).and_then(|line| {
            let at = line.iter().rposition(|&b| b == b' ')?;
            let crc = std::str::from_utf8(&line[at + 1..]).ok()?;
            let good = crc.len() == 8
                && u32::from_str_radix(crc, 16).is_ok_and(|c| c == crc32fast::hash(&line[..at]));
            good.then(|| line[..at].to_vec())
        });
        let Some(payload) = checked else {
            self.damaged.get_or_insert_with(|| {
                format!(
                    "line {n} of the emulated firmware's UART output is damaged: {:?}",
                    String::from_utf8_lossy(&raw[..raw.len().min(80)])
                )
            });
            return Ok(false);
        };
        if let Some(end) = payload.strip_prefix(b"END ") {
            if let Some(why) = self.damaged.take() {
                return Err(emulator_error(why));
            }
            let end = String::from_utf8_lossy(end);
            let pairs: Vec<(&str, &str)> = end
                .split_whitespace()
                .filter_map(|kv| kv.split_once('='))
                .collect();
            let counted = field(&pairs, "lines")?;
            if counted != self.lines.len() as u64 {
                return Err(emulator_error(format!(
                    "the emulated firmware sent {counted} lines, {} arrived",
                    self.lines.len()
                )));
            }
            self.ended = Some(field(&pairs, "ok")? == 1);
            return Ok(true);
        }
        self.lines.push(payload);
        Ok(false)
    }
}

/// A line's bytes as sent, less the harness's byte stuffing (`DB DC` for a newline, `DB DD`
/// for `DB`); `None` for a `DB` followed by anything else.
fn unescape(raw: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(raw.len());
    let mut bytes = raw.iter();
    while let Some(&b) = bytes.next() {
        out.push(match b {
            ESCAPE => match bytes.next()? {
                0xDC => b'\n',
                0xDD => ESCAPE,
                _ => return None,
            },
            b => b,
        });
    }
    Some(out)
}

/// The byte that starts an escaped byte in a UART line (`firmware/cortex-m4`'s `ESCAPE`).
const ESCAPE: u8 = 0xDB;

/// qemu, killed and reaped when dropped (on every path out of [`boot`]).
struct Qemu(Child);

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// What an emulator run gave back: the UART's checked lines.
struct Finished {
    /// The end marker said the run succeeded.
    ok: bool,
    lines: Vec<Vec<u8>>,
    wall_s: f64,
}

/// `-device loader`'s argument for the file `path` (a comma in a qemu option's value is
/// written twice).
fn loader_arg(path: &Path) -> std::ffi::OsString {
    use std::os::unix::ffi::{OsStrExt, OsStringExt};
    let mut arg = b"loader,file=".to_vec();
    for &b in path.as_os_str().as_bytes() {
        arg.push(b);
        if b == b',' {
            arg.push(b',');
        }
    }
    arg.extend_from_slice(format!(",addr={TAPE_ADDR:#x},force-raw=on").as_bytes());
    std::ffi::OsString::from_vec(arg)
}

/// Boots `elf` with `image` in its tape region, within `limit`, reading at most `max_bytes`
/// from its UART.
fn boot(
    elf: &Path,
    image: &[u8],
    limit: Duration,
    max_bytes: usize,
) -> Result<Finished, HostError> {
    if image.len() > TAPE_MAX_BYTES {
        return Err(HostError::BadValue {
            option: "LOG",
            why: format!(
                "its tape for the Cortex-M4 is {} bytes, more than the {TAPE_MAX_BYTES} bytes \
                 the emulated board's PSRAM holds: replay a shorter log with --m4",
                image.len()
            ),
        });
    }
    let elf = std::fs::canonicalize(elf).map_err(|source| HostError::Io {
        path: elf.to_path_buf(),
        source,
    })?;
    // Exclusive creation at a random name (a planted file or symlink is never written through);
    // removed when dropped.
    let mut tape = tempfile::Builder::new()
        .prefix("recd-m4-tape-")
        .suffix(".bin")
        .tempfile()
        .map_err(|source| HostError::Io {
            path: std::env::temp_dir(),
            source,
        })?;
    tape.write_all(image)
        .and_then(|()| tape.flush())
        .map_err(|source| HostError::Io {
            path: tape.path().to_path_buf(),
            source,
        })?;
    let qemu = std::env::var_os(QEMU_ENV).unwrap_or_else(|| "qemu-system-arm".into());
    let started = Instant::now();
    let child = Command::new(&qemu)
        .args(["-M", "mps2-an386", "-cpu", "cortex-m4"])
        // No default devices (monitor, parallel port, user-mode network), no network for the
        // board's LAN9118, no display, no semihosting: the UART is the only way out.
        .args(["-nodefaults", "-nic", "none", "-display", "none", "-monitor", "none"])
        .args(["-semihosting-config", "enable=off"])
        // The harness's reset request after its end marker ends qemu.
        .arg("-no-reboot")
        .args(["-icount", "shift=0", "-serial", "stdio", "-device"])
        .arg(loader_arg(tape.path()))
        .arg("-kernel")
        .arg(&elf)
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
    let mut qemu_run = Qemu(child);
    let (Some(mut stdout), Some(stderr)) = (qemu_run.0.stdout.take(), qemu_run.0.stderr.take())
    else {
        return Err(emulator_error("qemu's output pipes are missing"));
    };
    // The UART in chunks, read on a thread so that the wall time limit holds however the
    // firmware behaves; the thread ends when qemu does (or when this side stops listening).
    let (tx, rx) = mpsc::channel::<Vec<u8>>();
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 64 * 1024];
        while let Ok(n @ 1..) = stdout.read(&mut buf) {
            if tx.send(buf[..n].to_vec()).is_err() {
                break;
            }
        }
    });
    // qemu's messages: the first few kilobytes kept for an error, the rest drained.
    let messages = std::thread::spawn(move || {
        let mut kept = Vec::new();
        let mut stderr = stderr;
        let _ = (&mut stderr).take(4096).read_to_end(&mut kept);
        let _ = std::io::copy(&mut stderr, &mut std::io::sink());
        // Less the warning that `-nic none` always gives: the board's NIC has no network,
        // which is the point.
        String::from_utf8_lossy(&kept)
            .lines()
            .filter(|l| !l.ends_with("has no peer"))
            .collect::<Vec<_>>()
            .join("; ")
    });
    let mut uart = UartLines::new(max_bytes);
    let deadline = started + limit;
    loop {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(chunk) => {
                if uart.feed(&chunk)? {
                    break;
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                return Err(emulator_error(format!(
                    "the emulated firmware did not finish within {:.0} s",
                    limit.as_secs_f64()
                )));
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                // qemu closed its output before the end marker.
                // (A qemu that has exited keeps its status through the kill.)
                let _ = qemu_run.0.kill();
                let status = qemu_run
                    .0
                    .wait()
                    .map_or_else(|e| e.to_string(), |s| s.to_string());
                drop(qemu_run);
                let said = messages.join().unwrap_or_default();
                return Err(emulator_error(format!(
                    "qemu ended ({status}) before the emulated firmware's end marker{}{}{}",
                    uart.damaged.map(|d| format!(" ({d})")).unwrap_or_default(),
                    if said.is_empty() { "" } else { ": " },
                    said
                )));
            }
        }
    }
    drop(qemu_run);
    Ok(Finished {
        ok: uart.ended == Some(true),
        lines: uart.lines,
        wall_s: started.elapsed().as_secs_f64(),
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

    /// A line as the harness frames it, with its CRC-32 from the check value of the standard
    /// (CRC-32 of "123456789" is CBF43926) where the payload is that.
    fn framed(payload: &str) -> Vec<u8> {
        format!("{payload} {:08X}\n", crc32fast::hash(payload.as_bytes())).into_bytes()
    }

    #[test]
    fn lines_are_checked_counted_and_ended() {
        assert_eq!(framed("123456789"), b"123456789 CBF43926\n");
        let mut u = UartLines::new(1 << 20);
        let mut all = framed("O 00");
        all.extend(framed("M4 ticks=1"));
        all.extend(framed("END lines=2 ok=1"));
        all.extend(b"after the end: not read\n");
        // In pieces that split lines anywhere.
        let (a, b) = all.split_at(7);
        assert!(!u.feed(a).expect("part"));
        assert!(u.feed(b).expect("rest"));
        assert_eq!(u.lines, [&b"O 00"[..], b"M4 ticks=1"]);
        assert_eq!(u.ended, Some(true));
    }

    fn refusal(bytes: &[u8], max: usize) -> String {
        let mut u = UartLines::new(max);
        match u.feed(bytes) {
            Err(e) => e.to_string(),
            Ok(ended) => panic!("accepted (ended: {ended}): {:?}", u.lines),
        }
    }

    #[test]
    fn damaged_lost_forged_and_endless_output_is_refused() {
        // One bit flipped in the payload; a line with no CRC at all: refused at the end marker.
        let mut flipped = framed("O 0102");
        flipped[3] ^= 1;
        flipped.extend(framed("END lines=1 ok=1"));
        assert!(refusal(&flipped, 1 << 20).contains("line 1 of"), "flipped");
        let mut bare = b"O 00\n".to_vec();
        bare.extend(framed("END lines=1 ok=1"));
        assert!(refusal(&bare, 1 << 20).contains("damaged"));
        // A line the end marker does not count.
        let mut lost = framed("O 00");
        lost.extend(framed("END lines=2 ok=1"));
        assert!(refusal(&lost, 1 << 20).contains("sent 2 lines, 1 arrived"));
        // A fault, after the line it cut short (as the fault handler sends it).
        let mut fault = b"O 0".to_vec();
        fault.extend(b"\n");
        fault.extend(framed("HARDFAULT pc=0x00000100 lr=0x00000200"));
        let why = refusal(&fault, 1 << 20);
        assert!(why.contains("stopped: HARDFAULT pc=0x00000100"), "{why}");
        // Too long a line, too much output.
        assert!(refusal(&[b'x'; MAX_LINE_BYTES + 1], 1 << 20).contains("more than 1024"));
        let many: Vec<u8> = (0..100).flat_map(|_| framed("L")).collect();
        assert!(refusal(&many, 500).contains("more than 500 bytes"));
    }

    #[test]
    fn binary_payloads_are_unstuffed_before_their_crc_is_checked() {
        // A payload with a newline and the escape byte in it, stuffed as the harness sends it.
        let payload = [b'T', 1, 0x0A, 0xDB, 0x20, 7];
        let crc = crc32fast::hash(&payload);
        let mut sent = vec![b'T', 1, 0xDB, 0xDC, 0xDB, 0xDD, 0x20, 7];
        sent.extend(format!(" {crc:08X}\n").bytes());
        sent.extend(framed("END lines=1 ok=1"));
        let mut u = UartLines::new(1 << 20);
        assert!(u.feed(&sent).expect("good"));
        assert_eq!(u.lines, [payload.to_vec()]);
        // An escape byte followed by anything else is damage.
        sent[3] = 0x41;
        assert!(refusal(&sent, 1 << 20).contains("damaged"));
    }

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
    fn a_failed_end_marker_is_kept() {
        let mut u = UartLines::new(1 << 20);
        let mut bytes = framed("M4 error=bad-tape-crc");
        bytes.extend(framed("END lines=1 ok=0"));
        assert!(u.feed(&bytes).expect("well-formed"));
        assert_eq!(u.ended, Some(false));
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
