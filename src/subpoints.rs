//! Where a voxel's sub-points lie, for every mechanism: the eight points of a voxel's 2 × 2 × 2
//! sub-voxels (shifted, see [`SUB_POINT_SHIFT`]) whose share of feasible ones turns a voxel count
//! into that of a lattice twice as fine (the error estimates, `metrics::Errors`), and how far
//! they reach from the centre. Read it beside `shaders/common.wgsl`, its f32 twin. Each
//! mechanism's sub-voxel test (`mechanism::puu3::subvoxel` for the 3-PUU, `mechanism::rotary_delta`) is
//! built on it.

use crate::geometry::Vec3;

/// The sub-points' shift from the centres of the voxel's 2 × 2 × 2 sub-voxels (±1/4 of a voxel
/// edge): (±0.071, 0.125, ±0.029), the x and z shifts + for the four sub-points of even parity
/// and − for the four of odd parity.
///
/// Why shifted: the grids dexmap lays are mirror symmetric in y, like the workspaces of θ = 0
/// designs, whose creases lie in the plane y = 0; a voxel count errs alike on every lattice with
/// that symmetry (a crease is missed or hit by all of them), by an error that falls only like h.
/// The y shift of a quarter of a sub-voxel puts the sub-points at every eighth of a voxel across
/// that plane; the opposite x and z shifts break the remaining symmetry while keeping the mean
/// sub-point at the centre, so that the estimate of GDI, which weights the shares by 1/κ, gains no
/// first-order bias from them (nor from the y shift, by the mirror symmetry, where there is one).
pub const SUB_POINT_SHIFT: [f64; 3] = [0.071, 0.125, 0.029];

/// How far (in voxel edges) a surface may bend away from its tangent plane over the reach of the
/// sub-points before the plane misjudges a sub-point: those closer than this to a surface's plane
/// are tested exactly, and the near test adds it to the reach.
pub const SUB_POINT_MARGIN: f64 = 0.05;

/// The farthest any sub-point lies from its voxel's centre, |(1/4, 1/4, 1/4) + shift| = 0.567
/// voxel edges, with the margin: the reach of the near test where it has no normal.
pub const SUB_POINT_REACH: f64 = 0.62;

/// The offset of sub-point `c` (0..8; bit 0: +x, bit 1: +y, bit 2: +z), in voxel edges.
#[inline]
pub fn sub_offset(c: usize) -> Vec3 {
    let parity = if (c ^ (c >> 1) ^ (c >> 2)) & 1 == 0 {
        1.0
    } else {
        -1.0
    };
    let quarter = |bit: usize| if c >> bit & 1 == 0 { -0.25 } else { 0.25 };
    Vec3::new(
        quarter(0) + parity * SUB_POINT_SHIFT[0],
        quarter(1) + SUB_POINT_SHIFT[1],
        quarter(2) + parity * SUB_POINT_SHIFT[2],
    )
}

/// Sub-point `c` of the voxel of edge h centred at p.
#[inline]
pub fn sub_point(p: &Vec3, h: f64, c: usize) -> Vec3 {
    p + sub_offset(c) * h
}

/// The offset of sub-point `c`, or with `mirror` that of the mirror voxel's sub-point `c`
/// brought back by y → −y (the y component negated): what a voxel evaluated for itself and its
/// mirror twin (`crate::symmetry`) tests for the twin, whose sub-points are not the mirror
/// images of its own (the y shift is there to break that symmetry).
#[inline]
pub fn sub_offset_mirrored(c: usize, mirror: bool) -> Vec3 {
    let mut o = sub_offset(c);
    if mirror {
        o.y = -o.y;
    }
    o
}

/// The eight sub-points' offsets for a voxel edge h (`sub_offset_mirrored(c, mirror) * h`), by
/// component, for the voxel's own sub-points (`[0]`) and its mirror twin's (`[1]`): found once
/// per grid rather than per voxel, and laid out so that a plane's eight values vectorise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubOffsets {
    pub x: [[f64; 8]; 2],
    pub y: [[f64; 8]; 2],
    pub z: [[f64; 8]; 2],
}

impl SubOffsets {
    pub const ZERO: SubOffsets = SubOffsets {
        x: [[0.0; 8]; 2],
        y: [[0.0; 8]; 2],
        z: [[0.0; 8]; 2],
    };

    pub fn new(h: f64) -> SubOffsets {
        let mut out = SubOffsets::ZERO;
        for mirror in [false, true] {
            for c in 0..8 {
                let o = sub_offset_mirrored(c, mirror) * h;
                let m = usize::from(mirror);
                (out.x[m][c], out.y[m][c], out.z[m][c]) = (o.x, o.y, o.z);
            }
        }
        out
    }

    /// Sub-point c's offset (the twin's with `mirror`).
    #[inline(always)]
    pub fn get(&self, c: usize, mirror: bool) -> Vec3 {
        let m = usize::from(mirror);
        Vec3::new(self.x[m][c], self.y[m][c], self.z[m][c])
    }

    /// [`sub_point_share`] of the voxel at p (of the edge these offsets are for).
    #[inline]
    pub fn share(&self, p: &Vec3, mirror: bool, pass: impl Fn(&Vec3) -> bool) -> f64 {
        (0..8).filter(|&c| pass(&(p + self.get(c, mirror)))).count() as f64 / 8.0
    }
}

/// A bound on how far the sub-points reach along a unit normal n (in voxel edges), with the
/// margin: max over c of |n·offset(c)| ≤ |n|₁/4 + Σ shift_k |n_k|.
#[inline(always)]
pub fn reach_along(n: &Vec3) -> f64 {
    0.25 * (n.x.abs() + n.y.abs() + n.z.abs())
        + SUB_POINT_SHIFT[0] * n.x.abs()
        + SUB_POINT_SHIFT[1] * n.y.abs()
        + SUB_POINT_SHIFT[2] * n.z.abs()
        + SUB_POINT_MARGIN
}

/// The share of the eight sub-points of the voxel of edge h at p that pass `feasible`: the
/// exact share, for any mechanism.
pub fn sub_voxel_fraction_exact_by(p: &Vec3, h: f64, feasible: impl Fn(&Vec3) -> bool) -> f64 {
    sub_point_share(p, h, false, feasible)
}

/// The share of the eight sub-points (with `mirror`, of the mirror twin's, brought back: see
/// [`sub_offset_mirrored`]) of the voxel of edge h at p that pass `pass`.
pub fn sub_point_share(p: &Vec3, h: f64, mirror: bool, pass: impl Fn(&Vec3) -> bool) -> f64 {
    (0..8)
        .filter(|&c| pass(&(p + sub_offset_mirrored(c, mirror) * h)))
        .count() as f64
        / 8.0
}
