//! SocketCAN transport (the `socketcan` crate): a vcan interface in tests, a real adapter on the
//! bench. Frames carry their kernel receive timestamps; controller error frames (bus-off,
//! error-passive) are mapped to the firmware's bus fault.
//!
//! Opening checks the interface first, so that a missing or down interface is a clear bad-input
//! error (exit 2) naming it, not an I/O error from the first write.

use super::{BusEvent, FrameBus};
use crate::error::{BusFailure, HostError};
use firmware::{BusError, Frame};
use socketcan::{CanError, CanFrame, CanSocket, ErrorCause, Socket, SocketOptions};
use std::io::ErrorKind;
use std::time::Duration;

/// Linux errno: no buffer space (transmit queue full).
const ENOBUFS: i32 = 105;
/// Linux errno: network is down.
const ENETDOWN: i32 = 100;

/// How long a lockstep process polls for its peer's next frame before it sleeps
/// ([`CanBus::set_spin`]). In lockstep the peer answers within a tick's work: a poll that yields
/// the CPU between tries catches the answer without the sleep and wake-up, which cost hundreds
/// of µs each in an emulated guest (the round trip over vcan in the qemu guest went from 770 to
/// 300 µs); beyond this the process sleeps, so a stalled or dead peer costs no CPU.
pub const LOCKSTEP_SPIN: Duration = Duration::from_millis(2);

/// A raw CAN socket bound to one interface.
pub struct CanBus {
    socket: CanSocket,
    iface: String,
    spin: Duration,
}

/// Checks that `iface` exists and is up (sysfs), before any socket is opened.
pub fn check_interface(iface: &str) -> Result<(), HostError> {
    let bad = |why: String| HostError::BadValue {
        option: "--bus",
        why,
    };
    if iface.is_empty() || iface.contains('/') || iface.len() > 15 {
        return Err(bad(format!("`{iface}` is not a network interface name")));
    }
    let dir = std::path::Path::new("/sys/class/net").join(iface);
    if !dir.exists() {
        return Err(bad(format!(
            "CAN interface `{iface}` does not exist (for a virtual bus: `ip link add dev {iface} type vcan && ip link set up {iface}`)"
        )));
    }
    let flags = std::fs::read_to_string(dir.join("flags")).unwrap_or_default();
    let flags = u32::from_str_radix(flags.trim().trim_start_matches("0x"), 16).unwrap_or(0);
    if flags & 0x1 == 0 {
        return Err(bad(format!(
            "CAN interface `{iface}` is down (`ip link set up {iface}`)"
        )));
    }
    Ok(())
}

/// Maps a controller error frame to the firmware's bus fault, if it is one.
pub fn bus_error_of(error: &CanError) -> Option<BusError> {
    let mut out = None;
    for cause in error.causes() {
        match cause {
            ErrorCause::BusOff => return Some(BusError::BusOff),
            ErrorCause::Controller(p)
                if p.intersects(
                    socketcan::errors::ControllerProblems::RX_PASSIVE
                        | socketcan::errors::ControllerProblems::TX_PASSIVE,
                ) =>
            {
                out = Some(BusError::ErrorPassive)
            }
            _ => {}
        }
    }
    out
}

impl CanBus {
    /// Opens `iface` with error frames and receive timestamps enabled.
    pub fn open(iface: &str) -> Result<Self, HostError> {
        check_interface(iface)?;
        let io = |e: std::io::Error| HostError::Bus {
            iface: iface.to_string(),
            failure: BusFailure::Io(e),
        };
        let socket = CanSocket::open(iface).map_err(|e| match e.kind() {
            ErrorKind::Unsupported | ErrorKind::InvalidInput => HostError::BadValue {
                option: "--bus",
                why: format!("`{iface}` is not a CAN interface ({e})"),
            },
            _ => io(e),
        })?;
        socket.set_error_filter_accept_all().map_err(io)?;
        socket.set_recv_timestamp(true).map_err(io)?;
        socket.set_nonblocking(true).map_err(io)?;
        Ok(Self {
            socket,
            iface: iface.to_string(),
            spin: Duration::ZERO,
        })
    }

