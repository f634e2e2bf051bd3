//! The box that contains a design's workspace, and the voxel grids laid over it.
//!
//! The box is provable, not sampled: every feasible p satisfies p = e_i(d_i) + l·l_i0 for each limb,
//! with d_i within the stroke and l_i0 inside the limb's cone set U_i = {u : |u|=1, |u·n_i1| ≤ sin η,
//! |u·n_i2| ≤ sin η, σ_i u·d_i0 ≥ 0} (the last from the IK root on branch σ_i:
//! l_i0·d_i0 = σ_i sqrt(disc)/l).
//! So p_k ≤ max_d e_i(d)_k + l·max_{u∈U_i} u_k for every limb i and axis k; the box is the
//! intersection of the three limbs' boxes. For η ≤ 45° the support function of U_i is exact (see
//! [`cone_support`]), so the box is tight up to how the three limbs' sets intersect; above 45° the
//! corner candidates are not unit vectors and it is an upper bound, still valid but looser.

use crate::kinematics::{Limb, Puu3, Vec3};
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

/// max of dir·u over the cone set of a limb (the unit vectors around h with |u·n1|, |u·n2| ≤ s),
/// restricted to the hemisphere u·h ≥ 0. The set is a spherical quadrilateral bounded by four
/// small-circle arcs, so the maximum of a linear function is at dir itself (if inside), on one arc
/// (u in the plane of dir and that arc's normal), or at a corner.
pub fn cone_support(limb: &Limb, sin_cone: f64, dir: &Vec3) -> f64 {
    let (n1, n2, h) = (limb.cone_normal1, limb.cone_normal2, limb.home_dir);
    let s = sin_cone;
    let inside = |u: &Vec3| {
        u.dot(&n1).abs() <= s * (1.0 + 1e-12)
            && u.dot(&n2).abs() <= s * (1.0 + 1e-12)
            && u.dot(&h) >= -1e-12
    };
    let mut best = f64::NEG_INFINITY;
    let mut consider = |u: Vec3| {
        if inside(&u) {
            best = best.max(dir.dot(&u));
        }
    };
    consider(*dir);
    let c_side = (1.0 - s * s).max(0.0).sqrt();
    for n in [n1, n2] {
        let proj = dir - dir.dot(&n) * n;
        if proj.norm() > 1e-12 {
            let w = proj.normalize();
            for sign in [-1.0, 1.0] {
                consider(sign * s * n + c_side * w);
            }
        }
    }
    let c_corner = (1.0 - 2.0 * s * s).max(0.0).sqrt();
    for s1 in [-1.0, 1.0] {
        for s2 in [-1.0, 1.0] {
            consider(s1 * s * n1 + s2 * s * n2 + c_corner * h);
        }
    }
    best
}

/// The provable workspace box of a design, or None when the workspace is empty for certain (home
/// pose not assembled, or the limbs' boxes do not intersect).
pub fn workspace_box(m: &Puu3) -> Option<Aabb> {
    m.home?;
    let mut b = Aabb {
        min: [f64::NEG_INFINITY; 3],
        max: [f64::INFINITY; 3],
    };
    for limb in &m.limbs {
        // The −h half of the cone set is reachable only if some u in it has σ u·d_i0 ≥ 0, that
        // is if the +h half has a u with u·(−σ d_i0) ≥ 0.
        let mirror = cone_support(limb, m.sin_cone, &(-limb.branch * limb.rail_dir)) >= 0.0;
        for k in 0..3 {
            let mut axis = Vec3::zeros();
            axis[k] = 1.0;
            let mut up = cone_support(limb, m.sin_cone, &axis);
            let mut down = cone_support(limb, m.sin_cone, &-axis);
            if mirror {
                // Support of −U in direction x is the support of U in direction −x.
                up = up.max(down);
                down = up;
            }
            let centre = limb.rail_offset[k];
            let slide = m.half_stroke * limb.rail_dir[k].abs();
            b.max[k] = b.max[k].min(centre + slide + m.link * up);
            b.min[k] = b.min[k].max(centre - slide - m.link * down);
        }
    }
    (!b.is_empty()).then_some(b)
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
/// grid file's `res`.
pub fn check_resolution(v: u32) -> Result<u32, String> {
    if RESOLUTION_RANGE.contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{v} is out of range: res must be {}..={}",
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
