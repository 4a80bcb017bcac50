//! The REC damper firmware: the CAN protocol with its E2E protection, the velocity estimator,
//! the per-phase load-resistance (R_L) scheduler, and the fail-safe state machine, as a sans-IO
//! core that runs the same in unit tests, as a Linux process and on a microcontroller.
//!
//! What it must never do: use `std` or an allocator (`#![no_std]`, `heapless` for buffers,
//! `libm` for float math), panic on any input (every frame field is range-checked; no
//! `unwrap`, no indexing that frame data can push out of bounds), read a clock (time is an
//! argument), or command anything but short circuit (`R_L = 0`, maximum damping) outside the
//! Active state. Every fault commands short circuit on all phases within the tick that finds it.

#![no_std]

pub mod config;
pub mod core;
pub mod crc;
pub mod driver;
pub mod e2e;
#[cfg(feature = "embedded-can")]
pub mod embedded;
pub mod estimator;
pub mod protocol;
pub mod safety;
pub mod scheduler;

pub use crate::config::{Config, DamperConstants, Limits, ReferenceCurve, CONFIG_IMAGE_LEN};
pub use crate::core::{BusError, Counters, Firmware, Outbox};
pub use crate::protocol::{CanId, Corner, Frame, LoadResistance};
pub use crate::safety::{Faults, State};
