//! The CPU evaluator: the f64 oracle. It runs a mechanism's per-point test over a voxel grid in
//! parallel z-slabs (rayon) and keeps only sums and the usable-region profile (4 numbers per
//! layer and radial bin, O(res²)), and for the error estimates one bit a voxel (the
//! classification, 1/8 byte a voxel, freed when the design is done), never a per-voxel field.
//! Read it beside `shaders/reduce.wgsl` and `shaders/field.wgsl`.
//!
//! The voxel loop is generic over [`VoxelKernel`], which each mechanism implements beside its
//! kinematics (`mechanism::puu3::kinematics` for the 3-PUU, `crate::mechanism::rotary_delta`).

use crate::condition::{inverse_condition, inverse_condition_many};
use crate::geometry::Vec3;
use crate::kernel::FAR_FAILURE;
use crate::mechanism::Mechanism;
use crate::regions::{LayerProfile, Profile, ProfileLayout};
use crate::sums::{CellRange, Sums};
use crate::workspace::{SampleGrid, VoxelGrid};
use rayon::prelude::*;

// The per-voxel kernel each mechanism provides, at the paths it has always had.
pub use crate::kernel::{twin_code, Failure, VoxelKernel};

/// The counterpart of `reduce.wgsl`: sums over every voxel of `grid`, and the profile of the
/// usable regions (see [`crate::regions`]) with good voxels those with 1/κ ≥ `min_inv_cond`.
///
/// The arithmetic is that of the mechanism's `evaluate_point`, voxel for voxel, in an order that keeps the
/// cores busy: along a row, the branchy limb tests come first, and 1/κ of the row's feasible
/// voxels is taken after them, four at a time in SIMD lanes (`crate::condition`; the whole loop
/// is compiled for AVX2 too, picked at run time, with the same bits). Each z layer is one task, so the
/// layer's profile is private to it; a row's infeasible voxels only matter through the two
/// nearest to x = 0, found after the row from the feasible ones, so they cost nothing each. Slab partials are collected in z order and added in that
/// order, so the result is the same on every run and thread count.
///
/// The error estimates' sums ([`Sums::add_refined`]) come from a second pass over the layers
/// ([`refine_layer`]), on the boundary of the classification that the first keeps (one bit a
/// voxel): only those voxels get the near test and their eight sub-points, as in the second
/// dispatch of `reduce.wgsl` (`refine`). The voxels the boundary misses are a few (see
/// `tests/errors.rs`).
pub fn reduce(m: &Mechanism, grid: &VoxelGrid, min_inv_cond: f64) -> (Sums, Profile) {
    reduce_with_symmetry(m, grid, min_inv_cond, crate::symmetry::enabled())
}

/// [`reduce`], evaluating only half the grid where the mechanism and the grid are mirror
/// symmetric in y and `symmetry` allows it (see [`crate::symmetry`]), or every voxel.
pub fn reduce_with_symmetry(
    m: &Mechanism,
    grid: &VoxelGrid,
    min_inv_cond: f64,
    symmetry: bool,
) -> (Sums, Profile) {
    let half = symmetry && crate::symmetry::mirrored(m, grid);
    crate::each_mechanism!(m, m => reduce_with::<_, true, true>(m, grid, min_inv_cond, half))
}

/// [`reduce`] without the usable-region profile (the profile comes back empty) and without the
/// error estimates: the plain evaluation that the benchmarks compare against, to measure what
/// the regions and the estimates cost.
pub fn reduce_sums_only(m: &Mechanism, grid: &VoxelGrid) -> Sums {
    crate::each_mechanism!(m, m => reduce_with::<_, false, false>(m, grid, 0.0, false).0)
}

/// [`reduce`] without the error estimates, for the benchmark of what they cost.
pub fn reduce_without_estimates(
    m: &Mechanism,
    grid: &VoxelGrid,
    min_inv_cond: f64,
) -> (Sums, Profile) {
    crate::each_mechanism!(m, m => reduce_with::<_, true, false>(m, grid, min_inv_cond, false))
}

