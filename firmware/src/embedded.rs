//! Adapter to the `embedded-can` traits, so the core runs over any embedded-can driver.

use crate::protocol::{CanId, Frame};
use embedded_can::{Id, StandardId};

impl Frame {
    /// From a driver frame: `None` for extended IDs, remote frames and DLC > 8.
    pub fn from_embedded<F: embedded_can::Frame>(frame: &F) -> Option<Frame> {
        if frame.is_remote_frame() {
            return None;
        }
        match frame.id() {
            Id::Standard(id) => Frame::new(CanId::new(id.as_raw())?, frame.data()),
            Id::Extended(_) => None,
        }
    }

    /// Into a driver frame.
    pub fn to_embedded<F: embedded_can::Frame>(&self) -> Option<F> {
        F::new(StandardId::new(self.id.raw())?, self.payload())
    }
}
