//! The rotary delta's f64 model: its fail codes, design values and the vectors made of them,
//! the inverse and forward kinematics, the Jacobian rows, the constraints in order with the
//! near test of the error estimates (reach tori, limit spheres, ball-joint planes, the branch
//! seam and the assembly mode), the per-point test and the constraint margins.
//!
//! Read it beside `shaders/rotary_delta.wgsl`: the functions there have the same names and do
//! the same operations in the same order, in f32.

use super::spec;
use crate::condition::inverse_condition;
use crate::geometry::Vec3;
use crate::mechanism::common::{trilaterate, ForwardSolutions};
use crate::subpoints::{reach_along, SUB_POINT_REACH};
use serde::Serialize;

/// Why a point is not in a rotary delta's workspace, as codes (0 means feasible): the first
/// failing constraint, limb by limb, in the order reach, angle low, angle high, ball joint, then
/// (every limb passing) the assembly mode.
pub const NO_IK: u8 = 1;
/// θ_i < θ_min.
pub const ANGLE_LOW: u8 = 2;
/// θ_i > θ_max.
pub const ANGLE_HIGH: u8 = 3;
/// The forearm leaves the plane of its upper arm by more than η: |f_i·t_i| > sin η.
pub const BALL_JOINT: u8 = 4;
/// Every limb passes, but the platform is the upper of the two FK solutions of its arm angles
/// (the other assembly mode, across the parallel singularity where the three forearms lie in
/// one plane), not the working lower one that the arms drive it to: [`working_mode`].
pub const UPPER_MODE: u8 = 5;

/// The near flag of the assembly mode, past the limbs' 15 bits.
pub const MODE_BIT: u32 = spec::MODE_BIT;

/// Which FK solution p is, from the forearm directions of its IK: negative where p is the lower
/// one (the working mode), positive where it is the upper one, 0 on the parallel singularity.
/// The two solutions are mirror images through the plane of Q_i = p − ℓ f_i (docs/model-rotary-delta.md
/// §6), so p − p' = 2((p − Q_1)·n̂)n̂ and p is the lower where (p − Q_1)·n and n_z have opposite
/// signs, for n = (Q_2 − Q_1) × (Q_3 − Q_1). With p − Q_i = ℓ f_i, (p − Q_1)·n = ℓ³ f_1·(f_2 × f_3)
/// and n = ℓ² (f_1 − f_2) × (f_1 − f_3): the product of det[f_1, f_2, f_3] and that z, both of
/// unit vectors, so it needs no length. Also returned: the two factors.
#[inline(always)]
pub fn working_mode(f: [&Vec3; 3]) -> (f64, f64, f64) {
    let det = f[0].dot(&f[1].cross(f[2]));
    let tilt = (f[0] - f[1]).cross(&(f[0] - f[2])).z;
    (det * tilt, det, tilt)
}

/// Whether the assembly mode may change within the sub-points' reach r of p, from the forearm
/// directions and c_i of its limbs. With Q_i = p − ℓ f_i and m = (f_1 − f_2) × (f_1 − f_3) (the
/// plane's normal over ℓ²), p lies g = ℓ·det[f]/|m| from the plane of the Q_i, and its foot
/// there has barycentric coordinates λ_1 = (f_2 × f_3)·m/|m|² (and cyclically). A sub-point δ
/// away moves Q_i by at most |δ|/|c_i| (the elbow by L·dθ_i with dθ_i = f_i·δ/(L c_i)), so the
/// plane under the foot by at most Σ|λ_i|·|δ|/|c_i|, and g by at most |δ|(1 + Σ|λ_i|/|c_i|);
/// twice that, for the second order. The tilt m_z (whose sign says which side is down) moves by
/// at most |Δa||b| + |a||Δb| for a = f_1 − f_2, b = f_1 − f_3, with |Δf_i| ≤ |δ|(1 + 1/|c_i|)/ℓ;
/// twice that too. Where some c_i = 0 (an arm in line with its forearm) or the Q_i are in line
/// (m = 0), always. And always within the reach of the branch seam p_z = 0 (w_z = p_z for
/// every limb), where every working root jumps from θ to −θ at once: each Q_i then becomes
/// its mirror image in z while p stays, so det[f] changes sign and the tilt does not, and the
/// mode flips with no smooth change to bound (found by a review: a disc of the seam lies in
/// the workspace of some designs of the default sweep, ℓ/L = 1.5).
#[inline(always)]
pub(super) fn mode_near(
    m: &RotaryDelta,
    poses: &[(Vec3, f64); 3],
    (det, tilt): (f64, f64),
    p_z: f64,
    reach: f64,
) -> bool {
    let [(f1, c1), (f2, c2), (f3, c3)] = *poses;
    if p_z.abs() < reach || c1 == 0.0 || c2 == 0.0 || c3 == 0.0 {
        return true;
    }
    let normal = (f1 - f2).cross(&(f1 - f3));
    let size2 = normal.norm_squared();
    let r = reach / m.forearm;
    let lever = (f2.cross(&f3).dot(&normal) / c1).abs()
        + (f3.cross(&f1).dot(&normal) / c2).abs()
        + (f1.cross(&f2).dot(&normal) / c3).abs();
    // |det|/|m| ≤ 2r(1 + Σ|λ_i|/|c_i|), times |m|²: |det|·|m| ≤ 2r(|m|² + lever), where
    // lever = Σ|(f_j × f_k)·m|/|c_i| = |m|²·Σ|λ_i|/|c_i|. NaN (m = 0) flags.
    let plane_clear = det.abs() * size2.sqrt() > 2.0 * r * (size2 + lever);
    // m = a × b with a = f_1 − f_2, b = f_1 − f_3 moves by at most |Δa||b| + |a||Δb|.
    let moved = [c1, c2, c3].map(|c| r * (1.0 + 1.0 / c.abs()));
    let (a, b) = ((f1 - f2).norm(), (f1 - f3).norm());
    let tilt_clear = tilt.abs() > 2.0 * ((moved[0] + moved[1]) * b + a * (moved[0] + moved[2]));
    // A comparison with NaN is false: not clear, so near.
    !(plane_clear && tilt_clear)
}

