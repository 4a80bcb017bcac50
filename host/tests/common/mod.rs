//! What the tests of `recd` as a user runs it share: running the binary, reading its output,
//! temporary folders, and the Python with the independent readers the tests check against.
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

/// The Python of the set-up's virtual environment `target/tmp/{venv}` (`py-readers`, `py-junit`:
/// `xtask/src/needs.rs` lists what each holds), made by `cargo xtask setup`; a test fails, naming
/// that command, where it is missing.
pub fn python(venv: &str) -> PathBuf {
    hil_tests::tools::python(Path::new(env!("CARGO_TARGET_TMPDIR")), venv)
}
