//! The rotary delta's sub-voxel test behind the error estimates (`metrics::Errors`): for a
//! voxel the near test flags ([`DeltaNear`]), the share of its eight sub-points that are
//! feasible; and its [`crate::kernel::VoxelKernel`], the per-point test, near test and share as
//! the CPU voxel loop takes them. Read it beside `sub_voxel_fraction` in
//! `shaders/rotary_delta.wgsl`, its f32 twin.

use super::cell;
use super::kinematics::{
    feasible_forearms, feasible_forearms_failing, inverse_condition_unconstrained, limb_check_near,
    limb_near_bits, limb_pose, loop_terms, mode_near, scaled_jacobian_rows, working_mode,
    DeltaNear, RotaryDelta, MODE_BIT,
};
use crate::geometry::Vec3;

/// The ball-joint bits of every limb in a near mask.
const BALL_BITS: u32 = 0b1000 | 0b1000 << 5 | 0b1000 << 10;

/// Whether some constraint of some limb is violated at p beyond the sub-points' reach (then
/// every sub-point violates it too), whatever the order: the quick answer for most flagged
/// voxels outside the workspace, which fail one limb near its surface and another far from
/// its own.
pub fn violated_beyond_reach(m: &RotaryDelta, p: &Vec3, t: &DeltaNear) -> bool {
    flagged_limbs(m, p, t).is_none()
}

/// The limbs (bit i for limb i) with some constraint whose surface may be within the
/// sub-points' reach of p, every constraint tested whatever the order, and bit 3 where the
/// assembly mode may change there ([`MODE_LIMBS`]); or None when a constraint is violated
/// beyond reach ([`violated_beyond_reach`]). A limb left out satisfies its constraints at every
/// sub-point; without bit 3, so does the mode.
fn flagged_limbs(m: &RotaryDelta, p: &Vec3, t: &DeltaNear) -> Option<u32> {
    let mut limbs = 0;
    let mut poses = [(Vec3::zeros(), 0.0); 3];
    // Where some limb cannot reach p its mode is unknown there: tested at the sub-points.
    let mut reached = true;
    for (i, limb) in m.limbs.iter().enumerate() {
        let (w, a, b, c, disc) = loop_terms(m, limb, p);
        if disc.is_nan() || disc < 0.0 || a * a + b * b == 0.0 {
            if limb_near_bits(m, limb, p, (&w, a, b), None, t, 1) == 0 {
                return None;
            }
            limbs |= 1 << i;
            reached = false;
            continue;
        }
        let pose = limb_pose(m, limb, &w, a, b, c, disc);
        poses[i] = (pose.forearm_dir, pose.c);
        let bits = limb_near_bits(
            m,
            limb,
            p,
            (&w, a, b),
            Some((pose.pseudo, pose.c)),
            t,
            0b11111,
        );
        // An angle limit's flags include the branch plane's.
        if (pose.pseudo < m.pseudo_min && bits & 0b10010 == 0)
            || (pose.pseudo > m.pseudo_max && bits & 0b10100 == 0)
            || (p.dot(&limb.tangent).abs() > m.ball_reach && bits & 0b1000 == 0)
        {
            return None;
        }
        limbs |= u32::from(bits != 0) << i;
    }
    if !reached {
        return Some(limbs | MODE_LIMBS);
    }
    let (mode, det, tilt) = working_mode([&poses[0].0, &poses[1].0, &poses[2].0]);
    if mode_near(m, &poses, (det, tilt), p.z, t.reach) {
        Some(limbs | MODE_LIMBS)
    } else if mode < 0.0 {
        Some(limbs)
    } else {
        None
    }
}

/// The bit of [`flagged_limbs`] and [`tested_limbs`] that asks for the assembly mode to be
/// tested at the sub-points.
const MODE_LIMBS: u32 = 1 << 3;

/// The share of a flagged voxel's eight sub-points that are feasible. The surfaces are not
/// planes, so every sub-point is tested (a flagged voxel costs eight tests) on the limbs whose
/// constraints may change across the voxel, after the quick test of an infeasible centre for a
/// constraint violated beyond reach.
pub fn sub_voxel_fraction(
    m: &RotaryDelta,
    p: &Vec3,
    t: &DeltaNear,
    near: u32,
    centre_feasible: bool,
    mirror: bool,
) -> f64 {
    match tested_limbs(m, p, t, near, centre_feasible) {
        Some(limbs) => sub_voxel_fraction_of(m, p, t, near, centre_feasible, limbs, mirror),
        None => 0.0,
    }
}

