//! `cargo xtask` (an alias in `.cargo/config.toml`): `setup` installs what the tests need,
//! `test [ARGS…]` sets up and then runs `cargo test --release --workspace ARGS…`: the README's
//! test command, and what `.ci/run` runs.

use std::process::{Command, ExitCode};
use std::time::Instant;

const USAGE: &str = "usage: cargo xtask setup | cargo xtask test [CARGO TEST ARGS…]";

fn setup() -> Result<(), ExitCode> {
    let started = Instant::now();
    match xtask::install::setup() {
        Ok(()) => {
            println!("setup: done in {:.1} s", started.elapsed().as_secs_f64());
            Ok(())
        }
        Err(e) => {
            eprintln!("cargo xtask setup: {e}");
            Err(ExitCode::FAILURE)
        }
    }
}

fn test(args: &[String]) -> ExitCode {
    if let Err(code) = setup() {
        return code;
    }
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .args(["test", "--release", "--workspace"])
        .args(args)
        .current_dir(xtask::needs::workspace_root())
        .status();
    match status {
        Ok(s) if s.success() => ExitCode::SUCCESS,
        Ok(s) => ExitCode::from(s.code().and_then(|c| u8::try_from(c).ok()).unwrap_or(1)),
        Err(e) => {
            eprintln!("cargo xtask test: cannot run cargo test: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("setup") if args.len() == 1 => setup().map_or_else(|c| c, |()| ExitCode::SUCCESS),
        Some("test") => test(&args[1..]),
        Some("-h" | "--help" | "help") => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        _ => {
            eprintln!("{USAGE}");
            ExitCode::from(2)
        }
    }
}
