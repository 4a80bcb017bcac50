//! The firmware core on a Cortex-M4F: a bare-metal harness for `thumbv7em-none-eabihf` that runs
//! the unchanged `firmware` crate in qemu's `mps2-an386` board (Cortex-M4 with FPU), fed with the
//! frames of a logged run, so that the host can check bit for bit that the microcontroller build
//! sends what the host build sent, and measure what a firmware engineer asks first: flash, RAM,
//! stack and instructions per tick.
//!
//! What it must never do: contain firmware logic (everything it runs is `firmware::Firmware`,
//! as `recd replay --verify` runs it), hide a fault (a panic or a HardFault is reported through
//! semihosting and ends the run with a failure status), or trust its input: a tape with a bad
//! header, a frame of more than 8 bytes or an identifier past 11 bits is counted and skipped,
//! never a crash.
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
//! Here in the emulator both are replaced by a **tape**: the host writes the inbound frames of a
//! logged run, tick by tick, to a file, and the harness reads it through semihosting
//! (`SYS_OPEN`/`SYS_READ`, so qemu runs with `-semihosting-config enable=on,target=native`) and
//! writes what the core sends to another file. Files are named relative to qemu's working
//! directory: [`TAPE_IN`] and [`TAPE_OUT`]; a one-line report goes to semihosting's console
//! (qemu's stdout).
//!
//! # Tape format (all integers little-endian)
//!
//! - Input: [`TAPE_MAGIC`] (8 bytes), the firmware configuration image
//!   (`firmware::Config::to_image`, `firmware::CONFIG_IMAGE_LEN` bytes), then per tick: time µs
//!   (u64), the number of inbound frames (u8), and that many frames of [`FRAME_BYTES`] each:
//!   identifier (u16), length (u8), 8 data bytes.
//! - Output: per tick, the number of frames the core sent (u8) and the frames, in the same form.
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
//!   figure does not rest on the board's clock frequency.

#![no_std]

use core::fmt::Write as _;
use core::panic::PanicInfo;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hio, syscall};
use firmware::{CanId, Frame};

/// The input tape's name (relative to qemu's working directory).
pub const TAPE_IN: &str = "m4-in.bin\0";
/// The output tape's name.
pub const TAPE_OUT: &str = "m4-out.bin\0";
/// The input tape's first 8 bytes.
pub const TAPE_MAGIC: [u8; 8] = *b"RECDM4T1";
/// Bytes of one frame on a tape.
pub const FRAME_BYTES: usize = 11;
/// What free RAM is painted with before the run.
pub const STACK_PAINT: u32 = 0xC0FF_EE55;

/// Prints to the semihosting console (qemu's stdout); output that does not fit is cut.
#[macro_export]
macro_rules! report {
    ($($arg:tt)*) => {{
        let mut line: heapless::String<160> = heapless::String::new();
        let _ = core::fmt::Write::write_fmt(&mut line, format_args!($($arg)*));
        $crate::console(line.as_bytes());
    }};
}

/// Writes bytes to the semihosting console.
pub fn console(bytes: &[u8]) {
    if let Ok(mut out) = hio::hstdout() {
        let _ = out.write_all(bytes);
        let _ = out.write_all(b"\n");
    }
}

/// Ends the run: qemu exits 0 on success, 1 on failure.
pub fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // qemu does not come back from SYS_EXIT; a debugger might.
    loop {
        cortex_m::asm::bkpt();
    }
}

/// A host file opened through semihosting.
pub struct HostFile {
    fd: usize,
}

/// Semihosting `SYS_OPEN` modes.
#[derive(Clone, Copy)]
pub enum Mode {
    /// "rb".
    Read = 1,
    /// "wb".
    Write = 5,
}

impl HostFile {
    /// Opens `name` (NUL-terminated).
    pub fn open(name: &str, mode: Mode) -> Option<Self> {
        let bytes = name.as_bytes();
        let len = bytes.len().checked_sub(1)?;
        // SAFETY: SYS_OPEN reads `len` bytes of the name, which lives for the call.
        let fd = unsafe { syscall!(OPEN, bytes.as_ptr(), mode as usize, len) } as isize;
        (fd >= 0).then_some(Self { fd: fd as usize })
    }

