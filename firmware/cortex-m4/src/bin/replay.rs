//! Re-runs the firmware core on a tape of logged inbound frames (see the crate docs) and writes
//! what it sends, tick by tick: `Firmware::step(t, inbound)` exactly as `recd replay --verify`
//! calls it on the host. Ends with one report line:
//!
//! `M4 ticks=… frames_in=… frames_out=… bad_frames=… dropped_frames=… truncated=…
//! step_counts=… step_counts_max=… calib_counts=… calib_insns=… stack_bytes=… stack_limit=…
//! ok=…`
//!
//! (`step_counts`: SysTick counts summed over all `step` calls; `calib_*`: the calibration
//! loop's counts and known instruction count; `ok`: the output reached the host; `truncated`:
//! the tape ended inside a tick, which only a corrupted tape does.)

#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::{Config, Firmware, Frame, CONFIG_IMAGE_LEN};
use firmware_cortex_m4 as m4;
use m4::{HostFile, Line, Mode, Reader, Writer, FRAME_BYTES};

/// Frames one tick takes from the tape (a logged tick has at most five); the rest are counted
/// as dropped.
const TICK_FRAMES: usize = 16;

/// Iterations of the calibration loop (200,000 instructions).
const CALIBRATION_ITERS: u32 = 100_000;

#[entry]
fn main() -> ! {
    m4::paint_stack();
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        m4::report!("M4 error=peripherals");
        m4::exit(false)
    };
    let cycles = m4::Cycles::start(peripherals.SYST);
    let calib_counts = m4::calibrate(&cycles, CALIBRATION_ITERS);

    let (Some(input), Some(output)) = (
        HostFile::open(m4::TAPE_IN, Mode::Read),
        HostFile::open(m4::TAPE_OUT, Mode::Write),
    ) else {
        m4::report!("M4 error=cannot-open-tapes");
        m4::exit(false)
    };
    let mut input = Reader::new(input);
    let mut output = Writer::new(output);

    let mut magic = [0u8; 8];
    let mut image = [0u8; CONFIG_IMAGE_LEN];
    if !input.read_exact(&mut magic) || magic != m4::TAPE_MAGIC || !input.read_exact(&mut image) {
        m4::report!("M4 error=bad-tape-header");
        m4::exit(false)
    }
    let Some(cfg) = Config::from_image(&image) else {
        m4::report!("M4 error=bad-config-image");
        m4::exit(false)
    };
    let mut fw = Firmware::new(cfg);

    let mut ticks: u32 = 0;
    let mut frames_in: u32 = 0;
    let mut frames_out: u32 = 0;
    let mut bad_frames: u32 = 0;
    let mut dropped_frames: u32 = 0;
    let mut step_counts: u64 = 0;
    let mut step_counts_max: u32 = 0;
    let mut truncated = false;
    loop {
        let mut head = [0u8; 9];
        if !input.read_exact(&mut head) {
            break;
        }
        let mut t = [0u8; 8];
        t.copy_from_slice(&head[..8]);
        let t_us = u64::from_le_bytes(t);
        let mut inbound: heapless::Vec<Frame, TICK_FRAMES> = heapless::Vec::new();
        for _ in 0..head[8] {
            let mut raw = [0u8; FRAME_BYTES];
            if !input.read_exact(&mut raw) {
                truncated = true;
                break;
            }
            match m4::frame_from_tape(&raw) {
                Some(f) => {
                    frames_in += 1;
                    if inbound.push(f).is_err() {
                        dropped_frames += 1;
                    }
                }
                None => bad_frames += 1,
            }
        }
        if truncated {
            break;
        }
        let start = cycles.now();
        let out = fw.step(t_us, &inbound);
        let counts = m4::Cycles::elapsed(start, cycles.now());
        step_counts += u64::from(counts);
        step_counts_max = step_counts_max.max(counts);
        ticks += 1;
        // A tick sends at most two frames (the Outbox's capacity).
        output.put(&[out.len() as u8]);
        for f in &out {
            output.put_frame(f);
        }
        frames_out += out.len() as u32;
    }
    output.flush();
    let ok = output.ok;
    Line::new("M4")
        .kv("ticks", ticks)
        .kv("frames_in", frames_in)
        .kv("frames_out", frames_out)
        .kv("bad_frames", bad_frames)
        .kv("dropped_frames", dropped_frames)
        .kv("truncated", u8::from(truncated))
        .kv("step_counts", step_counts)
        .kv("step_counts_max", step_counts_max)
        .kv("calib_counts", calib_counts)
        .kv(
            "calib_insns",
            CALIBRATION_ITERS * m4::CALIBRATION_INSNS_PER_ITER,
        )
        .kv("stack_bytes", m4::stack_high_water_bytes())
        .kv("stack_limit", m4::stack_limit_bytes())
        .kv("ok", u8::from(ok))
        .print();
    m4::exit(ok)
}
