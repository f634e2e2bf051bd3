//! The `dexmap` command line.
//!
//! - `args.rs`: the schema, every command and flag (clap), with the flags generated from the
//!   mechanisms' parameter tables;
//! - `settings.rs`: the parsed flags made into a command's validated settings in one step, flags
//!   over a file's keys over the defaults;
//! - one file per command (`eval.rs` with `--designs`, `sweep.rs` with `merge`, `render.rs`,
//!   `export.rs`, `kinematics.rs` for `ik` and `fk`, `bench.rs`, `info.rs`, `man.rs` for `man`
//!   and `completions`), which runs it and prints its text or JSON;
//! - `report.rs`: the text tables;
//! - this file: the dispatch, and the one mapping of errors to exit codes ([`ErrorClass`]).

/// Writes to standard output; a write that fails (a full disk, `> /dev/full`) is an error with a
/// message, and a closed pipe (`| head`) ends the program quietly, never a panic.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let text = format!($($arg)*);
        writeln!(std::io::stdout().lock(), "{}", crate::printable(&text))
            .map_err(crate::cli::output_error)?
    }};
}
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let text = format!($($arg)*);
        write!(std::io::stdout().lock(), "{}", crate::printable(&text))
            .map_err(crate::cli::output_error)?
    }};
}

mod args;
mod bench;
mod eval;
mod export;
mod info;
mod kinematics;
mod man;
mod render;
mod report;
mod settings;
mod sweep;

pub use args::{
    BenchArgs, Cli, Command, DesignArgs, EvalArgs, ExportArgs, FkArgs, IkArgs, InfoArgs, MergeArgs,
    ParamFlags, RegionArgs, RenderArgs, SweepArgs, TrustArgs,
};
pub use report::metrics_table;

use crate::design::DesignError;
use crate::gpu::GpuError;
use crate::output::io::LockError;
use crate::output::render::RenderError;
use crate::regions::RegionError;
use crate::sweep::grid::GridError;
use crate::sweep::SweepError;
use anyhow::Result;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    crate::QUIET.store(cli.quiet, std::sync::atomic::Ordering::Relaxed);
    crate::symmetry::set_enabled(!cli.no_symmetry);
    crate::hierarchy::set_dense(cli.dense);
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(usize::from(n))
            .build_global()
            .map_err(|e| anyhow::anyhow!("cannot start {n} threads: {e}"))?;
    }
    // Ctrl-C / SIGTERM: a sweep installs its own handler (the first finishes the batch in
    // flight); every other command stops at once with 130.
    if !matches!(cli.command, Command::Sweep(_)) {
        install_stop_handler();
    }
    match cli.command {
        Command::Eval(args) => eval::eval(args),
        Command::Ik(args) => kinematics::ik(args),
        Command::Fk(args) => kinematics::fk(args),
        Command::Bench(args) => bench::bench(args),
        Command::Info(args) => info::info(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Merge(args) => sweep::merge(args),
        Command::Render(args) => render::render(args),
        Command::Export(args) => export::export(args),
        Command::Completions { shell } => man::completions(shell),
        Command::Man { command } => man::man(command.as_deref()),
    }
}

/// Ctrl-C / SIGTERM in any command but `sweep`: stop at once, exit 130, saying so. A file being
/// written at that moment is left as it was, its temporary and an export's lock removed.
fn install_stop_handler() {
    let _ = ctrlc::set_handler(|| {
        crate::output::io::remove_in_flight();
        eprintln!("dexmap: interrupted; stopped");
        std::process::exit(ErrorClass::Interrupted.code().into());
    });
}

/// How `dexmap` ends after [`run`]: on an error, its message on stderr and the exit code of its
/// [`ErrorClass`].
pub fn exit(result: Result<()>) -> std::process::ExitCode {
    let code = match result {
        Ok(()) => 0,
        Err(e) => {
            let class = ErrorClass::of(&e);
            if class != ErrorClass::ClosedOutput {
                eprintln!("dexmap: error: {}", crate::printable(&format!("{e:#}")));
            }
            class.code()
        }
    };
    if crate::gpu::compile_abandoned() {
        exit_past_a_running_compile(code);
    }
    std::process::ExitCode::from(code)
}

