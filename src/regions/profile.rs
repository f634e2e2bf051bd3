//! The profile the evaluators fill beside their sums (see the module above): per layer, each
//! shape's nearest bad bin and the good centres' Σ1/κ and min 1/κ per bin, and its layout.

use super::BIN_FRACTION;
use crate::workspace::VoxelGrid;

/// How a grid's profile is laid out: bins of Δ = h/2, as many as fit between the z axis and the
/// grid's nearest side (0 when the axis is outside the grid's footprint); see [`bins_of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileLayout {
    pub nz: u32,
    pub nbins: u32,
    pub delta: f64,
    /// 1/Δ: evaluators bin a centre as ⌊r · inv_delta⌋.
    pub inv_delta: f64,
}

impl ProfileLayout {
    pub fn of(grid: &VoxelGrid) -> ProfileLayout {
        let h = grid.voxel_size;
        let delta = BIN_FRACTION * h;
        let first = |k: usize| grid.origin[k] + 0.5 * h;
        let last = |k: usize| grid.origin[k] + (f64::from(grid.dims[k]) - 0.5) * h;
        // The outermost centres are the grid's padding: a region stays strictly inside them.
        let reach = (-first(0)).min(last(0)).min(-first(1)).min(last(1));
        let nbins = if reach > 0.0 && delta > 0.0 {
            ((reach / delta + 0.5).floor() as u32).min(4 * grid.dims[0].max(grid.dims[1]))
        } else {
            0
        };
        ProfileLayout {
            nz: grid.dims[2],
            nbins,
            delta,
            inv_delta: 1.0 / delta,
        }
    }

    /// Words of the GPU's profile for this layout (see `reduce.wgsl`).
    pub fn gpu_words(&self) -> u64 {
        u64::from(self.nz) * (2 + 4 * u64::from(self.nbins))
    }
}

/// The cylinder and box bins of a centre at (x, y): ⌊r/Δ + ½⌋ and ⌊max(|x|, |y|)/Δ + ½⌋, as
/// u32 (huge values saturate). The evaluators compute exactly this.
///
/// Bin edges sit at odd multiples of Δ/2 = h/4. Where the lattice is symmetric about an axis
/// (the y axis for θ = 0 designs), its coordinates there are odd multiples of h/2 and no centre
/// lies on an edge; without that shift whole rows sat exactly on edges and f32 and f64 binned
/// them differently. Elsewhere centres lie at arbitrary distances from the edges, and the two
/// paths can still differ by a bin for a centre within rounding of one.
#[inline(always)]
pub fn bins_of(x: f64, y: f64, inv_delta: f64) -> (u32, u32) {
    let r = (x * x + y * y).sqrt();
    let c = x.abs().max(y.abs());
    ((r * inv_delta + 0.5) as u32, (c * inv_delta + 0.5) as u32)
}

/// The half-width (radius) of a region of `bins` bins: its centres are those with r < (b - ½)Δ.
pub fn half_width(bins: u32, delta: f64) -> f64 {
    (f64::from(bins) - 0.5).max(0.0) * delta
}

/// One shape's part of a [`Profile`].
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeProfile {
    /// Per layer: the bin of the nearest bad centre (u32::MAX when none was seen).
    pub bad: Vec<u32>,
    /// Per layer and bin (layer-major): Σ1/κ and min 1/κ of the good centres (min: +∞ if none).
    pub sum: Vec<f64>,
    pub min: Vec<f64>,
}

impl ShapeProfile {
    fn new(layout: &ProfileLayout) -> ShapeProfile {
        let n = layout.nz as usize * layout.nbins as usize;
        ShapeProfile {
            bad: vec![u32::MAX; layout.nz as usize],
            sum: vec![0.0; n],
            min: vec![f64::INFINITY; n],
        }
    }
}

/// What the evaluators reduce for the usable regions of one design on one grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub layout: ProfileLayout,
    pub cylinder: ShapeProfile,
    pub cuboid: ShapeProfile,
}

impl Profile {
    pub fn new(layout: ProfileLayout) -> Profile {
        Profile {
            layout,
            cylinder: ShapeProfile::new(&layout),
            cuboid: ShapeProfile::new(&layout),
        }
    }

    /// Adds the voxels of another part of the same grid (a GPU design split across dispatches).
    pub fn merge(&mut self, other: &Profile) {
        for (a, b) in [
            (&mut self.cylinder, &other.cylinder),
            (&mut self.cuboid, &other.cuboid),
        ] {
            for (x, y) in a.bad.iter_mut().zip(&b.bad) {
                *x = (*x).min(*y);
            }
            for (x, y) in a.sum.iter_mut().zip(&b.sum) {
                *x += y;
            }
            for (x, y) in a.min.iter_mut().zip(&b.min) {
                *x = x.min(*y);
            }
        }
    }
}

/// The CPU's per-layer accumulator: one z layer's part of a [`Profile`]. `cpu::reduce` hands it
/// each row's feasible voxels and 1/κ ([`LayerProfile::row`]); the nearest bad bins come from
/// the gaps between them.
#[derive(Debug, Clone)]
pub struct LayerProfile {
    pub nbins: u32,
    pub inv_delta: f64,
    pub cyl_bad: u32,
    pub box_bad: u32,
    pub cyl_sum: Vec<f64>,
    pub cyl_min: Vec<f64>,
    pub box_sum: Vec<f64>,
    pub box_min: Vec<f64>,
}

