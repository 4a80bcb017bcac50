//! `recd`: the command line over the recd-engine and recd-campaigns libraries (see this
//! package's library for the dispatch and the exit statuses).

use clap::Parser;
use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Diagnostics go to stderr through `tracing`, filtered by RUST_LOG (docs/contract.md §5.2;
    // default: warnings and errors); stdout stays the command's output (`--json` stays parseable).
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .init();
    let cli = host::cli::Cli::parse();
    match host::run(cli) {
        Ok(out) => {
            let mut stdout = std::io::stdout().lock();
            // A closed pipe (`recd ... | head`) is not an error worth a panic.
            let _ = stdout.write_all(out.stdout.as_bytes());
            let _ = stdout.flush();
            match out.failure {
                None => ExitCode::SUCCESS,
                // The run failed but has its report (on stdout): the reason goes to stderr.
                Some(why) => {
                    eprintln!("recd: {why}");
                    ExitCode::from(1)
                }
            }
        }
        Err(e) => {
            eprintln!("recd: {}", message(&e));
            ExitCode::from(u8::try_from(host::exit_code(&e)).unwrap_or(1))
        }
    }
}

/// The error as the command line says it: a spec's field is its flag (`--field`), a positional
/// argument its upper-case name (`OUT`).
fn message(e: &host::Error) -> String {
    match e.engine() {
        Some(recd_engine::error::HostError::Spec(s))
            if s.field.bytes().all(|b| b.is_ascii_uppercase()) =>
        {
            format!("invalid value for {}: {}", s.field, s.why)
        }
        Some(recd_engine::error::HostError::Spec(s)) => {
            format!(
                "invalid value for --{}: {}",
                host::cli::flag_of(s.field),
                s.why
            )
        }
        _ => e.to_string(),
    }
}