/// The design values of a rotary delta, absolute lengths and angles in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DeltaParams {
    /// R: centre to each shoulder axis.
    pub base: f64,
    /// r: platform centre to the midpoint of each forearm's platform joints.
    pub platform: f64,
    /// L: shoulder axis to the elbow.
    pub arm: f64,
    /// ℓ: elbow to platform joint (the parallelogram's long side).
    pub forearm: f64,
    /// θ_min, θ_max: the actuated-angle limits, degrees from the base plane, positive downward.
    pub theta_min: f64,
    pub theta_max: f64,
    /// η: the ball joints' largest out-of-plane angle of a forearm, degrees.
    pub ball: f64,
}

impl DeltaParams {
    /// The parameters from a design's values by key (`DeltaParams::of` takes a `Design`, in
    /// `crate::mechanism`, so that the model here depends on no design table).
    pub fn from_values(value: crate::mechanism::tables::Values) -> DeltaParams {
        DeltaParams {
            base: value("base"),
            platform: value("platform"),
            arm: value("arm"),
            forearm: value("forearm"),
            theta_min: value("theta_min"),
            theta_max: value("theta_max"),
            ball: value("ball"),
        }
    }
}

/// One limb's fixed geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeltaLimb {
    /// u_i: the radial unit vector.
    pub radial: Vec3,
    /// t_i: the tangential unit vector, the direction of the shoulder axis.
    pub tangent: Vec3,
    /// (r − R) u_i, so that w_i = p + offset is the platform joint seen from the shoulder.
    pub offset: Vec3,
    /// Q_i(θ_min) and Q_i(θ_max), with Q_i(θ) = (R − r) u_i + L a_i(θ): the angle limit is met
    /// where |p − Q_i| = ℓ (the near test's spheres).
    pub limit_centres: [Vec3; 2],
}

/// A rotary delta turned into the vectors of its model, with its reference pose.
#[derive(Debug, Clone, PartialEq)]
pub struct RotaryDelta {
    pub params: DeltaParams,
    pub limbs: [DeltaLimb; 3],
    /// L and ℓ.
    pub arm: f64,
    pub forearm: f64,
    /// (L² − ℓ²) and 1/(2L), for the IK's C = (|w|² + L² − ℓ²)/(2L).
    pub arm2_minus_forearm2: f64,
    pub inv_two_arm: f64,
    /// θ_min, θ_max in radians, and their [`pseudo_angle`]s.
    pub angle_min: f64,
    pub angle_max: f64,
    pub pseudo_min: f64,
    pub pseudo_max: f64,
    /// ℓ sin η: the ball-joint test is |p·t_i| ≤ this (f_i·t_i = w_i·t_i/ℓ = p·t_i/ℓ).
    pub ball_reach: f64,
    /// The reference pose: every θ_i at (θ_min + θ_max)/2, the lower FK solution; None when the
    /// three spheres do not meet there (the design is not `assembled`; its workspace, which does
    /// not depend on that pose, need not be empty).
    pub reference: Option<Vec3>,
    /// The reference pose when the IK's working branch returns the mid angle there, as it does
    /// for every usual design: then it is feasible, which the thin-workspace search relies on.
    pub home: Option<Vec3>,
}

