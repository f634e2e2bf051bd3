//! The sub-voxel test behind the error estimates (`metrics::Errors`): for a voxel that the near
//! test of the limb checks flags ([`NearTest`]), how many of its eight sub-points are feasible.
//! Read it beside `sub_voxel_fraction` in `shaders/puu3.wgsl`, its f32 twin.
//!
//! A flagged voxel gets the flagged constraints' surfaces as planes (first-order distance and
//! normal at the centre); a sub-point clearly on one side of each is decided by them, and only
//! the sub-points within a margin of a surface are tested exactly. So a voxel costs about one
//! plain test more, not eight.

use crate::kinematics::{feasible_link_dirs, leg_terms, limb_near_all, NearTest, Puu3, Vec3};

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

/// Near the reach cylinder (l_i0·d_i0 = √disc/l → 0) the stroke and cone surfaces bend like
/// 1/(l·c³), so that their tangent planes and first-order distances no longer hold over a voxel:
/// where disc < this many h·l, a limb's stroke and cone constraints are always flagged, never
/// judged beyond reach, and its sub-points are tested exactly.
pub const CURVED_REACH: f64 = 5.0;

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

/// A constraint's surface near a voxel, to first order: the signed distance of the centre from
/// it (positive on the feasible side) and the unit normal pointing to the feasible side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    pub distance: f64,
    pub normal: Vec3,
}

/// The surfaces of the constraints flagged in `near` (bits as in
/// [`crate::kinematics::limb_check_near`]) as planes, from the gradients in closed form: the reach
/// cylinder's distance is l − |L_⊥| with normal −L_⊥/|L_⊥|; a stroke limit's distance is its
/// slack times |l_i0·d_i0| = √disc/l, with normal ±l_i0; a cone test g = sin η − |n·l_i0| has
/// ∇g = −sign(n·l_i0)(n − k l_i0)/l, k = (n·d_i0)/(l_i0·d_i0). `complete` is false when a limb
/// cannot reach p: its stroke and cone surfaces are then unknown, so a sub-point across its reach
/// surface must be tested.
pub struct NearSurfaces {
    pub surfaces: [Surface; 15],
    pub count: usize,
    pub complete: bool,
}

pub fn flagged_surfaces(m: &Puu3, p: &Vec3, near: u32, h: f64) -> NearSurfaces {
    let mut out = NearSurfaces {
        surfaces: [Surface {
            distance: 0.0,
            normal: Vec3::zeros(),
        }; 15],
        count: 0,
        complete: true,
    };
    for (i, limb) in m.limbs.iter().enumerate() {
        let bits = (near >> (5 * i)) & 31;
        if bits == 0 {
            continue;
        }
        let mut push = |distance: f64, normal: Vec3| {
            out.surfaces[out.count] = Surface { distance, normal };
            out.count += 1;
        };
        let (leg, along, disc) = leg_terms(m, limb, p);
        // Where the surfaces bend too much for their planes, every sub-point is tested.
        if disc < CURVED_REACH * h * m.link {
            out.complete = false;
            out.count = 0;
            return out;
        }
        if bits & 1 != 0 {
            let perp = leg - along * limb.rail_dir;
            let norm = perp.norm();
            if norm > 0.0 {
                push(m.link - norm, -perp / norm);
            }
        }
        // Unreachable, on the reach surface, or NaN.
        if disc.is_nan() || disc <= 0.0 {
            out.complete = false;
            continue;
        }
        if bits & !1 == 0 {
            continue;
        }
        let root = disc.sqrt();
        let d = along - limb.branch * root;
        let c = root * m.inv_link;
        let dir = (leg - d * limb.rail_dir) * m.inv_link;
        // l_i0·d_i0 = (d_i0·L − d)/l = σ√disc/l; d grows along σ·l_i0.
        let c_signed = limb.branch * c;
        let toward_d = dir * limb.branch;
        if bits & 2 != 0 {
            push((d + m.half_stroke) * c, toward_d);
        }
        if bits & 4 != 0 {
            push((m.half_stroke - d) * c, -toward_d);
        }
        for (bit, n) in [(8, &limb.cone_normal1), (16, &limb.cone_normal2)] {
            if bits & bit == 0 {
                continue;
            }
            let nd = n.dot(&dir);
            let k = n.dot(&limb.rail_dir) / c_signed;
            let grad = n - k * dir;
            let norm = grad.norm();
            if norm > 0.0 {
                let g = m.sin_cone - nd.abs();
                push(g * m.link / norm, -nd.signum() * grad / norm);
            } else {
                out.complete = false;
            }
        }
    }
    out
}

