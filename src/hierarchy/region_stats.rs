//! The regions' 1/κ on the hierarchical path: Σ1/κ and min 1/κ over the voxels of the regions
//! found from the walk's bad bins, the second of its two steps (see the module above).

use crate::geometry::Vec3;
use crate::kernel::VoxelKernel;
use crate::regions::{bins_of, ProfileLayout, RegionCells, Shape};
use crate::workspace::VoxelGrid;
use rayon::prelude::*;

/// Σ1/κ (each centre counted once, a mirror pair twice) and min 1/κ over the centres of each
/// region of `regions`: layers `k0`.. of `layers`, bins of the shape below `bins`, every centre
/// good for certain. One pass over the layers the regions span (in parallel, the layers' sums
/// added in z order), each centre's 1/κ taken once for all the regions that hold it, by
/// [`VoxelKernel::feasible_inverse_conditions`]: every centre passes its tests (the bins were
/// found from the same tests), so the mechanism may skip them (the 3-PUU does).
pub fn region_stats<M: VoxelKernel>(
    m: &M,
    grid: &VoxelGrid,
    half: bool,
    layout: &ProfileLayout,
    regions: &[(Shape, RegionCells)],
) -> Vec<(f64, f64)> {
    assert!(regions.len() <= 8, "a mask of 8 regions");
    let h = grid.voxel_size;
    // Centres of a bin below b lie within (b − ½)Δ of the axis (in r, or in |x| and |y|): a
    // row's candidates are those within a voxel more, each then binned exactly as the profile
    // bins it.
    let reach: Vec<f64> = regions
        .iter()
        .map(|(_, c)| (f64::from(c.bins) - 0.5) * layout.delta + h)
        .collect();
    let pass = Pass {
        m,
        grid,
        half,
        reach,
        regions,
        layout,
    };
    let wide = crate::lanes::wide();
    let layer = |k: u32| {
        #[cfg(target_arch = "x86_64")]
        if wide {
            // SAFETY: `wide` says the CPU has AVX2, all that `layer_avx2` enables.
            return unsafe { layer_avx2(&pass, k) };
        }
        layer(&pass, k)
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

/// What every layer of one [`region_stats`] pass shares.
struct Pass<'a, M: VoxelKernel> {
    m: &'a M,
    grid: &'a VoxelGrid,
    half: bool,
    /// Per region, how far from the axis its candidates reach.
    reach: Vec<f64>,
    regions: &'a [(Shape, RegionCells)],
    layout: &'a ProfileLayout,
}

/// [`layer`] compiled for AVX2, as the dense loop's layers are (`crate::lanes`): the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn layer_avx2<M: VoxelKernel>(pass: &Pass<M>, k: u32) -> Vec<(f64, f64)> {
    layer(pass, k)
}

/// Layer k's part of [`region_stats`]: each region's Σ1/κ and min 1/κ there.
#[inline(always)]
fn layer<M: VoxelKernel>(pass: &Pass<M>, k: u32) -> Vec<(f64, f64)> {
    let Pass {
        m,
        grid,
        half,
        reach,
        regions,
        layout,
    } = pass;
    let [nx, ny, _] = grid.dims;
    let rows = if *half { ny.div_ceil(2) } else { ny };
    let h = grid.voxel_size;
    let mut stats = vec![(0.0, f64::INFINITY); regions.len()];
    if crate::cancelled() {
        return stats;
    }
    let active: Vec<usize> = (0..regions.len())
        .filter(|&r| {
            (regions[r].1.k0..regions[r].1.k0 + regions[r].1.layers).contains(&(k as usize))
        })
        .collect();
    // A row's centres in the regions, and the regions holding each.
    let mut points = Vec::new();
    let mut masks = Vec::new();
    for j in 0..rows {
        let row = grid.centre(0, j, k);
        let twice = usize::from(*half && ny - 1 - j != j);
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
            points.push(Vec3::new(x, row.y, row.z));
            masks.push(mask);
        }
        let mut n = 0;
        m.feasible_inverse_conditions(&points, |v| {
            let mask = masks[n];
            n += 1;
            for (r, (sum, min)) in stats.iter_mut().enumerate() {
                if mask >> r & 1 == 1 {
                    *sum += if twice == 1 { v + v } else { v };
                    *min = min.min(v);
                }
            }
        });
        points.clear();
        masks.clear();
    }
    stats
}
