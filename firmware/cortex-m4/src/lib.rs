//! The firmware core on a Cortex-M4F: a bare-metal harness for `thumbv7em-none-eabihf` that runs
//! the unchanged `firmware` crate in qemu's `mps2-an386` board (Cortex-M4 with FPU), fed with the
//! frames of a logged run, so that the host can check bit for bit that the microcontroller build
//! sends what the host build sent, and measure what a firmware engineer asks first: flash, RAM,
//! stack and instructions per tick.
//!
//! What it must never do: contain firmware logic (everything it runs is `firmware::Firmware`,
//! as `recd replay --verify` runs it); reach the host by any path but the board's UART (no
//! semihosting: the harness makes no semihosting call, and the host runs qemu with semihosting
//! off and no network, so an ELF that tries one only faults); hide a fault (a panic or a
//! HardFault is reported on the UART and ends the run with a failure); or trust its input: a
//! tape with a bad header, a length past its memory region, a wrong checksum, a frame of more
//! than 8 bytes or an identifier past 11 bits is refused or counted and skipped, never a crash,
//! and nothing is read outside the tape's declared length.
//!
//! # Porting to a board
//!
//! Board-specific code stays out of `firmware/src`. What a board support crate provides is two
//! functions around the core, both sans-IO on the core's side:
//!
//! 1. **The CAN driver**, through `embedded-can` (enable the firmware's `embedded-can` feature):
//!    each received frame goes to `Firmware::on_frame(now_us, &Frame::from_embedded(&f)?)`, each
//!    frame of the tick's `Outbox` to the driver's `transmit(&frame.to_embedded()?)`.
//! 2. **The sample interrupt**: the ADC's conversion-complete interrupt (1 kHz) is the control
//!    tick; it reads the phase voltages and currents (or receives them as PHASE_VOLTAGE and
//!    PHASE_CURRENT frames) and calls `Firmware::tick(now_us)` with a free-running microsecond
//!    timer, then transmits what it returns.
//!
//! Here in the emulator both are replaced by a **tape** in memory and the **UART**: the host
//! puts the inbound frames of a logged run, tick by tick, into the board's PSRAM with qemu's
//! `-device loader` before the core starts ([`Tape`]: 16 MiB at `0x2100_0000`, the `TAPE`
//! region of `memory.x`, outside the firmware's 8 KiB RAM budget), and the harness writes what
//! the core sends, and its report, as checked lines to UART0 ([`Line`]), which qemu hands to
//! the host (`-serial stdio`). The last line is an end marker ([`finish`]); then the harness
//! asks for a system reset (`AIRCR.SYSRESETREQ`), which ends a qemu run with `-no-reboot` (the
//! host stops qemu at the end marker anyway).
//!
//! # Tape format (all integers little-endian)
//!
//! - Header ([`TAPE_HEADER_BYTES`]): the binary's magic (8 bytes: [`TAPE_MAGIC`] for `replay`),
//!   the body's length in bytes (u32, at most the region's size less the header) and the body's
//!   CRC-32 (IEEE, as zlib computes it; u32).
//! - `replay`'s body: the firmware configuration image (`firmware::Config::to_image`,
//!   `firmware::CONFIG_IMAGE_LEN` bytes), then per tick: time µs (u64), the number of inbound
//!   frames (u8), and that many frames of [`FRAME_BYTES`] each: identifier (u16), length (u8),
//!   8 data bytes. (`codec`'s body is its own: see that binary.)
//!
//! # UART lines
//!
//! Each line is `PAYLOAD CRC\n`, where CRC is the CRC-32 of PAYLOAD's bytes in 8 hex digits, so
//! the host can tell a damaged or forged line from a good one. PAYLOAD may be binary: a newline
//! in it is sent as the two bytes `DB DC`, a `DB` as `DB DD` (SLIP's byte stuffing; a text
//! payload is sent as it is). PAYLOAD starts with a tag: `T` and binary tick outputs (per tick,
//! the number of frames the core sent, u8, and the frames in tape form; a few hundred bytes of
//! ticks to a line: the UART is the slow part of a run, so every byte counts), `C` and a
//! codec record's text (`codec`), the binary's report line (`M4 key=value …`, `CODEC key=value …`), `PANIC …`, `HARDFAULT …` or
//! `UNEXPECTED EXCEPTION …` after a fault, and last `END lines=N ok=0|1`, where N counts the
//! lines before it, so a lost line is noticed too.
//!
//! # Measuring
//!
//! - **Stack**: at start-up the free RAM between the end of `.bss` and the stack pointer is
//!   painted with [`STACK_PAINT`]; at the end the lowest word that changed gives the stack's
//!   high-water mark ([`stack_high_water_bytes`]).
//! - **Instructions per tick**: qemu runs with `-icount shift=0`, so its virtual clock advances
//!   exactly 1 ns per instruction executed, and SysTick counts that clock (the board's 25 MHz
//!   processor clock: one count per 40 instructions). SysTick is read before and after each
//!   `Firmware::step`; the counts are converted with a calibration measured in the same run on a
//!   loop of known length ([`calibrate`]: `subs`/`bne`, two instructions an iteration), so the
//!   figure does not rest on the board's clock frequency. Writing to the UART happens outside
//!   the measured `step` calls.

