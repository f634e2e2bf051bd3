//! The sub-voxel test behind the error estimates (`metrics::Errors`): for a voxel that the near
//! test of the limb checks flags ([`NearTest`]), how many of its eight sub-points are feasible.
//! Read it beside `sub_voxel_fraction` in `shaders/puu3.wgsl`, its f32 twin.
//!
//! A flagged voxel gets the flagged constraints' surfaces as planes (first-order distance and
//! normal at the centre); a sub-point clearly on one side of each is decided by them, and only
//! the sub-points within a margin of a surface are tested exactly. So a voxel costs about one
//! plain test more, not eight.

use crate::mechanism::puu3::kinematics::{
    feasible_link_dirs, feasible_link_dirs_failing_limb, inverse_condition_unconstrained,
    leg_terms, limb_check_near, limb_near_all, scaled_jacobian_rows, NearTest, Puu3, Vec3,
};
// The sub-point geometry, shared by every mechanism (and its 3-PUU-specific constant), at the
// paths they have always had.
pub use crate::mechanism::puu3::kinematics::CURVED_REACH;
pub use crate::subpoints::*;

/// A constraint's surface near a voxel, to first order: the signed distance of the centre from
/// it (positive on the feasible side) and the unit normal pointing to the feasible side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    pub distance: f64,
    pub normal: Vec3,
}

/// The surfaces of the constraints flagged in `near` (bits as in
/// [`crate::mechanism::puu3::kinematics::limb_check_near`]) as planes, from the gradients in closed form: the reach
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

/// [`sub_voxel_fraction`] with every sub-point tested: the reference it must agree with.
pub fn sub_voxel_fraction_exact(m: &Puu3, p: &Vec3, h: f64) -> f64 {
    sub_point_share(p, h, false, |q| feasible_link_dirs(m, q).is_ok())
}

/// The 3-PUU's voxel test for the CPU evaluator (here beside its sub-voxel test, so that the
/// model in `mechanism::puu3::kinematics` depends on neither): `feasible_link_dirs_near`; the rows are the
/// link directions.
impl crate::kernel::VoxelKernel for Puu3 {
    type Near = NearTest;
    type Rows = [Vec3; 3];

    fn near_test(&self, h: f64) -> NearTest {
        NearTest::new(self, h)
    }
    #[inline(always)]
    fn check<const NEAR: bool>(
        &self,
        p: &Vec3,
        t: &NearTest,
        near: &mut u32,
    ) -> Result<[Vec3; 3], crate::kernel::Failure> {
        let (leg, along, disc) = leg_terms(self, &self.limbs[0], p);
        let first = (leg, along, disc, disc.max(0.0).sqrt());
        feasible_link_dirs_failing_limb::<NEAR>(self, p, first, t, near).map_err(|(r, k)| {
            crate::kernel::Failure {
                code: r as u8,
                limb: k as u8,
            }
        })
    }
    #[inline(always)]
    fn feasible_inverse_conditions(&self, points: &[Vec3], emit: impl FnMut(f64)) {
        crate::condition::inverse_conditions_in_lanes(self, points, emit)
    }
    fn limb_code(&self, p: &Vec3, limb: usize) -> u8 {
        let l = &self.limbs[limb];
        let (leg, along, disc) = leg_terms(self, l, p);
        let root = disc.max(0.0).sqrt();
        match limb_check_near::<false>(self, l, &leg, along, disc, root, &NearTest::NONE, 0, &mut 0)
        {
            Ok(_) => 0,
            Err(r) => r as u8,
        }
    }
    #[inline(always)]
    fn scaled_rows(&self, rows: &[Vec3; 3]) -> [Vec3; 3] {
        scaled_jacobian_rows(self, rows)
    }
    fn sub_voxel_fractions(
        &self,
        p: &Vec3,
        t: &NearTest,
        near: u32,
        feasible: bool,
        twin: bool,
    ) -> (f64, f64) {
        sub_voxel_fractions(self, p, t, near, feasible, twin)
    }
    fn inverse_condition_unconstrained(&self, p: &Vec3) -> f64 {
        inverse_condition_unconstrained(self, p)
    }
    #[inline(always)]
    fn settle_cell(
        &self,
        centre: &Vec3,
        radius: f64,
    ) -> Option<Result<(), crate::kernel::Failure>> {
        crate::mechanism::puu3::cell::settle_cell(self, centre, radius)
    }
    #[inline(always)]
    fn settle_limb(&self, centre: &Vec3, radius: f64, limb: usize) -> Option<u8> {
        crate::mechanism::puu3::cell::settle_limb(self, &self.limbs[limb], centre, radius)
    }
}