/// The limbs a flagged voxel's sub-points are tested on (bit i for limb i), or None when they
/// all fail. A feasible centre's test flagged every limb's constraints that may be within the
/// sub-points' reach; a failing centre's stopped at its failure, so its limbs are found anew.
fn tested_limbs(
    m: &RotaryDelta,
    p: &Vec3,
    t: &DeltaNear,
    near: u32,
    centre_feasible: bool,
) -> Option<u32> {
    if centre_feasible {
        let mode = if near & MODE_BIT != 0 { MODE_LIMBS } else { 0 };
        Some((0..3).fold(mode, |limbs, i| {
            limbs | u32::from(near >> (5 * i) & 31 != 0) << i
        }))
    } else {
        flagged_limbs(m, p, t)
    }
}

/// [`sub_voxel_fraction`] with the limbs to test known.
fn sub_voxel_fraction_of(
    m: &RotaryDelta,
    p: &Vec3,
    t: &DeltaNear,
    near: u32,
    centre_feasible: bool,
    limbs: u32,
    mirror: bool,
) -> f64 {
    // A feasible voxel near the ball joints' planes only: they are exact planes (p·t_i), so
    // they decide every sub-point.
    if centre_feasible && near & !BALL_BITS == 0 {
        return t.offsets.share(p, mirror, |q| {
            m.limbs
                .iter()
                .all(|l| q.dot(&l.tangent).abs() <= m.ball_reach)
        });
    }
    // Where the mode is to be tested, the whole point test (every limb's IK serves the mode's
    // test too); else the flagged limbs only.
    if limbs & MODE_LIMBS != 0 {
        return t
            .offsets
            .share(p, mirror, |q| feasible_forearms(m, q).is_ok());
    }
    t.offsets.share(p, mirror, |q| {
        m.limbs.iter().enumerate().all(|(i, limb)| {
            limbs >> i & 1 == 0
                || limb_check_near::<false>(m, limb, q, &DeltaNear::NONE, 0, &mut 0).is_ok()
        })
    })
}

/// The rotary delta's voxel test for the CPU evaluator; the rows are (f_i, c_i).
impl crate::kernel::VoxelKernel for RotaryDelta {
    type Near = DeltaNear;
    type Rows = [(Vec3, f64); 3];

    fn near_test(&self, h: f64) -> DeltaNear {
        DeltaNear::new(self, h)
    }
    #[inline(always)]
    fn check<const NEAR: bool>(
        &self,
        p: &Vec3,
        t: &DeltaNear,
        near: &mut u32,
    ) -> Result<[(Vec3, f64); 3], crate::kernel::Failure> {
        feasible_forearms_failing::<NEAR>(self, p, t, near).map_err(|(code, limb)| {
            crate::kernel::Failure {
                code,
                limb: limb as u8,
            }
        })
    }
    #[inline(always)]
    fn feasible_inverse_conditions(&self, points: &[Vec3], emit: impl FnMut(f64)) {
        crate::condition::inverse_conditions_in_lanes(self, points, emit)
    }
    fn limb_code(&self, p: &Vec3, limb: usize) -> u8 {
        match limb_check_near::<false>(self, &self.limbs[limb], p, &DeltaNear::NONE, 0, &mut 0) {
            Ok(_) => 0,
            Err(code) => code,
        }
    }
    #[inline(always)]
    fn scaled_rows(&self, rows: &[(Vec3, f64); 3]) -> [Vec3; 3] {
        scaled_jacobian_rows(rows)
    }
    fn sub_voxel_fractions(
        &self,
        p: &Vec3,
        t: &DeltaNear,
        near: u32,
        feasible: bool,
        twin: bool,
    ) -> (f64, f64) {
        // The limbs to test depend only on the centre: found once for both shares.
        let Some(limbs) = tested_limbs(self, p, t, near, feasible) else {
            return (0.0, 0.0);
        };
        let share = |mirror| sub_voxel_fraction_of(self, p, t, near, feasible, limbs, mirror);
        let own = share(false);
        (own, if twin { share(true) } else { own })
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
        cell::settle_cell(self, centre, radius)
    }
    #[inline(always)]
    fn settle_limb(&self, centre: &Vec3, radius: f64, limb: usize) -> Option<u8> {
        cell::settle_limb(self, limb, centre, radius)
    }
}
