//! A log's frames grouped by tick, bounded: what `recd replay` holds of a log it reads whole.

use crate::log::Dir;
use firmware::Frame;

/// Most frames a [`Ticks`] holds: a replay that reads the log whole (`--bus`, `--m4`, a
/// candump log, an MCAP log with ticks out of time order or parameters after its first frame)
/// holds every frame, 12 bytes each. A 600 s NEDC closed loop logs 2.5 million frames in
/// 600,000 ticks, so 8,000,000 is about 1,900 s (the whole NEDC is 1,180 s). A streamed
/// `--verify` holds a few thousand ticks at a time: there this bounds only a single hostile
/// tick. Near both limits, out of time order (sorted: the frames twice), `replay --verify`
/// peaked at 327–365 MB in runs here (`host/tests/hostile_logs.rs`, `most-held.mcap`).
pub const MAX_HELD_FRAMES: usize = 8_000_000;

/// Most ticks a [`Ticks`] holds (24 bytes each): 2,000,000 is 2,000 s at 1 kHz.
pub const MAX_HELD_TICKS: usize = 2_000_000;

/// A log's frames grouped by tick time, in time order: three vectors for the whole log, no
/// allocation per tick. Holds at most [`MAX_HELD_FRAMES`] frames in [`MAX_HELD_TICKS`] ticks:
/// what would go past is refused and [`Ticks::full`] says so (the caller refuses the log).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ticks {
    pub(super) spans: Vec<TickSpan>,
    pub(super) inbound: Vec<Frame>,
    pub(super) outbound: Vec<Frame>,
    pub(super) unsorted: bool,
    pub(super) full: bool,
}

/// One tick: its time and where its frames are (u32 offsets: the limits keep them small).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TickSpan {
    pub(super) t_us: u64,
    pub(super) inbound: std::ops::Range<u32>,
    pub(super) outbound: std::ops::Range<u32>,
}

fn range(r: &std::ops::Range<u32>) -> std::ops::Range<usize> {
    r.start as usize..r.end as usize
}

impl Ticks {
    /// Adds a frame read at tick `t_us` (frames of one tick arrive together in a log written by
    /// `recd`; anything else is sorted by [`Ticks::finish`]). Past the limits the frame is
    /// dropped and the ticks marked [`Ticks::full`].
    pub fn push(&mut self, t_us: u64, dir: Dir, frame: Frame) {
        if self.inbound.len() + self.outbound.len() >= MAX_HELD_FRAMES {
            self.full = true;
            return;
        }
        match self.spans.last() {
            Some(last) if last.t_us == t_us => {}
            last => {
                if self.spans.len() >= MAX_HELD_TICKS {
                    self.full = true;
                    return;
                }
                if last.is_some_and(|l| l.t_us > t_us) {
                    self.unsorted = true;
                }
                let (i, o) = (self.inbound.len() as u32, self.outbound.len() as u32);
                self.spans.push(TickSpan {
                    t_us,
                    inbound: i..i,
                    outbound: o..o,
                });
            }
        }
        let Some(span) = self.spans.last_mut() else {
            return;
        };
        match dir {
            Dir::HostToFirmware => {
                self.inbound.push(frame);
                span.inbound.end = self.inbound.len() as u32;
            }
            Dir::FirmwareToHost => {
                self.outbound.push(frame);
                span.outbound.end = self.outbound.len() as u32;
            }
        }
    }

    /// Whether frames were refused for the limits ([`MAX_HELD_FRAMES`], [`MAX_HELD_TICKS`]).
    pub fn full(&self) -> bool {
        self.full
    }

    /// Puts out-of-order ticks in time order (a stable sort: the frames of a tick keep their
    /// order) and merges ticks that share a time. The spans are sorted in place and the frames
    /// copied once into vectors of their exact size: at most the frames twice, never a copy of
    /// every frame with its time.
    pub fn finish(&mut self) {
        if !self.unsorted {
            return;
        }
        self.spans.sort_by_key(|s| s.t_us);
        let mut inbound = Vec::with_capacity(self.inbound.len());
        let mut outbound = Vec::with_capacity(self.outbound.len());
        // Spans are rewritten in place: the one written (w) is never after the one read (k).
        let mut w = 0;
        for k in 0..self.spans.len() {
            let (t_us, i, o) = {
                let s = &self.spans[k];
                (s.t_us, range(&s.inbound), range(&s.outbound))
            };
            let (i0, o0) = (inbound.len() as u32, outbound.len() as u32);
            inbound.extend_from_slice(&self.inbound[i]);
            outbound.extend_from_slice(&self.outbound[o]);
            let (i1, o1) = (inbound.len() as u32, outbound.len() as u32);
            if w > 0 && self.spans[w - 1].t_us == t_us {
                self.spans[w - 1].inbound.end = i1;
                self.spans[w - 1].outbound.end = o1;
            } else {
                self.spans[w] = TickSpan {
                    t_us,
                    inbound: i0..i1,
                    outbound: o0..o1,
                };
                w += 1;
            }
        }
        self.spans.truncate(w);
        self.inbound = inbound;
        self.outbound = outbound;
        self.unsorted = false;
    }

