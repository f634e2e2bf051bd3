//! The bottom floor of the outputs: files written through a temporary name, the PNG and SVG
//! savers, and the lock on an output folder. It uses nothing of the sweep, the renders, the
//! plots, the CLI or the GPU, so that any of them can write through it.
//!
//! **Atomic writes.** Every output file (results.csv, sweep.json, summary.json, plots, renders,
//! exports) goes to `<name>.tmp` beside the target and is then renamed over it, so that no reader
//! sees half a file; on any failure (a full disk, a file-size limit) the temporary goes and the
//! error names the file the caller asked for. A target that exists and is not a regular file (a
//! device, a FIFO, a folder) is refused, never replaced.
//!
//! **The folder lock.** An exclusive advisory lock on an output folder, so that two runs never
//! write into one folder at once (a requeued Slurm job starting a second `sweep --resume` while
//! the first still runs). The lock is `flock`-style (`File::try_lock`): the kernel releases it
//! when the process ends, however it ends, so a killed run never leaves a stale lock behind. The
//! lock file holds the holder's PID, for the message the second run prints. It is opened with
//! `O_NOFOLLOW` and refused when it is a link or not a regular file. `export` locks its one file
//! instead ([`FileLock`], `<file>.dexmap.lock`, removed after), so that exports to other files of
//! a folder go on.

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

/// The temporaries being written and the export locks held: what a process that ends at once
/// (Ctrl-C) removes first, so that it leaves neither behind.
static IN_FLIGHT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn track(path: &Path) {
    if let Ok(mut v) = IN_FLIGHT.lock() {
        v.push(path.to_path_buf());
    }
}

fn untrack(path: &Path) {
    if let Ok(mut v) = IN_FLIGHT.lock() {
        if let Some(i) = v.iter().position(|p| p == path) {
            v.swap_remove(i);
        }
    }
}

/// Removes the temporaries being written and the export locks held, for a process about to end
/// at once (the Ctrl-C handler). Never waits: if the list is busy, nothing is removed.
pub fn remove_in_flight() {
    if let Ok(v) = IN_FLIGHT.try_lock() {
        for p in v.iter() {
            let _ = fs::remove_file(p);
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
    Ok(Temporary::write(path, write)?.commit()?)
}

/// Writes several files as one: every one to its temporary first, and only when all are
/// written are they renamed over their targets, so that a failure while writing (a full disk,
/// the usual one) leaves none of them changed, rather than some new beside others old (an STL
/// beside its regions' files, a render's slices beside its top view). Only a rename that fails
/// after others succeeded (rare: each temporary sits beside its target), or a kill between the
/// renames, can still leave the set mixed.
pub fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> Result<(), WriteError> {
    let written = files
        .iter()
        .map(|(path, bytes)| {
            Temporary::write(path, |mut file| {
                file.write_all(bytes).map_err(WriteError::at(path))
            })
        })
        .collect::<Result<Vec<_>, WriteError>>()?;
    for t in written {
        t.commit()?;
    }
    Ok(())
}

/// A file written whole at `<name>.tmp` beside its target, renamed over the target by
/// [`Temporary::commit`]; removed when dropped otherwise.
struct Temporary {
    tmp: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl Temporary {
    /// `write` into a new temporary beside `path` (refused where `path` is not a regular file).
    fn write<E: From<WriteError>>(
        path: &Path,
        write: impl FnOnce(File) -> Result<(), E>,
    ) -> Result<Temporary, E> {
        let name = path
            .file_name()
            .filter(|_| !path.is_dir())
            .ok_or_else(|| WriteError {
                path: path.display().to_string(),
                cause: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
            })?;
        // The temporary file sits beside the target, so that the rename stays on one file
        // system.
        let mut tmp_name = name.to_os_string();
        tmp_name.push(".tmp");
        let tmp = path.with_file_name(tmp_name);
        if let Some(kind) = not_regular(path) {
            return Err(WriteError {
                path: path.display().to_string(),
                cause: std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("it is {kind}, not a regular file: dexmap writes only to regular files or new paths"),
                ),
            }
            .into());
        }
        // A stale temporary (a killed run's) goes first; the new one is made afresh, never
        // through a symbolic link left at its name.
        if fs::symlink_metadata(&tmp).is_ok_and(|m| !m.is_dir()) {
            let _ = fs::remove_file(&tmp);
        }
        track(&tmp);
        // From here on, dropping it (on any error below) removes the temporary.
        let temporary = Temporary {
            tmp,
            path: path.to_path_buf(),
            committed: false,
        };
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary.tmp)
            .map_err(|e| E::from(WriteError::at(path)(e)))?;
        write(file)?;
        Ok(temporary)
    }

    /// Renames the temporary over its target.
    fn commit(mut self) -> Result<(), WriteError> {
        fs::rename(&self.tmp, &self.path).map_err(WriteError::at(&self.path))?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_file(&self.tmp);
        }
        untrack(&self.tmp);
    }
}

