//! What the fuzz targets share (`fuzz_targets/`): the sandbox of the file targets. What it must
//! never do: let a fuzz input read a file that blocks or never ends.

use recd_vehicle::{is_fd_length, BusFrame};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// What every frame a vehicle-log reader hands over must be (the `mf4_read` and
/// `vehicle_logs` targets): an identifier in its range (11 or 29 bits), 0–8 bytes or a CAN FD
/// length (FD frames only past 8), and nothing in its buffer past that length.
pub fn check_bus_frame(f: &BusFrame) {
    let max = if f.extended { 0x1FFF_FFFF } else { 0x7FF };
    assert!(f.id <= max, "{f:?}");
    assert!(
        usize::from(f.len) <= 64 && is_fd_length(usize::from(f.len)),
        "{f:?}"
    );
    assert!(f.fd || f.len <= 8, "{f:?}");
    assert!(
        f.data[usize::from(f.len)..].iter().all(|&b| b == 0),
        "{f:?}"
    );
}

/// A path in an empty temporary folder (made once per process, removed at its exit), as the
/// fuzzed file's own path: what a sweep or plan names relative to its folder is not there.
pub fn path_in_empty_folder(name: &str) -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().expect("a temporary folder"))
        .path()
        .join(name)
}

/// Whether a TOML document names, in any of its strings, something that is not a plain file
/// or folder, or lies under `/dev`, `/proc` or `/sys` (resolved from `dir`): a device, a FIFO,
/// a terminal or a kernel file can block a read or never end, which is the machine's doing,
/// not the parser's; such an input is not run. (Absolute paths to ordinary files are read as
/// the command would read them.)
pub fn names_a_special_file(text: &str, dir: &Path) -> bool {
    fn walk(v: &toml::Value, dir: &Path) -> bool {
        match v {
            toml::Value::String(s) => special(&dir.join(s)),
            toml::Value::Array(items) => items.iter().any(|v| walk(v, dir)),
            toml::Value::Table(t) => t.values().any(|v| walk(v, dir)),
            _ => false,
        }
    }
    fn special(p: &Path) -> bool {
        match p.canonicalize() {
            Ok(c) => {
                !(c.is_file() || c.is_dir())
                    || ["/dev", "/proc", "/sys"].iter().any(|d| c.starts_with(d))
            }
            Err(_) => false,
        }
    }
    match text.parse::<toml::Table>() {
        Ok(t) => t.values().any(|v| walk(v, dir)),
        Err(_) => false,
    }
}
