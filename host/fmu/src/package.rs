//! The `.fmu` file: a ZIP archive of `modelDescription.xml` and the shared library at
//! `binaries/linux64/recd_damper.so` (FMI 2.0 §2.3) or `binaries/x86_64-linux/recd_damper.so`
//! (FMI 3.0 §2.5.1), written to a temporary file beside the
//! output and renamed over it, so a failed build never leaves half an FMU.

use crate::description::{model_description, FmiVersion, MODEL_IDENTIFIER};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why the FMU could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    /// The shared library could not be read.
    #[error("cannot read the FMU's library {path}: {source} (build it with `cargo build --release -p recd-fmu`, or name it with --library)")]
    Library {
        /// Its path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The library read is not an ELF shared object.
    #[error("{0} is not an ELF shared library")]
    NotElf(PathBuf),
    /// The output could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// Its path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// The archive's path of the shared library.
pub fn library_entry(version: FmiVersion) -> String {
    format!("{}/{MODEL_IDENTIFIER}.so", version.binaries_dir())
}

/// Writes the FMU of `version` to `out` with the shared library at `library`; returns the
/// archive's size.
pub fn write_fmu(out: &Path, library: &Path, version: FmiVersion) -> Result<u64, PackageError> {
    let so = std::fs::read(library).map_err(|source| PackageError::Library {
        path: library.to_path_buf(),
        source,
    })?;
    if !so.starts_with(b"\x7fELF") {
        return Err(PackageError::NotElf(library.to_path_buf()));
    }
    let write_err = |source: std::io::Error| PackageError::Write {
        path: out.to_path_buf(),
        source,
    };
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(write_err)?;
    {
        let mut zip = zip::ZipWriter::new(tmp.as_file_mut());
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        let zip_err = |e: zip::result::ZipError| write_err(std::io::Error::other(e));
        zip.start_file("modelDescription.xml", options)
            .map_err(zip_err)?;
        zip.write_all(model_description(version).as_bytes())
            .map_err(write_err)?;
        zip.start_file(library_entry(version), options.unix_permissions(0o755))
            .map_err(zip_err)?;
        zip.write_all(&so).map_err(write_err)?;
        zip.finish().map_err(zip_err)?;
    }
    tmp.as_file().sync_all().map_err(write_err)?;
    let size = tmp.as_file().metadata().map_err(write_err)?.len();
    tmp.persist(out).map_err(|e| write_err(e.error))?;
    Ok(size)
}