/// Encodes an RGB buffer as PNG and writes it through a temporary name.
pub fn save_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: Vec<u8>,
) -> Result<(), Box<dyn std::error::Error>> {
    write_atomic(path, &encode_png(width, height, rgb)?)?;
    Ok(())
}

/// An RGB buffer encoded as PNG (for [`write_all_atomic`]).
pub fn encode_png(
    width: u32,
    height: u32,
    rgb: Vec<u8>,
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or("image buffer size")?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)?;
    Ok(bytes.into_inner())
}

/// Writes an SVG drawing through a temporary name.
pub fn save_svg(path: &Path, text: &str) -> Result<(), WriteError> {
    write_atomic(path, text.as_bytes())
}

/// The lock file's name inside the locked folder.
pub const LOCK_FILE: &str = ".dexmap.lock";

/// What a file type is, for messages.
fn kind_of(t: &fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_file() {
        "a file"
    } else if t.is_dir() {
        "a folder"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// What `path` is when it exists (links followed) and is not a regular file: an output file is
/// written only over a regular file or at a new path, never over a device, a FIFO, a socket or a
/// folder (`--force` or not).
pub fn not_regular(path: &Path) -> Option<&'static str> {
    match fs::metadata(path) {
        Ok(m) if !m.is_file() => Some(kind_of(&m.file_type())),
        _ => None,
    }
}

/// Why `path` cannot be an output file, if it cannot: see [`not_regular`].
pub fn unfit_output_file(path: &Path) -> Option<String> {
    not_regular(path).map(|kind| {
        format!(
            "{} is {kind}, not a regular file: dexmap writes only to regular files or new paths (--force does not change that)",
            path.display()
        )
    })
}

/// Why `folder` cannot be an output folder, if it cannot: it exists and is not a folder, or it
/// is the root folder `/`.
pub fn unfit_output_folder(folder: &Path) -> Option<String> {
    match fs::metadata(folder) {
        Ok(m) if m.is_dir() => fs::canonicalize(folder)
            .is_ok_and(|c| c.parent().is_none())
            .then(|| {
                format!(
                    "{} is the root folder: dexmap writes several files into an output folder, so give it a folder of its own",
                    folder.display()
                )
            }),
        Ok(m) => Some(format!(
            "{} is {}, not a folder",
            folder.display(),
            kind_of(&m.file_type())
        )),
        Err(_) => None,
    }
}

/// Why a folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error("{folder} is in use by another dexmap run (pid {pid}); wait for it to finish or give another --out")]
    Busy { folder: String, pid: String },
    /// The lock file could not be created or locked.
    #[error("cannot write into {folder}: it is not a writable folder ({cause})")]
    Io {
        folder: String,
        /// The system error, in the message (not a separate source, which would print it twice).
        cause: std::io::Error,
    },
    /// The output is not a folder (or file) dexmap writes into: a file given as a folder, `/`.
    #[error("{0}")]
    Unfit(String),
    /// The lock file is a symbolic link, a folder or another file that is not a regular file:
    /// never followed nor written through.
    #[error("{lock} is {kind}, not a lock file: dexmap does not lock through it; remove it and run again")]
    Unsafe { lock: String, kind: &'static str },
}

/// Opens and locks the lock file `path` (creating it with `create`), exclusive or shared, never
/// through a symbolic link (`O_NOFOLLOW`) and only as a regular file. `folder` names the
/// locked thing in messages. With `create`, a lock file that was replaced or removed between its
/// opening and its locking (by a holder that removes its lock when done) is opened again.
fn lock_at(
    path: &Path,
    folder: &Path,
    create: bool,
    shared: bool,
) -> Result<Option<File>, LockError> {
    use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
    let io = |cause| LockError::Io {
        folder: folder.display().to_string(),
        cause,
    };
    let unsafe_lock = |kind| LockError::Unsafe {
        lock: path.display().to_string(),
        kind,
    };
    for _ in 0..8 {
        match fs::symlink_metadata(path) {
            Ok(m) if !m.is_file() => return Err(unsafe_lock(kind_of(&m.file_type()))),
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && !create => return Ok(None),
            Err(_) => {}
        }
        let opened = OpenOptions::new()
            .read(true)
            .write(!shared)
            .create(create && !shared)
            .truncate(false)
            .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
            .open(path);
        let mut file = match opened {
            Ok(f) => f,
            Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
                return Err(unsafe_lock("a symbolic link"))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && !create => return Ok(None),
            Err(e) => return Err(io(e)),
        };
        let meta = file.metadata().map_err(io)?;
        if !meta.is_file() {
            return Err(unsafe_lock(kind_of(&meta.file_type())));
        }
        let locked = if shared {
            file.try_lock_shared()
        } else {
            file.try_lock()
        };
        match locked {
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
                        pid.chars().filter(char::is_ascii_digit).take(20).collect()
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
        // Still the file at `path`? A holder that removes its lock file when done may have
        // removed it between our open and our lock: then lock the new one.
        match fs::symlink_metadata(path) {
            Ok(now) if now.dev() == meta.dev() && now.ino() == meta.ino() => {}
            _ => continue,
        }
        if !shared {
            file.set_len(0).map_err(io)?;
            file.rewind().map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            file.flush().map_err(io)?;
        }
        return Ok(Some(file));
    }
    Err(io(std::io::Error::other(format!(
        "{} keeps being replaced",
        path.display()
    ))))
}

/// Holds the lock until dropped.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
}

impl FolderLock {
    /// Locks `folder` (creating it if needed), or says who holds it. A folder that is a file,
    /// or `/`, is refused; the lock file is never followed through a symbolic link.
    pub fn acquire(folder: &Path) -> Result<FolderLock, LockError> {
        if let Some(why) = unfit_output_folder(folder) {
            return Err(LockError::Unfit(why));
        }
        fs::create_dir_all(folder).map_err(|cause| LockError::Io {
            folder: folder.display().to_string(),
            cause,
        })?;
        let path = folder.join(LOCK_FILE);
        let file = lock_at(&path, folder, true, false)?.expect("created");
        Ok(FolderLock { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The lock on one output file (`export`): `<file>.dexmap.lock` beside it, removed when
/// dropped, so that two runs never write one file at once while runs writing other files of
/// the folder go on. A folder another run has locked ([`FolderLock`], a sweep or render there)
/// is respected: its lock is taken shared, when it exists, never created.
#[derive(Debug)]
pub struct FileLock {
    file: Option<File>,
    _folder: Option<File>,
    path: PathBuf,
}

impl FileLock {
    /// Locks the output file `target` (creating its folder if needed), or says who holds it.
    pub fn acquire(target: &Path) -> Result<FileLock, LockError> {
        if let Some(why) = unfit_output_file(target) {
            return Err(LockError::Unfit(why));
        }
        let folder = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = target
            .file_name()
            .ok_or_else(|| LockError::Unfit(format!("{} is not a file name", target.display())))?;
        if let Some(why) = unfit_output_folder(&folder).filter(|_| !folder.is_dir()) {
            return Err(LockError::Unfit(why));
        }
        fs::create_dir_all(&folder).map_err(|cause| LockError::Io {
            folder: folder.display().to_string(),
            cause,
        })?;
        let folder_lock = lock_at(&folder.join(LOCK_FILE), &folder, false, true)?;
        let mut lock_name = name.to_os_string();
        lock_name.push(LOCK_FILE);
        let path = target.with_file_name(lock_name);
        let file = lock_at(&path, target, true, false)?;
        track(&path);
        Ok(FileLock {
            file,
            _folder: folder_lock,
            path,
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for FileLock {
    fn drop(&mut self) {
        // Removed while still held: a run waiting on it finds it gone and makes its own.
        if self.file.is_some() {
            let _ = fs::remove_file(&self.path);
        }
        untrack(&self.path);
        self.file = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A set of files whose last cannot be written (a folder at its name) leaves none of them,
    /// nor a temporary, and an older file at the first name as it was; a set that can be written
    /// is, whole.
    #[test]
    fn a_set_of_files_is_written_all_or_none() {
        let dir = tempfile::tempdir().unwrap();
        let (first, second) = (dir.path().join("a.stl"), dir.path().join("b.stl"));
        fs::write(&first, b"old").unwrap();
        fs::create_dir(&second).unwrap();
        let files = [
            (first.clone(), b"new".to_vec()),
            (second.clone(), b"x".to_vec()),
        ];
        let err = write_all_atomic(&files).unwrap_err();
        assert_eq!(err.path, second.display().to_string());
        assert_eq!(fs::read(&first).unwrap(), b"old");
        let mut names: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["a.stl", "b.stl"]);
        fs::remove_dir(&second).unwrap();
        write_all_atomic(&files).unwrap();
        assert_eq!(fs::read(&first).unwrap(), b"new");
        assert_eq!(fs::read(&second).unwrap(), b"x");
    }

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