/// The solution of one limb's inverse kinematics at a point, on the working branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeltaPose {
    /// cos θ_i and sin θ_i.
    pub cos: f64,
    pub sin: f64,
    /// [`pseudo_angle`] of θ_i: what the limit tests compare, without an atan2.
    pub pseudo: f64,
    /// f_i: the unit forearm direction, elbow to platform joint.
    pub forearm_dir: Vec3,
    /// c_i = f_i·[−sin θ_i u_i − cos θ_i ẑ], without unit: f_i·ṗ = L c_i θ̇_i. (Keeping L out
    /// keeps the scaled Jacobian rows f_i Π c_j free of units, so that their Gram invariants
    /// stay within f32 on the GPU at any scale of the design.)
    pub c: f64,
}

impl RotaryDelta {
    pub fn new(params: &DeltaParams) -> RotaryDelta {
        let (big_r, r, arm, forearm) = (params.base, params.platform, params.arm, params.forearm);
        let angle_min = params.theta_min.to_radians();
        let angle_max = params.theta_max.to_radians();
        let limbs = std::array::from_fn(|i| {
            let phi = (i as f64 * 120.0).to_radians();
            let radial = Vec3::new(phi.cos(), phi.sin(), 0.0);
            let centre = |angle: f64| {
                (big_r - r) * radial + arm * (angle.cos() * radial - angle.sin() * Vec3::z())
            };
            DeltaLimb {
                radial,
                tangent: Vec3::new(-phi.sin(), phi.cos(), 0.0),
                offset: (r - big_r) * radial,
                limit_centres: [centre(angle_min), centre(angle_max)],
            }
        });
        let mut m = RotaryDelta {
            params: *params,
            limbs,
            arm,
            forearm,
            arm2_minus_forearm2: arm * arm - forearm * forearm,
            inv_two_arm: 0.5 / arm,
            angle_min,
            angle_max,
            pseudo_min: pseudo_angle(angle_min.cos(), angle_min.sin()),
            pseudo_max: pseudo_angle(angle_max.cos(), angle_max.sin()),
            ball_reach: forearm * params.ball.to_radians().sin(),
            reference: None,
            home: None,
        };
        let mid = 0.5 * (angle_min + angle_max);
        m.reference = forward_kinematics(&m, [mid; 3]).working();
        m.home = m.reference.filter(|p| {
            m.limbs.iter().all(|limb| {
                inverse_kinematics(&m, limb, p)
                    .is_some_and(|pose| (pose.angle() - mid).abs() <= 1e-9 * (1.0 + mid.abs()))
            })
        });
        m
    }
}

/// The IK terms of one limb at p: (w_i, A, B, C, ρ² − C²), for A cos θ + B sin θ = C.
#[inline(always)]
pub fn loop_terms(m: &RotaryDelta, limb: &DeltaLimb, p: &Vec3) -> (Vec3, f64, f64, f64, f64) {
    let w = p + limb.offset;
    let a = w.dot(&limb.radial);
    let b = -w.z;
    let c = (w.dot(&w) + m.arm2_minus_forearm2) * m.inv_two_arm;
    (w, a, b, c, a * a + b * b - c * c)
}

/// IK of one limb: of the two roots θ = atan2(B, A) ± acos(C/ρ), the working branch (elbow out:
/// the larger cos θ), or None when |C| > ρ. In closed form, with s = √(ρ² − C²),
/// cos θ = (AC + |B|s)/ρ² and sin θ = (BC − sgn(B)·As)/ρ² (sgn(0) = +1).
pub fn inverse_kinematics(m: &RotaryDelta, limb: &DeltaLimb, p: &Vec3) -> Option<DeltaPose> {
    let (w, a, b, c, disc) = loop_terms(m, limb, p);
    // A NaN (a point so far out that |w|² overflows) is refused too; ρ = 0 (w on the shoulder
    // axis) leaves θ undefined.
    if disc.is_nan() || disc < 0.0 || a * a + b * b == 0.0 {
        return None;
    }
    Some(limb_pose(m, limb, &w, a, b, c, disc))
}

