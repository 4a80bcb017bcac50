//! The buses: what carries encoded frames between the host's nodes and the firmware.
//!
//! [`FrameBus`] is what a loop needs of a bus (send; take what has arrived, never waiting; wait
//! with a bound). Transports: [`can`] (SocketCAN: vcan in tests, a real adapter on the bench) and
//! [`loopback`] (in-process: the lockstep loopback bus, and a channel pair that stands in for a
//! CAN bus in tests).

pub mod can;
pub mod loopback;

pub use can::{CanBus, LOCKSTEP_SPIN};
pub use loopback::{ChannelBus, LoopbackBus, LOOPBACK_DEPTH};

use crate::error::HostError;
use firmware::{BusError, Frame};
use std::time::{Duration, SystemTime};

/// What a read produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BusEvent {
    /// A classic standard-ID data frame, with the kernel's receive time.
    Frame {
        /// The frame.
        frame: Frame,
        /// Receive timestamp (SO_TIMESTAMPNS).
        received: SystemTime,
    },
    /// The controller reported a condition the firmware treats as a bus fault.
    Error(BusError),
    /// A frame of no interest (extended ID, remote, CAN FD, an error report that is not a fault).
    Ignored,
}

/// What the bench loop needs of a bus: send a frame; take what has arrived, never waiting.
/// [`CanBus`] on the bench and over vcan; [`ChannelBus`] in process (tests).
pub trait FrameBus: Send {
    /// Sends one frame.
    fn send_frame(&self, frame: &Frame) -> Result<(), HostError>;
    /// The next event already received, if any.
    fn try_recv(&mut self) -> Result<Option<BusEvent>, HostError>;
    /// Waits up to `timeout` (sleeping, not spinning) for the next event.
    fn recv_wait(&mut self, timeout: Duration) -> Result<Option<BusEvent>, HostError>;
}