/// The share of the voxel of edge h centred at p that lies in the workspace, from its eight
/// sub-points: the feasible ones over 8. `near` holds the constraints the centre's test flagged
/// and `centre_feasible` its result; for a failing centre, whose test stopped at the failure, the
/// rest are tested first ([`limb_near_all`]). Each sub-point clearly on the feasible side of every
/// flagged surface is feasible, one clearly beyond any is not, and only the rest (within
/// [`SUB_POINT_MARGIN`] of a plane, where its curvature could mislead) are tested exactly.
/// With `mirror`, the share of the voxel's mirror twin's sub-points (see [`sub_offset_mirrored`]).
pub fn sub_voxel_fraction(
    m: &Puu3,
    p: &Vec3,
    t: &NearTest,
    near: u32,
    centre_feasible: bool,
    mirror: bool,
) -> f64 {
    match flagged_planes(m, p, t, near, centre_feasible) {
        Some(planes) => planes_share(m, p, t, &planes, mirror),
        None => 0.0,
    }
}

/// [`sub_voxel_fraction`] of the voxel's own sub-points and, with `twin`, of its mirror twin's
/// (else the second is the first): the near test of the other constraints and the surfaces'
/// planes, which depend only on the centre, are found once for both.
pub fn sub_voxel_fractions(
    m: &Puu3,
    p: &Vec3,
    t: &NearTest,
    near: u32,
    centre_feasible: bool,
    twin: bool,
) -> (f64, f64) {
    match flagged_planes(m, p, t, near, centre_feasible) {
        Some(planes) => {
            let own = planes_share(m, p, t, &planes, false);
            let other = if twin {
                planes_share(m, p, t, &planes, true)
            } else {
                own
            };
            (own, other)
        }
        None => (0.0, 0.0),
    }
}

/// The planes of every constraint whose surface is within the sub-points' reach, or None when
/// some constraint is violated beyond reach (every sub-point fails it). A failing centre's test
/// stopped at its failure: the limbs before the failing one passed, and their flags in `near`
/// are already those of [`limb_near_all`]; the failing limb and those after it are tested now.
fn flagged_planes(
    m: &Puu3,
    p: &Vec3,
    t: &NearTest,
    near: u32,
    centre_feasible: bool,
) -> Option<NearSurfaces> {
    let near = if centre_feasible {
        near
    } else {
        // The failing constraint's bit is the highest set (FAR_FAILURE is not, by the caller).
        let failing_limb = ((31 - near.leading_zeros()) / 5) as usize;
        let mut all = near & ((1 << (5 * failing_limb)) - 1);
        for (i, limb) in m.limbs.iter().enumerate().skip(failing_limb) {
            all |= limb_near_all(m, limb, p, t)? << (5 * i);
        }
        all
    };
    Some(flagged_surfaces(m, p, near, t.h))
}

/// The share of the sub-points (with `mirror`, the twin's) that pass, decided by the planes
/// where they are clear of them: a sub-point beyond some plane by more than the margin fails,
/// one inside every plane by more than it passes (where the planes are complete), and the rest
/// are tested exactly. Each plane is taken at the eight sub-points at once.
fn planes_share(m: &Puu3, p: &Vec3, t: &NearTest, planes: &NearSurfaces, mirror: bool) -> f64 {
    let margin = SUB_POINT_MARGIN * t.h;
    let side = usize::from(mirror);
    let (ox, oy, oz) = (&t.offsets.x[side], &t.offsets.y[side], &t.offsets.z[side]);
    let mut beyond = [false; 8];
    let mut clear = [true; 8];
    for s in &planes.surfaces[..planes.count] {
        let n = s.normal;
        for c in 0..8 {
            // s.distance + n·offset, in the order of `Vec3::dot`.
            let v = s.distance + (n.x * ox[c] + n.y * oy[c] + n.z * oz[c]);
            beyond[c] |= v < -margin;
            clear[c] &= v > margin;
        }
    }
    let feasible = (0..8)
        .filter(|&c| {
            !beyond[c]
                && ((clear[c] && planes.complete)
                    || feasible_link_dirs(m, &(p + t.offsets.get(c, mirror))).is_ok())
        })
        .count();
    feasible as f64 / 8.0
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

/// [`sub_voxel_fraction`] with every sub-point tested: the reference it must agree with.
pub fn sub_voxel_fraction_exact(m: &Puu3, p: &Vec3, h: f64) -> f64 {
    sub_point_share(p, h, false, |q| feasible_link_dirs(m, q).is_ok())
}
