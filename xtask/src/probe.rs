//! Whether a need of [`crate::needs`] is met on this machine: read-only checks, quick (no
//! network, no package manager), the same for `cargo xtask setup` and for the tests.

use crate::needs::{self, Probe, PythonEnv, SystemNeed};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The executable `name` on the `PATH`, as a shell's `command -v` finds it.
pub fn find_command(name: &str) -> Option<PathBuf> {
    find_command_in(name, &std::env::var_os("PATH")?)
}

/// The executable `name` in the folders of `path` (a `PATH` value), the first that has one.
pub fn find_command_in(name: &str, path: &std::ffi::OsStr) -> Option<PathBuf> {
    std::env::split_paths(path)
        .filter(|dir| !dir.as_os_str().is_empty())
        .map(|dir| dir.join(name))
        .find(|p| {
            p.metadata()
                .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
}

/// Whether `program ARGS` runs and exits 0 (its output discarded).
pub fn succeeds(program: &Path, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether `probe` holds here.
pub fn present(probe: &Probe) -> bool {
    match probe {
        Probe::Command(name) => find_command(name).is_some(),
        Probe::Path(path) => Path::new(path).exists(),
        Probe::PythonImports(modules) => find_command("python3")
            .is_some_and(|py| succeeds(&py, &["-c", &format!("import {modules}")])),
        Probe::VcanKernel => has_vcan_kernel(Path::new("/boot"), Path::new("/lib/modules")),
    }
}

/// Whether some `boot/vmlinuz-V` has the vcan driver in `modules/V` (plain or xz), as
/// `hil-tests/guest-run` looks for one to boot.
pub fn has_vcan_kernel(boot: &Path, modules: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(boot) else {
        return false;
    };
    entries.flatten().any(|e| {
        let name = e.file_name();
        let Some(version) = name.to_str().and_then(|n| n.strip_prefix("vmlinuz-")) else {
            return false;
        };
        let can = modules.join(version).join("kernel/drivers/net/can");
        ["vcan.ko", "vcan.ko.xz"]
            .iter()
            .any(|f| can.join(f).exists())
    })
}

/// Whether this kernel has native vcan, so that the vcan tests need no guest.
pub fn native_vcan() -> bool {
    Path::new(needs::NATIVE_VCAN).exists()
}

/// The needs of [`needs::SYSTEM`] this machine lacks (the guest's only where it is needed).
pub fn missing_system() -> Vec<&'static SystemNeed> {
    let native = native_vcan();
    crate::plan::needed(needs::SYSTEM, native)
        .filter(|n| !present(&n.probe))
        .collect()
}

/// The sysroot of the workspace's toolchain (`rustc --print sysroot`, run in the workspace so that
/// `rust-toolchain.toml` picks it).
pub fn sysroot() -> Option<PathBuf> {
    let out = Command::new("rustc")
        .args(["--print", "sysroot"])
        .current_dir(needs::workspace_root())
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !text.trim().is_empty()).then(|| PathBuf::from(text.trim()))
}

/// Whether the standard library for `target` is installed in the toolchain.
pub fn rust_target_present(target: &str) -> bool {
    sysroot().is_some_and(|s| s.join("lib/rustlib").join(target).join("lib").is_dir())
}

/// Whether `cargo SUBCOMMAND --version` runs (rustfmt, clippy).
pub fn cargo_subcommand_present(subcommand: &str) -> bool {
    let cargo = std::env::var_os("CARGO").map_or_else(|| PathBuf::from("cargo"), PathBuf::from);
    Command::new(cargo)
        .args([subcommand, "--version"])
        .current_dir(needs::workspace_root())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether the environment `env` under `target_tmp` imports what the tests import from it.
pub fn python_env_present(target_tmp: &Path, env: &PythonEnv) -> bool {
    let py = needs::python_of(target_tmp, env);
    py.exists() && succeeds(&py, &["-c", &format!("import {}", env.imports)])
}

/// The packages of [`needs::JS_PACKAGES`] missing from `node_modules`.
pub fn missing_js_packages(node_modules: &Path) -> Vec<&'static str> {
    needs::JS_PACKAGES
        .iter()
        .copied()
        .filter(|spec| {
            !node_modules
                .join(needs::npm_name(spec))
                .join("package.json")
                .is_file()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::has_vcan_kernel;
    use std::path::Path;

    fn touch(path: &Path) {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("dir");
        std::fs::write(path, b"").expect("file");
    }

    /// A kernel image counts when its own modules have vcan, plain or xz-compressed; one without
    /// vcan, or vcan modules without their kernel image, do not.
    #[test]
    fn a_vcan_kernel_is_an_image_whose_modules_have_vcan() {
        let root = std::env::temp_dir().join(format!("xtask-vcan-kernel-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let (boot, modules) = (root.join("boot"), root.join("modules"));
        assert!(!has_vcan_kernel(&boot, &modules), "no /boot");
        std::fs::create_dir_all(&boot).expect("boot");
        assert!(!has_vcan_kernel(&boot, &modules));
        touch(&boot.join("vmlinuz-6.1.0-9"));
        touch(&modules.join("6.1.0-9/kernel/drivers/net/can/slcan.ko"));
        touch(&modules.join("7.0.0-1/kernel/drivers/net/can/vcan.ko"));
        assert!(!has_vcan_kernel(&boot, &modules), "no image has vcan");
        for module in ["vcan.ko", "vcan.ko.xz"] {
            let path = modules.join("6.1.0-9/kernel/drivers/net/can").join(module);
            touch(&path);
            assert!(has_vcan_kernel(&boot, &modules), "{module}");
            std::fs::remove_file(&path).expect("rm");
        }
        let _ = std::fs::remove_dir_all(&root);
    }
}