/// The voxel loop. With `half`, only the rows j ≤ (ny − 1)/2 are evaluated and each row but the
/// middle one counts twice: for itself and for its mirror image ny − 1 − j.
fn reduce_with<M: VoxelKernel, const PROFILE: bool, const ESTIMATE: bool>(
    m: &M,
    grid: &VoxelGrid,
    min_inv_cond: f64,
    half: bool,
) -> (Sums, Profile) {
    let layout = ProfileLayout::of(grid);
    let pass = Pass {
        m,
        grid,
        min_inv_cond,
        half,
        near_test: m.near_test(grid.voxel_size),
        layout: if PROFILE {
            layout
        } else {
            ProfileLayout { nbins: 0, ..layout }
        },
    };
    let wide = crate::lanes::wide();
    let partials: Vec<(Sums, LayerProfile, Vec<u64>)> = (0..grid.dims[2])
        .into_par_iter()
        .map(|k| {
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: `wide` says the CPU has AVX2, all that `layer_avx2` enables.
                return unsafe { layer_avx2::<M, PROFILE, ESTIMATE>(&pass, k) };
            }
            layer::<M, PROFILE, ESTIMATE>(&pass, k)
        })
        .collect();
    let mut sums = Sums::default();
    let mut layers = Vec::with_capacity(partials.len());
    let mut classes = Vec::with_capacity(partials.len());
    for (s, layer, class) in partials {
        sums.merge(&s);
        layers.push(layer);
        classes.push(class);
    }
    if ESTIMATE {
        sums.merge(&refine_all(&pass, &classes));
    }
    (sums, LayerProfile::stack(pass.layout, layers))
}

/// The error estimates' sums over the classification `classes` (every layer's bits, as
/// [`layer`] lays them out): the second pass of [`reduce`], for an evaluator that classed the
/// voxels another way (`crate::hierarchy`), with the same result bit for bit.
pub(crate) fn refine_classification<M: VoxelKernel>(
    m: &M,
    grid: &VoxelGrid,
    half: bool,
    classes: &[Vec<u64>],
) -> Sums {
    let pass = Pass {
        m,
        grid,
        min_inv_cond: 0.0,
        half,
        near_test: m.near_test(grid.voxel_size),
        layout: ProfileLayout {
            nbins: 0,
            ..ProfileLayout::of(grid)
        },
    };
    refine_all(&pass, classes)
}

/// [`refine_layer`] over every layer, the partials added in z order.
fn refine_all<M: VoxelKernel>(pass: &Pass<M>, classes: &[Vec<u64>]) -> Sums {
    let refined: Vec<Sums> = (0..pass.grid.dims[2])
        .into_par_iter()
        .map(|k| refine_layer(pass, k, classes))
        .collect();
    let mut sums = Sums::default();
    for s in &refined {
        sums.merge(s);
    }
    sums
}

/// What every z layer of one reduction shares.
struct Pass<'a, M: VoxelKernel> {
    m: &'a M,
    grid: &'a VoxelGrid,
    min_inv_cond: f64,
    /// Whether only the rows j ≤ (ny − 1)/2 are evaluated (see [`reduce_with`]).
    half: bool,
    near_test: M::Near,
    /// The profile's layout (no bins without the profile).
    layout: ProfileLayout,
}

/// [`layer`] compiled for AVX2: the lanes (`crate::lanes`) become one instruction each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn layer_avx2<M: VoxelKernel, const PROFILE: bool, const ESTIMATE: bool>(
    pass: &Pass<M>,
    k: u32,
) -> (Sums, LayerProfile, Vec<u64>) {
    layer::<M, PROFILE, ESTIMATE>(pass, k)
}