/// The scaled rows at four points in lanes, for `VoxelKernel::feasible_inverse_conditions` at
/// points where every limb passes its tests (without the tests): with [`inverse_condition`], bit
/// for bit what [`feasible_forearms_near`] and [`scaled_jacobian_rows`] give there (the
/// operations of [`loop_terms`] and [`limb_pose`] in their order, the products with z's
/// components included, so that even zeros keep their signs), meaningless elsewhere.
impl crate::condition::RowsInLanes for RotaryDelta {
    #[inline(always)]
    fn rows_in_lanes(&self, p: [crate::lanes::F64x4; 3]) -> [[crate::lanes::F64x4; 3]; 3] {
        use crate::condition::dot_lanes as dot;
        use crate::lanes::{F64x4, Real};
        let m = self;
        let s = F64x4::splat;
        let abs = |x: F64x4| F64x4([x.0[0].abs(), x.0[1].abs(), x.0[2].abs(), x.0[3].abs()]);
        let neg = |x: F64x4| F64x4([-x.0[0], -x.0[1], -x.0[2], -x.0[3]]);
        let z = [s(0.0), s(0.0), s(1.0)];
        let mut forearms = [[s(0.0); 3]; 3];
        let mut c_of = [s(0.0); 3];
        for (k, limb) in m.limbs.iter().enumerate() {
            let radial = [s(limb.radial.x), s(limb.radial.y), s(limb.radial.z)];
            let o = &limb.offset;
            let w = [p[0] + s(o.x), p[1] + s(o.y), p[2] + s(o.z)];
            let a = dot(w, radial);
            let b = neg(w[2]);
            let c = (dot(w, w) + s(m.arm2_minus_forearm2)) * s(m.inv_two_arm);
            let disc = a * a + b * b - c * c;
            let root = disc.sqrt();
            let inv_rho2 = s(1.0) / (a * a + b * b);
            let sign = F64x4::select(b.lt(s(0.0)), s(-1.0), s(1.0));
            let cos = (a * c + abs(b) * root) * inv_rho2;
            let sin = (b * c - sign * a * root) * inv_rho2;
            let minus_sin = neg(sin);
            let mut tangential = [s(0.0); 3];
            for e in 0..3 {
                let arm_dir = cos * radial[e] - sin * z[e];
                forearms[k][e] = (w[e] - s(m.arm) * arm_dir) / s(m.forearm);
                tangential[e] = minus_sin * radial[e] - cos * z[e];
            }
            c_of[k] = dot(forearms[k], tangential);
        }
        let scale = [c_of[1] * c_of[2], c_of[0] * c_of[2], c_of[0] * c_of[1]];
        let mut rows = forearms;
        for (row, scale) in rows.iter_mut().zip(scale) {
            for x in row.iter_mut() {
                *x = *x * scale;
            }
        }
        rows
    }
}

/// The working-branch pose from a limb's loop terms (disc ≥ 0, ρ > 0).
#[inline(always)]
pub fn limb_pose(
    m: &RotaryDelta,
    limb: &DeltaLimb,
    w: &Vec3,
    a: f64,
    b: f64,
    c: f64,
    disc: f64,
) -> DeltaPose {
    let s = disc.sqrt();
    let inv_rho2 = 1.0 / (a * a + b * b);
    let sign = if b >= 0.0 { 1.0 } else { -1.0 };
    let cos = (a * c + b.abs() * s) * inv_rho2;
    let sin = (b * c - sign * a * s) * inv_rho2;
    let arm_dir = cos * limb.radial - sin * Vec3::z();
    let forearm_dir = (w - m.arm * arm_dir) / m.forearm;
    let c_i = forearm_dir.dot(&(-sin * limb.radial - cos * Vec3::z()));
    DeltaPose {
        cos,
        sin,
        pseudo: pseudo_angle(cos, sin),
        forearm_dir,
        c: c_i,
    }
}

impl DeltaPose {
    /// θ_i in radians, in (−π, π].
    pub fn angle(&self) -> f64 {
        self.sin.atan2(self.cos)
    }
}

/// A strictly increasing function of θ ∈ (−π, π] from (cos θ, sin θ), in (−2, 2], with no
/// trigonometric call (the "diamond angle": the position on the unit diamond |x| + |y| = 1 of
/// the ray at θ). The kernel compares it with the limits' own, so that the angle tests cost a
/// division instead of an atan2; its slope in θ lies in [1/2, 1], so a difference of pseudo
/// angles is a lower bound of the difference of angles.
#[inline(always)]
pub fn pseudo_angle(cos: f64, sin: f64) -> f64 {
    let d = cos.abs() + sin.abs();
    if d == 0.0 {
        return 0.0;
    }
    let (x, y) = (cos / d, sin / d);
    // On the diamond: quadrant by quadrant, 0 at θ = 0, ±1 at ±90°, 2 at 180°.
    if y >= 0.0 {
        1.0 - x
    } else {
        x - 1.0
    }
}

/// IK of every limb.
pub fn inverse_kinematics_all(m: &RotaryDelta, p: &Vec3) -> [Option<DeltaPose>; 3] {
    m.limbs.map(|limb| inverse_kinematics(m, &limb, p))
}

/// FK: p at distance ℓ from each Q_i = E_i − r u_i = (R − r)u_i + L a_i(θ_i) (trilateration);
/// the working solution is the lower one. Angles in radians.
pub fn forward_kinematics(m: &RotaryDelta, angles: [f64; 3]) -> ForwardSolutions {
    let centres: [Vec3; 3] = std::array::from_fn(|i| {
        let limb = &m.limbs[i];
        let t = angles[i];
        -limb.offset + m.arm * (t.cos() * limb.radial - t.sin() * Vec3::z())
    });
    trilaterate(&centres, m.forearm)
}

