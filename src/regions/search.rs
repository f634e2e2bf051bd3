//! The search for the usable regions in a [`Profile`]: the largest, widest or tallest run of
//! layers under the histogram of nearest bad bins, a required region's fit and its margins.

use super::*;
use crate::workspace::VoxelGrid;

/// Bins usable in each layer: the nearest bad bin, capped at the layout's bins, and 0 where the
/// bins below it hold no lattice centre at all (bin 0, r < h/4, is often empty): a region must
/// contain a centre to be known good.
fn usable_bins(s: &ShapeProfile, layout: &ProfileLayout, counts: &[u64]) -> Vec<u32> {
    let first_filled = counts
        .iter()
        .position(|&c| c > 0)
        .map_or(u32::MAX, |b| b as u32);
    s.bad
        .iter()
        .map(|&b| {
            let b = b.min(layout.nbins);
            if b > first_filled {
                b
            } else {
                0
            }
        })
        .collect()
}

/// The run of largest volume ((2·bins − 1)² · layers, as the region's width is (2b − 1)Δ); ties
/// go to the lowest, then the shortest run.
fn largest_run(bins: &[u32]) -> Option<RegionCells> {
    let mut best: Option<(u64, RegionCells)> = None;
    for k0 in 0..bins.len() {
        let mut b = u32::MAX;
        for (k1, &bk) in bins.iter().enumerate().skip(k0) {
            b = b.min(bk);
            if b == 0 {
                break;
            }
            let layers = k1 - k0 + 1;
            let w = 2 * u64::from(b) - 1;
            let v = w * w * layers as u64;
            if best.is_none_or(|(bv, _)| v > bv) {
                best = Some((
                    v,
                    RegionCells {
                        k0,
                        layers,
                        bins: b,
                    },
                ));
            }
        }
    }
    best.map(|(_, r)| r)
}

/// The widest run of exactly `layers` layers (ties: the lowest).
fn widest_run(bins: &[u32], layers: usize) -> Option<RegionCells> {
    if layers == 0 || layers > bins.len() {
        return None;
    }
    let mut best: Option<RegionCells> = None;
    for k0 in 0..=bins.len() - layers {
        let b = *bins[k0..k0 + layers].iter().min().expect("layers > 0");
        if b > 0 && best.is_none_or(|r| b > r.bins) {
            best = Some(RegionCells {
                k0,
                layers,
                bins: b,
            });
        }
    }
    best
}

/// The tallest run whose layers all have at least `need` bins (ties: the lowest).
fn tallest_run(bins: &[u32], need: u32) -> Option<RegionCells> {
    let mut best: Option<RegionCells> = None;
    let mut start = None;
    for k in 0..=bins.len() {
        let ok = k < bins.len() && bins[k] >= need && need > 0;
        match (ok, start) {
            (true, None) => start = Some(k),
            (false, Some(k0)) => {
                let layers = k - k0;
                if best.is_none_or(|r| layers > r.layers) {
                    best = Some(RegionCells {
                        k0,
                        layers,
                        bins: need,
                    });
                }
                start = None;
            }
            _ => {}
        }
    }
    best
}

/// Centres of the xy lattice per bin, for each shape: every layer has the same lattice.
fn lattice_counts(grid: &VoxelGrid, layout: &ProfileLayout) -> (Vec<u64>, Vec<u64>) {
    let n = layout.nbins as usize;
    let (mut cyl, mut cub) = (vec![0u64; n], vec![0u64; n]);
    let h = grid.voxel_size;
    let row0 = grid.centre(0, 0, 0);
    for j in 0..grid.dims[1] {
        let y = grid.centre(0, j, 0).y;
        for i in 0..grid.dims[0] {
            // The same arithmetic as the CPU kernel's centres.
            let x = row0.x + f64::from(i) * h;
            let (rb, cb) = bins_of(x, y, layout.inv_delta);
            if rb < layout.nbins {
                cyl[rb as usize] += 1;
            }
            if cb < layout.nbins {
                cub[cb as usize] += 1;
            }
        }
    }
    (cyl, cub)
}

