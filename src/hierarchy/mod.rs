//! Hierarchical evaluation on the CPU: the sums of [`crate::cpu::reduce`] over the same
//! [`VoxelGrid`], at a cost that grows with the workspace's surface rather than its volume.
//!
//! The grid is cut into coarse cells of 2^k fine voxels on an edge (k = [`HierarchyOptions`]'
//! `coarse_log2`, 16 voxels by default), aligned at the grid's corner and clipped at its far
//! edges. Each cell gets its mechanism's cell test ([`VoxelKernel::settle_cell`]) on the
//! smallest ball that holds the centres of its fine voxels; a cell the test settles is counted
//! whole (every fine voxel feasible, or every one failing with the same first reason), and any
//! other is cut into its eight halves, level by level, down to [`LEAF_EDGE`] voxels, which are
//! evaluated voxel by voxel exactly as the dense loop does (the same centre arithmetic, the same
//! `check`). So the classification of every fine voxel is the dense grid's: `feasible`,
//! `fail_counts`, `boundary_feasible`, `feasible_cells` and `max_abs_z` are bit for bit those of
//! the dense evaluation, with symmetry as there (by halves where [`crate::symmetry`] allows it:
//! the rows j ≤ (ny − 1)/2, each standing for its mirror row, a failing cell's twin reason from
//! [`VoxelKernel::settle_limb`] as [`twin_code`] takes it).
//!
//! Σ1/κ over the settled feasible cells is found as [`HierarchyOptions`]' `inside` says: exactly
//! (every fine voxel's 1/κ; GDI then equals the dense one to rounding, the sums being added in
//! another order), or by a tensor Gauss rule per cell for the discrete sum over its fine
//! centres ([`InsideSum::Quadrature`]), with an error estimate in
//! `Sums::inv_cond_error` (see [`HierarchicalSums`]).
//!
//! The sub-voxel error estimates (`fraction_excess`, `fraction_excess_inv_cond`,
//! `refined_voxels`) are the dense evaluation's bit for bit, with [`HierarchyOptions`]'
//! `estimates`: the walk keeps the classification (one bit a fine voxel, as the dense loop
//! does) and the dense loop's second pass runs over its boundary, which the cells do not
//! shrink (a settled cell's face beside a voxel classed otherwise is on it).
//!
//! The usable regions ([`reduce_hierarchical_regions`]) come in two steps. The walk finds each
//! layer's nearest bad bins (`crate::regions`: a bad voxel is infeasible, or below the floor
//! of 1/κ): a settled failing cell through its centre nearest the z axis in each layer (the
//! bins grow with |x| and |y|), a feasible voxel below a floor above 0 by its own 1/κ (so with
//! such a floor every feasible voxel's 1/κ is taken: Σ1/κ is then exact). Those bins are the
//! dense evaluation's bit for bit, and the regions' places depend on them alone. Then Σ1/κ and
//! min 1/κ over the centres of each region found are taken voxel by voxel ([`region_stats`]),
//! layer after layer: the minimum bit for bit the dense one, the sum to rounding. That costs
//! the regions' voxels, not the workspace's.

use crate::mechanism::Mechanism;
use crate::regions::{find_regions_with, RegionCells, RegionSpec, Regions, Shape};
use crate::sums::Sums;
use crate::workspace::VoxelGrid;
use std::sync::atomic::{AtomicBool, Ordering};

mod quadrature;
mod region_stats;
mod walk;

pub use quadrature::discrete_gauss;
pub use region_stats::region_stats;
use walk::walk_grid;

/// Grids of more than this many voxels are evaluated hierarchically by the CPU backend
/// ([`reduce_regions`]) unless `--dense` says otherwise: 2^21, what a res-128 grid holds at
/// most (128³), so that res 128 and below keep the dense loop (about as fast there, and the
/// reference of the speed targets); above it the hierarchical path was measured faster on
/// both presets (docs/performance.md).
pub const HIERARCHICAL_MIN_VOXELS: u64 = 1 << 21;

static DENSE: AtomicBool = AtomicBool::new(false);

/// Whether the CPU backend evaluates every grid voxel by voxel (`--dense`).
pub fn dense() -> bool {
    DENSE.load(Ordering::Relaxed)
}

/// Makes the CPU backend evaluate every grid voxel by voxel, or not (`--dense`), for the whole
/// process.
pub fn set_dense(on: bool) {
    DENSE.store(on, Ordering::Relaxed);
}

/// Whether the CPU backend evaluates `grid` hierarchically for regions under the floor
/// `min_inv_cond`: a grid of more than [`HIERARCHICAL_MIN_VOXELS`], no floor (a floor above 0
/// takes every feasible voxel's 1/κ on either path, and the hierarchical one was measured no
/// faster then: docs/performance.md), without `--dense`.
pub fn used_for(grid: &VoxelGrid, min_inv_cond: f64) -> bool {
    !dense() && min_inv_cond <= 0.0 && grid.total() > HIERARCHICAL_MIN_VOXELS
}

