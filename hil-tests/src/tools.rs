//! What the tests need from the machine, found or failed: each lookup reads the set-up list
//! (`xtask::needs`) and panics with one line naming what is missing and `cargo xtask setup`.
//! Tests never install anything, and never skip for a missing tool.
//!
//! A tool that is not on the list is a mistake in the test (set-up would never install it):
//! asking for one fails, naming the list.

use std::path::{Path, PathBuf};
use xtask::needs::{self, SystemNeed};
use xtask::{plan, probe};

fn listed(tool: &str) -> &'static SystemNeed {
    needs::SYSTEM
        .iter()
        .find(|n| n.tool == tool)
        .unwrap_or_else(|| {
            panic!("`{tool}` is not in the set-up list: add it to xtask/src/needs.rs")
        })
}

fn fail(tests: &str, what: &[String]) -> ! {
    panic!("{}", plan::missing_line(tests, what))
}

/// The program `tool` on the `PATH` (a tool of the set-up list).
pub fn command(tool: &str) -> PathBuf {
    let path = std::env::var_os("PATH").unwrap_or_default();
    command_in(tool, &path).unwrap_or_else(|line| panic!("{line}"))
}

/// The program `tool` in the folders of `path`, or the line a test fails with.
fn command_in(tool: &str, path: &std::ffi::OsStr) -> Result<PathBuf, String> {
    let need = listed(tool);
    assert!(
        matches!(need.probe, needs::Probe::Command(c) if c == tool),
        "`{tool}` is no command"
    );
    probe::find_command_in(tool, path)
        .ok_or_else(|| plan::missing_line(need.tests, &[plan::describe(need)]))
}

/// Checks that every system need of the tests `tests` (a [`SystemNeed::tests`] name: "slurm",
/// "vcan guest", …) is there, naming all that are missing in one line.
pub fn require_for(tests: &str) {
    let group: Vec<&SystemNeed> = needs::SYSTEM.iter().filter(|n| n.tests == tests).collect();
    assert!(
        !group.is_empty(),
        "no tests `{tests}` in the set-up list (xtask/src/needs.rs)"
    );
    let missing: Vec<String> = group
        .into_iter()
        .filter(|n| !probe::present(&n.probe))
        .map(plan::describe)
        .collect();
    if !missing.is_empty() {
        fail(tests, &missing);
    }
}

/// Checks that the Rust standard library for `target` (a target of the set-up list) is installed.
pub fn rust_target(target: &str) {
    assert!(
        needs::RUST_TARGETS.contains(&target),
        "the rust target {target} is not in the set-up list: add it to xtask/src/needs.rs"
    );
    if !probe::rust_target_present(target) {
        fail("cortex-m4", &[format!("the rust target {target} (rustup)")]);
    }
}

/// The Python of the set-up's environment `dir` (`py-readers`, …) under `target_tmp` (the test's
/// `CARGO_TARGET_TMPDIR`), checked to import what the tests import from it.
pub fn python(target_tmp: &Path, dir: &str) -> PathBuf {
    let env = needs::PYTHON_ENVS
        .iter()
        .find(|e| e.dir == dir)
        .unwrap_or_else(|| panic!("no Python environment `{dir}` in xtask/src/needs.rs"));
    if !probe::python_env_present(target_tmp, env) {
        fail(
            "python readers",
            &[format!(
                "{} with {}",
                target_tmp.join(dir).display(),
                env.packages.join(", ")
            )],
        );
    }
    needs::python_of(target_tmp, env)
}

/// The `node_modules` of Foxglove's MCAP readers (`target/tmp/js-readers`), and `node` to run them.
pub fn js_modules() -> PathBuf {
    command("node");
    let modules = needs::js_modules_dir();
    let missing = probe::missing_js_packages(&modules);
    if !missing.is_empty() {
        fail(
            "js readers",
            &[format!("{} in {}", missing.join(" "), modules.display())],
        );
    }
    modules
}

#[cfg(test)]
mod tests {
    use super::command_in;
    use std::os::unix::fs::PermissionsExt;

    /// A tool is found where it is an executable file on the path; anywhere else the test fails
    /// with the one line naming the tool, its package and `cargo xtask setup`.
    #[test]
    fn a_tool_is_an_executable_on_the_path_or_one_line_naming_the_setup() {
        let dir = std::env::temp_dir().join(format!("hil-tools-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("bin")).expect("dir");
        let fake = dir.join("bin/chromium");
        std::fs::write(&fake, "#!/bin/sh\n").expect("file");
        let line =
            "report tests: chromium (Debian package chromium) missing: run `cargo xtask setup`";
        let path = std::env::join_paths([dir.clone(), dir.join("bin")]).expect("path");
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        assert_eq!(
            command_in("chromium", &path),
            Err(line.to_string()),
            "not executable"
        );
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        assert_eq!(command_in("chromium", &path), Ok(fake));
        assert_eq!(command_in("chromium", "".as_ref()), Err(line.to_string()));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    #[should_panic(expected = "`gcc` is not in the set-up list")]
    fn a_tool_not_on_the_list_is_a_mistake_in_the_test() {
        let _ = command_in("gcc", "/usr/bin".as_ref());
    }
}
