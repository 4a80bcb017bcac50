//! Files `recd` makes final and files it reads whole: the two rules every command shares.
//!
//! - **Written atomically and durably.** A result file (a sweep table or shard, a report page
//!   and its CSV/SVG data, `results.json`, `junit.xml`, `calibrate --out`) is written to a
//!   temporary file made in the same folder with exclusive creation and a random name (the
//!   `tempfile` crate: no predictable name that a planted symlink could redirect), synced,
//!   renamed over the target, and then the folder itself is synced, so that after a crash or a
//!   power cut the target is either the old file or the whole new one, and the rename is on disk.
//! - **Read whole only up to a bound.** A file from another machine read whole (a sweep file, a
//!   plan, a parameter file, an FE table, a drive cycle) is refused past
//!   [`MAX_TEXT_INPUT_BYTES`], before it is read, so that a hostile or mistaken file (a log
//!   given where a plan goes, `/dev/zero`) cannot take the memory.

use crate::error::HostError;
use std::io::{Read, Write};
use std::path::Path;

/// The largest text input `recd` reads whole: 64 MiB (the shipped sweep files, plans and FE
/// tables are a few KiB; a drive cycle sampled at 10 Hz for a day is 20 MiB).
pub const MAX_TEXT_INPUT_BYTES: u64 = 64 << 20;

fn io(path: &Path) -> impl Fn(std::io::Error) -> HostError + '_ {
    move |source| HostError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path` atomically and durably (see the module docs).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), HostError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // The mode a plain `File::create` gives (0666 less the umask), not tempfile's private 0600:
    // the renamed file is the result, for whoever reads the folder.
    let mut tmp = tempfile::Builder::new()
        .prefix(".recd-")
        .suffix(".tmp")
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
        .tempfile_in(dir)
        .map_err(io(path))?;
    tmp.write_all(bytes).map_err(io(path))?;
    tmp.as_file().sync_all().map_err(io(path))?;
    tmp.persist(path).map_err(|e| io(path)(e.error))?;
    sync_dir(dir)
}

/// Syncs a folder, so that the renames and creations in it are on disk.
pub fn sync_dir(dir: &Path) -> Result<(), HostError> {
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io(dir))
}

/// Reads a text file whole, refusing one larger than [`MAX_TEXT_INPUT_BYTES`] (or not UTF-8)
/// with an error naming it.
pub fn read_text(path: &Path) -> Result<String, HostError> {
    read_text_bounded(path, MAX_TEXT_INPUT_BYTES)
}

/// [`read_text`] with another bound.
pub fn read_text_bounded(path: &Path, max_bytes: u64) -> Result<String, HostError> {
    let file = std::fs::File::open(path).map_err(io(path))?;
    let too_big = || HostError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "larger than {} MiB: not a file recd reads whole",
                max_bytes >> 20
            ),
        ),
    };
    // The length, where the file has one; a pipe or a device is bounded by the read below.
    if file
        .metadata()
        .is_ok_and(|m| m.is_file() && m.len() > max_bytes)
    {
        return Err(too_big());
    }
    let mut text = String::new();
    file.take(max_bytes + 1)
        .read_to_string(&mut text)
        .map_err(io(path))?;
    if text.len() as u64 > max_bytes {
        return Err(too_big());
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("table.csv");
        std::fs::write(&path, "old").expect("old");
        write_atomically(&path, b"new").expect("write");
        assert_eq!(std::fs::read_to_string(&path).expect("read"), "new");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["table.csv"], "no temporary left behind");
        // Readable by others as a plain `File::create`'s would be.
        let mode = |p: &Path| {
            std::os::unix::fs::PermissionsExt::mode(
                &std::fs::metadata(p).expect("meta").permissions(),
            ) & 0o777
        };
        let plain = dir.path().join("plain");
        std::fs::File::create(&plain).expect("plain");
        assert_eq!(mode(&path), mode(&plain));
    }

    /// A symlink planted at the old predictable temporary name (`.NAME.tmp-PID`) is not
    /// followed: the write goes to a fresh file, the link's target is untouched.
    #[test]
    fn a_planted_symlink_is_not_followed() {
        let dir = tempfile::tempdir().expect("dir");
        let victim = dir.path().join("victim");
        std::fs::write(&victim, "precious").expect("victim");
        let path = dir.path().join("report.html");
        let planted = dir
            .path()
            .join(format!(".report.html.tmp-{}", std::process::id()));
        std::os::unix::fs::symlink(&victim, &planted).expect("symlink");
        write_atomically(&path, b"page").expect("write");
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "precious"
        );
        assert_eq!(std::fs::read_to_string(&path).expect("page"), "page");
    }

    #[test]
    fn a_text_input_past_the_bound_is_refused_before_it_is_read() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("plan.toml");
        std::fs::write(&path, "x".repeat(2048)).expect("write");
        assert_eq!(read_text_bounded(&path, 4096).expect("fits").len(), 2048);
        let e = read_text_bounded(&path, 1024).expect_err("too big");
        assert!(e.to_string().contains("plan.toml"), "{e}");
        assert!(e.is_bad_input());
        // A device with no length: bounded by the read.
        let e = read_text_bounded(Path::new("/dev/zero"), 1024).expect_err("endless");
        assert!(e.to_string().contains("/dev/zero"), "{e}");
    }
}
