//! What the tests of `recd` as a user runs it share: running the binary, reading its output,
//! temporary folders, and a Python with the independent readers the tests check against.
//!
//! Each test file is a crate of its own and uses only some of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `recd` of this build with `args`.
pub fn recd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recd"))
        .args(args)
        .output()
        .expect("recd runs")
}

/// The run's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run's stdout then stderr as text (for failure messages).
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The JSON report of a run that must succeed.
pub fn json_ok(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("json")
}

/// Bad input: exit status 2, a message naming the problem (every needle), no panic.
pub fn assert_bad_input(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
}

/// A path as the `&str` a command line takes.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// An empty folder `recd-{suite}-{pid}-{name}` under the system's temporary folder.
pub fn temp_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recd-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A Python 3 that can `import {modules}`: the system's if it can, else a virtual environment
/// `target/tmp/{venv}` made once with pip installing `packages` (where the system Python
/// refuses `pip install`, a venv still takes it), so the README's test command needs no set-up
/// step of its own.
pub fn python_with(modules: &str, packages: &[&str], venv: &str) -> PathBuf {
    let has = |py: &Path| {
        Command::new(py)
            .args(["-c", &format!("import {modules}")])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    let system = PathBuf::from("python3");
    if has(&system) {
        return system;
    }
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(venv);
    let py = venv.join("bin").join("python3");
    if has(&py) {
        return py;
    }
    eprintln!("installing {packages:?} into {}", venv.display());
    let run = |cmd: &mut Command| {
        let out = cmd.output().expect("python3 runs");
        assert!(
            out.status.success(),
            "{cmd:?} failed (the tests need Python 3 with venv and pip, and PyPI): {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    run(Command::new("python3").args(["-m", "venv", s(&venv)]));
    run(Command::new(&py)
        .args(["-m", "pip", "install", "--quiet"])
        .args(packages));
    assert!(has(&py), "{} still cannot import {modules}", py.display());
    py
}