/// The Jacobian J = J_q⁻¹ J_x (θ̇ = J ṗ), rows f_i/(L c_i); None where some c_i = 0.
pub fn jacobian(m: &RotaryDelta, poses: &[DeltaPose; 3]) -> Option<nalgebra::Matrix3<f64>> {
    let mut j = nalgebra::Matrix3::zeros();
    for (i, pose) in poses.iter().enumerate() {
        if pose.c == 0.0 {
            return None;
        }
        j.set_row(i, &(pose.forearm_dir / (m.arm * pose.c)).transpose());
    }
    Some(j)
}

/// Rows of c_1 c_2 c_3 J: f_i·Π_{j≠i} c_j, the same κ without division (as for the 3-PUU).
pub fn scaled_jacobian_rows(poses: &[(Vec3, f64); 3]) -> [Vec3; 3] {
    let [(f0, c0), (f1, c1), (f2, c2)] = *poses;
    [f0 * (c1 * c2), f1 * (c0 * c2), f2 * (c0 * c1)]
}

/// The near test of the error estimates for a rotary delta. Its constraint surfaces are tori,
/// spheres and planes whose distance from a point has a closed form, so most of the test is
/// exact; a voxel is flagged when some surface passes within the sub-points' reach (the
/// farthest, r = [`SUB_POINT_REACH`]·h, or along the surface's normal where it has one):
/// - reach: d_min = √((ρ − L)² + (w·t)²) ≤ ℓ ≤ d_max = √((ρ + L)² + (w·t)²) (the distances from
///   w to the elbow circle), so its surfaces are the tori d_min = ℓ and d_max = ℓ; from outside
///   (no IK at the centre) a torus counts only where the arm angle at which the roots merge is
///   near the limits, since the sub-points that reach have about that angle;
/// - an angle limit holds with equality only on the sphere |p − Q_i(θ_lim)| = ℓ, and only where
///   the working angle is near the limit to first order (|θ − θ_lim|·|c| < 2r): a point farther
///   from that sphere has the same side of the limit at every sub-point, as long as the root
///   does not switch to its mirror image, which happens only on the plane w_z = 0 (tested too,
///   where the mirrored angle could change the verdict);
/// - the ball joints: the planes p·t_i = ±ℓ sin η.
///
/// A failing voxel is tested for its failing constraint only: beyond reach, every sub-point
/// fails it too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeltaNear {
    pub h: f64,
    /// r, and the squared bounds (ℓ − r)², (ℓ + r)² of a distance within r of ℓ.
    pub reach: f64,
    pub inner2: f64,
    pub outer2: f64,
    /// The sub-points' offsets for this voxel edge, found once.
    pub offsets: crate::subpoints::SubOffsets,
}

impl DeltaNear {
    /// No voxel is near (for the callers that do not estimate errors).
    pub const NONE: DeltaNear = DeltaNear {
        h: 0.0,
        reach: 0.0,
        inner2: 0.0,
        outer2: 0.0,
        offsets: crate::subpoints::SubOffsets::ZERO,
    };

    pub fn new(m: &RotaryDelta, h: f64) -> DeltaNear {
        let r = SUB_POINT_REACH * h;
        DeltaNear {
            h,
            reach: r,
            inner2: if r < m.forearm {
                (m.forearm - r) * (m.forearm - r)
            } else {
                -1.0
            },
            outer2: (m.forearm + r) * (m.forearm + r),
            offsets: crate::subpoints::SubOffsets::new(h),
        }
    }

    /// Whether a squared distance d² has |d − ℓ| < r.
    #[inline(always)]
    fn shell(&self, d2: f64) -> bool {
        d2 > self.inner2 && d2 < self.outer2
    }
}

