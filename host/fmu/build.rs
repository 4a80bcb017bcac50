//! Links the FMU's shared library without debug information (`--strip-debug`): the release
//! profile keeps line tables for the workspace's backtraces and profiles, which would make the
//! library most of the `.fmu` an importer downloads. Only the cdylib is affected; the rlib and
//! the tests keep theirs.
//!
//! The library needs glibc's libc, libm and loader and libgcc_s (Rust's unwinder, which
//! `catch_unwind` at the C boundary relies on): what every glibc Linux has (Debian marks them
//! essential); glibc cannot be linked into a shared library.
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,--strip-debug");
    println!("cargo:rerun-if-changed=build.rs");
}
