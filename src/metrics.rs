//! Reduction results and the performance indices of MODEL.md §6.

use crate::design::Design;
use crate::kinematics::FailReason;
use crate::workspace::VoxelGrid;
use serde::Serialize;
use std::collections::BTreeMap;

/// What a backend's reduction returns for one design on one grid: sums, never per-voxel data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sums {
    /// Voxels whose centre is feasible.
    pub feasible: u64,
    /// Σ 1/κ over the feasible voxel centres.
    pub sum_inv_cond: f64,
    /// max |p_z| over the feasible voxel centres (0 when none).
    pub max_abs_z: f64,
    /// Infeasible voxels by first failing reason, indexed by [`FailReason::index`].
    pub fail_counts: [u64; 5],
    /// Feasible voxels in the outermost layer of the grid (must be 0: see `VoxelGrid::covering`).
    pub boundary_feasible: u64,
}

impl Sums {
    /// Adds another partial sum (for a disjoint set of voxels).
    pub fn merge(&mut self, other: &Sums) {
        self.feasible += other.feasible;
        self.sum_inv_cond += other.sum_inv_cond;
        self.max_abs_z = self.max_abs_z.max(other.max_abs_z);
        for (a, b) in self.fail_counts.iter_mut().zip(other.fail_counts) {
            *a += b;
        }
        self.boundary_feasible += other.boundary_feasible;
    }
}

/// The default weights w_d of the mixed index.
pub const DEFAULT_WEIGHTS: [f64; 3] = [0.0, 0.5, 1.0];

/// Every index of one design's workspace.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    pub design: Design,
    /// Whether the home pose can be assembled; when not, the workspace is empty.
    pub assembled: bool,
    /// Workspace volume V (absolute units³).
    pub volume: f64,
    /// V / Δd³.
    pub volume_per_stroke3: f64,
    /// Global dexterity index: mean 1/κ over the feasible voxels.
    pub gdi: f64,
    /// Robot size V* = (3√3/4) a² max|p_z|.
    pub robot_size: f64,
    pub max_abs_z: f64,
    /// Space utility ratio V / V*.
    pub sur: f64,
    /// Mixed index η = w_d GDI + (1 - w_d) SUR for each requested w_d (key: w_d as text).
    pub mixed: BTreeMap<String, f64>,
    pub feasible_voxels: u64,
    pub total_voxels: u64,
    pub voxel_size: f64,
    pub bbox_min: [f64; 3],
    pub bbox_max: [f64; 3],
    /// Voxels along the longest edge (as asked), and along x, y, z (as laid).
    pub resolution: u32,
    pub dims: [u32; 3],
    /// How many times the grid had to grow because its outer layer was not empty.
    pub box_growths: u32,
    pub fail_counts: BTreeMap<&'static str, u64>,
    pub backend: String,
    pub seconds: f64,
    pub voxels_per_second: f64,
}

/// Formats a weight as a stable JSON key ("0", "0.5", "1").
/// Formats a weight as a JSON key and CSV column suffix: the shortest text that reads back as the
/// same number ("0", "0.5", "0.1234567"), so that distinct weights never share a key.
pub fn weight_key(w: f64) -> String {
    format!("{}", w + 0.0)
}

/// The weights without repeats, in the order given.
pub fn unique_weights(weights: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &w in weights {
        if !out.contains(&w) {
            out.push(w);
        }
    }
    out
}

/// The mixed index of MODEL.md §6.
pub fn mixed_index(gdi: f64, sur: f64, wd: f64) -> f64 {
    wd * gdi + (1.0 - wd) * sur
}

impl Metrics {
    /// Turns a design's sums on its grid into the indices. `grid` is None when the workspace is
    /// empty for certain and nothing was evaluated.
    #[allow(clippy::too_many_arguments)]
    pub fn from_sums(
        design: &Design,
        assembled: bool,
        grid: Option<&VoxelGrid>,
        resolution: u32,
        sums: &Sums,
        box_growths: u32,
        weights: &[f64],
        backend: &str,
        seconds: f64,
    ) -> Metrics {
        let voxel_size = grid.map_or(0.0, |g| g.voxel_size);
        let total = grid.map_or(0, |g| g.total());
        let volume = sums.feasible as f64 * voxel_size.powi(3);
        let gdi = if sums.feasible > 0 {
            sums.sum_inv_cond / sums.feasible as f64
        } else {
            0.0
        };
        let max_abs_z = if sums.feasible > 0 {
            sums.max_abs_z
        } else {
            0.0
        };
        let robot_size = 3.0 * 3f64.sqrt() / 4.0 * design.a * design.a * max_abs_z;
        let sur = if robot_size > 0.0 {
            volume / robot_size
        } else {
            0.0
        };
        let bounds = grid.map(|g| g.bounds());
        Metrics {
            design: design.clone(),
            assembled,
            volume,
            volume_per_stroke3: volume / design.stroke.powi(3),
            gdi,
            robot_size,
            max_abs_z,
            sur,
            mixed: weights
                .iter()
                .map(|&w| (weight_key(w), mixed_index(gdi, sur, w)))
                .collect(),
            feasible_voxels: sums.feasible,
            total_voxels: total,
            voxel_size,
            bbox_min: bounds.map_or([0.0; 3], |b| b.min),
            bbox_max: bounds.map_or([0.0; 3], |b| b.max),
            resolution,
            dims: grid.map_or([0; 3], |g| g.dims),
            box_growths,
            fail_counts: FailReason::ALL
                .iter()
                .map(|r| (r.key(), sums.fail_counts[r.index()]))
                .collect(),
            backend: backend.to_string(),
            seconds,
            voxels_per_second: if seconds > 0.0 {
                total as f64 / seconds
            } else {
                0.0
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_deduplicated_in_order() {
        assert_eq!(unique_weights(&[1.0, 0.0, 1.0, 0.5]), vec![1.0, 0.0, 0.5]);
        assert_ne!(weight_key(0.1234567), weight_key(0.1234568));
        assert_eq!(weight_key(1e-7), "0.0000001");
    }

    #[test]
    fn weight_keys_are_short() {
        assert_eq!(weight_key(0.0), "0");
        assert_eq!(weight_key(0.5), "0.5");
        assert_eq!(weight_key(1.0), "1");
        assert_eq!(weight_key(0.1), "0.1");
    }
}
