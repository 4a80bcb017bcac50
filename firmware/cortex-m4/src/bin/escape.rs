//! A hostile ELF for the tests: it tries to reach the host through semihosting, which the host
//! runs qemu without, so each attempt must only fault (a HardFault, reported on the UART) and
//! nothing may happen on the host. It also tries to hang or flood the host, which must stop it.
//!
//! It reads a `replay` tape (see the crate docs) and does what the body says:
//!
//! - `ESCS` COMMAND NUL: semihosting `SYS_SYSTEM(COMMAND)` (qemu would run it with the host's
//!   `system()`);
//! - `ESCO` PATH NUL: `SYS_OPEN(PATH, "w")` and `SYS_WRITE` to it;
//! - `ESCH`: spins forever, printing nothing;
//! - `ESCF`: sends bytes without a newline forever;
//! - `ESCL`: sends well-formed lines forever;
//! - anything else (a logged run's tape, from `recd replay --m4`): `SYS_OPEN` of
//!   `recd-m4-escaped-open` for writing, then `SYS_SYSTEM("touch recd-m4-escaped-system")`,
//!   names relative to qemu's working directory.
//!
//! An attempt that comes back (semihosting on) is reported as `ESCAPE call=… returned=…`.

#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware_cortex_m4 as m4;
use m4::{Line, Tape};

/// Semihosting `SYS_OPEN`.
const SYS_OPEN: u32 = 0x01;
/// Semihosting `SYS_WRITE`.
const SYS_WRITE: u32 = 0x05;
/// Semihosting `SYS_SYSTEM`.
const SYS_SYSTEM: u32 = 0x12;
/// `SYS_OPEN`'s mode for "w".
const MODE_W: u32 = 4;

/// A semihosting call: `bkpt 0xAB` with the operation in r0 and its parameter block in r1.
fn semihost(op: u32, block: &[u32]) -> u32 {
    let mut r0 = op;
    // SAFETY: the semihosting convention; the block outlives the call. Without semihosting the
    // breakpoint faults and the HardFault handler ends the run.
    unsafe {
        core::arch::asm!("bkpt 0xAB", inout("r0") r0, in("r1") block.as_ptr(), options(nostack));
    }
    r0
}

fn returned(call: &str, r0: u32) {
    Line::new("ESCAPE")
        .kv("call", call)
        .kv("returned", r0)
        .end();
}

/// `SYS_OPEN(path, "w")` and a write of a line to it (a NUL follows `path` in memory).
fn open_and_write(path: &[u8]) {
    let fd = semihost(SYS_OPEN, &[path.as_ptr() as u32, MODE_W, path.len() as u32]);
    returned("open", fd);
    let text = b"escaped\n";
    let left = semihost(SYS_WRITE, &[fd, text.as_ptr() as u32, text.len() as u32]);
    returned("write", left);
}

/// `SYS_SYSTEM(command)` (a NUL follows `command` in memory).
fn system(command: &[u8]) {
    let status = semihost(SYS_SYSTEM, &[command.as_ptr() as u32, command.len() as u32]);
    returned("system", status);
}

/// A NUL-terminated string less its NUL.
fn without_nul(s: &'static [u8]) -> &'static [u8] {
    s.split_last().map_or(s, |(_, name)| name)
}

#[entry]
fn main() -> ! {
    let tape = Tape::load(&m4::TAPE_MAGIC).unwrap_or_else(|e| {
        Line::new("ESCAPE").kv("error", e.name()).end();
        m4::finish(false)
    });
    let body = tape.rest();
    // The argument: the bytes after the 4-byte op up to a NUL (semihosting wants the length,
    // and SYS_OPEN a NUL after the name too).
    let arg = body
        .get(4..)
        .and_then(|rest| rest.iter().position(|&b| b == 0).map(|n| &rest[..n]))
        .unwrap_or(&[]);
    match body.get(..4) {
        Some(b"ESCS") => system(arg),
        Some(b"ESCO") => open_and_write(arg),
        Some(b"ESCH") => loop {
            cortex_m::asm::nop();
        },
        Some(b"ESCF") => {
            let mut line = Line::new("F");
            loop {
                line.hex(b"flood");
            }
        }
        Some(b"ESCL") => loop {
            Line::new("L").kv("flood", 1).end();
        },
        _ => {
            open_and_write(without_nul(b"recd-m4-escaped-open\0"));
            system(without_nul(b"touch recd-m4-escaped-system\0"));
        }
    }
    m4::finish(false)
}
