//! The installing half of `cargo xtask setup`: each step checks first ([`crate::probe`]) and
//! changes nothing when its need is met, so that a set-up machine is left as it is, in seconds.

use crate::needs::{self, PythonEnv};
use crate::plan::{self, AptStep};
use crate::probe;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Why set-up could not finish: one line, naming what is missing and what to run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SetupError {}

type Step = Result<(), SetupError>;

/// Runs `cmd` (output shown, stdin closed); an error naming it and `why` when it fails.
fn run(cmd: &mut Command, why: &str) -> Step {
    let status = cmd
        .stdin(Stdio::null())
        .status()
        .map_err(|e| SetupError(format!("{why}: cannot run {cmd:?}: {e}")))?;
    if status.success() {
        Ok(())
    } else {
        Err(SetupError(format!("{why}: {cmd:?} failed ({status})")))
    }
}

/// Whether this process runs as root (uid 0), from `/proc/self/status`.
pub fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status").is_ok_and(|s| {
        s.lines()
            .find_map(|l| l.strip_prefix("Uid:"))
            .and_then(|ids| ids.split_whitespace().nth(1))
            == Some("0")
    })
}

/// The Debian packages of the missing system needs: installed non-interactively as root, or an
/// error naming them and the commands when not root.
pub fn system_packages() -> Step {
    let missing = probe::missing_system();
    match plan::apt_step(&missing, is_root()) {
        AptStep::Nothing => {
            println!("setup: system packages: all present");
            Ok(())
        }
        AptStep::NotRoot(_) => Err(SetupError(plan::not_root_message(&missing))),
        AptStep::Install(packages) => {
            println!("setup: installing Debian packages {}", packages.join(" "));
            let apt = |args: &[&str]| {
                let mut c = Command::new("apt-get");
                c.args(args).env("DEBIAN_FRONTEND", "noninteractive");
                c
            };
            run(
                apt(&["update", "-qq"]).stdout(Stdio::null()),
                "apt-get update",
            )?;
            let mut install = apt(&["install", "-y", "-qq", "--no-install-recommends"]);
            run(
                install.args(&packages).stdout(Stdio::null()),
                "apt-get install",
            )?;
            let still: Vec<String> = probe::missing_system()
                .iter()
                .map(|n| plan::describe(n))
                .collect();
            if still.is_empty() {
                Ok(())
            } else {
                Err(SetupError(format!(
                    "still missing after apt-get install: {}",
                    still.join(", ")
                )))
            }
        }
    }
}

/// The rustup targets and the components `.ci/run` uses.
pub fn rust() -> Step {
    for target in needs::RUST_TARGETS {
        if probe::rust_target_present(target) {
            println!("setup: rust target {target}: present");
            continue;
        }
        println!("setup: adding the rust target {target}");
        let mut c = Command::new("rustup");
        c.args(["target", "add", target])
            .current_dir(needs::workspace_root());
        run(&mut c, &format!("the rust target {target} (rustup)"))?;
    }
    for (subcommand, component) in needs::RUST_COMPONENTS {
        if probe::cargo_subcommand_present(subcommand) {
            continue;
        }
        println!("setup: adding the rustup component {component}");
        let mut c = Command::new("rustup");
        c.args(["component", "add", component])
            .current_dir(needs::workspace_root());
        run(
            &mut c,
            &format!("cargo {subcommand} (rustup component {component})"),
        )?;
    }
    Ok(())
}

/// Cargo's target directory of this workspace (`cargo metadata`: `CARGO_TARGET_DIR` and
/// configuration included), whose `tmp/` is the tests' `CARGO_TARGET_TMPDIR`.
pub fn target_dir() -> Result<PathBuf, SetupError> {
    let cargo = std::env::var_os("CARGO").map_or_else(|| PathBuf::from("cargo"), PathBuf::from);
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(needs::workspace_root())
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| SetupError(format!("cargo metadata does not run: {e}")))?;
    let json = String::from_utf8_lossy(&out.stdout);
    json_string_field(&json, "target_directory")
        .map(PathBuf::from)
        .ok_or_else(|| SetupError("cargo metadata gave no target_directory".into()))
}

