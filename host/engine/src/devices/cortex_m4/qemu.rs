//! qemu-system-arm running the harness: spawned with no path to the host but its UART, fed the
//! tape by its loader, read within a wall time limit, killed and reaped on every way out.

use super::uart::UartLines;
use super::{emulator_error, QEMU_ENV, TAPE_ADDR, TAPE_MAX_BYTES};
use crate::error::HostError;
use std::io::{Read, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// qemu, killed and reaped when dropped (on every path out of [`boot`]).
struct Qemu(Child);

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// What an emulator run gave back: the UART's checked lines.
pub(super) struct Finished {
    /// The end marker said the run succeeded.
    pub(super) ok: bool,
    pub(super) lines: Vec<Vec<u8>>,
    pub(super) wall_s: f64,
}

/// `-device loader`'s argument for the file `path` (a comma in a qemu option's value is
/// written twice).
pub(super) fn loader_arg(path: &Path) -> std::ffi::OsString {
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

/// A running qemu, the channel of its UART's chunks, and the thread keeping its messages.
type Spawned = (
    Qemu,
    mpsc::Receiver<Vec<u8>>,
    std::thread::JoinHandle<String>,
);

/// A file holding the tape image, made with exclusive creation at a random name (a planted
/// file or symlink is never written through); removed when dropped.
fn tape_file(image: &[u8]) -> Result<tempfile::NamedTempFile, HostError> {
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
    Ok(tape)
}

/// qemu started on `elf` with the tape at `tape`; its UART in chunks on the channel (read on a
/// thread of its own, which ends when qemu does), and its messages (the first few kilobytes,
/// the rest drained) from the joined thread.
fn spawn(elf: &Path, tape: &Path) -> Result<Spawned, HostError> {
    let qemu = std::env::var_os(QEMU_ENV).unwrap_or_else(|| "qemu-system-arm".into());
    let child = Command::new(&qemu)
        .args(["-M", "mps2-an386", "-cpu", "cortex-m4"])
        // No default devices (monitor, parallel port, user-mode network), no network for the
        // board's LAN9118, no display, no semihosting: the UART is the only way out.
        .args(["-nodefaults", "-nic", "none", "-display", "none", "-monitor", "none"])
        .args(["-semihosting-config", "enable=off"])
        // The harness's reset request after its end marker ends qemu.
        .arg("-no-reboot")
        .args(["-icount", "shift=0", "-serial", "stdio", "-device"])
        .arg(loader_arg(tape))
        .arg("-kernel")
        .arg(elf)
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
    Ok((qemu_run, rx, messages))
}

/// Boots `elf` with `image` in its tape region, within `limit`, reading at most `max_bytes`
/// from its UART.
pub(super) fn boot(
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
    let tape = tape_file(image)?;
    let started = Instant::now();
    let (mut qemu_run, rx, messages) = spawn(&elf, tape.path())?;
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
