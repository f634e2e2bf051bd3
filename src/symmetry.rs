//! Half the work by symmetry. A mechanism whose workspace is mirror symmetric under y → −y
//! (`Mechanism::mirror_y`: the 3-PUU with θ = 0, the rotary delta) on a grid centred in y has
//! every voxel's twin in row ny − 1 − j: the evaluators test the rows j ≤ (ny − 1)/2 only and
//! count each but the middle one twice.
//!
//! What stays exact: the feasible count and so V, Σ1/κ and so GDI, max|p_z|, the usable
//! regions' profile, the boundary and error-estimate sums, up to the voxels within rounding of
//! a limit (a mirrored centre is the row's centre negated, which the grid's own centre of that
//! row equals to within an ulp); and the fail counts by reason: the mirror makes limb 2 limb 3,
//! so a twin's first failing constraint is found in the limb order 1, 3, 2
//! (`crate::cpu::twin_code`).
//!
//! `--no-symmetry` (or [`set_enabled`]) evaluates every voxel.

use crate::mechanism::Mechanism;
use crate::workspace::VoxelGrid;
use std::sync::atomic::{AtomicBool, Ordering};

static DISABLED: AtomicBool = AtomicBool::new(false);

/// Whether the evaluators use symmetry (the default).
pub fn enabled() -> bool {
    !DISABLED.load(Ordering::Relaxed)
}

/// Turns symmetry on or off for the whole process (`--no-symmetry`).
pub fn set_enabled(on: bool) {
    DISABLED.store(!on, Ordering::Relaxed);
}

/// Whether `grid` can be evaluated by halves for `m`: the mechanism is mirror symmetric in y and
/// the grid is centred in y (its y extent symmetric about 0 to within 1e-9 of a voxel, as the
/// provable box of such a mechanism is; a grid fitted to a thin workspace may not be).
pub fn mirrored(m: &Mechanism, grid: &VoxelGrid) -> bool {
    let h = grid.voxel_size;
    let centre = grid.origin[1] + 0.5 * f64::from(grid.dims[1]) * h;
    m.mirror_y() && centre.abs() <= 1e-9 * h
}
