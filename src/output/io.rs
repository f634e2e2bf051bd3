//! The bottom floor of the outputs: files written through a temporary name, the PNG and SVG
//! savers, and the lock on an output folder. It uses nothing of the sweep, the renders, the
//! plots, the CLI or the GPU, so that any of them can write through it.
//!
//! **Atomic writes.** Every output file (results.csv, sweep.json, summary.json, plots, renders,
//! exports) goes to `<name>.tmp` beside the target and is then renamed over it, so that no reader
//! sees half a file; on any failure (a full disk, a file-size limit) the temporary goes and the
//! error names the file the caller asked for.
//!
//! **The folder lock.** An exclusive advisory lock on an output folder, so that two runs never
//! write into one folder at once (a requeued Slurm job starting a second `sweep --resume` while
//! the first still runs). The lock is `flock`-style (`File::try_lock`): the kernel releases it
//! when the process ends, however it ends, so a killed run never leaves a stale lock behind. The
//! lock file holds the holder's PID, for the message the second run prints.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Writing a file failed: the file the caller asked for (never its temporary) and the system
/// error.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {cause}")]
pub struct WriteError {
    pub path: String,
    /// The system error, in the message (not a separate source, which would print it twice).
    pub cause: std::io::Error,
}

impl WriteError {
    fn at(path: &Path) -> impl FnOnce(std::io::Error) -> WriteError + '_ {
        move |cause| WriteError {
            path: path.display().to_string(),
            cause,
        }
    }
}

/// Writes `bytes` to `path` through a temporary name, so that no reader sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |mut file| {
        file.write_all(bytes).map_err(WriteError::at(path))
    })
}

/// Writes `path` through a temporary name as [`write_atomic`] does, for a file written piece by
/// piece: `write` gets the temporary file (and closes it by dropping it); its error, or one of
/// creating or renaming the temporary, removes the temporary and comes back.
pub fn write_atomic_with<E: From<WriteError>>(
    path: &Path,
    write: impl FnOnce(File) -> Result<(), E>,
) -> Result<(), E> {
    let name = path
        .file_name()
        .filter(|_| !path.is_dir())
        .ok_or_else(|| WriteError {
            path: path.display().to_string(),
            cause: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
        })?;
    // The temporary file sits beside the target, so that the rename stays on one file system.
    let mut tmp_name = name.to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let written = File::create(&tmp)
        .map_err(|e| E::from(WriteError::at(path)(e)))
        .and_then(write)
        .and_then(|()| fs::rename(&tmp, path).map_err(|e| E::from(WriteError::at(path)(e))));
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// Encodes an RGB buffer as PNG and writes it through a temporary name.
pub fn save_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: Vec<u8>,
) -> Result<(), Box<dyn std::error::Error>> {
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or("image buffer size")?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)?;
    write_atomic(path, bytes.get_ref())?;
    Ok(())
}

/// Writes an SVG drawing through a temporary name.
pub fn save_svg(path: &Path, text: &str) -> Result<(), WriteError> {
    write_atomic(path, text.as_bytes())
}

/// The lock file's name inside the locked folder.
pub const LOCK_FILE: &str = ".dexmap.lock";

/// Why a folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error("{folder} is in use by another dexmap run (pid {pid}); wait for it to finish or choose another output folder")]
    Busy { folder: String, pid: String },
    /// The lock file could not be created or locked.
    #[error("cannot lock {folder}: {cause}")]
    Io {
        folder: String,
        /// The system error, in the message (not a separate source, which would print it twice).
        cause: std::io::Error,
    },
}

/// Holds the lock until dropped.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
}

impl FolderLock {
    /// Locks `folder` (creating it if needed), or says who holds it.
    pub fn acquire(folder: &Path) -> Result<FolderLock, LockError> {
        let io = |source| LockError::Io {
            folder: folder.display().to_string(),
            cause: source,
        };
        fs::create_dir_all(folder).map_err(io)?;
        let path = folder.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut pid = String::new();
                let _ = file.read_to_string(&mut pid);
                let pid = pid.trim();
                return Err(LockError::Busy {
                    folder: folder.display().to_string(),
                    pid: if pid.is_empty() {
                        "unknown".into()
                    } else {
                        pid.to_string()
                    },
                });
            }
            // A file system without locks (Lustre without -o flock, some NFS): go on unlocked,
            // saying so, rather than refuse every run there.
            Err(std::fs::TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
                crate::notice(&format!(
                    "dexmap: {} cannot be locked on this file system ({e}); make sure no other run writes there",
                    folder.display()
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(FolderLock { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A write that fails half-way leaves neither the temporary nor a target, and its error names
    /// the target (writing to a folder path: tests/sweep.rs).
    #[test]
    fn a_failed_atomic_write_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.csv");
        let err = write_atomic_with(&target, |mut f| {
            f.write_all(b"half").map_err(WriteError::at(&target))?;
            Err(WriteError::at(&target)(std::io::Error::other("full")))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), format!("{}: full", target.display()));
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomic(&target, b"whole").unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_second_lock_on_the_folder_is_refused_until_the_first_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let first = FolderLock::acquire(dir.path()).unwrap();
        let err = FolderLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(err.contains(&std::process::id().to_string()), "{err}");
        assert!(err.contains("in use"), "{err}");
        drop(first);
        FolderLock::acquire(dir.path()).unwrap();
    }
}