#![no_std]

use core::fmt::Write as _;
use core::panic::PanicInfo;
use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{exception, ExceptionFrame};
use firmware::{CanId, Frame};

/// `replay`'s tape magic: its first 8 bytes.
pub const TAPE_MAGIC: [u8; 8] = *b"RECDM4T2";
/// Bytes of the tape's header: magic, body length, body CRC-32.
pub const TAPE_HEADER_BYTES: usize = 16;
/// Bytes of one frame on a tape.
pub const FRAME_BYTES: usize = 11;
/// What free RAM is painted with before the run.
pub const STACK_PAINT: u32 = 0xC0FF_EE55;

/// The CRC-32 (IEEE 802.3, reflected polynomial `0xEDB8_8320`), four bits at a time: a 64-byte
/// table in flash instead of zlib's kilobyte.
#[derive(Clone, Copy)]
pub struct Crc32(u32);

/// `Crc32`'s table: the remainder of each 4-bit value.
const CRC_NIBBLES: [u32; 16] = {
    let mut table = [0u32; 16];
    let mut i = 0;
    while i < 16 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 4 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

impl Crc32 {
    /// A CRC over no bytes yet.
    pub const fn new() -> Self {
        Self(!0)
    }

    /// Adds `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut c = self.0;
        for &b in bytes {
            c ^= u32::from(b);
            c = (c >> 4) ^ CRC_NIBBLES[(c & 15) as usize];
            c = (c >> 4) ^ CRC_NIBBLES[(c & 15) as usize];
        }
        self.0 = c;
    }

    /// The CRC of the bytes added.
    pub const fn value(self) -> u32 {
        !self.0
    }
}

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

/// The board's UART0 (an Arm CMSDK APB UART at `0x4000_4000` on mps2-an386), transmit only.
mod uart {
    const BASE: usize = 0x4000_4000;
    const DATA: *mut u32 = BASE as *mut u32;
    const STATE: *const u32 = (BASE + 0x4) as *const u32;
    const CTRL: *mut u32 = (BASE + 0x8) as *mut u32;
    const BAUDDIV: *mut u32 = (BASE + 0x10) as *mut u32;
    /// STATE: the transmit buffer holds a byte.
    const STATE_TX_FULL: u32 = 1;
    /// CTRL: transmitter enabled.
    const CTRL_TX_EN: u32 = 1;

    /// Enables the transmitter (the smallest divider the UART allows; qemu sends at once).
    pub fn enable() {
        // SAFETY: the UART's own registers, written only from this module.
        unsafe {
            core::ptr::write_volatile(BAUDDIV, 16);
            core::ptr::write_volatile(CTRL, CTRL_TX_EN);
        }
    }

    /// Waits until the transmit buffer is empty.
    pub fn drain() {
        // SAFETY: reads the UART's state register.
        while unsafe { core::ptr::read_volatile(STATE) } & STATE_TX_FULL != 0 {}
    }

    /// Sends one byte, waiting while the transmit buffer is full (the host reads slowly). Not
    /// inlined: every line's byte goes through here, and flash is what it saves.
    #[inline(never)]
    pub fn put(b: u8) {
        drain();
        // SAFETY: the UART's data register; the buffer is empty.
        unsafe { core::ptr::write_volatile(DATA, u32::from(b)) };
    }
}

/// Lines sent so far (the end marker's count).
static LINES: AtomicU32 = AtomicU32::new(0);

/// The escape byte of a line's payload: a newline in the payload is sent as `ESCAPE`,
/// [`ESCAPED_NEWLINE`], an `ESCAPE` as `ESCAPE`, [`ESCAPED_ESCAPE`] (SLIP's byte stuffing).
pub const ESCAPE: u8 = 0xDB;
/// What follows [`ESCAPE`] for a newline.
pub const ESCAPED_NEWLINE: u8 = 0xDC;
/// What follows [`ESCAPE`] for an `ESCAPE`.
pub const ESCAPED_ESCAPE: u8 = 0xDD;

/// One line to the host over the UART, sent as it is written: `PAYLOAD CRC\n` (see the crate
/// docs), the payload's newlines and escape bytes escaped, so that it may be binary.
pub struct Line {
    crc: Crc32,
    len: usize,
}