    /// [`CanBus::recv`] polls (yielding the CPU between tries) for up to `spin` before it sleeps:
    /// [`LOCKSTEP_SPIN`] for lockstep loops, zero (the default) for real time.
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin;
    }

    /// The run's error for a failure of this interface.
    fn failed(&self, failure: BusFailure) -> HostError {
        HostError::Bus {
            iface: self.iface.clone(),
            failure,
        }
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// Sends one frame (retries while the transmit queue is full, up to ~10 ms).
    pub fn send(&self, frame: &Frame) -> Result<(), HostError> {
        let Some(f) = frame.to_embedded::<CanFrame>() else {
            return Err(HostError::Unsendable { id: frame.id.raw() });
        };
        let mut tries = 0;
        loop {
            match self.socket.write_frame(&f) {
                Ok(()) => return Ok(()),
                Err(e)
                    if e.raw_os_error() == Some(ENOBUFS) || e.kind() == ErrorKind::WouldBlock =>
                {
                    tries += 1;
                    if tries > 100 {
                        return Err(self.failed(BusFailure::QueueFull));
                    }
                    std::thread::sleep(Duration::from_micros(100));
                }
                Err(e) if e.raw_os_error() == Some(ENETDOWN) => {
                    return Err(self.failed(BusFailure::Down));
                }
                Err(e) => return Err(self.failed(BusFailure::Io(e))),
            }
        }
    }

    /// Waits up to `timeout` for one event; `None` when the time ran out. The wait is a
    /// `ppoll` with nanosecond timeout (an `SO_RCVTIMEO` would round it up to a scheduler tick,
    /// 4 ms here); a zero timeout only looks.
    pub fn recv(&mut self, timeout: Duration) -> Result<Option<BusEvent>, HostError> {
        use nix::poll::{ppoll, PollFd, PollFlags};
        use nix::sys::time::TimeSpec;
        use std::os::fd::AsFd;
        // A frame already queued is read at once; else, in lockstep, polled for a moment (see
        // LOCKSTEP_SPIN), then waited for asleep.
        if let Some(ev) = self.read_now()? {
            return Ok(Some(ev));
        }
        if timeout.is_zero() {
            return Ok(None);
        }
        let start = std::time::Instant::now();
        let spin = timeout.min(self.spin);
        let mut tries = 0u32;
        while start.elapsed() < spin {
            // Yield now and then, so that a peer waiting for this CPU gets it.
            tries += 1;
            if tries.is_multiple_of(8) {
                std::thread::yield_now();
            }
            if let Some(ev) = self.read_now()? {
                return Ok(Some(ev));
            }
        }
        let left = timeout.saturating_sub(start.elapsed());
        let mut fds = [PollFd::new(self.socket.as_fd(), PollFlags::POLLIN)];
        match ppoll(&mut fds, Some(TimeSpec::from_duration(left)), None) {
            Ok(0) => return Ok(None),
            Ok(_) => {}
            Err(nix::errno::Errno::EINTR) => return Ok(None),
            Err(e) => return Err(self.failed(BusFailure::Poll(std::io::Error::from(e)))),
        }
        self.read_now()
    }

    /// One event if one is queued (the socket is non-blocking), else None.
    fn read_now(&mut self) -> Result<Option<BusEvent>, HostError> {
        match self.socket.read_frame_with_timestamp() {
            Ok((CanFrame::Data(d), received)) => Ok(Some(match Frame::from_embedded(&d) {
                Some(frame) => BusEvent::Frame { frame, received },
                None => BusEvent::Ignored,
            })),
            Ok((CanFrame::Error(e), _)) => Ok(Some(match bus_error_of(&CanError::from(e)) {
                Some(b) => BusEvent::Error(b),
                None => BusEvent::Ignored,
            })),
            Ok((CanFrame::Remote(_), _)) => Ok(Some(BusEvent::Ignored)),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(self.failed(BusFailure::Io(e))),
        }
    }
}

impl FrameBus for CanBus {
    fn send_frame(&self, frame: &Frame) -> Result<(), HostError> {
        self.send(frame)
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, HostError> {
        self.recv(Duration::ZERO)
    }

    fn recv_wait(&mut self, timeout: Duration) -> Result<Option<BusEvent>, HostError> {
        self.recv(timeout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use socketcan::CanErrorFrame;

    #[test]
    fn controller_errors_map_to_the_bus_fault() {
        // CAN_ERR_BUSOFF = 0x40; CAN_ERR_CRTL = 0x04 with data[1] = CAN_ERR_CRTL_TX_PASSIVE (0x20).
        let off = CanErrorFrame::new_error(0x40, &[0; 8]).expect("frame");
        assert_eq!(bus_error_of(&CanError::from(off)), Some(BusError::BusOff));
        let passive = CanErrorFrame::new_error(0x04, &[0, 0x20, 0, 0, 0, 0, 0, 0]).expect("frame");
        assert_eq!(
            bus_error_of(&CanError::from(passive)),
            Some(BusError::ErrorPassive)
        );
        let warning = CanErrorFrame::new_error(0x04, &[0, 0x08, 0, 0, 0, 0, 0, 0]).expect("frame");
        assert_eq!(bus_error_of(&CanError::from(warning)), None);
    }

    #[test]
    fn missing_interfaces_are_bad_input() {
        let e = check_interface("nosuchcan9").expect_err("missing");
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("nosuchcan9") && e.to_string().contains("does not exist"));
        assert!(check_interface("../etc").is_err());
        // `lo` exists: up, it is not CAN, and opening says so (or, without AF_CAN, fails
        // clearly); down, the check says that.
        match check_interface("lo") {
            Ok(()) => {
                let e = CanBus::open("lo").err().expect("lo is not CAN");
                assert!(e.to_string().contains("`lo`"), "{e}");
            }
            Err(e) => assert!(
                e.to_string().contains("`lo`") && e.to_string().contains("down"),
                "{e}"
            ),
        }
    }
}