/// The near flags of one limb at p among the `wanted` bits, from its loop terms and (where the
/// limb reaches p) its pseudo angle and c_i: bit c for constraint c (0 reach, 1 angle low,
/// 2 angle high, 3 ball joint), the reach bit also for the branch plane. A failing voxel wants
/// only its failing constraint's, so that most voxels pay for one test.
#[inline(always)]
pub(super) fn limb_near_bits(
    m: &RotaryDelta,
    limb: &DeltaLimb,
    p: &Vec3,
    (w, a, b): (&Vec3, f64, f64),
    angle: Option<(f64, f64)>,
    t: &DeltaNear,
    wanted: u32,
) -> u32 {
    let mut bits = 0;
    if wanted & 1 != 0 && reach_near(m, (w, a, b), angle.is_some(), t) {
        bits |= 1;
    }
    if let (true, Some((pseudo, c))) = (wanted & 0b10000 != 0, angle) {
        if branch_near(m, b, pseudo, c, t) {
            bits |= 0b10000;
        }
    }
    // On the sphere of a limit that the working angle is far from, the other root meets the
    // limit, not this one: a first-order bound |θ − θ_lim|·|c| on the distance (with a factor 2
    // for the bending) sets such voxels aside (in pseudo angles, whose differences bound those
    // of angles from below).
    let angle_far = |limit: f64| match angle {
        Some((pseudo, c)) => (pseudo - limit).abs() * m.arm * c.abs() > 2.0 * t.reach,
        None => false,
    };
    if wanted & 0b10 != 0
        && !angle_far(m.pseudo_min)
        && sphere_near(m, p, &limb.limit_centres[0], t)
    {
        bits |= 0b10;
    }
    if wanted & 0b100 != 0
        && !angle_far(m.pseudo_max)
        && sphere_near(m, p, &limb.limit_centres[1], t)
    {
        bits |= 0b100;
    }
    // The ball joints' planes p·t_i = ±ℓ sin η: the sub-points reach along t_i by reach_along.
    if wanted & 0b1000 != 0
        && (m.ball_reach - p.dot(&limb.tangent).abs()).abs() < t.h * reach_along(&limb.tangent)
    {
        bits |= 0b1000;
    }
    bits
}

/// Whether the sphere |p − q| = ℓ passes within the sub-points' reach along its normal (its
/// radius ℓ is many voxels, so that it bends within the margin over a voxel).
#[inline(always)]
fn sphere_near(m: &RotaryDelta, p: &Vec3, q: &Vec3, t: &DeltaNear) -> bool {
    let d2 = (p - q).norm_squared();
    if !t.shell(d2) {
        return false;
    }
    let d = d2.sqrt();
    d == 0.0 || (d - m.forearm).abs() < t.h * reach_along(&((p - q) / d))
}

/// Whether the branch plane w_z = 0 (where the working root switches to its mirror image, of
/// pseudo angle −pseudo) is within reach and the switch could change the limb's verdict: the
/// mirrored angle within 2r/|c| of a limit, or on the other side of the limits.
#[inline(always)]
fn branch_near(m: &RotaryDelta, b: f64, pseudo: f64, c: f64, t: &DeltaNear) -> bool {
    if b.abs() >= t.reach {
        return false;
    }
    let margin = 2.0 * t.reach / (m.arm * c.abs());
    let inside = |v: f64| v >= m.pseudo_min && v <= m.pseudo_max;
    let mirror = -pseudo;
    inside(mirror) != inside(pseudo)
        || (mirror - m.pseudo_min).abs() < margin
        || (mirror - m.pseudo_max).abs() < margin
}

/// Whether a reach surface passes within reach of p.
#[inline(always)]
fn reach_near(m: &RotaryDelta, (w, a, b): (&Vec3, f64, f64), reached: bool, t: &DeltaNear) -> bool {
    // d_min² = |w|² + L² − 2Lρ and d_max² = |w|² + L² + 2Lρ: each is within the shell when
    // 2Lρ lies between two bounds, compared squared so that no square root is taken.
    let rho2 = a * a + b * b;
    let base2 = w.dot(w) + m.arm * m.arm;
    let two_l_rho2 = 4.0 * m.arm * m.arm * rho2;
    let below = |x: f64| x < 0.0 || x * x < two_l_rho2; // x < 2Lρ
    let above = |x: f64| x > 0.0 && x * x > two_l_rho2; // x > 2Lρ
    let inner2 = t.inner2.max(0.0);
    let outer = below(base2 - t.outer2) && above(base2 - inner2);
    let inner = below(inner2 - base2) && above(t.outer2 - base2);
    if reached {
        return outer || inner;
    }
    // Where the limb cannot reach p, a sub-point across a reach surface reaches with its arm
    // near the angle where the two roots merge: atan2(B, A) on the outer torus (C = ρ),
    // atan2(−B, −A) on the inner (C = −ρ), within β ≈ √(2ℓδ/(Lρ)) for a depth δ ≤ 2r, and the
    // merge angle itself moves by at most 2r/ρ. A merge angle that far beyond the limits makes
    // every such sub-point fail an angle limit: the surface does not count.
    if !(outer || inner) {
        return false;
    }
    let rho = rho2.sqrt();
    let margin = (4.0 * m.forearm * t.reach / (m.arm * rho)).sqrt() + 2.0 * t.reach / rho;
    let within = |merge: f64| {
        [
            merge,
            merge - std::f64::consts::TAU,
            merge + std::f64::consts::TAU,
        ]
        .iter()
        .any(|&v| v >= m.angle_min - margin && v <= m.angle_max + margin)
    };
    (outer && within(b.atan2(a))) || (inner && within((-b).atan2(-a)))
}

