//! Real time at the edges: the wall-clock pacing of a 1 kHz loop and the OS setup it asks for
//! ([`pacing`]), the runner that puts a loop on its own thread beside tokio ([`runner`]), and
//! the CPU steal time over a run ([`steal`]).

pub mod pacing;
pub mod runner;
pub mod steal;