/// Ends the process at once with `code`, skipping the C library's exit handlers and static
/// destructors: a shader compile left running past the timeout is still inside the driver's
/// compiler, which those handlers tear down (a crash at exit instead of the exit code).
fn exit_past_a_running_compile(code: u8) -> ! {
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    #[cfg(unix)]
    // SAFETY: _exit only ends the process; everything written is flushed above.
    unsafe {
        libc::_exit(i32::from(code))
    }
    #[cfg(not(unix))]
    std::process::exit(i32::from(code))
}

/// Refuses an `--out` folder that is a file or `/` (before any work).
pub(crate) fn check_out_folder(out: &std::path::Path) -> Result<(), InputError> {
    match crate::output::io::unfit_output_folder(out) {
        Some(why) => Err(InputError(format!("--out {why}"))),
        None => Ok(()),
    }
}

/// Refuses an output file that exists and is not a regular file (before any work).
pub(crate) fn check_out_file(out: &std::path::Path) -> Result<(), InputError> {
    match crate::output::io::unfit_output_file(out) {
        Some(why) => Err(InputError(format!("--out {why}"))),
        None => Ok(()),
    }
}

/// An error that is the user's input, not the program: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Standard output was closed by the reader (`dexmap ... | head`): nothing more to say.
#[derive(Debug, thiserror::Error)]
#[error("standard output was closed")]
pub struct ClosedOutput;

/// The error for a failed write to standard output.
pub fn output_error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        ClosedOutput.into()
    } else {
        anyhow::anyhow!("cannot write to standard output: {e}")
    }
}

/// What kind of error ended a command, which decides the exit code. [`ErrorClass::of`] is the
/// one place that tells them apart (clap's own refusals of a flag exit with 2 as well):
///
/// | class          | code | errors |
/// |----------------|------|--------|
/// | `Usage`        | 2    | the user's input: a flag, a design, a `--designs` file, a grid file, a requirement; a results folder that is not what `--resume` or `merge` needs (another sweep's, unfinished, rows that do not read, no sweep.json); an output that exists, without `--force`; an `--out` that is no regular file (a device, a FIFO, a folder) or no folder (a file, `/`); a GPU setting that cannot be used (`DEXMAP_SUBGROUPS`, `DEXMAP_GPU_TIMEOUT`) or a `DEXMAP_FONT` that is no font; a render, export or bench of a design with nothing to draw or time; an output folder that another run holds |
/// | `Failure`      | 1    | what dexmap could not do: make a folder or write a file (a full disk, a read-only folder, one that cannot be locked, a lock file that is a link or a folder), the GPU, a picture, standard output (`> /dev/full`) |
/// | `Interrupted`  | 130  | Ctrl-C or SIGTERM stopped a command (128 + SIGINT) |
/// | `ClosedOutput` | 0    | the reader of standard output (`head`) closed it: no message |
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorClass {
    Usage,
    Failure,
    Interrupted,
    ClosedOutput,
}

