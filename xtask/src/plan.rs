//! What set-up does with what is missing, as pure functions of the facts (what is missing,
//! whether the kernel has vcan, whether we are root), so that the decisions are tested without
//! touching the machine.

use crate::needs::{SystemNeed, VCAN_GUEST};

/// The command that installs everything: named by every "missing" message.
pub const SETUP_COMMAND: &str = "cargo xtask setup";

/// The needs of `list` that apply on this machine: those of the vcan guest only where the kernel
/// has no native vcan.
pub fn needed(
    list: &'static [SystemNeed],
    native_vcan: bool,
) -> impl Iterator<Item = &'static SystemNeed> {
    list.iter()
        .filter(move |n| !(native_vcan && n.tests == VCAN_GUEST))
}

/// The Debian packages that bring `missing`, sorted, each once.
pub fn packages(missing: &[&SystemNeed]) -> Vec<&'static str> {
    let mut p: Vec<&'static str> = missing.iter().map(|n| n.package).collect();
    p.sort_unstable();
    p.dedup();
    p
}

/// What set-up does about the system packages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AptStep {
    /// Everything is there: apt is not run at all.
    Nothing,
    /// `apt-get update`, then `apt-get install` of these (root, non-interactive).
    Install(Vec<&'static str>),
    /// These are missing and we are not root: stop with [`not_root_message`].
    NotRoot(Vec<&'static str>),
}

/// The apt step for `missing`, as root or not.
pub fn apt_step(missing: &[&SystemNeed], is_root: bool) -> AptStep {
    let packages = packages(missing);
    if packages.is_empty() {
        AptStep::Nothing
    } else if is_root {
        AptStep::Install(packages)
    } else {
        AptStep::NotRoot(packages)
    }
}

/// The `apt-get install` command line for `packages`.
pub fn apt_install_line(packages: &[&str]) -> String {
    format!(
        "apt-get install -y --no-install-recommends {}",
        packages.join(" ")
    )
}

/// Why set-up stops when not root: what is missing, in which packages, and the commands.
pub fn not_root_message(missing: &[&SystemNeed]) -> String {
    let tools: Vec<String> = missing
        .iter()
        .map(|n| format!("{} ({})", n.tool, n.package))
        .collect();
    format!(
        "missing Debian packages for the tests: {}; run `{SETUP_COMMAND}` as root, or `sudo {}` and then `{SETUP_COMMAND}`",
        tools.join(", "),
        apt_install_line(&packages(missing))
    )
}

/// The one line a test fails with when `what` is missing: what, and the set-up command.
pub fn missing_line(tests: &str, what: &[String]) -> String {
    format!(
        "{tests} tests: {} missing: run `{SETUP_COMMAND}`",
        what.join(", ")
    )
}

/// A missing system need as a test names it: the tool and its package.
pub fn describe(need: &SystemNeed) -> String {
    format!("{} (Debian package {})", need.tool, need.package)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::needs::{Probe, SYSTEM};

    fn by_tool(tool: &str) -> &'static SystemNeed {
        SYSTEM
            .iter()
            .find(|n| n.tool == tool)
            .unwrap_or_else(|| panic!("{tool} not in the list"))
    }

    #[test]
    fn nothing_missing_runs_no_apt_root_or_not() {
        assert_eq!(apt_step(&[], true), AptStep::Nothing);
        assert_eq!(apt_step(&[], false), AptStep::Nothing);
    }

    #[test]
    fn tools_of_one_package_install_it_once_and_packages_are_sorted() {
        let missing = [
            by_tool("sbatch"),
            by_tool("chromium"),
            by_tool("scancel"),
            by_tool("munged"),
        ];
        assert_eq!(
            apt_step(&missing, true),
            AptStep::Install(vec!["chromium", "munge", "slurm-client"])
        );
    }

    #[test]
    fn not_root_names_the_packages_and_both_commands() {
        let missing = [by_tool("qemu-system-arm"), by_tool("chromium")];
        assert_eq!(
            apt_step(&missing, false),
            AptStep::NotRoot(vec!["chromium", "qemu-system-arm"])
        );
        let m = not_root_message(&missing);
        assert!(m.contains("qemu-system-arm (qemu-system-arm)"), "{m}");
        assert!(m.contains("chromium (chromium)"), "{m}");
        assert!(
            m.contains("sudo apt-get install -y --no-install-recommends chromium qemu-system-arm"),
            "{m}"
        );
        assert!(m.contains("`cargo xtask setup` as root"), "{m}");
        assert!(!m.contains('\n'), "one line: {m}");
    }

    #[test]
    fn the_guest_is_needed_only_without_native_vcan() {
        let with_guest: Vec<&str> = needed(SYSTEM, false).map(|n| n.package).collect();
        let native: Vec<&str> = needed(SYSTEM, true).map(|n| n.package).collect();
        for guest in ["qemu-system-x86", "busybox-static", "linux-image-amd64"] {
            assert!(with_guest.contains(&guest), "{guest}");
            assert!(!native.contains(&guest), "{guest} needed with native vcan");
        }
        // Everything else is needed either way.
        assert_eq!(with_guest.len(), SYSTEM.len());
        assert!(native.contains(&"iproute2") && native.contains(&"qemu-system-arm"));
    }

    /// Every command a test runs is on the list with the Debian package that ships it (checked
    /// against Debian 12's package contents).
    #[test]
    fn the_list_names_debian_packages_of_the_tools() {
        for (tool, package) in [
            ("qemu-system-x86_64", "qemu-system-x86"),
            ("qemu-system-arm", "qemu-system-arm"),
            ("node", "nodejs"),
            ("npm", "npm"),
            ("mungekey", "munge"),
            ("slurmctld", "slurmctld"),
            ("slurmd", "slurmd"),
            ("squeue", "slurm-client"),
            ("chromium", "chromium"),
            ("modprobe", "kmod"),
            ("ip", "iproute2"),
        ] {
            let n = by_tool(tool);
            assert_eq!((n.package, n.probe), (package, Probe::Command(tool)));
        }
        let mut tools: Vec<&str> = SYSTEM.iter().map(|n| n.tool).collect();
        tools.sort_unstable();
        let before = tools.len();
        tools.dedup();
        assert_eq!(tools.len(), before, "a tool listed twice");
    }

    #[test]
    fn a_missing_line_is_one_line_naming_the_tool_and_the_command() {
        let line = missing_line("report", &[describe(by_tool("chromium"))]);
        assert_eq!(
            line,
            "report tests: chromium (Debian package chromium) missing: run `cargo xtask setup`"
        );
    }

    #[test]
    fn npm_names_drop_the_version_only() {
        assert_eq!(crate::needs::npm_name("@mcap/core@2"), "@mcap/core");
        assert_eq!(crate::needs::npm_name("@mcap/core"), "@mcap/core");
        assert_eq!(crate::needs::npm_name("left-pad@1"), "left-pad");
    }
}
