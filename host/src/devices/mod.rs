//! The nodes around the firmware on the damper's bus, as the host simulates or plays them: the
//! power stage (hardware), the host node (HOST_CONTROL), and the fault injections that act on
//! them.

pub mod host_node;
pub mod inject;
pub mod stage;