    /// Moves every tick but the last (which may still be filling) out into a batch: `fresh` (a
    /// spent batch, reused) takes this one's place with the last tick in it.
    pub(super) fn split_last(&mut self, mut fresh: Ticks) -> Ticks {
        fresh.clear();
        if let Some(last) = self.spans.pop() {
            let (i, o) = (range(&last.inbound), range(&last.outbound));
            fresh.spans.push(TickSpan {
                t_us: last.t_us,
                inbound: 0..i.len() as u32,
                outbound: 0..o.len() as u32,
            });
            fresh.inbound.extend_from_slice(&self.inbound[i.clone()]);
            fresh.outbound.extend_from_slice(&self.outbound[o.clone()]);
            self.inbound.truncate(i.start);
            self.outbound.truncate(o.start);
        }
        fresh.full = self.full;
        std::mem::replace(self, fresh)
    }

    /// Appends `other`'s ticks (a later stretch of the log): a first tick at this one's last time
    /// joins it; an earlier one marks the ticks unsorted.
    pub(super) fn append(&mut self, other: &Ticks) {
        self.unsorted |= other.unsorted;
        self.full |= other.full;
        for (t_us, inbound, outbound) in other.iter() {
            let joins = self.spans.last().is_some_and(|l| l.t_us == t_us);
            if self.inbound.len() + self.outbound.len() + inbound.len() + outbound.len()
                > MAX_HELD_FRAMES
                || (!joins && self.spans.len() >= MAX_HELD_TICKS)
            {
                self.full = true;
                return;
            }
            let (i, o) = (self.inbound.len() as u32, self.outbound.len() as u32);
            self.inbound.extend_from_slice(inbound);
            self.outbound.extend_from_slice(outbound);
            let (i1, o1) = (self.inbound.len() as u32, self.outbound.len() as u32);
            match self.spans.last_mut() {
                Some(last) if joins => {
                    last.inbound.end = i1;
                    last.outbound.end = o1;
                }
                last => {
                    if last.is_some_and(|l| l.t_us > t_us) {
                        self.unsorted = true;
                    }
                    self.spans.push(TickSpan {
                        t_us,
                        inbound: i..i1,
                        outbound: o..o1,
                    });
                }
            }
        }
    }

    /// Empties, keeping the allocations.
    pub(super) fn clear(&mut self) {
        self.spans.clear();
        self.inbound.clear();
        self.outbound.clear();
        self.unsorted = false;
        self.full = false;
    }

    /// The time of the first and of the last tick, µs.
    pub(super) fn time_range(&self) -> Option<(u64, u64)> {
        Some((self.spans.first()?.t_us, self.spans.last()?.t_us))
    }

    /// A truncated log ends mid-tick: its last tick is left out of a comparison.
    pub(super) fn drop_last(&mut self) {
        if let Some(s) = self.spans.pop() {
            self.inbound.truncate(s.inbound.start as usize);
            self.outbound.truncate(s.outbound.start as usize);
        }
    }

    /// Ticks held.
    pub fn len(&self) -> usize {
        self.spans.len()
    }

    /// Whether no tick is held.
    pub fn is_empty(&self) -> bool {
        self.spans.is_empty()
    }

    /// Frames into the firmware.
    pub fn inbound_count(&self) -> usize {
        self.inbound.len()
    }

    /// Frames out of the firmware.
    pub fn outbound_count(&self) -> usize {
        self.outbound.len()
    }

    /// (time, inbound frames, logged outbound frames) of each tick.
    pub fn iter(&self) -> impl Iterator<Item = (u64, &[Frame], &[Frame])> + '_ {
        self.spans.iter().map(|s| {
            (
                s.t_us,
                &self.inbound[range(&s.inbound)],
                &self.outbound[range(&s.outbound)],
            )
        })
    }
}