/// One z layer of the voxel loop: its sums, its profile and (with `ESTIMATE`; else empty) its
/// classification, one bit a voxel (set where feasible), [`row_words`] words a row for the
/// rows evaluated.
#[inline(always)]
fn layer<M: VoxelKernel, const PROFILE: bool, const ESTIMATE: bool>(
    pass: &Pass<M>,
    k: u32,
) -> (Sums, LayerProfile, Vec<u64>) {
    let &Pass {
        m,
        grid,
        min_inv_cond,
        half,
        ref near_test,
        ref layout,
    } = pass;
    let [nx, ny, _] = grid.dims;
    let rows = if half { ny.div_ceil(2) } else { ny };
    let h = grid.voxel_size;
    let mut s = Sums::default();
    let mut layer = LayerProfile::new(layout);
    let words = row_words(nx);
    let mut class = if ESTIMATE {
        vec![0u64; rows as usize * words]
    } else {
        Vec::new()
    };
    let mut pending: Vec<M::Rows> = Vec::with_capacity(nx as usize);
    let mut scaled: Vec<[Vec3; 3]> = Vec::with_capacity(nx as usize);
    // Indices along the row of the feasible voxels, and their 1/κ.
    let mut pending_i: Vec<u32> = Vec::with_capacity(nx as usize);
    let mut pending_v: Vec<f64> = Vec::with_capacity(nx as usize);
    for j in 0..rows {
        // Cancelled (by an embedding program): the sums are discarded, so stop at once.
        if crate::cancelled() {
            break;
        }
        let row = grid.centre(0, j, k);
        // The mirror row, counted with this one (or this row itself, once).
        let mirror = ny - 1 - j;
        let w = if half && mirror != j { 2 } else { 1 };
        // The first and last feasible i of the row.
        let mut row_cells: Option<(u32, u32)> = None;
        for i in 0..nx {
            let p = voxel_centre(&row, i, h);
            match m.check::<false>(&p, near_test, &mut 0) {
                Ok(dirs) => {
                    if ESTIMATE {
                        class[j as usize * words + i as usize / 64] |= 1 << (i % 64);
                    }
                    s.feasible += w;
                    row_cells = Some(match row_cells {
                        Some((lo, hi)) => (lo.min(i), hi.max(i)),
                        None => (i, i),
                    });
                    s.max_abs_z = s.max_abs_z.max(p.z.abs());
                    if grid.on_boundary(i, j, k) {
                        s.boundary_feasible += w;
                    }
                    pending.push(dirs);
                    if PROFILE {
                        pending_i.push(i);
                    }
                }
                // A row that stands for its mirror counts the twin's own reason.
                Err(f) if w == 2 => {
                    s.fail_counts[usize::from(f.code) - 1] += 1;
                    let twin = twin_code(f, || m.limb_code(&p, 2));
                    s.fail_counts[usize::from(twin) - 1] += 1;
                }
                Err(f) => s.fail_counts[usize::from(f.code) - 1] += w,
            }
        }
        // 1/κ of the row's feasible voxels, in order, in lanes.
        scaled.extend(pending.iter().map(|rows| m.scaled_rows(rows)));
        inverse_condition_many(&scaled, |v| {
            s.sum_inv_cond += if w == 2 { v + v } else { v };
            if PROFILE {
                pending_v.push(v);
            }
        });
        if PROFILE {
            let weight = if w == 2 { 2.0 } else { 1.0 };
            layer.row(
                row.y,
                (row.x, h, nx),
                &pending_i,
                &pending_v,
                min_inv_cond,
                weight,
            );
        }
        if let Some((lo, hi)) = row_cells {
            let top = if half { mirror } else { j };
            let cells = CellRange::of(lo, j, k).union(&CellRange::of(hi, top, k));
            s.feasible_cells = Some(match s.feasible_cells {
                Some(c) => c.union(&cells),
                None => cells,
            });
        }
        pending.clear();
        scaled.clear();
        pending_i.clear();
        pending_v.clear();
    }
    (s, layer, class)
}

/// Voxel i of the row whose first centre is `row`: the same arithmetic in both passes.
#[inline(always)]
fn voxel_centre(row: &Vec3, i: u32, h: f64) -> Vec3 {
    Vec3::new(row.x + f64::from(i) * h, row.y, row.z)
}

/// The u64 words of a row of a layer's classification.
pub(crate) fn row_words(nx: u32) -> usize {
    nx.div_ceil(64) as usize
}