/// The error types [`ErrorClass::of`] tells apart, found by downcasting.
enum Cause<'a> {
    Closed,
    Input,
    Design,
    Region,
    Grid,
    Sweep(&'a SweepError),
    Render(&'a RenderError),
    Gpu(&'a GpuError),
    Lock(&'a LockError),
    Other,
}

impl<'a> Cause<'a> {
    fn of(e: &'a anyhow::Error) -> Cause<'a> {
        if e.is::<ClosedOutput>() {
            Cause::Closed
        } else if e.is::<InputError>() {
            Cause::Input
        } else if e.is::<DesignError>() {
            Cause::Design
        } else if e.is::<RegionError>() {
            Cause::Region
        } else if e.is::<GridError>() {
            Cause::Grid
        } else if let Some(s) = e.downcast_ref::<SweepError>() {
            Cause::Sweep(s)
        } else if let Some(r) = e.downcast_ref::<RenderError>() {
            Cause::Render(r)
        } else if let Some(g) = e.downcast_ref::<GpuError>() {
            Cause::Gpu(g)
        } else if let Some(l) = e.downcast_ref::<LockError>() {
            Cause::Lock(l)
        } else {
            Cause::Other
        }
    }
}

impl ErrorClass {
    /// The process's exit code.
    pub const fn code(self) -> u8 {
        match self {
            ErrorClass::ClosedOutput => 0,
            ErrorClass::Failure => 1,
            ErrorClass::Usage => 2,
            ErrorClass::Interrupted => 130,
        }
    }

    /// The class of an error that [`run`] returned: the table above, as one match. Every
    /// variant of [`SweepError`], [`RenderError`] and [`LockError`] is named (no wildcard), so
    /// that a new one has to be placed here; the GPU's errors are failures but for its settings.
    pub fn of(e: &anyhow::Error) -> ErrorClass {
        use ErrorClass::{Failure, Interrupted, Usage};
        match Cause::of(e) {
            Cause::Closed => ErrorClass::ClosedOutput,
            Cause::Input | Cause::Design | Cause::Region | Cause::Grid => Usage,
            Cause::Sweep(
                SweepError::Mismatch(_) | SweepError::Csv { .. } | SweepError::Input { .. },
            ) => Usage,
            Cause::Sweep(
                SweepError::Interrupted { .. }
                | SweepError::InterruptedRefine { .. }
                | SweepError::InterruptedConfirm
                | SweepError::InterruptedTol,
            ) => Interrupted,
            Cause::Sweep(SweepError::Io { .. }) => Failure,
            // A picture of a design with nothing to draw (no workspace, no region for the view
            // asked for): the input's, as a design that does not assemble is for `eval`'s flags.
            Cause::Render(RenderError::Empty(_)) => Usage,
            Cause::Render(RenderError::Draw(_)) => Failure,
            // Another run holds the output folder (README, "One run per folder").
            Cause::Lock(LockError::Busy { .. })
            | Cause::Sweep(SweepError::Lock(LockError::Busy { .. }))
            | Cause::Render(RenderError::Lock(LockError::Busy { .. })) => Usage,
            // An output that is no folder (a file, `/`) or no regular file (a device, a FIFO).
            Cause::Lock(LockError::Unfit(_))
            | Cause::Sweep(SweepError::Lock(LockError::Unfit(_)))
            | Cause::Render(RenderError::Lock(LockError::Unfit(_))) => Usage,
            // The folder cannot be locked at all (read-only, its lock a folder or a link): I/O,
            // as its writes.
            Cause::Lock(LockError::Io { .. } | LockError::Unsafe { .. })
            | Cause::Sweep(SweepError::Lock(LockError::Io { .. } | LockError::Unsafe { .. }))
            | Cause::Render(RenderError::Lock(LockError::Io { .. } | LockError::Unsafe { .. })) => {
                Failure
            }
            // DEXMAP_SUBGROUPS, DEXMAP_GPU_TIMEOUT and the like: a setting, not the GPU.
            Cause::Gpu(GpuError::BadSetting { .. } | GpuError::Unsupported { .. })
            | Cause::Sweep(SweepError::Gpu(
                GpuError::BadSetting { .. } | GpuError::Unsupported { .. },
            ))
            | Cause::Render(RenderError::Gpu(
                GpuError::BadSetting { .. } | GpuError::Unsupported { .. },
            )) => Usage,
            Cause::Gpu(_)
            | Cause::Sweep(SweepError::Gpu(_))
            | Cause::Render(RenderError::Gpu(_)) => Failure,
            Cause::Other => Failure,
        }
    }
}

/// The exit code for an error returned by [`run`]: see [`ErrorClass`].
pub fn exit_code(e: &anyhow::Error) -> u8 {
    ErrorClass::of(e).code()
}
