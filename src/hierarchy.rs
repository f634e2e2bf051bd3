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

use crate::condition::inverse_condition_many;
use crate::geometry::Vec3;
use crate::kernel::{twin_code, Failure, VoxelKernel};
use crate::mechanism::Mechanism;
use crate::regions::{
    bins_of, find_regions_with, Profile, ProfileLayout, RegionCells, RegionSpec, Regions, Shape,
    ShapeProfile,
};
use crate::sums::{CellRange, Sums};
use crate::workspace::VoxelGrid;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

/// Grids of at least this many voxels are evaluated hierarchically by the CPU backend
/// ([`reduce_regions`]) unless `--dense` says otherwise (about a res-256 grid of the
/// paper-max-volume preset): below it the dense loop was measured as fast (docs/performance.md).
pub const HIERARCHICAL_MIN_VOXELS: u64 = 1 << 23;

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

/// Whether the CPU backend evaluates `grid` hierarchically: a grid of at least
/// [`HIERARCHICAL_MIN_VOXELS`], without `--dense`.
pub fn used_for(grid: &VoxelGrid) -> bool {
    !dense() && grid.total() >= HIERARCHICAL_MIN_VOXELS
}

/// What the CPU backend computes for one design on `grid`: its sums and its usable regions
/// under `spec`. Hierarchically where [`used_for`] says so (Σ1/κ by quadrature, its estimate
/// in `Sums::inv_cond_error`, by halves where `--no-symmetry` allows it), else by the dense
/// loop ([`crate::cpu::reduce`]). Either way V, the fail counts, the error estimates' sums and
/// the regions' places are the same.
pub fn reduce_regions(m: &Mechanism, grid: &VoxelGrid, spec: &RegionSpec) -> (Sums, Regions) {
    if used_for(grid) {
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
    /// Fine voxels (or quadrature nodes) of settled cells that were evaluated and whose own
    /// test disagreed with the cell's verdict: 0 unless the cell test is wrong. Such a cell is
    /// counted voxel by voxel, by each voxel's own test.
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

/// Σ1/κ (each centre counted once, a mirror pair twice) and min 1/κ over the centres of each
/// region of `regions`: layers `k0`.. of `layers`, bins of the shape below `bins`, every centre
/// good for certain. One pass over the layers the regions span (in parallel, the layers' sums
/// added in z order), each centre tested once for all the regions that hold it. A centre that
/// fails its test (none can, the bins having been found from the same tests) is left out.
pub fn region_stats<M: VoxelKernel>(
    m: &M,
    grid: &VoxelGrid,
    half: bool,
    layout: &ProfileLayout,
    regions: &[(Shape, RegionCells)],
) -> Vec<(f64, f64)> {
    assert!(regions.len() <= 8, "a mask of 8 regions");
    let [nx, ny, _] = grid.dims;
    let rows = if half { ny.div_ceil(2) } else { ny };
    let near = m.near_test(grid.voxel_size);
    let h = grid.voxel_size;
    // Centres of a bin below b lie within (b − ½)Δ of the axis (in r, or in |x| and |y|): a
    // row's candidates are those within a voxel more, each then binned exactly as the profile
    // bins it.
    let reach: Vec<f64> = regions
        .iter()
        .map(|(_, c)| (f64::from(c.bins) - 0.5) * layout.delta + h)
        .collect();
    let layer = |k: u32| -> Vec<(f64, f64)> {
        let mut stats = vec![(0.0, f64::INFINITY); regions.len()];
        if crate::cancelled() {
            return stats;
        }
        let active: Vec<usize> = (0..regions.len())
            .filter(|&r| {
                (regions[r].1.k0..regions[r].1.k0 + regions[r].1.layers).contains(&(k as usize))
            })
            .collect();
        // The rows waiting for their 1/κ (of weight 1 and 2), with the regions holding each.
        let mut pending: [Vec<(M::Rows, u8)>; 2] = [Vec::new(), Vec::new()];
        let mut scaled = Vec::new();
        let mut flush = |pending: &mut [Vec<(M::Rows, u8)>; 2], stats: &mut [(f64, f64)]| {
            for (twice, waiting) in pending.iter_mut().enumerate() {
                scaled.clear();
                scaled.extend(waiting.iter().map(|(r, _)| m.scaled_rows(r)));
                let mut n = 0;
                inverse_condition_many(&scaled, |v| {
                    let mask = waiting[n].1;
                    n += 1;
                    for (r, (sum, min)) in stats.iter_mut().enumerate() {
                        if mask >> r & 1 == 1 {
                            *sum += if twice == 1 { v + v } else { v };
                            *min = min.min(v);
                        }
                    }
                });
                waiting.clear();
            }
        };
        for j in 0..rows {
            let row = grid.centre(0, j, k);
            let twice = usize::from(half && ny - 1 - j != j);
            // The candidates: the union of the active regions' chords.
            let (mut from, mut to) = (f64::INFINITY, f64::NEG_INFINITY);
            for &r in &active {
                if row.y.abs() > reach[r] {
                    continue;
                }
                let half_chord = match regions[r].0 {
                    Shape::Cylinder => (reach[r] * reach[r] - row.y * row.y).max(0.0).sqrt(),
                    Shape::Box => reach[r],
                };
                from = from.min(((-half_chord - row.x) / h).floor().max(0.0));
                to = to.max(((half_chord - row.x) / h).ceil().min(f64::from(nx) - 1.0));
            }
            if to < from {
                continue;
            }
            for i in from as u32..=to as u32 {
                let x = row.x + f64::from(i) * h;
                let (rb, cb) = bins_of(x, row.y, layout.inv_delta);
                let mut mask = 0u8;
                for &r in &active {
                    let (shape, cells) = regions[r];
                    let bin = match shape {
                        Shape::Cylinder => rb,
                        Shape::Box => cb,
                    };
                    if bin < cells.bins {
                        mask |= 1 << r;
                    }
                }
                if mask == 0 {
                    continue;
                }
                let p = Vec3::new(x, row.y, row.z);
                if let Ok(rows) = m.check::<false>(&p, &near, &mut 0) {
                    pending[twice].push((rows, mask));
                }
            }
            if pending[0].len() + pending[1].len() > 1024 {
                flush(&mut pending, &mut stats);
            }
        }
        flush(&mut pending, &mut stats);
        stats
    };
    let lo = regions.iter().map(|(_, c)| c.k0).min().unwrap_or(0) as u32;
    let hi = regions
        .iter()
        .map(|(_, c)| c.k0 + c.layers)
        .max()
        .unwrap_or(0) as u32;
    let partials: Vec<Vec<(f64, f64)>> = (lo..hi).into_par_iter().map(layer).collect();
    let mut out = vec![(0.0, f64::INFINITY); regions.len()];
    for p in partials {
        for ((sum, min), (s, m)) in out.iter_mut().zip(p) {
            *sum += s;
            *min = min.min(m);
        }
    }
    out
}

/// A box of fine voxels: indices lo..hi (exclusive) on each axis.
type Cells = ([u32; 3], [u32; 3]);

/// What every coarse cell of one evaluation shares.
struct Walk<'a, M: VoxelKernel> {
    m: &'a M,
    grid: &'a VoxelGrid,
    near: M::Near,
    /// Whether only the rows j < `rows` = ⌈ny/2⌉ are evaluated, each but the middle one for
    /// its mirror row too.
    half: bool,
    /// The evaluated extent: nx, the rows, nz.
    dims: [u32; 3],
    coarse: u32,
    inside: InsideSum,
    /// The quadrature rules for a run of n fine centres, at `rules[n]`: the taken rule's nodes
    /// and weights, then the compared rules' (see [`discrete_gauss`], [`QUADRATURE_NODES`]);
    /// those of the smaller cells at `small_rules[n]` ([`SMALL_QUADRATURE_NODES`]).
    rules: Vec<[Vec<(f64, f64)>; 3]>,
    small_rules: Vec<[Vec<(f64, f64)>; 2]>,
    /// With the estimates, the classification (a bit set where feasible) in the dense loop's
    /// layout: [`crate::cpu::row_words`] words a row, the evaluated rows of each layer, layer
    /// after layer; atomic, since a word spans coarse cells evaluated on other threads. Empty
    /// without the estimates.
    classes: Vec<AtomicU64>,
    words: usize,
    /// With the regions, the profile's layout, the floor of 1/κ below which a feasible voxel is
    /// bad, and each layer's nearest bad bins (cylinder, box: 2 a layer), the least seen.
    regions: Option<(ProfileLayout, f64)>,
    bad: Vec<AtomicU32>,
}

/// One coarse cell's accumulator: the result so far, and the feasible voxels' rows waiting for
/// their 1/κ (of weight 1, and of weight 2 for a row standing for its mirror too); with the
/// regions, the nearest bad bins of the cell's layers (the first at `first_layer`), and with a
/// floor above 0 where each waiting row's voxel is (its layer, x, y).
struct Acc<R> {
    out: HierarchicalSums,
    pending: [Vec<R>; 2],
    scaled: Vec<[Vec3; 3]>,
    pending_at: [Vec<(u32, f64, f64)>; 2],
    bad: Vec<[u32; 2]>,
    first_layer: u32,
}

impl<R> Acc<R> {
    /// The bins of a bad centre at (x, y) in layer k.
    #[inline(always)]
    fn bad(&mut self, inv_delta: f64, k: u32, x: f64, y: f64) {
        let (rb, cb) = bins_of(x, y, inv_delta);
        let b = &mut self.bad[(k - self.first_layer) as usize];
        b[0] = b[0].min(rb);
        b[1] = b[1].min(cb);
    }
}

fn walk_grid<M: VoxelKernel>(
    m: &M,
    grid: &VoxelGrid,
    options: &HierarchyOptions,
    half: bool,
    min_inv_cond: Option<f64>,
) -> (HierarchicalSums, Option<Profile>) {
    let layout = ProfileLayout::of(grid);
    let [nx, ny, nz] = grid.dims;
    let rows = if half { ny.div_ceil(2) } else { ny };
    let coarse = 1u32 << options.coarse_log2.min(10);
    let words = crate::cpu::row_words(nx);
    let rules_of = |nodes: &[usize]| -> Vec<Vec<Vec<(f64, f64)>>> {
        match options.inside {
            InsideSum::Exact => Vec::new(),
            InsideSum::Quadrature => (0..=coarse as usize)
                .map(|n| nodes.iter().map(|&q| discrete_gauss(n, q)).collect())
                .collect(),
        }
    };
    let rules = rules_of(&QUADRATURE_NODES)
        .into_iter()
        .map(|r| <[_; 3]>::try_from(r).expect("three rules"))
        .collect();
    let small_rules = rules_of(&SMALL_QUADRATURE_NODES)
        .into_iter()
        .map(|r| <[_; 2]>::try_from(r).expect("two rules"))
        .collect();
    let walk = Walk {
        m,
        grid,
        near: m.near_test(grid.voxel_size),
        half,
        dims: [nx, rows, nz],
        coarse,
        inside: options.inside,
        rules,
        small_rules,
        classes: if options.estimates {
            (0..words * rows as usize * nz as usize)
                .map(|_| AtomicU64::new(0))
                .collect()
        } else {
            Vec::new()
        },
        words,
        regions: min_inv_cond.map(|v| (layout, v)),
        bad: if min_inv_cond.is_some() {
            (0..2 * nz).map(|_| AtomicU32::new(u32::MAX)).collect()
        } else {
            Vec::new()
        },
    };
    let counts = walk.dims.map(|d| d.div_ceil(coarse));
    let total = counts.iter().map(|&c| c as usize).product::<usize>();
    let wide = crate::lanes::wide();
    let partials: Vec<HierarchicalSums> = (0..total)
        .into_par_iter()
        .map(|n| {
            if crate::cancelled() {
                return HierarchicalSums::default();
            }
            let (i, rest) = (n % counts[0] as usize, n / counts[0] as usize);
            let (j, k) = (rest % counts[1] as usize, rest / counts[1] as usize);
            let lo = [i, j, k].map(|c| c as u32 * coarse);
            let mut acc = Acc {
                out: HierarchicalSums::default(),
                pending: [Vec::new(), Vec::new()],
                scaled: Vec::new(),
                pending_at: [Vec::new(), Vec::new()],
                bad: Vec::new(),
                first_layer: lo[2],
            };
            if walk.regions.is_some() {
                acc.bad = vec![[u32::MAX; 2]; (nz - lo[2]).min(coarse) as usize];
            }
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: `wide` says the CPU has AVX2, all that `coarse_cell_avx2` enables.
                unsafe { coarse_cell_avx2(&walk, lo, &mut acc) };
            } else {
                coarse_cell(&walk, lo, &mut acc);
            }
            #[cfg(not(target_arch = "x86_64"))]
            coarse_cell(&walk, lo, &mut acc);
            walk.flush(&mut acc);
            // The least bins seen: the same whatever order the cells come in.
            for (n, b) in acc.bad.iter().enumerate() {
                let k = lo[2] as usize + n;
                for (shape, &bin) in b.iter().enumerate() {
                    if bin != u32::MAX {
                        walk.bad[2 * k + shape].fetch_min(bin, Ordering::Relaxed);
                    }
                }
            }
            acc.out
        })
        .collect();
    let mut out = HierarchicalSums::default();
    for p in &partials {
        out.merge(p);
    }
    let profile = walk.regions.map(|(layout, _)| {
        let bad = |shape: usize| -> Vec<u32> {
            (0..nz as usize)
                .map(|k| walk.bad[2 * k + shape].load(Ordering::Relaxed))
                .collect()
        };
        let shape = |shape: usize| ShapeProfile {
            bad: bad(shape),
            sum: Vec::new(),
            min: Vec::new(),
        };
        Profile {
            layout,
            cylinder: shape(0),
            cuboid: shape(1),
        }
    });
    if options.estimates {
        let layer = words * rows as usize;
        let classes: Vec<Vec<u64>> = walk
            .classes
            .chunks(layer.max(1))
            .map(|c| c.iter().map(|w| w.load(Ordering::Relaxed)).collect())
            .collect();
        out.sums
            .merge(&crate::cpu::refine_classification(m, grid, half, &classes));
    }
    (out, profile)
}

