//! The firmware builds with no `std` anywhere in its dependency tree (default features off):
//! `nostd-check` defines the panic handler, which collides with std's if std is linked.

use std::process::Command;

#[test]
fn firmware_builds_without_std() {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/nostd-check/Cargo.toml");
    let target_dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/nostd-check");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "build",
            "--release",
            "--quiet",
            "--manifest-path",
            manifest,
            "--target-dir",
            target_dir,
        ])
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "the firmware does not build as no_std:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The crate root declares `#![no_std]` (the build above proves the dependencies are too).
#[test]
fn crate_root_is_no_std() {
    let lib = include_str!("../src/lib.rs");
    assert!(lib.lines().any(|l| l.trim() == "#![no_std]"));
    assert!(!lib.contains("extern crate std") && !lib.contains("extern crate alloc"));
}
