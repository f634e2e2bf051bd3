//! The rotary delta's cell test for the hierarchical evaluator (`crate::hierarchy`): whether
//! every point of a ball gets the same verdict from the per-point test
//! ([`super::kinematics::feasible_forearms`]), limb by limb ([`settle_delta_limb`]: reach,
//! angle limits, ball joint) and then the assembly mode ([`settle_delta_mode`]), each bound
//! exact or Lipschitz over the ball with a margin that covers the test's f64 rounding.

use super::kinematics::{
    limb_pose, loop_terms, working_mode, DeltaLimb, RotaryDelta, ANGLE_HIGH, ANGLE_LOW, BALL_JOINT,
    NO_IK, UPPER_MODE,
};
use crate::geometry::Vec3;

/// The relative margin by which every bound of the cell test must clear a limit before a cell
/// is settled: of a limb's length scale S = L + ℓ + |w_i| + r for the lengths, and times S/L
/// for the angles (radians) and the mode's unit-free terms, whose rounding grows like S/L.
/// Far above f64's rounding of the per-point test where the test settles at all: it needs the
/// arm plane's distance ρ and the root √(ρ² − C²) to stay above [`CELL_ROOT_FLOOR`] of S,
/// below which the angle's rounding grows like 1/ρ².
pub const CELL_TOLERANCE: f64 = 1e-7;

/// Below this share of a limb's scale, ρ or √(ρ² − C²) over a cell leaves it unsettled.
pub const CELL_ROOT_FLOOR: f64 = 1e-3;

/// What the cell test of one limb that passes all over a ball keeps for the assembly mode: the
/// forearm direction f_i and c_i at the centre, and how far f_i may move over the ball.
#[derive(Debug, Clone, Copy)]
struct CellLimb {
    forearm_dir: Vec3,
    moved: f64,
    /// The limb's margin for unit-free terms, [`CELL_TOLERANCE`]·S/L.
    unit_free_tol: f64,
}

/// The cell test of one rotary-delta limb (`VoxelKernel::settle_limb`): Ok(Some(kept)) where
/// every point within `radius` of `centre` passes the limb's constraints, Err(code) where
/// every such point fails with that first code, Ok(None) when not proven. The bounds, each
/// exact or a Lipschitz bound over the ball:
/// - reach: the distances d_min, d_max from w_i to the elbow circle are 1-Lipschitz (a
///   distance to a set, and the largest distance to it), and the limb reaches p iff
///   d_min ≤ ℓ ≤ d_max;
/// - the angle limits: on either side of the branch seam w_z = 0 (which the ball must not
///   meet) the working angle is a smooth root with |∇θ| = ℓ/(L√disc), and
///   disc = (ℓ² − d_min²)(d_max² − ℓ²)/(4L²), bounded below by d_min's and d_max's ranges;
/// - the ball joint: p·t_i is linear;
/// - for the mode, f_i = (w_i − L a_i(θ_i))/ℓ has df = (I − a_i' f_iᵀ/c_i)dp/ℓ (a_i' = ∂a_i/∂θ,
///   a_i'·f_i = c_i), whose norm is max(1, 1/|c_i|) = 1/|c_i| with c_i = √disc/ℓ: f_i moves by
///   at most r/√disc over the ball.
// Each "proven" branch needs a comparison that holds, so that a NaN leaves the cell open: the
// negated comparisons are meant.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
fn settle_delta_limb(
    m: &RotaryDelta,
    limb: &DeltaLimb,
    centre: &Vec3,
    radius: f64,
) -> Result<Option<CellLimb>, u8> {
    let (w, a, b, c, disc) = loop_terms(m, limb, centre);
    let (arm, forearm) = (m.arm, m.forearm);
    let scale = arm + forearm + w.norm() + radius;
    let tol = CELL_TOLERANCE * scale;
    let rho = (a * a + b * b).sqrt();
    let across = w.dot(&limb.tangent);
    let d_min = ((rho - arm) * (rho - arm) + across * across).sqrt();
    let d_max = ((rho + arm) * (rho + arm) + across * across).sqrt();
    if d_min - radius > forearm + tol || d_max + radius < forearm - tol {
        return Err(NO_IK);
    }
    let (near_hi, far_lo) = (d_min + radius, d_max - radius);
    if !(near_hi < forearm - tol && far_lo > forearm + tol) {
        return Ok(None);
    }
    // The seam w_z = −B = 0, where the working root jumps to its mirror image, must not meet
    // the ball; nor may ρ or the root be so small that the angle's rounding grows.
    let floor = CELL_ROOT_FLOOR * scale;
    let disc_lo =
        (forearm - near_hi) * (forearm + near_hi) * (far_lo - forearm) * (far_lo + forearm)
            / (4.0 * arm * arm);
    if !(b.abs() > radius + tol && rho - radius > floor && disc_lo > floor * floor && disc >= 0.0) {
        return Ok(None);
    }
    let root_lo = disc_lo.sqrt();
    let pose = limb_pose(m, limb, &w, a, b, c, disc);
    let angle = pose.angle();
    let spread = radius * forearm / (arm * root_lo);
    let angle_tol = CELL_TOLERANCE * scale / arm;
    let (lo, hi) = (angle - spread, angle + spread);
    if hi < m.angle_min - angle_tol {
        return Err(ANGLE_LOW);
    }
    if !(lo > m.angle_min + angle_tol) {
        return Ok(None);
    }
    if lo > m.angle_max + angle_tol {
        return Err(ANGLE_HIGH);
    }
    if !(hi < m.angle_max - angle_tol) {
        return Ok(None);
    }
    let t = centre.dot(&limb.tangent).abs();
    if t - radius > m.ball_reach + tol {
        return Err(BALL_JOINT);
    }
    if !(t + radius < m.ball_reach - tol) {
        return Ok(None);
    }
    Ok(Some(CellLimb {
        forearm_dir: pose.forearm_dir,
        moved: radius / root_lo,
        unit_free_tol: angle_tol,
    }))
}