/// [`coarse_cell`] compiled for AVX2, as the dense loop's layers are (`crate::lanes`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn coarse_cell_avx2<M: VoxelKernel>(walk: &Walk<M>, lo: [u32; 3], acc: &mut Acc<M::Rows>) {
    coarse_cell(walk, lo, acc)
}

/// One coarse cell with its corner at `lo`, into `acc`: settled, or cut level by level (an
/// explicit stack, children in a fixed order, so that the result is the same on every run).
/// Some of its feasible voxels may still wait for their 1/κ ([`Walk::flush`]).
#[inline(always)]
fn coarse_cell<M: VoxelKernel>(walk: &Walk<M>, lo: [u32; 3], acc: &mut Acc<M::Rows>) {
    let mut stack = vec![(lo, walk.coarse)];
    while let Some((lo, size)) = stack.pop() {
        let hi: [u32; 3] = std::array::from_fn(|a| (lo[a] + size).min(walk.dims[a]));
        if (0..3).any(|a| lo[a] >= hi[a]) {
            continue;
        }
        let cells = (lo, hi);
        if size <= LEAF_EDGE {
            walk.voxels(acc, cells, None);
            continue;
        }
        let (centre, radius) = walk.ball(cells);
        acc.out.cells_tested += 1;
        let settled = match walk.m.settle_cell(&centre, radius) {
            Some(Ok(())) => {
                walk.feasible_cell(acc, cells);
                true
            }
            Some(Err(f)) => walk.failing_cell(acc, cells, f, &centre, radius),
            None => false,
        };
        if settled {
            acc.out.cells_settled += 1;
            continue;
        }
        let s = size / 2;
        if s <= LEAF_EDGE {
            // The children are leaves: their voxels in one pass, in the children's order.
            walk.voxels(acc, cells, None);
            continue;
        }
        for child in (0..8u32).rev() {
            let corner = [0, 1, 2].map(|a| lo[a] + (child >> a & 1) * s);
            stack.push((corner, s));
        }
        if acc.pending[0].len() + acc.pending[1].len() > 1024 {
            walk.flush(acc);
        }
    }
}