impl Line {
    /// A line starting with `tag`.
    pub fn new(tag: &str) -> Self {
        uart::enable();
        let mut line = Self {
            crc: Crc32::new(),
            len: 0,
        };
        line.bytes(tag.as_bytes());
        line
    }

    /// Appends bytes, binary or text.
    #[inline(never)]
    pub fn bytes(&mut self, bytes: &[u8]) {
        self.crc.update(bytes);
        self.len += bytes.len();
        for &b in bytes {
            match b {
                b'\n' => {
                    uart::put(ESCAPE);
                    uart::put(ESCAPED_NEWLINE);
                }
                ESCAPE => {
                    uart::put(ESCAPE);
                    uart::put(ESCAPED_ESCAPE);
                }
                _ => uart::put(b),
            }
        }
    }

    /// Bytes of payload so far.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the payload is empty (it never is: it has its tag).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends ` key=value`.
    pub fn kv(mut self, key: &str, value: impl core::fmt::Display) -> Self {
        let _ = write!(self, " {key}={value}");
        self
    }

    /// Appends a frame in tape form (binary).
    pub fn frame(&mut self, f: &Frame) {
        self.bytes(&f.id.raw().to_le_bytes());
        self.bytes(&[f.len]);
        self.bytes(&f.data);
    }

    /// Appends bytes in hex, two digits each.
    pub fn hex(&mut self, bytes: &[u8]) {
        const DIGITS: &[u8; 16] = b"0123456789ABCDEF";
        for &b in bytes {
            self.bytes(&[DIGITS[usize::from(b >> 4)], DIGITS[usize::from(b & 15)]]);
        }
    }

    /// Ends the line: its CRC and the newline.
    pub fn end(self) {
        let crc = self.crc.value();
        uart::put(b' ');
        for shift in (0..8).rev() {
            uart::put(b"0123456789ABCDEF"[((crc >> (shift * 4)) & 15) as usize]);
        }
        uart::put(b'\n');
        LINES.fetch_add(1, Ordering::Relaxed);
    }
}

impl core::fmt::Write for Line {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        self.bytes(s.as_bytes());
        Ok(())
    }
}

/// Ends the run: the end marker (`END lines=N ok=0|1`), then a system reset request, which
/// ends qemu (run with `-no-reboot`); on a board it restarts the firmware.
pub fn finish(ok: bool) -> ! {
    Line::new("END")
        .kv("lines", LINES.load(Ordering::Relaxed))
        .kv("ok", u8::from(ok))
        .end();
    uart::drain();
    cortex_m::peripheral::SCB::sys_reset()
}

/// Why a tape was refused (its name in the report line's `error=`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TapeError {
    /// The first 8 bytes are not the binary's magic (no tape was loaded, or another's).
    Magic,
    /// The declared body length runs past the tape's memory region.
    Length,
    /// The body's CRC-32 is not the header's.
    Crc,
}

impl TapeError {
    /// The name the report line gives it.
    pub fn name(self) -> &'static str {
        match self {
            TapeError::Magic => "bad-tape-magic",
            TapeError::Length => "bad-tape-length",
            TapeError::Crc => "bad-tape-crc",
        }
    }
}

extern "C" {
    /// Start of the tape's memory region (the board's PSRAM; `memory.x`).
    static __tape_start: u8;
    /// End of it.
    static __tape_end: u8;
}

/// The input tape, as the host's loader put it into the tape region, its header checked: a
/// cursor over the body that never reads past the declared length.
pub struct Tape {
    body: &'static [u8],
}

impl Tape {
    /// The tape in memory, if its header has `magic`, a length within the region and the body's
    /// CRC-32.
    pub fn load(magic: &[u8; 8]) -> Result<Self, TapeError> {
        let start = core::ptr::addr_of!(__tape_start);
        let len = core::ptr::addr_of!(__tape_end) as usize - start as usize;
        // SAFETY: the region is board RAM that nothing in this program writes (the linker
        // places nothing there); the loader filled it before the core started.
        let region: &'static [u8] = unsafe { core::slice::from_raw_parts(start, len) };
        let header = region.get(..TAPE_HEADER_BYTES).ok_or(TapeError::Length)?;
        if header[..8] != magic[..] {
            return Err(TapeError::Magic);
        }
        let word = |at: usize| {
            u32::from_le_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]])
        };
        let body = region[TAPE_HEADER_BYTES..]
            .get(..word(8) as usize)
            .ok_or(TapeError::Length)?;
        let mut crc = Crc32::new();
        crc.update(body);
        if crc.value() != word(12) {
            return Err(TapeError::Crc);
        }
        Ok(Self { body })
    }

    /// The next `n` bytes, or `None` (and nothing taken) if fewer are left.
    pub fn take(&mut self, n: usize) -> Option<&'static [u8]> {
        if n > self.body.len() {
            return None;
        }
        let (head, rest) = self.body.split_at(n);
        self.body = rest;
        Some(head)
    }

    /// The next `N` bytes as an array.
    pub fn take_array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.take(N)?.try_into().ok()
    }

    /// What is left of the body.
    pub fn rest(&self) -> &'static [u8] {
        self.body
    }

    /// Whether the body is used up.
    pub fn is_empty(&self) -> bool {
        self.body.is_empty()
    }
}