/// What the CPU backend computes for one design on `grid`: its sums and its usable regions
/// under `spec`. Hierarchically where [`used_for`] says so (Σ1/κ by quadrature, its estimate
/// in `Sums::inv_cond_error`, by halves where `--no-symmetry` allows it), else by the dense
/// loop ([`crate::cpu::reduce`]). Either way V, the fail counts, the error estimates' sums and
/// the regions' places are the same.
pub fn reduce_regions(m: &Mechanism, grid: &VoxelGrid, spec: &RegionSpec) -> (Sums, Regions) {
    if used_for(grid, spec.min_inv_cond) {
        let options = HierarchyOptions {
            inside: InsideSum::Quadrature,
            symmetry: crate::symmetry::enabled(),
            ..HierarchyOptions::default()
        };
        let (h, regions) = reduce_hierarchical_regions(m, grid, &options, spec);
        (h.sums, regions)
    } else {
        let (sums, profile) = crate::cpu::reduce(m, grid, spec.min_inv_cond);
        (sums, crate::regions::find_regions(&profile, grid, spec))
    }
}

/// Cells of at most this many fine voxels on an edge are evaluated voxel by voxel. 1: even a
/// cell of 2³ voxels is tested first (measured: at res 512 it evaluates 40 % fewer voxels
/// than stopping at 2³ and takes 25 % less time).
pub const LEAF_EDGE: u32 = 1;

/// Settled feasible cells of fewer fine voxels than this take the exact sum even with
/// [`InsideSum::Quadrature`]: for a 4³ cell the small rules' 9 evaluations replace 64, for a
/// 2³ cell nothing is saved.
pub const QUADRATURE_MIN_VOXELS: u64 = 64;

/// Settled feasible cells of at least this many fine voxels take [`QUADRATURE_NODES`], smaller
/// ones [`SMALL_QUADRATURE_NODES`]: the large rules cost up to 99 evaluations.
pub const LARGE_QUADRATURE_MIN_VOXELS: u64 = 256;

/// The nodes per axis of the quadrature rule whose value is taken, then of the two coarser
/// rules whose differences make its error estimate, in a cell of at least
/// [`LARGE_QUADRATURE_MIN_VOXELS`].
pub const QUADRATURE_NODES: [usize; 3] = [4, 3, 2];

/// The same in a smaller cell (of 4 voxels on an edge at most, where a cubic fits 1/κ far
/// better than a 4-node rule's error bound needs): the 2-node rule, and the midpoint rule
/// whose difference from it is the error estimate.
pub const SMALL_QUADRATURE_NODES: [usize; 2] = [2, 1];

/// How Σ1/κ over the settled feasible cells is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InsideSum {
    /// 1/κ at every feasible fine voxel, as the dense loop takes it.
    Exact,
    /// A settled feasible cell of at least [`QUADRATURE_MIN_VOXELS`] voxels (and not on the
    /// middle row of a grid evaluated by halves) by the tensor product of discrete Gauss rules
    /// for the sum over its fine centres, 4 nodes per axis; |Q₄ − Q₃| + |Q₃ − Q₂| (the
    /// rules of 4, 3 and 2 nodes) is the cell's error estimate. Cells of fewer than
    /// [`LARGE_QUADRATURE_MIN_VOXELS`] take 2 nodes per axis, with |Q₂ − Q₁| as the estimate.
    Quadrature,
}

/// The settings of a hierarchical evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HierarchyOptions {
    /// The coarse cells have 2^coarse_log2 fine voxels on an edge (at most 2^10; more is
    /// taken as 10).
    pub coarse_log2: u32,
    pub inside: InsideSum,
    /// Whether to evaluate by halves where [`crate::symmetry::mirrored`] allows it.
    pub symmetry: bool,
    /// Whether to compute the sub-voxel error sums, bit for bit those of the dense evaluation:
    /// the classification is kept, one bit a fine voxel, and the dense loop's second pass
    /// (`cpu::refine_classification`) runs over its boundary.
    pub estimates: bool,
}

impl Default for HierarchyOptions {
    /// Coarse cells of 16³ fine voxels, Σ1/κ exact, by halves where the grid allows it, with
    /// the error estimates.
    fn default() -> HierarchyOptions {
        HierarchyOptions {
            coarse_log2: 4,
            inside: InsideSum::Exact,
            symmetry: true,
            estimates: true,
        }
    }
}