impl LayerProfile {
    pub fn new(layout: &ProfileLayout) -> LayerProfile {
        let n = layout.nbins as usize;
        LayerProfile {
            nbins: layout.nbins,
            inv_delta: layout.inv_delta,
            cyl_bad: u32::MAX,
            box_bad: u32::MAX,
            cyl_sum: vec![0.0; n],
            cyl_min: vec![f64::INFINITY; n],
            box_sum: vec![0.0; n],
            box_min: vec![f64::INFINITY; n],
        }
    }

    /// A good centre at (x, y) with 1/κ = v, binned at once.
    #[inline(always)]
    pub fn good(&mut self, x: f64, y: f64, v: f64) {
        let (rb, cb) = bins_of(x, y, self.inv_delta);
        self.add(rb, cb, v);
    }

    /// One row of the grid at y, whose voxel i has its centre at x0 + i·h (i < nx): the indices
    /// of its feasible voxels in increasing order and their 1/κ (good when ≥ `min_inv_cond`).
    /// Of the infeasible voxels only the nearest on each side of x = 0 matter; they are found
    /// from the gaps in the feasible indices. The bins are computed for the whole row first, in
    /// a loop the compiler vectorises, then added. `weight` 2 adds the row for its mirror row
    /// too (`crate::symmetry`: the same bins, since they depend on |y| only).
    #[allow(clippy::too_many_arguments)]
    pub fn row(
        &mut self,
        y: f64,
        (x0, h, nx): (f64, f64, u32),
        feasible: &[u32],
        values: &[f64],
        min_inv_cond: f64,
        weight: f64,
    ) {
        let x_of = |i: u32| x0 + f64::from(i) * h;
        let mut bad = f64::INFINITY;
        // The voxel index where x = 0 (fractional); the nearest infeasible voxel at or left of
        // it, and at or right of it.
        let axis = -x0 / h;
        let left = axis.floor().min(f64::from(nx) - 1.0);
        if left >= 0.0 {
            let mut j = left as u32;
            let mut pos = feasible.partition_point(|&v| v <= j);
            loop {
                if pos > 0 && feasible[pos - 1] == j {
                    pos -= 1;
                    if j == 0 {
                        break;
                    }
                    j -= 1;
                } else {
                    bad = bad.min(x_of(j).abs());
                    break;
                }
            }
        }
        let right = axis.ceil().max(0.0);
        if right < f64::from(nx) {
            let mut j = right as u32;
            let mut pos = feasible.partition_point(|&v| v < j);
            while j < nx {
                if pos < feasible.len() && feasible[pos] == j {
                    pos += 1;
                    j += 1;
                } else {
                    bad = bad.min(x_of(j).abs());
                    break;
                }
            }
        }
        const CHUNK: usize = 16;
        for (ic, vc) in feasible.chunks(CHUNK).zip(values.chunks(CHUNK)) {
            let mut bins = [(0u32, 0u32); CHUNK];
            for (b, &i) in bins.iter_mut().zip(ic) {
                *b = bins_of(x_of(i), y, self.inv_delta);
            }
            for ((&(rb, cb), &i), &v) in bins.iter().zip(ic).zip(vc) {
                if v >= min_inv_cond {
                    self.add_weighted(rb, cb, v, if weight == 1.0 { v } else { v * weight });
                } else {
                    bad = bad.min(x_of(i).abs());
                }
            }
        }
        if bad.is_finite() {
            self.bad(bad, y);
        }
    }

    #[inline(always)]
    fn add(&mut self, rb: u32, cb: u32, v: f64) {
        self.add_weighted(rb, cb, v, v);
    }

    /// [`Self::add`] of a value counted `sum` / v times in the sums (its minimum once).
    #[inline(always)]
    fn add_weighted(&mut self, rb: u32, cb: u32, v: f64, sum: f64) {
        if rb < self.nbins {
            self.cyl_sum[rb as usize] += sum;
            let m = &mut self.cyl_min[rb as usize];
            *m = m.min(v);
        }
        if cb < self.nbins {
            self.box_sum[cb as usize] += sum;
            let m = &mut self.box_min[cb as usize];
            *m = m.min(v);
        }
    }

    /// A bad centre at (x, y) (for a row, the one nearest to x = 0 is enough).
    #[inline(always)]
    pub fn bad(&mut self, x: f64, y: f64) {
        let (rb, cb) = bins_of(x, y, self.inv_delta);
        self.cyl_bad = self.cyl_bad.min(rb);
        self.box_bad = self.box_bad.min(cb);
    }

    /// Stacks the layers (in z order) into a profile.
    pub fn stack(layout: ProfileLayout, layers: impl IntoIterator<Item = LayerProfile>) -> Profile {
        let mut p = Profile {
            layout,
            cylinder: ShapeProfile {
                bad: Vec::new(),
                sum: Vec::new(),
                min: Vec::new(),
            },
            cuboid: ShapeProfile {
                bad: Vec::new(),
                sum: Vec::new(),
                min: Vec::new(),
            },
        };
        for l in layers {
            p.cylinder.bad.push(l.cyl_bad);
            p.cylinder.sum.extend(l.cyl_sum);
            p.cylinder.min.extend(l.cyl_min);
            p.cuboid.bad.push(l.box_bad);
            p.cuboid.sum.extend(l.box_sum);
            p.cuboid.min.extend(l.box_min);
        }
        p
    }
}
