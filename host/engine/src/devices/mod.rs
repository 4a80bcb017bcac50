//! The nodes around the firmware on the damper's bus, as the host simulates or plays them: the
//! power stage (hardware), the host node (HOST_CONTROL), and the fault injections that act on
//! them; the firmware's own Cortex-M4 build, run in an emulator; and the bench's test rig (the
//! motions it is commanded and its limits).

pub mod cortex_m4;
pub mod host_node;
pub mod inject;
pub mod rig;
pub mod stage;
