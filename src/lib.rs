//! dexmap: workspace and dexterity maps of the general 3-PUU translational parallel manipulator,
//! on the GPU through wgpu, with an f64 CPU path as the reference.
//!
//! The data flows in the order of the modules: [`design`] → [`kinematics`] → [`workspace`] →
//! [`cpu`] / [`gpu`] behind [`backend`] (each reducing a design to its [`sums`]) → [`evaluate`] →
//! [`metrics`] → [`sweep`]; [`output`] writes the pictures and files; [`cli`] drives it.

pub mod backend;
pub mod cli;
pub mod colormap;
pub mod condition;
pub mod cpu;
pub mod design;
pub mod evaluate;
pub mod geometry;
pub mod gpu;
pub mod hierarchy;
pub mod kernel;
pub mod lanes;
pub mod mechanism;
pub mod metrics;
pub mod output;
pub mod regions;
pub mod subpoints;
pub mod sums;
pub mod sweep;
pub mod symmetry;
pub mod workspace;

/// Set by `--quiet`: no notices and no progress bars.
pub static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Set by a program that embeds the library (the Python package, on Ctrl-C) to stop the
/// evaluation in flight: the CPU evaluator then skips the rows it has not started, so that a
/// call returns within about a row's time. What an evaluation returns while it is set is
/// meaningless: whoever sets it discards that, and clears the flag before the next evaluation.
/// The command line never sets it (its Ctrl-C ends the process, or a sweep after its batch).
pub static CANCEL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether [`CANCEL`] is set.
#[inline]
pub fn cancelled() -> bool {
    CANCEL.load(std::sync::atomic::Ordering::Relaxed)
}

/// A one-line notice on stderr (the CPU fallback, a sweep's start), unless `--quiet`.
pub fn notice(message: &str) {
    if !QUIET.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!("{}", printable(message));
    }
}

/// The cap on a design or grid file (TOML): far above any real one.
pub const TOML_CAP: u64 = 1 << 20;
/// The cap on a `--designs` table (a file or standard input).
pub const DESIGNS_CAP: u64 = 64 << 20;

/// Reads a whole text input from `path`, refusing more than `cap` bytes (an endless `/dev/zero`,
/// a FIFO that never ends) and a path that is neither a regular file nor a FIFO (a folder, a
/// device).
pub fn read_capped(path: &std::path::Path, cap: u64) -> std::io::Result<String> {
    use std::os::unix::fs::FileTypeExt;
    let meta = std::fs::metadata(path)?;
    let t = meta.file_type();
    if !(t.is_file() || t.is_fifo()) {
        let kind = if t.is_dir() {
            "a folder"
        } else if t.is_char_device() || t.is_block_device() {
            "a device"
        } else {
            "not a regular file"
        };
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("it is {kind}: give a regular file (or a FIFO)"),
        ));
    }
    read_stream_capped(std::fs::File::open(path)?, cap)
}

/// Reads a whole text stream (standard input), refusing more than `cap` bytes.
pub fn read_stream_capped(reader: impl std::io::Read, cap: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let mut bytes = Vec::new();
    reader.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!("larger than {} MiB, the cap on this input", cap >> 20),
        ));
    }
    String::from_utf8(bytes).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        )
    })
}

/// Text for a terminal: control characters (ESC, BEL, a carriage return: from a design's name,
/// a file's name) escaped as `\u{1b}`, but for line feeds and tabs, so that nothing printed
/// drives the terminal.
pub fn printable(text: &str) -> std::borrow::Cow<'_, str> {
    if !text
        .chars()
        .any(|c| c.is_control() && c != '\n' && c != '\t')
    {
        return std::borrow::Cow::Borrowed(text);
    }
    text.chars()
        .map(|c| {
            if c.is_control() && c != '\n' && c != '\t' {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect::<String>()
        .into()
}

/// The 3-PUU's model at the path it had before the mechanism folders ([`mechanism::puu3`]), for
/// the library's users and tests.
pub mod kinematics {
    pub use crate::mechanism::puu3::kinematics::*;
}

/// The 3-PUU's sub-voxel test at the path it had before the mechanism folders.
pub mod subvoxel {
    pub use crate::mechanism::puu3::subvoxel::*;
}
