//! The box that contains a 3-PUU design's workspace.
//!
//! The box is provable, not sampled: every feasible p satisfies p = e_i(d_i) + l·l_i0 for each limb,
//! with d_i within the stroke and l_i0 inside the limb's cone set U_i = {u : |u|=1, |u·n_i1| ≤ sin η,
//! |u·n_i2| ≤ sin η, σ_i u·d_i0 ≥ 0} (the last from the IK root on branch σ_i:
//! l_i0·d_i0 = σ_i sqrt(disc)/l).
//! So p_k ≤ max_d e_i(d)_k + l·max_{u∈U_i} u_k for every limb i and axis k; the box is the
//! intersection of the three limbs' boxes. For η ≤ 45° the support function of U_i is exact (see
//! [`cone_support`]), so the box is tight up to how the three limbs' sets intersect; above 45° the
//! corner candidates are not unit vectors and it is an upper bound, still valid but looser.

use super::kinematics::{Limb, Puu3, Vec3};
use crate::workspace::Aabb;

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
