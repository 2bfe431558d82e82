//! Output files that are complete or absent.

use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// An output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An I/O error on `path`.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The output directory was deleted or replaced while the run was writing into it.
    #[error(
        "the output directory {0} was deleted or replaced while the run was writing into it; the run stopped (its outputs there are lost)"
    )]
    DirectoryGone(PathBuf),
    /// A file continued from a checkpoint is shorter than it was when the checkpoint was
    /// written.
    #[error(
        "{path} holds {length} bytes, but the checkpoint was written when it held {expected}: the file was cut or replaced after that checkpoint (or the checkpoint was copied from a later point of the run); restore the file, or start the run afresh with --overwrite"
    )]
    BehindCheckpoint {
        /// The file.
        path: PathBuf,
        /// Its length now (bytes).
        length: u64,
        /// Its length when the checkpoint was written (bytes).
        expected: u64,
    },
    /// Something that should have been caught earlier.
    #[error("internal error: {0}")]
    Invalid(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

/// Writes `bytes` to `path` through a temporary file in the same directory, synced and then
/// renamed over `path` (its directory is created if missing): readers see the old file or the
/// new one, never a part.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    let mut f = File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(bytes).map_err(io(&tmp))?;
    f.sync_all().map_err(io(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// A CSV time series (`energy.csv`, `collisions.csv`): a header, then whole rows appended;
/// buffered rows are written with one `write_all` each flush, at most every two seconds and on
/// [`EnergyLog::flush`].
pub struct EnergyLog {
    path: PathBuf,
    file: File,
    pending: String,
    last_flush: Instant,
    /// Bytes in the file after the last flush.
    written: u64,
}

impl EnergyLog {
    /// Creates `energy.csv` with its header (replacing an old one).
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        Self::create_with_header(path, crate::run::ENERGY_HEADER)
    }

    /// Creates a CSV file with `header` (a line ending in a newline), replacing an old one.
    pub fn create_with_header(path: &Path, header: &str) -> Result<Self, OutputError> {
        let mut file = OpenOptions::new().create(true).write(true).truncate(true).open(path).map_err(io(path))?;
        file.write_all(header.as_bytes()).map_err(io(path))?;
        let written = header.len() as u64;
        Ok(Self { path: path.to_path_buf(), file, pending: String::new(), last_flush: Instant::now(), written })
    }

    /// Opens an existing file to continue it after its first `bytes` bytes (the rows up to a
    /// checkpoint): rows written after that checkpoint, by a run that was then killed, are
    /// cut off, so that resuming neither duplicates nor loses a row.
    pub fn open_at(path: &Path, bytes: u64) -> Result<Self, OutputError> {
        let file = OpenOptions::new().write(true).open(path).map_err(io(path))?;
        let length = file.metadata().map_err(io(path))?.len();
        if length < bytes {
            return Err(OutputError::BehindCheckpoint { path: path.to_path_buf(), length, expected: bytes });
        }
        file.set_len(bytes).map_err(io(path))?;
        let mut file = file;
        file.seek(SeekFrom::End(0)).map_err(io(path))?;
        Ok(Self { path: path.to_path_buf(), file, pending: String::new(), last_flush: Instant::now(), written: bytes })
    }

    /// Bytes in the file after the last flush.
    pub fn bytes(&self) -> u64 {
        self.written
    }

    /// Appends one row (ending in a newline).
    pub fn append(&mut self, row: &str) -> Result<(), OutputError> {
        self.pending.push_str(row);
        if self.last_flush.elapsed() > Duration::from_secs(2) || self.pending.len() > 1 << 20 {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the buffered rows.
    pub fn flush(&mut self) -> Result<(), OutputError> {
        if !self.pending.is_empty() {
            self.file.write_all(self.pending.as_bytes()).map_err(io(&self.path))?;
            self.written += self.pending.len() as u64;
            self.pending.clear();
        }
        self.file.flush().map_err(io(&self.path))?;
        self.last_flush = Instant::now();
        Ok(())
    }
}

impl Drop for EnergyLog {
    fn drop(&mut self) {
        // Best effort: a row buffered when an error unwinds the run is still worth keeping.
        let _ = self.flush();
    }
}

/// `YYYYMMDD-HHMMSS` in UTC for `time`.
pub fn timestamp(time: SystemTime) -> String {
    let secs = time.duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, (rem % 3600) / 60, rem % 60)
}

/// Gregorian date of a day count since 1970-01-01 (H. Hinnant's civil-from-days algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates() {
        assert_eq!(timestamp(UNIX_EPOCH), "19700101-000000");
        // 2026-12-13 04:05:06 UTC = 1797134706 s.
        assert_eq!(timestamp(UNIX_EPOCH + Duration::from_secs(1_797_134_706)), "20261213-040506");
        // Leap day 2024-02-29 12:00:00 = 1709208000.
        assert_eq!(timestamp(UNIX_EPOCH + Duration::from_secs(1_709_208_000)), "20240229-120000");
    }

    #[test]
    fn atomic_write_replaces() {
        let dir = std::env::temp_dir().join(format!("dem-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.txt");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert!(!dir.join(".a.txt.tmp").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
