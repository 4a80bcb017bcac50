//! Re-runs the firmware core on a tape of logged inbound frames (see the crate docs) and sends
//! what it sends, tick by tick, in `T` lines: `Firmware::step(t, inbound)` exactly as
//! `recd replay --verify` calls it on the host. Then one report line and the end marker:
//!
//! `M4 ticks=… frames_in=… frames_out=… bad_frames=… dropped_frames=… truncated=…
//! step_counts=… step_counts_max=… calib_counts=… calib_insns=… stack_bytes=… stack_limit=…`
//!
//! (`step_counts`: SysTick counts summed over all `step` calls; `calib_*`: the calibration
//! loop's counts and known instruction count; `truncated`: the tape ended inside a tick, which
//! only a corrupted tape does). A tape it refuses gives `M4 error=…` instead (`bad-tape-magic`,
//! `bad-tape-length`, `bad-tape-crc`, `bad-config-image`) and a failed end marker.

#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::{Config, Firmware, Frame, CONFIG_IMAGE_LEN};
use firmware_cortex_m4 as m4;
use m4::{Line, Tape, FRAME_BYTES};

/// Frames one tick takes from the tape (a logged tick has at most five); the rest are counted
/// as dropped.
const TICK_FRAMES: usize = 16;

/// Bytes of a `T` line's payload after which it is ended (a tick adds at most 23).
const LINE_BYTES: usize = 240;

/// Iterations of the calibration loop (200,000 instructions).
const CALIBRATION_ITERS: u32 = 100_000;

/// Refuses the tape: the report line names why.
fn refuse(why: &str) -> ! {
    Line::new("M4").kv("error", why).end();
    m4::finish(false)
}

#[entry]
fn main() -> ! {
    m4::paint_stack();
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        refuse("peripherals")
    };
    let cycles = m4::Cycles::start(peripherals.SYST);
    let calib_counts = m4::calibrate(&cycles, CALIBRATION_ITERS);

    let mut tape = Tape::load(&m4::TAPE_MAGIC).unwrap_or_else(|e| refuse(e.name()));
    let Some(cfg) = tape
        .take_array::<CONFIG_IMAGE_LEN>()
        .and_then(|image| Config::from_image(&image))
    else {
        refuse("bad-config-image")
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
    let mut line: Option<Line> = None;
    while !tape.is_empty() {
        let Some(head) = tape.take_array::<9>() else {
            truncated = true;
            break;
        };
        let mut t = [0u8; 8];
        t.copy_from_slice(&head[..8]);
        let t_us = u64::from_le_bytes(t);
        let mut inbound: heapless::Vec<Frame, TICK_FRAMES> = heapless::Vec::new();
        for _ in 0..head[8] {
            let Some(raw) = tape.take_array::<FRAME_BYTES>() else {
                truncated = true;
                break;
            };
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
        let open = line.get_or_insert_with(|| Line::new("T"));
        open.bytes(&[out.len() as u8]);
        for f in &out {
            open.frame(f);
        }
        if let Some(full) = line.take_if(|l| l.len() >= LINE_BYTES) {
            full.end();
        }
        frames_out += out.len() as u32;
    }
    if let Some(last) = line {
        last.end();
    }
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
        .end();
    m4::finish(true)
}