/// A frame from its tape form; `None` for an identifier past 11 bits or a length past 8.
pub fn frame_from_tape(b: &[u8; FRAME_BYTES]) -> Option<Frame> {
    let id = CanId::new(u16::from_le_bytes([b[0], b[1]]))?;
    let len = usize::from(b[2]);
    Frame::new(id, b.get(3..3 + len)?)
}

/// The cycle counter: SysTick counting the processor clock, free-running over its 24 bits.
pub struct Cycles {
    syst: cortex_m::peripheral::SYST,
}

/// SysTick's range.
const SYST_MASK: u32 = 0x00FF_FFFF;

impl Cycles {
    /// Starts SysTick (no interrupt).
    pub fn start(mut syst: cortex_m::peripheral::SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(SYST_MASK);
        syst.clear_current();
        syst.disable_interrupt();
        syst.enable_counter();
        Self { syst }
    }

    /// The counter now (it counts down).
    #[inline(always)]
    pub fn now(&self) -> u32 {
        let _ = &self.syst;
        cortex_m::peripheral::SYST::get_current()
    }

    /// Counts elapsed from `start` to `end` (readings of [`Cycles::now`], less than 2^24 apart).
    #[inline(always)]
    pub fn elapsed(start: u32, end: u32) -> u32 {
        start.wrapping_sub(end) & SYST_MASK
    }
}

/// Instructions per iteration of the calibration loop.
pub const CALIBRATION_INSNS_PER_ITER: u32 = 2;

/// Runs `iterations` of a two-instruction loop (`subs`, `bne`) and returns the SysTick counts it
/// took: with the loop's known instruction count this gives instructions per count.
pub fn calibrate(cycles: &Cycles, iterations: u32) -> u32 {
    let start = cycles.now();
    // SAFETY: a register-only countdown loop; it touches no memory.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) iterations.max(1) => _,
            options(nomem, nostack),
        );
    }
    Cycles::elapsed(start, cycles.now())
}

extern "C" {
    /// End of `.bss`/`.uninit` (cortex-m-rt's `link.x`).
    static __sheap: u32;
    /// Top of the stack (end of RAM).
    static _stack_start: u32;
}

/// The stack's bounds: (lowest address it may reach, its top).
fn stack_bounds() -> (usize, usize) {
    (
        core::ptr::addr_of!(__sheap) as usize,
        core::ptr::addr_of!(_stack_start) as usize,
    )
}

/// Bytes the stack may use: from its top down to the end of `.bss`.
pub fn stack_limit_bytes() -> usize {
    let (low, top) = stack_bounds();
    top - low
}

/// Paints the free RAM below the current stack pointer (less a margin for this call's frame).
pub fn paint_stack() {
    let (low, _) = stack_bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let mut p = low;
    while p + 4 <= sp.saturating_sub(64) {
        // SAFETY: RAM between the end of .bss and the stack pointer belongs to nothing yet.
        unsafe { core::ptr::write_volatile(p as *mut u32, STACK_PAINT) };
        p += 4;
    }
}

/// The deepest the stack has reached since [`paint_stack`], bytes below its top.
pub fn stack_high_water_bytes() -> usize {
    let (low, top) = stack_bounds();
    let mut p = low;
    // SAFETY: reads words of RAM between the end of .bss and the top of the stack.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == STACK_PAINT {
        p += 4;
    }
    top - p
}

/// Starts a fault's line on a line of its own (a line the fault cut short is left damaged, and
/// the host sees the fault line whole).
fn fault_line(tag: &str) -> Line {
    uart::enable();
    uart::put(b'\n');
    Line::new(tag)
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    let mut line = fault_line("PANIC");
    if let Some(loc) = info.location() {
        let _ = write!(line, " at {}:{}", loc.file(), loc.line());
    }
    line.end();
    finish(false)
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    let mut line = fault_line("HARDFAULT");
    let _ = write!(line, " pc={:#010x} lr={:#010x}", frame.pc(), frame.lr());
    line.end();
    finish(false)
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    let mut line = fault_line("UNEXPECTED EXCEPTION");
    let _ = write!(line, " {irqn}");
    line.end();
    finish(false)
}
