//! The Cortex-M4F harness (`firmware/cortex-m4`) for the tests that run the firmware in
//! `qemu-system-arm`: built once. The rustup target and the emulator come from `cargo xtask
//! setup`; a test fails, naming that command, where either is missing.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The Cortex-M4F target.
const M4_TARGET: &str = "thumbv7em-none-eabihf";

fn run_tool(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// A binary of the Cortex-M4F harness (`firmware/cortex-m4`: `replay`, `codec`, `escape`), built once per
/// test binary into `target/cortex-m4/`. It needs the rustup target `thumbv7em-none-eabihf` and
/// Debian's `qemu-system-arm` to run it; a test fails with one line naming the missing one and
/// `cargo xtask setup`.
pub fn cortex_m4_elf(name: &str) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        crate::tools::rust_target(M4_TARGET);
        crate::tools::command("qemu-system-arm");
        let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
        let target_dir = root.join("target/cortex-m4");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let out = run_tool(
            Command::new(cargo)
                .args(["build", "--release", "--quiet", "--features", "sim-clock"])
                .args(["--target", M4_TARGET])
                .arg("--manifest-path")
                .arg(root.join("firmware/cortex-m4/Cargo.toml"))
                .arg("--target-dir")
                .arg(&target_dir),
        );
        assert!(
            out.status.success(),
            "the Cortex-M4 harness does not build:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        target_dir.join(M4_TARGET).join("release")
    });
    dir.join(name)
}