    /// Reads up to `buf.len()` bytes; the count read (0 at the end of the file or on an error).
    pub fn read(&mut self, buf: &mut [u8]) -> usize {
        // SAFETY: SYS_READ writes at most `buf.len()` bytes into `buf`; it returns the count
        // *not* read.
        let left = unsafe { syscall!(READ, self.fd, buf.as_mut_ptr(), buf.len()) };
        buf.len().saturating_sub(left)
    }

    /// Writes all of `buf`; false on a host error.
    pub fn write(&mut self, buf: &[u8]) -> bool {
        // SAFETY: SYS_WRITE reads `buf.len()` bytes of `buf`; it returns the count not written.
        let left = unsafe { syscall!(WRITE, self.fd, buf.as_ptr(), buf.len()) };
        left == 0
    }
}

impl Drop for HostFile {
    fn drop(&mut self) {
        // SAFETY: closes the descriptor this value owns.
        unsafe {
            syscall!(CLOSE, self.fd);
        }
    }
}

/// A buffered reader over a host file (semihosting calls are traps into the emulator: a few
/// hundred bytes at a time keeps them rare).
pub struct Reader {
    file: HostFile,
    buf: [u8; 256],
    at: usize,
    end: usize,
}

impl Reader {
    /// Reads through `file`.
    pub fn new(file: HostFile) -> Self {
        Self {
            file,
            buf: [0; 256],
            at: 0,
            end: 0,
        }
    }

    /// Fills `out` completely; false if the file ended first.
    pub fn read_exact(&mut self, out: &mut [u8]) -> bool {
        let mut done = 0;
        while done < out.len() {
            if self.at == self.end {
                self.at = 0;
                self.end = self.file.read(&mut self.buf);
                if self.end == 0 {
                    return false;
                }
            }
            let n = (self.end - self.at).min(out.len() - done);
            out[done..done + n].copy_from_slice(&self.buf[self.at..self.at + n]);
            self.at += n;
            done += n;
        }
        true
    }
}

/// A buffered writer to a host file.
pub struct Writer {
    file: HostFile,
    buf: heapless::Vec<u8, 256>,
    /// Whether every write so far reached the host.
    pub ok: bool,
}

impl Writer {
    /// Writes through `file`.
    pub fn new(file: HostFile) -> Self {
        Self {
            file,
            buf: heapless::Vec::new(),
            ok: true,
        }
    }

    /// Appends bytes.
    pub fn put(&mut self, bytes: &[u8]) {
        for &b in bytes {
            if self.buf.push(b).is_err() {
                self.flush();
                let _ = self.buf.push(b);
            }
        }
    }

    /// Hands what is buffered to the host.
    pub fn flush(&mut self) {
        if !self.buf.is_empty() {
            self.ok &= self.file.write(&self.buf);
            self.buf.clear();
        }
    }

    /// A frame in tape form.
    pub fn put_frame(&mut self, f: &Frame) {
        self.put(&f.id.raw().to_le_bytes());
        self.put(&[f.len]);
        self.put(&f.data);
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

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    if let Some(loc) = info.location() {
        report!("PANIC at {}:{}", loc.file(), loc.line());
    } else {
        report!("PANIC");
    }
    exit(false)
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    report!("HARDFAULT pc={:#010x} lr={:#010x}", frame.pc(), frame.lr());
    exit(false)
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    report!("UNEXPECTED EXCEPTION {}", irqn);
    exit(false)
}

/// Writes a line of `key=value` pairs to the console, for the host to parse.
pub struct Line(heapless::String<320>);

impl Line {
    /// An empty line starting with `tag`.
    pub fn new(tag: &str) -> Self {
        let mut s = heapless::String::new();
        let _ = s.push_str(tag);
        Self(s)
    }

    /// Appends ` key=value`.
    pub fn kv(mut self, key: &str, value: impl core::fmt::Display) -> Self {
        let _ = write!(self.0, " {key}={value}");
        self
    }

    /// Prints it.
    pub fn print(self) {
        console(self.0.as_bytes());
    }
}