/// The second pass of the error estimates over one z layer: the voxels on the boundary of the
/// classification (some 6-neighbour classed otherwise; outside the grid counts as infeasible)
/// get the near test, and those with a constraint's surface within the sub-points' reach their
/// sub-points' share ([`VoxelKernel::sub_voxel_fractions`]). A voxel whose six neighbours share
/// its class almost always shares it with its sub-points too, which lie within its own cell,
/// so the near test is not run on the bulk of the grid (it flags several times as many voxels,
/// whose sub-points mostly agree with their centre). `classes` holds every layer's bits from
/// [`layer`]; with `half`, the row after the last evaluated one is the mirror of the row
/// before it.
fn refine_layer<M: VoxelKernel>(pass: &Pass<M>, k: u32, classes: &[Vec<u64>]) -> Sums {
    if crate::cancelled() {
        return Sums::default();
    }
    let &Pass {
        m,
        grid,
        half,
        ref near_test,
        ..
    } = pass;
    let [nx, ny, _] = grid.dims;
    let rows = if half { ny.div_ceil(2) } else { ny };
    let words = row_words(nx);
    let h = grid.voxel_size;
    // Word `word` of row j of a layer's classification (0 outside the grid).
    let word_of = |layer: Option<&Vec<u64>>, j: Option<u32>, word: usize| match (layer, j) {
        (Some(bits), Some(j)) => bits[j as usize * words + word],
        _ => 0,
    };
    let here = Some(&classes[k as usize]);
    let below = k.checked_sub(1).map(|k| &classes[k as usize]);
    let above = classes.get(k as usize + 1);
    let tail_mask = match nx % 64 {
        0 => u64::MAX,
        r => (1 << r) - 1,
    };
    let mut s = Sums::default();
    for j in 0..rows {
        // A row of the half but the middle one stands for its mirror row too.
        let twin = half && ny - 1 - j != j;
        // Past the evaluated half, row j + 1 is the mirror of row ny − 2 − j.
        let after = if j + 1 >= ny {
            None
        } else if j + 1 < rows {
            Some(j + 1)
        } else {
            Some(ny - 2 - j)
        };
        let row = grid.centre(0, j, k);
        for word in 0..words {
            let c = word_of(here, Some(j), word);
            // Bit i of `left` is voxel i − 1's class, of `right` voxel i + 1's.
            let left = c << 1
                | word
                    .checked_sub(1)
                    .map_or(0, |w| word_of(here, Some(j), w) >> 63);
            let right = c >> 1
                | if word + 1 < words {
                    word_of(here, Some(j), word + 1) << 63
                } else {
                    0
                };
            let mut edge = (c ^ left)
                | (c ^ right)
                | (c ^ word_of(here, j.checked_sub(1), word))
                | (c ^ word_of(here, after, word))
                | (c ^ word_of(below, Some(j), word))
                | (c ^ word_of(above, Some(j), word));
            if word + 1 == words {
                edge &= tail_mask;
            }
            while edge != 0 {
                let i = (word * 64) as u32 + edge.trailing_zeros();
                edge &= edge - 1;
                refine_voxel(m, near_test, &voxel_centre(&row, i, h), twin, &mut s);
            }
        }
    }
    s
}

/// One boundary voxel's sub-voxel terms ([`Sums::add_refined`]), for itself and, with `twin`,
/// for its mirror twin.
#[inline(always)]
fn refine_voxel<M: VoxelKernel>(m: &M, t: &M::Near, p: &Vec3, twin: bool, s: &mut Sums) {
    let mut near = 0u32;
    let dirs = m.check::<true>(p, t, &mut near);
    // A voxel whose failing constraint is beyond reach has share 0, as its count says; so
    // does every sub-point of one with no surface within reach.
    if near == 0 || near & FAR_FAILURE != 0 {
        return;
    }
    let ok = dirs.is_ok();
    let (f, other) = m.sub_voxel_fractions(p, t, near, ok, twin);
    // A row counted once has no twin: its "twin" adds nothing.
    let other = if twin { other } else { f64::from(u8::from(ok)) };
    match dirs {
        Ok(rows) => {
            if f != 1.0 || other != 1.0 {
                let v = inverse_condition(&m.scaled_rows(&rows));
                s.add_refined(f, true, || v);
                s.add_refined(other, true, || v);
            }
        }
        Err(_) => {
            // The twin's centre has the same 1/κ, by the symmetry.
            let mut w_centre = None;
            let mut centre =
                || *w_centre.get_or_insert_with(|| m.inverse_condition_unconstrained(p));
            s.add_refined(f, false, &mut centre);
            s.add_refined(other, false, &mut centre);
        }
    }
}