/// Whether the assembly mode is the same all over a ball whose limbs all pass there: Some(true)
/// for the working mode, Some(false) for the upper, None when not proven. With each f_i a unit
/// vector moving by at most δ_i, det[f_1, f_2, f_3] moves by at most
/// Σ_i δ_i(|f_j × f_k| + δ_j + δ_k) (a sum of three determinants, each with one difference),
/// and the tilt ((f_1 − f_2) × (f_1 − f_3))_z by at most |Δa|(|b| + |Δb|) + |a||Δb| for
/// a = f_1 − f_2, b = f_1 − f_3; both must keep their signs.
#[inline(always)]
fn settle_delta_mode(limbs: &[CellLimb; 3]) -> Option<bool> {
    let b = mode_bounds(limbs);
    (b.det.abs() > b.det_moved && b.tilt.abs() > b.tilt_moved).then_some(b.mode < 0.0)
}

/// The assembly mode's terms at a ball's centre (det[f], the tilt, and their product, whose
/// sign is the mode) and how far det and the tilt may move over the ball, margins included.
#[derive(Debug, Clone, Copy)]
struct ModeBounds {
    mode: f64,
    det: f64,
    det_moved: f64,
    tilt: f64,
    tilt_moved: f64,
}

/// [`settle_delta_mode`]'s bounds (see there).
#[inline(always)]
fn mode_bounds(limbs: &[CellLimb; 3]) -> ModeBounds {
    let [f1, f2, f3] = limbs.map(|l| l.forearm_dir);
    let [m1, m2, m3] = limbs.map(|l| l.moved);
    let (mode, det, tilt) = working_mode([&f1, &f2, &f3]);
    let (a, b) = ((f1 - f2).norm(), (f1 - f3).norm());
    let (da, db) = (m1 + m2, m1 + m3);
    let tol = limbs.iter().map(|l| l.unit_free_tol).fold(0.0, f64::max);
    let det_moved = m1 * (f2.cross(&f3).norm() + m2 + m3)
        + m2 * (f3.cross(&f1).norm() + m3 + m1)
        + m3 * (f1.cross(&f2).norm() + m1 + m2)
        + tol;
    let tilt_moved = da * (b + db) + a * db + tol;
    ModeBounds {
        mode,
        det,
        det_moved,
        tilt,
        tilt_moved,
    }
}

/// `VoxelKernel::settle_cell` for the rotary delta: the limbs in their order, then the mode.
#[inline(always)]
pub fn settle_cell(
    m: &RotaryDelta,
    centre: &Vec3,
    radius: f64,
) -> Option<Result<(), crate::kernel::Failure>> {
    let mut kept = [CellLimb {
        forearm_dir: Vec3::zeros(),
        moved: 0.0,
        unit_free_tol: 0.0,
    }; 3];
    for (k, limb) in m.limbs.iter().enumerate() {
        match settle_delta_limb(m, limb, centre, radius) {
            Ok(Some(l)) => kept[k] = l,
            Ok(None) => return None,
            Err(code) => {
                return Some(Err(crate::kernel::Failure {
                    code,
                    limb: k as u8,
                }))
            }
        }
    }
    Some(match settle_delta_mode(&kept)? {
        true => Ok(()),
        false => Err(crate::kernel::Failure {
            code: UPPER_MODE,
            limb: 3,
        }),
    })
}

