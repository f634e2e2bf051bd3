//! What an evaluator (`cpu::reduce`, the GPU's `reduce.wgsl`) makes of one design on one grid:
//! sums over its voxels, never per-voxel data. [`crate::metrics`] turns them into the indices.

use crate::workspace::{Aabb, VoxelGrid};

/// What a backend's reduction returns for one design on one grid: sums, never per-voxel data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sums {
    /// Voxels whose centre is feasible.
    pub feasible: u64,
    /// Σ 1/κ over the feasible voxel centres.
    pub sum_inv_cond: f64,
    /// max |p_z| over the feasible voxel centres (0 when none).
    pub max_abs_z: f64,
    /// Infeasible voxels by first failing reason, indexed by its code − 1 (the mechanism's
    /// `ReasonSpec`s; unused slots stay 0).
    pub fail_counts: [u64; crate::mechanism::FAIL_SLOTS],
    /// Feasible voxels in the outermost layer of the grid (must be 0: see `VoxelGrid::covering`).
    pub boundary_feasible: u64,
    /// The box of the feasible voxels' indices (i, j, k), None when there are none: where on the
    /// grid the workspace was seen, which a grid fitted to a thin workspace must cover.
    pub feasible_cells: Option<CellRange>,
    /// The sub-voxel sums of the error estimates (see [`crate::metrics::Errors`]), over the refined voxels
    /// whose share f of feasible sub-points ([`crate::mechanism::puu3::subvoxel::sub_voxel_fraction`]) differs
    /// from their count χ (1 feasible, 0 not): Σ(f − χ) ...
    pub fraction_excess: f64,
    /// ... Σ(f − χ)·w, with w the voxel's 1/κ at its centre (without constraints;
    /// [`crate::mechanism::puu3::kinematics::inverse_condition_unconstrained`]) ...
    pub fraction_excess_inv_cond: f64,
    /// ... and how many voxels they are.
    pub refined_voxels: u64,
    /// The error estimate of `sum_inv_cond` where it was not summed voxel by voxel: 0 from the
    /// dense evaluators, the quadrature's estimate from the hierarchical one
    /// ([`crate::hierarchy`]). It enters GDI's error ([`crate::metrics::Errors`]).
    pub inv_cond_error: f64,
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
        self.feasible_cells = match (self.feasible_cells, other.feasible_cells) {
            (Some(a), Some(b)) => Some(a.union(&b)),
            (a, b) => a.or(b),
        };
        self.fraction_excess += other.fraction_excess;
        self.fraction_excess_inv_cond += other.fraction_excess_inv_cond;
        self.refined_voxels += other.refined_voxels;
        self.inv_cond_error += other.inv_cond_error;
    }

    /// Adds the sub-voxel terms of one voxel that passed the [`crate::mechanism::puu3::kinematics::NearTest`]: its
    /// share `f` of feasible sub-points, whether its centre is feasible, and (computed only when
    /// needed) its 1/κ.
    #[inline]
    pub fn add_refined(&mut self, f: f64, feasible: bool, inv_cond: impl FnOnce() -> f64) {
        let chi = if feasible { 1.0 } else { 0.0 };
        if f == chi {
            return;
        }
        self.fraction_excess += f - chi;
        self.fraction_excess_inv_cond += (f - chi) * inv_cond();
        self.refined_voxels += 1;
    }
}

/// An inclusive box of voxel indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRange {
    pub lo: [u32; 3],
    pub hi: [u32; 3],
}

impl CellRange {
    pub fn of(i: u32, j: u32, k: u32) -> CellRange {
        CellRange {
            lo: [i, j, k],
            hi: [i, j, k],
        }
    }
    pub fn union(&self, o: &CellRange) -> CellRange {
        CellRange {
            lo: std::array::from_fn(|a| self.lo[a].min(o.lo[a])),
            hi: std::array::from_fn(|a| self.hi[a].max(o.hi[a])),
        }
    }
    /// The box the cells cover on a grid.
    pub fn bounds(&self, grid: &VoxelGrid) -> Aabb {
        let h = grid.voxel_size;
        Aabb {
            min: std::array::from_fn(|a| grid.origin[a] + f64::from(self.lo[a]) * h),
            max: std::array::from_fn(|a| grid.origin[a] + f64::from(self.hi[a] + 1) * h),
        }
    }
}
