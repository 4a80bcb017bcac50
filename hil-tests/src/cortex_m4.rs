//! The Cortex-M4F harness (`firmware/cortex-m4`) for the tests that run the firmware in
//! `qemu-system-arm`: built once, with the rustup target and the emulator added where missing.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The Cortex-M4F target.
const M4_TARGET: &str = "thumbv7em-none-eabihf";

fn run_tool(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// The rustup target, added if missing.
fn ensure_target() {
    let installed = run_tool(Command::new("rustup").args(["target", "list", "--installed"]));
    if String::from_utf8_lossy(&installed.stdout)
        .lines()
        .any(|l| l.trim() == M4_TARGET)
    {
        return;
    }
    eprintln!("cortex_m4: adding the rustup target {M4_TARGET}");
    let add = run_tool(Command::new("rustup").args(["target", "add", M4_TARGET]));
    assert!(
        add.status.success(),
        "`rustup target add {M4_TARGET}` failed: {}",
        String::from_utf8_lossy(&add.stderr)
    );
}

/// qemu-system-arm, installed with apt-get if missing (root only).
fn ensure_qemu() {
    let has = || {
        Command::new("qemu-system-arm")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if has() {
        return;
    }
    eprintln!("cortex_m4: installing Debian's qemu-system-arm");
    let apt = Command::new("apt-get")
        .args(["install", "-y", "-qq", "--no-install-recommends"])
        .arg("qemu-system-arm")
        .env("DEBIAN_FRONTEND", "noninteractive")
        .output();
    assert!(
        has(),
        "qemu-system-arm is missing and could not be installed (apt-get, as root: {:?}); \
         install Debian's qemu-system-arm",
        apt.map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
    );
}

/// A binary of the Cortex-M4F harness (`firmware/cortex-m4`: `replay`, `codec`, `escape`), built once per
/// test binary into `target/cortex-m4/`, with what it needs: the rustup target
/// `thumbv7em-none-eabihf` and Debian's `qemu-system-arm` to run it, each added when missing
/// (the latter as root); a test fails, naming the missing piece, where that cannot be done.
pub fn cortex_m4_elf(name: &str) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        ensure_target();
        ensure_qemu();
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
