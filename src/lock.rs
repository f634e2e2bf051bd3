//! An exclusive advisory lock on an output folder, so that two runs never write into one folder
//! at once (a requeued Slurm job starting a second `sweep --resume` while the first still runs).
//!
//! The lock is `flock`-style (`File::try_lock`): the kernel releases it when the process ends,
//! however it ends, so a killed run never leaves a stale lock behind. The lock file holds the
//! holder's PID, for the message the second run prints.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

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