impl<M: VoxelKernel> Walk<'_, M> {
    /// How many times row j counts: twice for a row standing for its mirror row too.
    #[inline(always)]
    fn weight(&self, j: u32) -> u64 {
        let ny = self.grid.dims[1];
        if self.half && ny - 1 - j != j {
            2
        } else {
            1
        }
    }

    /// The fine voxel centre (i, j, k) with the dense loop's arithmetic (`cpu::voxel_centre`).
    #[inline(always)]
    fn centre(&self, i: u32, j: u32, k: u32) -> Vec3 {
        let row = self.grid.centre(0, j, k);
        Vec3::new(row.x + f64::from(i) * self.grid.voxel_size, row.y, row.z)
    }

    /// The centre and radius of a ball holding the fine centres of `cells`, widened by far
    /// more than the rounding of their coordinates.
    #[inline(always)]
    fn ball(&self, (lo, hi): Cells) -> (Vec3, f64) {
        let a = self.centre(lo[0], lo[1], lo[2]);
        let b = self.centre(hi[0] - 1, hi[1] - 1, hi[2] - 1);
        let h = self.grid.voxel_size;
        (
            0.5 * (a + b),
            0.5 * (b - a).norm() * (1.0 + 1e-9) + 1e-9 * h,
        )
    }

    /// Every voxel of `cells` by its own test, as the dense loop does; with `expect`, the
    /// verdict the cell test gave them, whose contradictions are counted.
    #[inline(always)]
    fn voxels(&self, acc: &mut Acc<M::Rows>, (lo, hi): Cells, expect: Option<Result<(), Failure>>) {
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                let w = self.weight(j);
                // The feasible run so far along the row, counted whole where it ends.
                let mut run_start = None;
                for i in lo[0]..hi[0] {
                    let p = self.centre(i, j, k);
                    acc.out.voxels_evaluated += 1;
                    let verdict = self.m.check::<false>(&p, &self.near, &mut 0);
                    if let Some(e) = expect {
                        if e != verdict.as_ref().map(|_| ()).map_err(|f| *f) {
                            acc.out.contradictions += 1;
                        }
                    }
                    if let Some((layout, floor)) = self.regions {
                        match verdict {
                            Ok(_) if floor > 0.0 => {
                                acc.pending_at[usize::from(w == 2)].push((k, p.x, p.y))
                            }
                            Ok(_) => {}
                            Err(_) => acc.bad(layout.inv_delta, k, p.x, p.y),
                        }
                    }
                    match verdict {
                        Ok(rows) => {
                            run_start.get_or_insert(i);
                            acc.pending[usize::from(w == 2)].push(rows);
                            continue;
                        }
                        Err(f) if w == 2 => {
                            let s = &mut acc.out.sums;
                            s.fail_counts[usize::from(f.code) - 1] += 1;
                            let twin = twin_code(f, || self.m.limb_code(&p, 2));
                            s.fail_counts[usize::from(twin) - 1] += 1;
                        }
                        Err(f) => acc.out.sums.fail_counts[usize::from(f.code) - 1] += 1,
                    }
                    if let Some(start) = run_start.take() {
                        self.count_feasible(&mut acc.out.sums, ([start, j, k], [i, j + 1, k + 1]));
                    }
                }
                if let Some(start) = run_start {
                    self.count_feasible(&mut acc.out.sums, ([start, j, k], [hi[0], j + 1, k + 1]));
                }
            }
        }
    }

    /// 1/κ of the waiting rows, in lanes; with a floor above 0, a voxel below it is bad.
    #[inline(always)]
    fn flush(&self, acc: &mut Acc<M::Rows>) {
        for twice in 0..2 {
            acc.scaled.clear();
            acc.scaled.extend(
                acc.pending[twice]
                    .iter()
                    .map(|rows| self.m.scaled_rows(rows)),
            );
            let s = &mut acc.out.sums;
            match self.regions {
                Some((layout, floor)) if floor > 0.0 => {
                    let mut below = Vec::new();
                    let at = &acc.pending_at[twice];
                    let mut n = 0;
                    inverse_condition_many(&acc.scaled, |v| {
                        s.sum_inv_cond += if twice == 1 { v + v } else { v };
                        if v < floor {
                            below.push(at[n]);
                        }
                        n += 1;
                    });
                    for (k, x, y) in below {
                        acc.bad(layout.inv_delta, k, x, y);
                    }
                }
                _ => inverse_condition_many(&acc.scaled, |v| {
                    s.sum_inv_cond += if twice == 1 { v + v } else { v };
                }),
            }
            acc.pending[twice].clear();
            acc.pending_at[twice].clear();
        }
    }

    /// Counts the voxels of `cells`, all feasible: their number, boundary voxels, the box of
    /// feasible cells and max|p_z| (not Σ1/κ), each as the dense loop counts it.
    #[inline(always)]
    fn count_feasible(&self, s: &mut Sums, (lo, hi): Cells) {
        if !self.classes.is_empty() {
            self.mark_feasible((lo, hi));
        }
        let [nx, ny, nz] = self.grid.dims;
        let grid_dims = [nx, ny, nz];
        let (w2, w1) = self.row_weights(lo[1], hi[1]);
        let plane = u64::from(hi[0] - lo[0]) * u64::from(hi[2] - lo[2]);
        s.feasible += plane * (2 * w2 + w1);
        // Boundary voxels: all but those inside on every axis, row by row for the weights.
        let inner = |a: usize, from: u32, to: u32| {
            u64::from((to.min(grid_dims[a] - 1)).saturating_sub(from.max(1)))
        };
        let inner_xz = inner(0, lo[0], hi[0]) * inner(2, lo[2], hi[2]);
        for j in lo[1]..hi[1] {
            let interior = if j > 0 && j + 1 < ny { inner_xz } else { 0 };
            s.boundary_feasible += (plane - interior) * self.weight(j);
        }
        let z = |k: u32| self.grid.centre(0, 0, k).z.abs();
        s.max_abs_z = s.max_abs_z.max(z(lo[2])).max(z(hi[2] - 1));
        let top = if self.half { ny - 1 - lo[1] } else { hi[1] - 1 };
        let box_ = CellRange {
            lo,
            hi: [hi[0] - 1, top, hi[2] - 1],
        };
        s.feasible_cells = Some(match s.feasible_cells {
            Some(c) => c.union(&box_),
            None => box_,
        });
    }

    /// Sets the classification's bits of `cells`, all feasible.
    #[inline(never)]
    fn mark_feasible(&self, (lo, hi): Cells) {
        let rows = self.dims[1] as usize;
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                let row = (k as usize * rows + j as usize) * self.words;
                let mut i = lo[0];
                while i < hi[0] {
                    let word = i / 64;
                    let end = hi[0].min((word + 1) * 64);
                    let (from, to) = (i % 64, end - word * 64);
                    let mask = if to - from == 64 {
                        u64::MAX
                    } else {
                        ((1u64 << (to - from)) - 1) << from
                    };
                    self.classes[row + word as usize].fetch_or(mask, Ordering::Relaxed);
                    i = end;
                }
            }
        }
    }

    /// The voxels of rows lo..hi that count twice, and those that count once, per (i, k).
    #[inline(always)]
    fn row_weights(&self, lo: u32, hi: u32) -> (u64, u64) {
        (lo..hi).fold((0, 0), |(two, one), j| {
            if self.weight(j) == 2 {
                (two + 1, one)
            } else {
                (two, one + 1)
            }
        })
    }

    /// A cell settled feasible: counted whole, with Σ1/κ exact or by quadrature.
    #[inline(always)]
    fn feasible_cell(&self, acc: &mut Acc<M::Rows>, cells: Cells) {
        let (lo, hi) = cells;
        let voxels: u64 = (0..3).map(|a| u64::from(hi[a] - lo[a])).product();
        let (w2, w1) = self.row_weights(lo[1], hi[1]);
        let uniform = w1 == 0 || w2 == 0;
        // A floor above 0 needs every voxel's 1/κ against it.
        let floor = self.regions.map_or(0.0, |(_, floor)| floor);
        let quadrature = self.inside == InsideSum::Quadrature && floor <= 0.0;
        if quadrature && voxels >= QUADRATURE_MIN_VOXELS && uniform {
            let large = voxels >= LARGE_QUADRATURE_MIN_VOXELS;
            if let Some((value, error)) = self.quadrature(acc, cells, large) {
                let w = if w2 > 0 { 2.0 } else { 1.0 };
                self.count_feasible(&mut acc.out.sums, cells);
                acc.out.sums.sum_inv_cond += w * value;
                acc.out.sums.inv_cond_error += w * error;
                return;
            }
        }
        self.voxels(acc, cells, Some(Ok(())));
    }

    /// Σ1/κ over the fine centres of `cells` by the tensor rules (the large ones or the small
    /// ones), and its error estimate: the sum of the differences between successive rules.
    /// None (a contradiction counted) where a node fails its test.
    #[inline(always)]
    fn quadrature(
        &self,
        acc: &mut Acc<M::Rows>,
        (lo, hi): Cells,
        large: bool,
    ) -> Option<(f64, f64)> {
        let h = self.grid.voxel_size;
        let corner = self.centre(lo[0], lo[1], lo[2]);
        let rules = |a: usize| -> &[Vec<(f64, f64)>] {
            let n = (hi[a] - lo[a]) as usize;
            if large {
                &self.rules[n]
            } else {
                &self.small_rules[n]
            }
        };
        let axes_rules = [rules(0), rules(1), rules(2)];
        let mut values = [0.0; 3];
        let count = axes_rules[0].len();
        let mut weights = Vec::with_capacity(64);
        for (r, value) in values.iter_mut().enumerate().take(count) {
            let axes: [&[(f64, f64)]; 3] = std::array::from_fn(|a| axes_rules[a][r].as_slice());
            acc.scaled.clear();
            weights.clear();
            for &(z, wz) in axes[2] {
                for &(y, wy) in axes[1] {
                    for &(x, wx) in axes[0] {
                        let p = corner + Vec3::new(x, y, z) * h;
                        acc.out.quadrature_points += 1;
                        match self.m.check::<false>(&p, &self.near, &mut 0) {
                            Ok(rows) => acc.scaled.push(self.m.scaled_rows(&rows)),
                            Err(_) => {
                                acc.out.contradictions += 1;
                                return None;
                            }
                        }
                        weights.push(wx * wy * wz);
                    }
                }
            }
            let mut n = 0;
            inverse_condition_many(&acc.scaled, |v| {
                *value += weights[n] * v;
                n += 1;
            });
        }
        let error = values[..count]
            .windows(2)
            .map(|w| (w[0] - w[1]).abs())
            .sum();
        Some((values[0], error))
    }

    /// A cell settled failing with `f` on every fine voxel: counted whole, its mirror rows'
    /// reason from the twin's limb settled too; false (nothing counted) where that is not
    /// proven.
    #[inline(always)]
    fn failing_cell(
        &self,
        acc: &mut Acc<M::Rows>,
        (lo, hi): Cells,
        f: Failure,
        centre: &Vec3,
        radius: f64,
    ) -> bool {
        let (w2, w1) = self.row_weights(lo[1], hi[1]);
        let plane = u64::from(hi[0] - lo[0]) * u64::from(hi[2] - lo[2]);
        let twin = if w2 > 0 && f.limb == 1 {
            match self.m.settle_limb(centre, radius, 2) {
                Some(third) => twin_code(f, || third),
                None => return false,
            }
        } else {
            f.code
        };
        let s = &mut acc.out.sums;
        s.fail_counts[usize::from(f.code) - 1] += plane * (w1 + w2);
        s.fail_counts[usize::from(twin) - 1] += plane * w2;
        if let Some((layout, _)) = self.regions {
            // The bins grow with |x| and |y|: the centre nearest the axis has the least.
            let nearest = |lo: u32, hi: u32, at: &dyn Fn(u32) -> f64| {
                // The last centre at or left of 0, give or take rounding, and its neighbours.
                let h = self.grid.voxel_size;
                let guess = lo + ((-at(lo) / h).floor().max(0.0) as u32).min(hi - 1 - lo);
                [
                    guess.saturating_sub(1).max(lo),
                    guess,
                    (guess + 1).min(hi - 1),
                ]
                .into_iter()
                .map(|i| at(i).abs())
                .fold(f64::INFINITY, f64::min)
            };
            let x = nearest(lo[0], hi[0], &|i| self.centre(i, 0, 0).x);
            let y = nearest(lo[1], hi[1], &|j| self.grid.centre(0, j, 0).y);
            for k in lo[2]..hi[2] {
                acc.bad(layout.inv_delta, k, x, y);
            }
        }
        true
    }
}

