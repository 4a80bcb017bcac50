//! Logs on the disk: the writer thread syncs the files every [`SYNC_INTERVAL`] while a run goes
//! on, and a finished log with its folder entry, so that a power cut or a kernel crash loses at
//! most the last interval, and nothing of a log whose run ended. Only files on a disk are synced:
//! a log to `/dev/null`, a pipe or a terminal has no disk under it (their `fsync` fails with
//! EINVAL).

use crate::{io_err, LogError};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How often, at most, the writer syncs the log files to the disk while a run goes on (on its
/// own thread: the loop never waits for a disk).
pub const SYNC_INTERVAL: Duration = Duration::from_secs(2);

/// Whether a log goes to a file on a disk.
fn on_disk(file: &File) -> bool {
    file.metadata().is_ok_and(|m| m.is_file())
}

/// Syncs the data written so far (flushed before) of each file to the disk.
pub(crate) fn sync_data<'a>(
    files: impl Iterator<Item = (&'a PathBuf, &'a File)>,
) -> Result<(), LogError> {
    for (path, file) in files {
        if on_disk(file) {
            file.sync_data().map_err(|e| io_err(path, e))?;
        }
    }
    Ok(())
}

/// A finished log on the disk: the file and its folder's entry for it.
pub(crate) fn finish_file(path: &Path, file: &File) -> Result<(), LogError> {
    if !on_disk(file) {
        return Ok(());
    }
    file.sync_all().map_err(|e| io_err(path, e))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io_err(dir, e))
}

#[cfg(test)]
mod tests {
    use crate::*;
    use models::{PhaseLoads, PlantSample};
    use std::path::PathBuf;
    use std::time::SystemTime;

    /// A log to a target with no disk under it (`/dev/null`) finishes: syncing is for files on
    /// a disk only; a log to a file is synced and whole when `finish` returns.
    #[test]
    fn logs_finish_on_devices_and_files_alike() {
        let dir = std::env::temp_dir().join(format!("recd-log-sync-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        for (mcap, candump) in [
            (PathBuf::from("/dev/null"), PathBuf::from("/dev/null")),
            (dir.join("run.mcap"), dir.join("run.log")),
        ] {
            let mut sink = LogSink::start(
                Some(mcap.clone()),
                Some(candump.clone()),
                "vcan0",
                SystemTime::now(),
                Backpressure::Block,
            )
            .expect("opens")
            .expect("a sink");
            sink.push(Record::Plant {
                t_us: 0,
                plant: plant_record(&PlantSample::default(), &PhaseLoads::SHORT),
            });
            let stats = sink.finish().expect("finishes");
            if mcap.starts_with(&dir) {
                let bytes = std::fs::read(&mcap).expect("read");
                assert_eq!(stats.mcap_bytes, bytes.len() as u64);
                assert!(mcap::Summary::read(&bytes).expect("summary").is_some());
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