/// One limb's constraints in order, and with `NEAR` its near flags: bits 5·limb + c of `near`
/// (c: 0 reach, 1 angle low, 2 angle high, 3 ball joint, 4 branch plane), or [`crate::kernel::FAR_FAILURE`] when the constraint that fails is
/// beyond reach. Ok((f_i, c_i)) when the limb passes.
#[inline(always)]
pub fn limb_check_near<const NEAR: bool>(
    m: &RotaryDelta,
    limb: &DeltaLimb,
    p: &Vec3,
    t: &DeltaNear,
    bit: u32,
    near: &mut u32,
) -> Result<(Vec3, f64), u8> {
    let (pose, passed) = limb_check_deferred::<NEAR>(m, limb, p, t, bit, near)?;
    if NEAR {
        *near |= passed.flags(m, limb, p, t) << bit;
    }
    Ok(pose)
}

/// What a limb that passed keeps for its own near flags ([`DeltaPass::flags`]), taken later
/// and only where they count: when the whole voxel passes, or a later limb fails within reach.
#[derive(Debug, Clone, Copy)]
pub struct DeltaPass {
    w: Vec3,
    a: f64,
    b: f64,
    angle: (f64, f64),
}

impl DeltaPass {
    const NONE: DeltaPass = DeltaPass {
        w: Vec3::new(0.0, 0.0, 0.0),
        a: 0.0,
        b: 0.0,
        angle: (0.0, 0.0),
    };

    /// The near flags of the limb that passed at p (bits 0..5).
    #[inline(always)]
    fn flags(&self, m: &RotaryDelta, limb: &DeltaLimb, p: &Vec3, t: &DeltaNear) -> u32 {
        let terms = (&self.w, self.a, self.b);
        limb_near_bits(m, limb, p, terms, Some(self.angle), t, 0b11111)
    }
}

/// [`limb_check_near`] with a limb that passes giving the terms of its flags instead of them
/// (a failing limb's flag, or FAR_FAILURE, is set as there).
#[inline(always)]
fn limb_check_deferred<const NEAR: bool>(
    m: &RotaryDelta,
    limb: &DeltaLimb,
    p: &Vec3,
    t: &DeltaNear,
    bit: u32,
    near: &mut u32,
) -> Result<((Vec3, f64), DeltaPass), u8> {
    let (w, a, b, c, disc) = loop_terms(m, limb, p);
    let bits = |near: &mut u32, code: u8, angle: Option<(f64, f64)>| {
        // The failing constraint's own flags (the branch plane and the reach go with the
        // angles: across them the angle is another).
        let own = match code {
            NO_IK => 1,
            ANGLE_LOW => 0b10010,
            ANGLE_HIGH => 0b10100,
            _ => 0b1000,
        };
        *near |= match limb_near_bits(m, limb, p, (&w, a, b), angle, t, own) {
            0 => crate::kernel::FAR_FAILURE,
            flags => flags << bit,
        };
    };
    if disc.is_nan() || disc < 0.0 || a * a + b * b == 0.0 {
        if NEAR {
            bits(near, NO_IK, None);
        }
        return Err(NO_IK);
    }
    let pose = limb_pose(m, limb, &w, a, b, c, disc);
    let fail = if pose.pseudo < m.pseudo_min {
        ANGLE_LOW
    } else if pose.pseudo > m.pseudo_max {
        ANGLE_HIGH
    } else if p.dot(&limb.tangent).abs() > m.ball_reach {
        BALL_JOINT
    } else {
        0
    };
    if fail != 0 {
        if NEAR {
            bits(near, fail, Some((pose.pseudo, pose.c)));
        }
        return Err(fail);
    }
    let passed = DeltaPass {
        w,
        a,
        b,
        angle: (pose.pseudo, pose.c),
    };
    Ok(((pose.forearm_dir, pose.c), passed))
}

/// Every limb's (f_i, c_i) when p passes every constraint, else the first failing reason's code;
/// with `NEAR`, the near flags as in [`limb_check_near`], where they count: a voxel whose
/// failing constraint is beyond reach has a share of 0 whatever the limbs before it, so their
/// flags are taken only for a voxel that passes or fails within reach.
#[inline(always)]
pub fn feasible_forearms_near<const NEAR: bool>(
    m: &RotaryDelta,
    p: &Vec3,
    t: &DeltaNear,
    near: &mut u32,
) -> Result<[(Vec3, f64); 3], u8> {
    feasible_forearms_failing::<NEAR>(m, p, t, near).map_err(|(code, _)| code)
}

