//! The project's set-up in one place: the list of what the tests need beyond Rust ([`needs`]:
//! Debian packages, the Cortex-M4F rust target, the Python environments and npm packages under
//! `target/`), the checks of whether each is there ([`probe`]), and `cargo xtask setup`, which
//! installs what is missing ([`install`], deciding by [`plan`]).
//!
//! The tests read the same list (through `hil_tests::tools`) and fail, naming `cargo xtask setup`,
//! where something is missing. What this crate must never do: install anything as a side effect
//! of a probe, or prompt (set-up runs in CI with no standard input); and no dependencies, so that
//! it builds in seconds on a fresh machine.

pub mod install;
pub mod needs;
pub mod plan;
pub mod probe;
