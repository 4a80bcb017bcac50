//! Buses carrying real encoded frames between the host's nodes and the firmware.
//!
//! [`LoopbackBus`] is the in-process bus of lockstep runs: two bounded queues (host → firmware,
//! firmware → host), no allocation; a full queue drops the frame and counts it, as a CAN
//! controller's full transmit mailbox would.

use firmware::Frame;
use heapless::Deque;

/// Queue depth per direction (a tick puts at most 4 frames on the bus per direction).
pub const LOOPBACK_DEPTH: usize = 16;

/// The in-process bus.
#[derive(Debug, Default)]
pub struct LoopbackBus {
    to_firmware: Deque<Frame, LOOPBACK_DEPTH>,
    to_host: Deque<Frame, LOOPBACK_DEPTH>,
    dropped: u64,
}

impl LoopbackBus {
    /// Empty queues.
    pub fn new() -> Self {
        Self::default()
    }

    /// Host side sends.
    pub fn send_to_firmware(&mut self, frame: Frame) {
        if self.to_firmware.push_back(frame).is_err() {
            self.dropped += 1;
        }
    }

    /// Firmware side sends.
    pub fn send_to_host(&mut self, frame: Frame) {
        if self.to_host.push_back(frame).is_err() {
            self.dropped += 1;
        }
    }

    /// Firmware side receives.
    pub fn recv_at_firmware(&mut self) -> Option<Frame> {
        self.to_firmware.pop_front()
    }

    /// Host side receives.
    pub fn recv_at_host(&mut self) -> Option<Frame> {
        self.to_host.pop_front()
    }

    /// Frames dropped on full queues.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}