/// Σ1/κ and min 1/κ of the good centres of a run's layers in the bins below its `bins`, from
/// the profile's per-bin sums and minima.
fn profile_stats(s: &ShapeProfile, layout: &ProfileLayout, run: RegionCells) -> (f64, f64) {
    let nb = layout.nbins as usize;
    let (mut sum, mut min) = (0.0, f64::INFINITY);
    for k in run.k0..run.k0 + run.layers {
        for b in 0..run.bins as usize {
            sum += s.sum[k * nb + b];
            min = min.min(s.min[k * nb + b]);
        }
    }
    (sum, min)
}

/// The statistics and extent of a run as a region of `width` × `height` centred in the run's
/// layers (for a fixed height the run may be a little taller than the region), its Σ1/κ and
/// min 1/κ from `stats`.
#[allow(clippy::too_many_arguments)]
fn region_of(
    run: RegionCells,
    shape: Shape,
    stats: &dyn Fn(Shape, RegionCells) -> (f64, f64),
    counts: &[u64],
    grid: &VoxelGrid,
    width: f64,
    height: f64,
) -> Region {
    let (sum, min) = stats(shape, run);
    let voxels = counts[..run.bins as usize].iter().sum::<u64>() * run.layers as u64;
    let h = grid.voxel_size;
    let run_lo = grid.origin[2] + run.k0 as f64 * h;
    let run_height = run.layers as f64 * h;
    let z_lo = run_lo + 0.5 * (run_height - height);
    let area = match shape {
        Shape::Cylinder => std::f64::consts::PI * 0.25 * width * width,
        Shape::Box => width * width,
    };
    Region {
        width,
        height,
        z_lo,
        z_hi: z_lo + height,
        volume: area * height,
        mean_inv_cond: if voxels > 0 { sum / voxels as f64 } else { 0.0 },
        min_inv_cond: if min.is_finite() { min } else { 0.0 },
        voxels,
    }
}

/// Layers needed for a height (a run of n layers is n·h tall).
fn layers_for(height: f64, h: f64) -> usize {
    let n = (height / h * (1.0 - 1e-12)).ceil();
    if n.is_finite() && n < 1e9 {
        (n as usize).max(1)
    } else {
        usize::MAX
    }
}

/// Bins needed for a width (a region of b bins is (2b - 1)Δ wide).
fn bins_for(width: f64, delta: f64) -> u32 {
    let n = ((0.5 * width / delta + 0.5) * (1.0 - 1e-12)).ceil();
    if n.is_finite() && n < 4e9 {
        (n as u32).max(1)
    } else {
        u32::MAX
    }
}

/// The usable regions (and the required one) of a design from its profile on `grid`.
pub fn find_regions(profile: &Profile, grid: &VoxelGrid, spec: &RegionSpec) -> Regions {
    let stats = |shape: Shape, run: RegionCells| {
        let s = match shape {
            Shape::Cylinder => &profile.cylinder,
            Shape::Box => &profile.cuboid,
        };
        profile_stats(s, &profile.layout, run)
    };
    find_regions_with(profile, grid, spec, &stats)
}