/// What a hierarchical evaluation returns: the dense evaluation's [`Sums`] (the sub-voxel
/// error sums 0 without [`HierarchyOptions`]' `estimates`) and how it went.
///
/// `sums.inv_cond_error` is the error estimate of `sums.sum_inv_cond` against the exact sum
/// over the fine voxels: Σ over the cells summed by quadrature of |Q₄ − Q₃| + |Q₃ − Q₂|
/// (|Q₂ − Q₁| in a cell of fewer than [`LARGE_QUADRATURE_MIN_VOXELS`]; each counted as often
/// as its voxels), 0 with [`InsideSum::Exact`]. An estimate, not a proof: the n-node rule is
/// exact for polynomials of degree 2n − 1 in each coordinate, so where 1/κ is smooth over the
/// cell each difference is far above the 4-node rule's error. The second term is there for
/// the cells beside a kink of 1/κ (where two singular values of the Jacobian cross, as on the
/// axis of a mirror-symmetric 3-PUU), where |Q₄ − Q₃| alone was seen to fall below the error
/// by a factor of 2 (`tests/hierarchy.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HierarchicalSums {
    pub sums: Sums,
    /// Fine voxels evaluated one by one (each mirror pair once).
    pub voxels_evaluated: u64,
    /// Cell tests made, and cells they settled.
    pub cells_tested: u64,
    pub cells_settled: u64,
    /// Points where 1/κ was taken for a quadrature rule.
    pub quadrature_points: u64,
    /// Fine voxels of settled feasible cells evaluated one by one (those too small for the
    /// quadrature, or with Σ1/κ exact) whose own test disagreed with the cell's verdict: 0
    /// unless the cell test is wrong. Such a voxel is counted by its own test. A quadrature
    /// rule's nodes are not tested (the cell test's proof covers them; `tests/hierarchy.rs`
    /// checks the proofs against brute force).
    pub contradictions: u64,
}

impl HierarchicalSums {
    /// Adds the result over a disjoint set of voxels.
    pub fn merge(&mut self, o: &HierarchicalSums) {
        self.sums.merge(&o.sums);
        self.voxels_evaluated += o.voxels_evaluated;
        self.cells_tested += o.cells_tested;
        self.cells_settled += o.cells_settled;
        self.quadrature_points += o.quadrature_points;
        self.contradictions += o.contradictions;
    }
}

/// [`reduce_hierarchical_with`] with the default options, by halves where `--no-symmetry`
/// ([`crate::symmetry::enabled`]) allows it: the counterpart of
/// [`crate::cpu::reduce_sums_only`]'s and [`crate::cpu::reduce`]'s sums.
pub fn reduce_hierarchical(m: &Mechanism, grid: &VoxelGrid) -> HierarchicalSums {
    let options = HierarchyOptions {
        symmetry: crate::symmetry::enabled(),
        ..HierarchyOptions::default()
    };
    reduce_hierarchical_with(m, grid, &options)
}

/// The hierarchical evaluation of `m` on `grid` (see the module's documentation).
pub fn reduce_hierarchical_with(
    m: &Mechanism,
    grid: &VoxelGrid,
    options: &HierarchyOptions,
) -> HierarchicalSums {
    let half = options.symmetry && crate::symmetry::mirrored(m, grid);
    crate::each_mechanism!(m, m => walk_grid(m, grid, options, half, None).0)
}

/// [`reduce_hierarchical_with`] with the usable regions under `spec` (see the module's
/// documentation): the counterpart of [`crate::cpu::reduce_with_symmetry`] and
/// [`crate::regions::find_regions`], with the same regions (their 1/κ sums to rounding). A
/// floor above 0 (`spec.min_inv_cond`) takes every feasible voxel's 1/κ, whatever
/// `options.inside` says.
pub fn reduce_hierarchical_regions(
    m: &Mechanism,
    grid: &VoxelGrid,
    options: &HierarchyOptions,
    spec: &RegionSpec,
) -> (HierarchicalSums, Regions) {
    let half = options.symmetry && crate::symmetry::mirrored(m, grid);
    crate::each_mechanism!(m, m => {
        let (sums, bad) = walk_grid(m, grid, options, half, Some(spec.min_inv_cond));
        let profile = bad.expect("the bad bins were asked for");
        // The regions' places first (they depend on the bad bins alone), then their 1/κ in one
        // pass over their voxels.
        let wanted = std::cell::RefCell::new(Vec::new());
        find_regions_with(&profile, grid, spec, &|shape, cells| {
            wanted.borrow_mut().push((shape, cells));
            (0.0, f64::INFINITY)
        });
        let wanted = wanted.into_inner();
        let stats = region_stats(m, grid, half, &profile.layout, &wanted);
        let lookup = |shape: Shape, cells: RegionCells| {
            let n = wanted.iter().position(|w| *w == (shape, cells));
            n.map_or((0.0, f64::INFINITY), |n| stats[n])
        };
        (sums, find_regions_with(&profile, grid, spec, &lookup))
    })
}