/// The discrete Gauss rule of `nodes` points for the sum of a function over the n points
/// t = 0, 1, …, n − 1: (t_q, w_q) with Σ w_q f(t_q) = Σ_t f(t) for every polynomial f of degree
/// below 2·nodes. Its nodes are the eigenvalues of the Jacobi matrix of the discrete Chebyshev
/// (Gram) polynomials, α_k = (n − 1)/2 and β_k = k²(n² − k²)/(4(4k² − 1)), and the weights n
/// times the squared first components of the eigenvectors (Golub and Welsch). Where n ≤ nodes,
/// the points themselves with weight 1: the exact sum.
pub fn discrete_gauss(n: usize, nodes: usize) -> Vec<(f64, f64)> {
    if n <= nodes {
        return (0..n).map(|t| (t as f64, 1.0)).collect();
    }
    let nf = n as f64;
    let jacobi = nalgebra::DMatrix::from_fn(nodes, nodes, |r, c| {
        if r == c {
            0.5 * (nf - 1.0)
        } else if r.abs_diff(c) == 1 {
            let k = r.max(c) as f64;
            (k * k * (nf * nf - k * k) / (4.0 * (4.0 * k * k - 1.0))).sqrt()
        } else {
            0.0
        }
    });
    let eigen = nalgebra::SymmetricEigen::new(jacobi);
    let mut rule: Vec<(f64, f64)> = (0..nodes)
        .map(|q| {
            let v = eigen.eigenvectors[(0, q)];
            (eigen.eigenvalues[q], nf * v * v)
        })
        .collect();
    rule.sort_by(|a, b| a.0.total_cmp(&b.0));
    rule
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_gauss_sums_polynomials_of_degree_below_twice_its_nodes_exactly() {
        for n in [5usize, 8, 13, 16] {
            for nodes in [3usize, 4] {
                let rule = discrete_gauss(n, nodes);
                assert_eq!(rule.len(), nodes);
                for degree in 0..2 * nodes as i32 {
                    let exact: f64 = (0..n).map(|t| (t as f64).powi(degree)).sum();
                    let by_rule: f64 = rule.iter().map(|&(t, w)| w * t.powi(degree)).sum();
                    approx::assert_relative_eq!(by_rule, exact, max_relative = 1e-11);
                }
                // Nodes within the points' hull, weights positive.
                for &(t, w) in &rule {
                    assert!(
                        t > 0.0 && t < (n - 1) as f64 && w > 0.0,
                        "{n} {nodes}: {t} {w}"
                    );
                }
                // And not exact one degree higher (the test can fail).
                let d = 2 * nodes as i32;
                let exact: f64 = (0..n).map(|t| (t as f64).powi(d)).sum();
                let by_rule: f64 = rule.iter().map(|&(t, w)| w * t.powi(d)).sum();
                assert!((by_rule - exact).abs() > 1e-9 * exact);
            }
        }
    }

    #[test]
    fn discrete_gauss_of_few_points_is_the_points() {
        assert_eq!(
            discrete_gauss(3, 4),
            vec![(0.0, 1.0), (1.0, 1.0), (2.0, 1.0)]
        );
    }
}