/// [`find_regions`] from a profile's nearest bad bins alone (its sums and minima may be
/// empty), with `stats` giving Σ1/κ (as the profile's sums count it: by halves, a centre of a
/// row evaluated for its mirror row too counts twice) and min 1/κ over the centres of each
/// region chosen: what an evaluator that does not
/// keep every voxel's 1/κ in bins provides (`crate::hierarchy`). The regions' places depend on
/// the bad bins only.
pub fn find_regions_with(
    profile: &Profile,
    grid: &VoxelGrid,
    spec: &RegionSpec,
    stats: &dyn Fn(Shape, RegionCells) -> (f64, f64),
) -> Regions {
    let layout = &profile.layout;
    let (cyl_counts, box_counts) = lattice_counts(grid, layout);
    let h = grid.voxel_size;
    let delta = layout.delta;
    let shape_region = |shape: Shape, s: &ShapeProfile, counts: &[u64]| -> Region {
        let bins = usable_bins(s, layout, counts);
        let width_of = |b: u32| 2.0 * half_width(b, delta);
        let found = match spec.fix {
            None => largest_run(&bins).map(|r| (r, width_of(r.bins), r.layers as f64 * h)),
            Some(Fix::Height(height)) => {
                widest_run(&bins, layers_for(height, h)).map(|r| (r, width_of(r.bins), height))
            }
            Some(Fix::Width(width)) => {
                tallest_run(&bins, bins_for(width, delta)).map(|r| (r, width, r.layers as f64 * h))
            }
        };
        found.map_or(Region::default(), |(run, w, ht)| {
            region_of(run, shape, stats, counts, grid, w, ht)
        })
    };
    let required = spec.require.map(|req| {
        let (s, counts) = match req.shape {
            Shape::Cylinder => (&profile.cylinder, &cyl_counts),
            Shape::Box => (&profile.cuboid, &box_counts),
        };
        let bins = usable_bins(s, layout, counts);
        let need_bins = bins_for(req.width, delta);
        let need_layers = layers_for(req.height, h);
        // The widest region of `layers` layers, and the tallest of `need` bins (0 when none).
        let widest_width = |layers: usize| {
            widest_run(&bins, layers.max(1)).map_or(0.0, |r| 2.0 * half_width(r.bins, delta))
        };
        let tallest_height =
            |need: u32| tallest_run(&bins, need.max(1)).map_or(0.0, |r| r.layers as f64 * h);
        let widest = widest_run(&bins, need_layers);
        let fits = widest.is_some_and(|r| r.bins >= need_bins);
        // The intervals. Across: the nearest bad centre of a layer lies in the bin the region
        // stops at, so the true free radius is within a bin (Δ = h/2) of the lattice's, either
        // side: h in width. Along z: a region of height H spans n = ⌈H/h⌉ layer centres on the
        // lattice, while a true one of that height may need only n − 1 of them or n + 1 to stay
        // between good layers; and a run of n good layers is (n ± 1)·h tall. The width of n ∓ 1
        // layers (and the height of ∓ 1 bins) carries the slope of the boundary at the run's
        // ends, so a region that barely fits has a wide interval.
        let width = widest_width(need_layers);
        let width_lo = (widest_width(need_layers.saturating_add(1)) - h).max(0.0);
        let width_hi = widest_width(need_layers.saturating_sub(1)) + h;
        let height = tallest_height(need_bins);
        let height_lo = (tallest_height(need_bins.saturating_add(1)) - h).max(0.0);
        let height_hi = tallest_height(need_bins.saturating_sub(1)) + h;
        let margins = Margins {
            width_margin: width - req.width,
            width_margin_lo: width_lo - req.width,
            width_margin_hi: width_hi - req.width,
            height_margin: height - req.height,
            height_margin_lo: height_lo - req.height,
            height_margin_hi: height_hi - req.height,
        };
        let answer = margins.answer();
        let placed = match widest {
            Some(r) if fits => region_of(
                RegionCells {
                    bins: need_bins,
                    ..r
                },
                req.shape,
                stats,
                counts,
                grid,
                req.width,
                req.height,
            ),
            _ => Region::default(),
        };
        RequiredFit {
            requirement: req,
            answer,
            holds: answer == Answer::Holds,
            margins,
            placed,
        }
    });
    Regions {
        min_inv_cond: spec.min_inv_cond,
        cylinder: shape_region(Shape::Cylinder, &profile.cylinder, &cyl_counts),
        cuboid: shape_region(Shape::Box, &profile.cuboid, &box_counts),
        required,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_on_a_small_histogram() {
        let bins = [0, 3, 4, 4, 2, 5, 5, 5, 0];
        // Scores (2b − 1)²·layers: 7²·2 = 98, 5²·3 = 75, 3²·7 = 63, 9²·3 = 243: the last wins.
        assert_eq!(
            largest_run(&bins),
            Some(RegionCells {
                k0: 5,
                layers: 3,
                bins: 5
            })
        );
        assert_eq!(widest_run(&bins, 2).unwrap().bins, 5);
        assert_eq!(widest_run(&bins, 4).unwrap().bins, 2);
        assert_eq!(widest_run(&bins, 9), None);
        assert_eq!(tallest_run(&bins, 4).unwrap().layers, 3);
        assert_eq!(tallest_run(&bins, 4).unwrap().k0, 5);
        assert_eq!(tallest_run(&bins, 2).unwrap().layers, 7);
        assert_eq!(tallest_run(&bins, 6), None);
        // Ranked by the reported volume, (2b − 1)²·layers, not b²·layers: 3 bins for 10 layers
        // (25·10 = 250) beat 2 bins for 23 (9·23 = 207), which b² (90 vs 92) got wrong.
        let mut bins = vec![3u32; 10];
        bins.push(0);
        bins.extend([2u32; 23]);
        assert_eq!(largest_run(&bins).unwrap().bins, 3);
    }
}
