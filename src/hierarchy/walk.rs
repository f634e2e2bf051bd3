//! The walk of the hierarchical evaluation: coarse cells settled whole by the mechanism's cell
//! test or halved down to single voxels (see the module above).

use super::{
    discrete_gauss, HierarchicalSums, HierarchyOptions, InsideSum, LARGE_QUADRATURE_MIN_VOXELS,
    LEAF_EDGE, QUADRATURE_MIN_VOXELS, QUADRATURE_NODES, SMALL_QUADRATURE_NODES,
};
use crate::condition::inverse_condition_many;
use crate::geometry::Vec3;
use crate::kernel::{twin_code, Failure, VoxelKernel};
use crate::regions::{bins_of, Profile, ProfileLayout, ShapeProfile};
use crate::sums::{CellRange, Sums};
use crate::workspace::VoxelGrid;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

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
        mark_bad(&mut self.bad, self.first_layer, inv_delta, (k, x, y));
    }
}

/// The bins of a bad centre at (x, y) in layer k, into the least bins of the layers from
/// `first_layer` on.
#[inline(always)]
fn mark_bad(bad: &mut [[u32; 2]], first_layer: u32, inv_delta: f64, (k, x, y): (u32, f64, f64)) {
    let (rb, cb) = bins_of(x, y, inv_delta);
    let b = &mut bad[(k - first_layer) as usize];
    b[0] = b[0].min(rb);
    b[1] = b[1].min(cb);
}

/// The walk over `grid` (by halves with `half`): the sums, and with a floor `min_inv_cond` a
/// profile holding each layer's nearest bad bins only (its sums and minima empty).
pub(super) fn walk_grid<M: VoxelKernel>(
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
/// Its feasible voxels' 1/κ are taken here ([`Walk::flush`]), in the AVX2 build with the rest.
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
    walk.flush(acc);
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
                    let (at, bad, first) = (&acc.pending_at[twice], &mut acc.bad, acc.first_layer);
                    let mut n = 0;
                    inverse_condition_many(&acc.scaled, |v| {
                        s.sum_inv_cond += if twice == 1 { v + v } else { v };
                        // Good only when v ≥ floor, as `LayerProfile::row` takes it (a NaN
                        // is bad there too).
                        if v.is_nan() || v < floor {
                            mark_bad(bad, first, layout.inv_delta, at[n]);
                        }
                        n += 1;
                    });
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
            let (value, error) = self.quadrature(acc, cells, large);
            let w = if w2 > 0 { 2.0 } else { 1.0 };
            self.count_feasible(&mut acc.out.sums, cells);
            acc.out.sums.sum_inv_cond += w * value;
            acc.out.sums.inv_cond_error += w * error;
            return;
        }
        self.voxels(acc, cells, Some(Ok(())));
    }

    /// Σ1/κ over the fine centres of `cells` by the tensor rules (the large ones or the small
    /// ones), and its error estimate: the sum of the differences between successive rules.
    /// The nodes lie in the cell's ball, which the cell test proved feasible, so their 1/κ are
    /// taken without the tests ([`VoxelKernel::feasible_inverse_conditions`]).
    #[inline(always)]
    fn quadrature(&self, acc: &mut Acc<M::Rows>, (lo, hi): Cells, large: bool) -> (f64, f64) {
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
        let mut points = Vec::with_capacity(64);
        for (r, value) in values.iter_mut().enumerate().take(count) {
            let axes: [&[(f64, f64)]; 3] = std::array::from_fn(|a| axes_rules[a][r].as_slice());
            points.clear();
            weights.clear();
            for &(z, wz) in axes[2] {
                for &(y, wy) in axes[1] {
                    for &(x, wx) in axes[0] {
                        points.push(corner + Vec3::new(x, y, z) * h);
                        weights.push(wx * wy * wz);
                    }
                }
            }
            acc.out.quadrature_points += points.len() as u64;
            let mut n = 0;
            self.m.feasible_inverse_conditions(&points, |v| {
                *value += weights[n] * v;
                n += 1;
            });
        }
        let error = values[..count]
            .windows(2)
            .map(|w| (w[0] - w[1]).abs())
            .sum();
        (values[0], error)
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