/// Per-point results of field mode: 1/κ (0 where infeasible) and the fail code (0 = feasible,
/// otherwise [`crate::mechanism::puu3::kinematics::FailReason`] as u8), x fastest, then y, then z.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub dims: [u32; 3],
    pub inv_cond: Vec<f32>,
    pub reason: Vec<u8>,
}

impl Field {
    /// A field where no point is reachable: what a design whose home pose cannot be assembled
    /// has (docs/model.md §5), coded NoIk.
    pub fn unreachable(dims: [u32; 3]) -> Field {
        let n = dims.iter().map(|&d| d as usize).product();
        Field {
            dims,
            inv_cond: vec![0.0; n],
            reason: vec![crate::kernel::NO_IK; n],
        }
    }

    pub fn index(&self, i: u32, j: u32, k: u32) -> usize {
        ((k as usize * self.dims[1] as usize) + j as usize) * self.dims[0] as usize + i as usize
    }
}

/// The counterpart of `field.wgsl`: every sample point's 1/κ and fail code.
pub fn field(m: &Mechanism, grid: &SampleGrid) -> Field {
    let [nx, ny, nz] = grid.dims;
    let rows: Vec<(Vec<f32>, Vec<u8>)> = (0..ny * nz)
        .into_par_iter()
        .map(|row| {
            if crate::cancelled() {
                return (vec![0.0; nx as usize], vec![0; nx as usize]);
            }
            let (j, k) = (row % ny, row / ny);
            (0..nx)
                .map(|i| match m.evaluate_point(&grid.point(i, j, k)) {
                    Ok(v) => (v as f32, 0u8),
                    Err(r) => (0.0, r),
                })
                .unzip()
        })
        .collect();
    let mut f = Field {
        dims: grid.dims,
        inv_cond: Vec::with_capacity(grid.total() as usize),
        reason: Vec::with_capacity(grid.total() as usize),
    };
    for (v, r) in rows {
        f.inv_cond.extend(v);
        f.reason.extend(r);
    }
    f
}

/// The counterpart of `field_max_z` in `field.wgsl`: for each (i, j), the best 1/κ over the nz
/// points along the lattice's third axis (reason 0 when some point is feasible, else the reason
/// of the last point). The result is a 2-D field (dims [nx, ny, 1]).
pub fn field_max_z(m: &Mechanism, grid: &SampleGrid) -> Field {
    through_z(grid, |i, j| {
        let mut best = (0.0f32, crate::kernel::NO_IK);
        for k in 0..grid.dims[2] {
            match m.evaluate_point(&grid.point(i, j, k)) {
                Ok(v) => {
                    let v = v as f32;
                    if best.1 != 0 || v > best.0 {
                        best = (v, 0);
                    }
                }
                Err(r) if best.1 != 0 => best.1 = r,
                Err(_) => {}
            }
        }
        best
    })
}

/// The counterpart of `field_min_z` in `field.wgsl`: for each (i, j), whether all nz points along
/// the lattice's third axis are feasible, with the worst 1/κ among them (else 0 and the reason of
/// the first point that fails). A 2-D field (dims [nx, ny, 1]): what a printer can print.
pub fn field_min_z(m: &Mechanism, grid: &SampleGrid) -> Field {
    through_z(grid, |i, j| {
        let mut worst = (1.0f32, 0u8);
        for k in 0..grid.dims[2] {
            match m.evaluate_point(&grid.point(i, j, k)) {
                Ok(v) => worst.0 = worst.0.min(v as f32),
                Err(r) => return (0.0, r),
            }
        }
        worst
    })
}

/// A 2-D field (dims [nx, ny, 1]) from one (1/κ, code) per (i, j) column of the lattice.
fn through_z(grid: &SampleGrid, column: impl Fn(u32, u32) -> (f32, u8) + Sync) -> Field {
    let [nx, ny, _] = grid.dims;
    let (inv_cond, reason) = (0..nx * ny)
        .into_par_iter()
        .map(|n| column(n % nx, n / nx))
        .collect::<Vec<_>>()
        .into_iter()
        .unzip();
    Field {
        dims: [nx, ny, 1],
        inv_cond,
        reason,
    }
}