/// The string value of the first `"key":"…"` in `json` (JSON escapes of `"`, `\` and `/` undone).
pub fn json_string_field(json: &str, key: &str) -> Option<String> {
    let start = json.find(&format!("\"{key}\":\""))? + key.len() + 4;
    let mut out = String::new();
    let mut chars = json[start..].chars();
    while let Some(c) = chars.next() {
        match c {
            '"' => return Some(out),
            '\\' => match chars.next()? {
                c @ ('"' | '\\' | '/') => out.push(c),
                _ => return None,
            },
            c => out.push(c),
        }
    }
    None
}

/// A Python virtual environment of the tests, made and filled by pip where it is missing or
/// cannot import what the tests import.
pub fn python_env(target_tmp: &Path, env: &PythonEnv) -> Step {
    let dir = target_tmp.join(env.dir);
    if probe::python_env_present(target_tmp, env) {
        println!("setup: python {}: present", dir.display());
        return Ok(());
    }
    println!(
        "setup: installing {} into {}",
        env.packages.join(", "),
        dir.display()
    );
    let why = format!("the Python environment {}", dir.display());
    run(Command::new("python3").args(["-m", "venv"]).arg(&dir), &why)?;
    let py = needs::python_of(target_tmp, env);
    run(
        Command::new(&py)
            .args(["-m", "pip", "install", "--quiet"])
            .args(env.packages),
        &why,
    )?;
    if probe::python_env_present(target_tmp, env) {
        Ok(())
    } else {
        Err(SetupError(format!(
            "{why}: {} still cannot import {}",
            py.display(),
            env.imports
        )))
    }
}

/// Foxglove's MCAP readers, installed with npm where any is missing.
pub fn js_readers() -> Step {
    let modules = needs::js_modules_dir();
    let dir = modules.parent().unwrap_or(&modules).to_path_buf();
    if probe::missing_js_packages(&modules).is_empty() {
        println!("setup: npm packages in {}: present", dir.display());
        return Ok(());
    }
    println!(
        "setup: installing {} (npm) into {}",
        needs::JS_PACKAGES.join(" "),
        dir.display()
    );
    let why = format!("the npm packages in {}", dir.display());
    std::fs::create_dir_all(&dir).map_err(|e| SetupError(format!("{why}: {e}")))?;
    let manifest = dir.join("package.json");
    if !manifest.exists() {
        std::fs::write(&manifest, "{\"private\": true}\n")
            .map_err(|e| SetupError(format!("{}: {e}", manifest.display())))?;
    }
    run(
        Command::new("npm")
            .args(["install", "--silent", "--no-audit", "--no-fund"])
            .args(needs::JS_PACKAGES)
            .current_dir(&dir),
        &why,
    )?;
    let still = probe::missing_js_packages(&modules);
    if still.is_empty() {
        Ok(())
    } else {
        Err(SetupError(format!(
            "{why}: still missing {}",
            still.join(" ")
        )))
    }
}

/// Everything, in order: system packages first (the later steps use python3 and npm).
pub fn setup() -> Step {
    system_packages()?;
    rust()?;
    let target_tmp = target_dir()?.join("tmp");
    for env in needs::PYTHON_ENVS {
        python_env(&target_tmp, env)?;
    }
    js_readers()
}

#[cfg(test)]
mod tests {
    use super::json_string_field;

    #[test]
    fn the_target_directory_is_read_from_cargo_metadata_json() {
        let json = r#"{"packages":[],"target_directory":"/work/t \"x\"\\y","version":1}"#;
        assert_eq!(
            json_string_field(json, "target_directory").as_deref(),
            Some("/work/t \"x\"\\y")
        );
        assert_eq!(json_string_field(json, "workspace_root"), None);
        assert_eq!(
            json_string_field(r#"{"target_directory":"/a"#, "target_directory"),
            None
        );
    }
}
