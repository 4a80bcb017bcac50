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

    /// Whether both queues are empty (between the ticks of a lockstep run).
    pub fn is_idle(&self) -> bool {
        self.to_firmware.is_empty() && self.to_host.is_empty()
    }

    /// Frames dropped on full queues.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// One end of an in-process two-node bus over channels: what one end sends the other receives,
/// stamped with the wall clock. For tests of the bench loop without SocketCAN (a channel send
/// may allocate: not a model of a controller's mailbox, and not used in a production loop).
pub struct ChannelBus {
    tx: std::sync::mpsc::Sender<Frame>,
    rx: std::sync::mpsc::Receiver<Frame>,
}

impl ChannelBus {
    /// Two connected ends.
    pub fn pair() -> (Self, Self) {
        let (a_tx, b_rx) = std::sync::mpsc::channel();
        let (b_tx, a_rx) = std::sync::mpsc::channel();
        (Self { tx: a_tx, rx: a_rx }, Self { tx: b_tx, rx: b_rx })
    }

    /// Waits up to `timeout` for a frame.
    pub fn recv_timeout(&self, timeout: std::time::Duration) -> Option<Frame> {
        self.rx.recv_timeout(timeout).ok()
    }
}

impl crate::bus::FrameBus for ChannelBus {
    fn send_frame(&self, frame: &Frame) -> Result<(), crate::error::HostError> {
        // The other end gone is a bus without listeners: the frame is lost, as on CAN.
        let _ = self.tx.send(*frame);
        Ok(())
    }

    fn recv_wait(
        &mut self,
        timeout: std::time::Duration,
    ) -> Result<Option<crate::bus::BusEvent>, crate::error::HostError> {
        Ok(self
            .rx
            .recv_timeout(timeout)
            .ok()
            .map(|frame| crate::bus::BusEvent::Frame {
                frame,
                received: std::time::SystemTime::now(),
            }))
    }

    fn try_recv(&mut self) -> Result<Option<crate::bus::BusEvent>, crate::error::HostError> {
        Ok(self
            .rx
            .try_recv()
            .ok()
            .map(|frame| crate::bus::BusEvent::Frame {
                frame,
                received: std::time::SystemTime::now(),
            }))
    }
}
