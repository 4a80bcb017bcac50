//! What can stop an FE run.

use std::path::{Path, PathBuf};

/// An FE run's failure: its input refused, a program missing or failing, an output unreadable.
#[derive(Debug, thiserror::Error)]
pub enum FeError {
    /// gmsh or getdp is not on the PATH.
    #[error("{tool} not found on the PATH: install the Debian package `{package}` (`cargo xtask setup` does)")]
    MissingTool {
        /// The program.
        tool: &'static str,
        /// The Debian package that brings it.
        package: &'static str,
    },
    /// A program could not be started.
    #[error("cannot start {program}: {source}")]
    Spawn {
        /// The program.
        program: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// A program failed.
    #[error("{program} failed in {} (exit status {}): {message}", folder.display(), status.map_or("none (killed)".to_string(), |s| s.to_string()))]
    Solver {
        /// The program.
        program: &'static str,
        /// Its working folder (kept, with its inputs).
        folder: PathBuf,
        /// Its exit status.
        status: Option<i32>,
        /// Its error line, or the end of its output.
        message: String,
    },
    /// The Newton loop did not converge.
    #[error("getdp's Newton iterations did not converge in {} (relative residual {residual:.3e})", folder.display())]
    NoConvergence {
        /// The solve's folder.
        folder: PathBuf,
        /// The last relative residual.
        residual: f64,
    },
    /// A program's output is not what was expected.
    #[error("{}: expected {what}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// What it should hold.
        what: &'static str,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The model cannot be meshed.
    #[error("the FE model: {0}")]
    Model(#[from] crate::model::ModelError),
    /// The geometry file is refused.
    #[error("{}: {message}", path.display())]
    Geometry {
        /// The file.
        path: PathBuf,
        /// What is wrong, with its key.
        message: String,
    },
    /// A value of the spec out of its range.
    #[error("`{option}` = {why}")]
    BadValue {
        /// The spec's field.
        option: &'static str,
        /// What is wrong.
        why: String,
    },
    /// The computed table could not be read back or fitted (a defect, or a degenerate geometry).
    #[error("the FE table: {0}")]
    Table(String),
    /// Writing a result through the engine's files.
    #[error(transparent)]
    Engine(#[from] recd_engine::error::HostError),
}

impl FeError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        FeError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Whether the input was refused (exit 2) rather than the run failing (exit 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            FeError::MissingTool { .. }
            | FeError::Geometry { .. }
            | FeError::Model(_)
            | FeError::BadValue { .. } => true,
            FeError::Engine(e) => e.is_bad_input(),
            _ => false,
        }
    }
}
