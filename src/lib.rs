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

/// A one-line notice on stderr (the CPU fallback, a sweep's start), unless `--quiet`.
pub fn notice(message: &str) {
    if !QUIET.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!("{message}");
    }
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
