//! The nodes around the firmware on the damper's bus, as the host simulates or plays them: the
//! power stage (hardware), the host node (HOST_CONTROL), and the fault injections that act on
//! them; and the firmware's own Cortex-M4 build, run in an emulator.

pub mod cortex_m4;
pub mod host_node;
pub mod inject;
pub mod stage;
