//! The install list: everything the tests need that a fresh machine lacks, each with how to tell
//! that it is there ([`Probe`]) and where it comes from. `cargo xtask setup` installs from it;
//! the tests look their tools up in it (`hil_tests::tools`) and fail, naming `cargo xtask setup`,
//! where one is missing. Nothing else in the repository installs anything.

/// How to tell that a need is met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Probe {
    /// An executable of this name on the `PATH`.
    Command(&'static str),
    /// A file or folder at this absolute path.
    Path(&'static str),
    /// `python3 -c "import MODULES"` succeeds (the system Python 3).
    PythonImports(&'static str),
    /// A kernel image `/boot/vmlinuz-V` whose modules (`/lib/modules/V`) include vcan: what
    /// `hil-tests/guest-run` boots.
    VcanKernel,
}

/// A program or file the tests use, from a Debian package.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SystemNeed {
    /// The name the tests ask for it by (`hil_tests::tools::command`), and errors show.
    pub tool: &'static str,
    /// How to tell that it is there.
    pub probe: Probe,
    /// The Debian package that brings it.
    pub package: &'static str,
    /// The tests that use it (`hil_tests::tools::require_for` takes this name).
    pub tests: &'static str,
}

/// Which tests run in the qemu guest of `hil-tests/guest-run`: those of [`SystemNeed::tests`]
/// equal to this are needed only where the kernel has no `vcan0` (the vcan tests' own rule:
/// `hil-tests/tests/vcan.rs` boots the guest exactly when `/sys/class/net/vcan0` is missing).
pub const VCAN_GUEST: &str = "vcan guest";

/// Where a kernel with native vcan shows its bus.
pub const NATIVE_VCAN: &str = "/sys/class/net/vcan0";

const fn need(
    tool: &'static str,
    probe: Probe,
    package: &'static str,
    tests: &'static str,
) -> SystemNeed {
    SystemNeed {
        tool,
        probe,
        package,
        tests,
    }
}

const fn cmd(tool: &'static str, package: &'static str, tests: &'static str) -> SystemNeed {
    need(tool, Probe::Command(tool), package, tests)
}

/// The system packages the tests need (Debian's names), one line per thing a test uses.
pub const SYSTEM: &[SystemNeed] = &[
    // hil-tests/guest-run: a qemu guest with Debian's kernel and a busybox initramfs.
    cmd("qemu-system-x86_64", "qemu-system-x86", VCAN_GUEST),
    need(
        "busybox-static",
        Probe::Path("/usr/share/doc/busybox-static"),
        "busybox-static",
        VCAN_GUEST,
    ),
    need(
        "a kernel with vcan modules",
        Probe::VcanKernel,
        "linux-image-amd64",
        VCAN_GUEST,
    ),
    cmd("cpio", "cpio", VCAN_GUEST),
    cmd("modprobe", "kmod", VCAN_GUEST),
    cmd("xz", "xz-utils", VCAN_GUEST),
    cmd("ip", "iproute2", "vcan"),
    // The Cortex-M4F firmware in an emulator (host/tests/cortex_m4.rs, `recd replay --m4`).
    cmd("qemu-system-arm", "qemu-system-arm", "cortex-m4"),
    // The log and plan tests' independent readers: Python packages in virtual environments.
    cmd("python3", "python3", "python readers"),
    need(
        "python3 -m venv",
        Probe::PythonImports("ensurepip, venv"),
        "python3-venv",
        "python readers",
    ),
    // …and Foxglove's MCAP reader, in Node.js.
    cmd("node", "nodejs", "js readers"),
    cmd("npm", "npm", "js readers"),
    // `recd sweep` on a real one-node Slurm (hil-tests/tests/slurm.rs).
    cmd("munged", "munge", "slurm"),
    cmd("mungekey", "munge", "slurm"),
    cmd("munge", "munge", "slurm"),
    cmd("unmunge", "munge", "slurm"),
    cmd("slurmctld", "slurmctld", "slurm"),
    cmd("slurmd", "slurmd", "slurm"),
    cmd("sbatch", "slurm-client", "slurm"),
    cmd("sinfo", "slurm-client", "slurm"),
    cmd("squeue", "slurm-client", "slurm"),
    cmd("scontrol", "slurm-client", "slurm"),
    cmd("scancel", "slurm-client", "slurm"),
    // The FE model's mesher and solver (`recd fe`, host/fe/tests/).
    cmd("gmsh", "gmsh", "fe"),
    cmd("getdp", "getdp", "fe"),
    // `recd report`'s page in a real browser (host/tests/report.rs).
    cmd("chromium", "chromium", "report"),
];

/// Rust targets beside the host's (rustup): the Cortex-M4F build of the firmware
/// (`firmware/cortex-m4`, built by the tests and by `.ci/run`'s clippy step).
pub const RUST_TARGETS: &[&str] = &["thumbv7em-none-eabihf"];

/// Cargo subcommands `.ci/run` uses (rustup components of `rust-toolchain.toml`).
pub const RUST_COMPONENTS: &[(&str, &str)] = &[("fmt", "rustfmt"), ("clippy", "clippy")];

/// A Python virtual environment of the tests under cargo's `target/tmp/` (`CARGO_TARGET_TMPDIR`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PythonEnv {
    /// Its folder under `target/tmp/`.
    pub dir: &'static str,
    /// What pip installs into it (PyPI names).
    pub packages: &'static [&'static str],
    /// What the tests import from it (`import …`): its probe.
    pub imports: &'static str,
}

