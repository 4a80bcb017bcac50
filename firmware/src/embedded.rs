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

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::ExtendedId;

    /// A minimal driver frame type, as a HAL would define it.
    #[derive(Debug, PartialEq)]
    struct HalFrame {
        id: Id,
        data: heapless::Vec<u8, 8>,
        remote: bool,
    }

    impl embedded_can::Frame for HalFrame {
        fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
            Some(Self {
                id: id.into(),
                data: heapless::Vec::from_slice(data).ok()?,
                remote: false,
            })
        }
        fn new_remote(id: impl Into<Id>, _dlc: usize) -> Option<Self> {
            Some(Self {
                id: id.into(),
                data: heapless::Vec::new(),
                remote: true,
            })
        }
        fn is_extended(&self) -> bool {
            matches!(self.id, Id::Extended(_))
        }
        fn is_remote_frame(&self) -> bool {
            self.remote
        }
        fn id(&self) -> Id {
            self.id
        }
        fn dlc(&self) -> usize {
            self.data.len()
        }
        fn data(&self) -> &[u8] {
            &self.data
        }
    }

    #[test]
    fn round_trips_through_a_driver_frame() {
        let f =
            Frame::new(CanId::new(0x110).expect("id"), &[1, 2, 3, 4, 5, 6, 7, 8]).expect("frame");
        let hal: HalFrame = f.to_embedded().expect("fits");
        assert_eq!(Frame::from_embedded(&hal), Some(f));
        let ext = <HalFrame as embedded_can::Frame>::new(ExtendedId::new(0x110).expect("id"), &[0])
            .expect("frame");
        assert_eq!(Frame::from_embedded(&ext), None);
        let remote =
            <HalFrame as embedded_can::Frame>::new_remote(StandardId::new(0x110).expect("id"), 8)
                .expect("frame");
        assert_eq!(Frame::from_embedded(&remote), None);
    }
}