/// [`feasible_forearms_near`] with the failing limb's index beside the code (3 for the
/// assembly mode, a test of the whole point).
#[inline(always)]
pub fn feasible_forearms_failing<const NEAR: bool>(
    m: &RotaryDelta,
    p: &Vec3,
    t: &DeltaNear,
    near: &mut u32,
) -> Result<[(Vec3, f64); 3], (u8, usize)> {
    let mut poses = [(Vec3::zeros(), 0.0); 3];
    let mut passed = [DeltaPass::NONE; 3];
    let flags_before = |near: &mut u32, upto: usize, passed: &[DeltaPass; 3]| {
        for (k, (terms, limb)) in passed.iter().zip(&m.limbs).enumerate().take(upto) {
            *near |= terms.flags(m, limb, p, t) << (5 * k);
        }
    };
    for (k, limb) in m.limbs.iter().enumerate() {
        match limb_check_deferred::<NEAR>(m, limb, p, t, 5 * k as u32, near) {
            Ok((pose, terms)) => {
                poses[k] = pose;
                passed[k] = terms;
            }
            Err(code) => {
                if NEAR && *near & crate::kernel::FAR_FAILURE == 0 {
                    flags_before(near, k, &passed);
                }
                return Err((code, k));
            }
        }
    }
    let (mode, det, tilt) = working_mode([&poses[0].0, &poses[1].0, &poses[2].0]);
    // NaN (a degenerate pose) fails too.
    let working = mode < 0.0;
    if NEAR {
        if mode_near(m, &poses, (det, tilt), p.z, t.reach) {
            *near |= MODE_BIT;
        } else if !working {
            *near |= crate::kernel::FAR_FAILURE;
            return Err((UPPER_MODE, 3));
        }
        flags_before(near, 3, &passed);
    }
    if !working {
        return Err((UPPER_MODE, 3));
    }
    Ok(poses)
}

/// [`feasible_forearms_near`] without the near test.
pub fn feasible_forearms(m: &RotaryDelta, p: &Vec3) -> Result<[(Vec3, f64); 3], u8> {
    feasible_forearms_near::<false>(m, p, &DeltaNear::NONE, &mut 0)
}

/// The feasibility test and 1/κ at one point: Ok(1/κ) or the first failing reason's code.
pub fn evaluate_point(m: &RotaryDelta, p: &Vec3) -> Result<f64, u8> {
    let poses = feasible_forearms(m, p)?;
    Ok(inverse_condition(&scaled_jacobian_rows(&poses)))
}

/// 1/κ at p wherever every limb has an IK solution (the constraints aside), else 0 (its limit
/// at the reach boundary, where c_i → 0).
pub fn inverse_condition_unconstrained(m: &RotaryDelta, p: &Vec3) -> f64 {
    let mut poses = [(Vec3::zeros(), 0.0); 3];
    for (limb, pose) in m.limbs.iter().zip(&mut poses) {
        match inverse_kinematics(m, limb, p) {
            Some(q) => *pose = (q.forearm_dir, q.c),
            None => return 0.0,
        }
    }
    inverse_condition(&scaled_jacobian_rows(&poses))
}

/// [`constraint_margins`] and the assembly mode's, −[`working_mode`] (positive in the working
/// mode; 0 where some limb cannot reach p).
pub fn all_margins(m: &RotaryDelta, p: &Vec3) -> Vec<f64> {
    let mut out: Vec<f64> = constraint_margins(m, p).into_iter().flatten().collect();
    out.push(match inverse_kinematics_all(m, p) {
        [Some(a), Some(b), Some(c)] => {
            -working_mode([&a.forearm_dir, &b.forearm_dir, &c.forearm_dir]).0
        }
        _ => 0.0,
    });
    out
}

/// Signed margins of every constraint at a point, dimensionless, so that "within rounding of
/// its limit" can be checked (positive is satisfied). For each limb: reach (ρ² − C²)/L²,
/// angle low and high (radians), the ball joint (ℓ sin η − |p·t_i|)/ℓ, and the branch plane
/// w_z/ℓ (where the working branch switches). A limb that cannot be reached has only its reach
/// margin (the rest 0).
pub fn constraint_margins(m: &RotaryDelta, p: &Vec3) -> [[f64; 5]; 3] {
    std::array::from_fn(|i| {
        let limb = &m.limbs[i];
        let (w, a, b, c, disc) = loop_terms(m, limb, p);
        let reach = disc / (m.arm * m.arm);
        if disc.is_nan() || disc < 0.0 || a * a + b * b == 0.0 {
            return [reach, 0.0, 0.0, 0.0, 0.0];
        }
        let pose = limb_pose(m, limb, &w, a, b, c, disc);
        [
            reach,
            pose.angle() - m.angle_min,
            m.angle_max - pose.angle(),
            (m.ball_reach - p.dot(&limb.tangent).abs()) / m.forearm,
            w.z / m.forearm,
        ]
    })
}