/// `VoxelKernel::settle_limb` for the rotary delta: one limb's constraints alone.
#[inline(always)]
pub fn settle_limb(m: &RotaryDelta, limb: usize, centre: &Vec3, radius: f64) -> Option<u8> {
    match settle_delta_limb(m, &m.limbs[limb], centre, radius) {
        Ok(Some(_)) => Some(0),
        Ok(None) => None,
        Err(code) => Some(code),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanism::Mechanism;

    /// xorshift64*: numbers in [0, 1), the same on every run.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// The bounds behind the assembly mode's settling hold over the ball: each forearm
    /// direction moves by at most its `moved`, det[f] and the tilt by at most theirs, at many
    /// points of balls where every limb passes, on random designs. The mode itself changes
    /// smoothly nowhere in these designs' workspaces (only across the branch seam, which the
    /// limbs' test keeps out), so only this test fails when the bounds are too small (weakening
    /// them 50× failed no other test); it also requires the movement seen to reach a quarter of
    /// each bound (seen: 0.99, 0.71 and 0.57), so that a bound 4× too small fails here.
    #[test]
    fn mode_bounds_hold_over_the_ball() {
        let mut rng = Rng(0x5eed_cafe);
        let (mut balls, mut worst) = (0, [0.0f64; 3]);
        for _ in 0..16 {
            let arm = rng.range(150.0, 400.0);
            let design = crate::design::Design::rotary_delta(
                "bounds",
                rng.range(100.0, 300.0),
                rng.range(0.0, 100.0),
                arm,
                rng.range(1.5, 3.5) * arm,
                rng.range(-60.0, 0.0),
                rng.range(45.0, 110.0),
                rng.range(15.0, 45.0),
            )
            .unwrap();
            let Mechanism::RotaryDelta(m) = Mechanism::new(&design) else {
                unreachable!("a rotary delta")
            };
            let Some(bbox) = super::super::workspace_box(&m) else {
                continue;
            };
            for _ in 0..300 {
                let c = Vec3::from_fn(|a, _| rng.range(bbox.min[a], bbox.max[a]));
                let radius = rng.range(1e-3, 5e-2) * arm;
                let mut kept = [CellLimb {
                    forearm_dir: Vec3::zeros(),
                    moved: 0.0,
                    unit_free_tol: 0.0,
                }; 3];
                let passes = (0..3).all(|k| match settle_delta_limb(&m, &m.limbs[k], &c, radius) {
                    Ok(Some(l)) => {
                        kept[k] = l;
                        true
                    }
                    _ => false,
                });
                if !passes {
                    continue;
                }
                balls += 1;
                let b = mode_bounds(&kept);
                for _ in 0..40 {
                    // A point of the ball, most of them near its surface.
                    let dir = Vec3::from_fn(|_, _| rng.range(-1.0, 1.0)).normalize();
                    let p = c + dir * radius * rng.next().cbrt();
                    let f: [Vec3; 3] = std::array::from_fn(|k| {
                        let (w, a, bb, cc, disc) = loop_terms(&m, &m.limbs[k], &p);
                        limb_pose(&m, &m.limbs[k], &w, a, bb, cc, disc).forearm_dir
                    });
                    for k in 0..3 {
                        let moved = (f[k] - kept[k].forearm_dir).norm();
                        assert!(moved <= kept[k].moved, "limb {k} at {p:?}: {moved}");
                        worst[0] = worst[0].max(moved / kept[k].moved);
                    }
                    let (_, det, tilt) = working_mode([&f[0], &f[1], &f[2]]);
                    assert!((det - b.det).abs() <= b.det_moved, "det at {p:?}: {b:?}");
                    assert!(
                        (tilt - b.tilt).abs() <= b.tilt_moved,
                        "tilt at {p:?}: {b:?}"
                    );
                    worst[1] = worst[1].max((det - b.det).abs() / b.det_moved);
                    worst[2] = worst[2].max((tilt - b.tilt).abs() / b.tilt_moved);
                }
            }
        }
        assert!(balls > 300, "{balls} balls where every limb passes");
        assert!(
            worst.iter().all(|&w| w > 0.25),
            "the largest movement seen of f, det, tilt over its bound: {worst:?}"
        );
    }
}
