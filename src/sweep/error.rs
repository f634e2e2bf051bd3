//! What can go wrong in a sweep or a merge.

use std::path::Path;

/// Errors of sweeps and merges.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Reading or writing a file failed.
    #[error("{path}: {cause}")]
    Io {
        path: String,
        /// The system error, in the message (not a separate source, which would print it twice).
        cause: std::io::Error,
    },
    /// A results folder given to read (`--resume`'s, a shard folder of `merge`) lacks a file or
    /// cannot be read: the folder given is wrong, as with [`SweepError::Mismatch`].
    #[error("{path}: {cause}")]
    Input {
        path: String,
        /// The system error, in the message.
        cause: std::io::Error,
    },
    /// A results file could not be parsed.
    #[error("{path}: {message}")]
    Csv { path: String, message: String },
    /// The folder holds results of another sweep, or a run would overwrite results.
    #[error("{0}")]
    Mismatch(String),
    /// The evaluator failed.
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    /// Another run holds the output folder.
    #[error(transparent)]
    Lock(#[from] crate::output::io::LockError),
    /// The run was interrupted (Ctrl-C / SIGTERM); the CSV holds every finished batch.
    #[error("interrupted after {done} of {total} designs (summary.json and the plots cover those, marked partial); `--resume` finishes the sweep (and redoes --refine)")]
    Interrupted { done: u64, total: u64 },
    /// The run was interrupted during `--refine`, after every design of the grid was done.
    #[error("interrupted during --refine: all {designs} designs are done and in results.csv, summary.json and the plots are those of the steps done, marked partial; `--resume --refine` redoes the refinement")]
    InterruptedRefine { designs: u64 },
    /// The run was interrupted while confirming a requirement's answer at finer resolutions.
    #[error("interrupted while confirming the requirement's answer at finer resolutions: every design of the grid is done and in results.csv, and summary.json (marked partial) ranks them at the grid's resolution, without the confirmation that says which design holds; `--resume` redoes the confirmation")]
    InterruptedConfirm,
    /// The run was interrupted while confirming the optima to `--tol`.
    #[error("interrupted while confirming the optima to --tol at finer resolutions: every design of the grid is done and in results.csv, but the optima are not confirmed (summary.json is marked partial; sweep.json stays unfinished); `--resume` redoes the confirmation")]
    InterruptedTol,
}

impl From<crate::output::io::WriteError> for SweepError {
    fn from(e: crate::output::io::WriteError) -> Self {
        SweepError::Io {
            path: e.path,
            cause: e.cause,
        }
    }
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.display().to_string(),
        cause: source,
    }
}

/// The error for a file of a results folder that a run reads as its input.
pub(super) fn input_err(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Input {
        path: path.display().to_string(),
        cause: source,
    }
}
