//! The voxel grids laid over a design's workspace box ([`Aabb`], which each mechanism proves:
//! `mechanism::puu3::bounds`, `mechanism::rotary_delta`), and the sample lattices of renders.

use crate::geometry::Vec3;
use serde::Serialize;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    pub fn extent(&self) -> [f64; 3] {
        std::array::from_fn(|k| self.max[k] - self.min[k])
    }
    pub fn is_empty(&self) -> bool {
        (0..3).any(|k| self.max[k] < self.min[k])
    }
}

/// A regular grid of cubic voxels; voxel (i, j, k) has its centre at origin + (i+½, j+½, k+½)·size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VoxelGrid {
    /// The corner of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Edge length of a voxel.
    pub voxel_size: f64,
    /// Voxels along x, y, z.
    pub dims: [u32; 3],
}

/// Accepted values of `--res`.
pub const RESOLUTION_RANGE: std::ops::RangeInclusive<u32> = 8..=1024;

/// Checks a resolution (voxels along the longest box edge): a `--res` or `--max-res` flag, or a
/// grid file's `res`, named `field` in the message.
pub fn check_resolution(field: &str, v: u32) -> Result<u32, String> {
    if RESOLUTION_RANGE.contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{v} is out of range: {field} must be {}..={}",
            RESOLUTION_RANGE.start(),
            RESOLUTION_RANGE.end()
        ))
    }
}

impl VoxelGrid {
    /// A grid of `res` voxels along its longest axis: res - 2 span the longest edge of `bbox`,
    /// and one extra layer of voxels lies outside the box on every side. That layer is wholly
    /// outside the provable box, so it must come out empty; a feasible voxel there means the box
    /// was too small.
    pub fn covering(bbox: &Aabb, res: u32) -> VoxelGrid {
        let res = res.max(3);
        let ext = bbox.extent();
        // No absolute floor: a design scaled by any factor gets the same grid, scaled.
        let longest = ext.iter().cloned().fold(0.0, f64::max);
        let longest = if longest > 0.0 {
            longest
        } else {
            f64::MIN_POSITIVE
        };
        let voxel_size = longest / f64::from(res - 2);
        let dims: [u32; 3] = std::array::from_fn(|k| {
            let inner = (ext[k] / voxel_size - 1e-9).ceil().max(1.0) as u32;
            inner + 2
        });
        let origin = std::array::from_fn(|k| {
            let centre = 0.5 * (bbox.min[k] + bbox.max[k]);
            centre - 0.5 * f64::from(dims[k]) * voxel_size
        });
        VoxelGrid {
            origin,
            voxel_size,
            dims,
        }
    }

    pub fn total(&self) -> u64 {
        self.dims.iter().map(|&d| u64::from(d)).product()
    }

    pub fn centre(&self, i: u32, j: u32, k: u32) -> Vec3 {
        Vec3::new(
            self.origin[0] + (f64::from(i) + 0.5) * self.voxel_size,
            self.origin[1] + (f64::from(j) + 0.5) * self.voxel_size,
            self.origin[2] + (f64::from(k) + 0.5) * self.voxel_size,
        )
    }

    pub fn bounds(&self) -> Aabb {
        Aabb {
            min: self.origin,
            max: std::array::from_fn(|k| {
                self.origin[k] + f64::from(self.dims[k]) * self.voxel_size
            }),
        }
    }

    /// Whether voxel (i, j, k) is in the outermost layer.
    pub fn on_boundary(&self, i: u32, j: u32, k: u32) -> bool {
        i == 0
            || j == 0
            || k == 0
            || i + 1 == self.dims[0]
            || j + 1 == self.dims[1]
            || k + 1 == self.dims[2]
    }

    /// The same voxels with `layers` more layers on every side (used when the outer layer of a
    /// grid was not empty).
    pub fn grown(&self, layers: u32) -> VoxelGrid {
        VoxelGrid {
            origin: std::array::from_fn(|k| self.origin[k] - f64::from(layers) * self.voxel_size),
            voxel_size: self.voxel_size,
            dims: self.dims.map(|d| d + 2 * layers),
        }
    }
}

/// A general lattice of sample points for field mode: point (i, j, k) is
/// origin + i·step[0] + j·step[1] + k·step[2]. A z slice of `px × px` pixels is one with dims
/// [px, px, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SampleGrid {
    pub origin: [f64; 3],
    pub steps: [[f64; 3]; 3],
    pub dims: [u32; 3],
}

impl SampleGrid {
    pub fn point(&self, i: u32, j: u32, k: u32) -> Vec3 {
        let idx = [f64::from(i), f64::from(j), f64::from(k)];
        Vec3::from_fn(|c, _| {
            self.origin[c] + (0..3).map(|a| idx[a] * self.steps[a][c]).sum::<f64>()
        })
    }
    pub fn total(&self) -> u64 {
        self.dims.iter().map(|&d| u64::from(d)).product()
    }
    /// The voxel centres of a voxel grid as a sample grid.
    pub fn from_voxels(g: &VoxelGrid) -> SampleGrid {
        let h = g.voxel_size;
        SampleGrid {
            origin: g.origin.map(|o| o + 0.5 * h),
            steps: [[h, 0.0, 0.0], [0.0, h, 0.0], [0.0, 0.0, h]],
            dims: g.dims,
        }
    }
}

/// How a rendered lattice's third axis is combined into one pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Through {
    /// No third axis: the lattice is one slice.
    Slice,
    /// The best 1/κ along it (`field_max_z`).
    Best,
    /// Feasible only where every point along it is, with the worst 1/κ (`field_min_z`).
    AllFeasible,
}