/// The Python environments of the tests.
pub const PYTHON_ENVS: &[PythonEnv] = &[
    // The MCAP and candump readers the logs are checked against (host/tests/logging.rs).
    PythonEnv {
        dir: "py-readers",
        packages: &["mcap", "python-can"],
        imports: "mcap, can",
    },
    // A test car's drive log written by the engineer's own tools: cantools builds the vehicle
    // DBC and encodes the frames, python-can writes candump, ASC and BLF, and converts a run's
    // candump; asammdf (with canmatrix, its DBC reader) opens the MF4 files recd writes and
    // decodes their bus logging (host/tests/vehicle_logs.rs, hil-tests/readers/vehicle_log.py).
    PythonEnv {
        dir: "py-vehicle",
        packages: &["python-can", "cantools", "asammdf", "canmatrix"],
        imports: "can, cantools, asammdf, canmatrix",
    },
    // The JUnit XML schema check of `recd test` (host/tests/test_plan.rs).
    PythonEnv {
        dir: "py-junit",
        packages: &["junitparser"],
        imports: "junitparser",
    },
    // The FMU importer a Python user has: FMPy validates the FMU and simulates it
    // (host/tests/fmu.rs); numpy integrates the test's own quarter car.
    PythonEnv {
        dir: "py-fmpy",
        packages: &["fmpy", "numpy"],
        imports: "fmpy, numpy",
    },
];

/// Foxglove's MCAP readers (npm, at the major versions checked), in [`JS_READERS_DIR`]:
/// `hil-tests/readers/indexed.cjs` reads the logs with them; and Foxglove's WebSocket protocol
/// client over `ws`, the live view's test client (`host/tests/live/client.cjs`).
pub const JS_PACKAGES: &[&str] = &[
    "@mcap/core@2",
    "@mcap/nodejs@1",
    "@mcap/support@1",
    "@foxglove/rosmsg@5",
    "@foxglove/rosmsg-serialization@2",
    "@foxglove/ws-protocol@0.8",
    "ws@8",
];

/// Where the npm packages live, under the workspace root (not cargo's target directory: the vcan
/// tests read them inside the guest, which sees the working tree).
pub const JS_READERS_DIR: &str = "target/tmp/js-readers";

/// The npm package name of `spec` (`@mcap/core@2` → `@mcap/core`): its folder in `node_modules`.
pub fn npm_name(spec: &str) -> &str {
    match spec.rfind('@') {
        Some(at) if at > 0 => &spec[..at],
        _ => spec,
    }
}

/// The workspace root (this crate's parent folder).
pub fn workspace_root() -> std::path::PathBuf {
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}

/// The `node_modules` folder of [`JS_PACKAGES`].
pub fn js_modules_dir() -> std::path::PathBuf {
    workspace_root().join(JS_READERS_DIR).join("node_modules")
}

/// The Python of the environment `env` under `target_tmp` (cargo's `CARGO_TARGET_TMPDIR`).
pub fn python_of(target_tmp: &std::path::Path, env: &PythonEnv) -> std::path::PathBuf {
    target_tmp.join(env.dir).join("bin").join("python3")
}
