//! The f64 reference kinematics of docs/model.md §2–§5: inverse and forward kinematics, the Jacobian and
//! its inverse condition number 1/κ, the U-joint cone angles, and the per-point feasibility test.
//!
//! Read it beside `shaders/puu3.wgsl`: the functions there have the same names and do the same
//! operations in the same order, in f32.

pub use crate::condition::{inverse_condition, inverse_condition_many};
use nalgebra::Matrix3;
use serde::Serialize;

pub use crate::geometry::Vec3;

/// Near the reach cylinder (l_i0·d_i0 = √disc/l → 0) the stroke and cone surfaces bend like
/// 1/(l·c³), so that their tangent planes and first-order distances no longer hold over a voxel:
/// where disc < this many h·l, a limb's stroke and cone constraints are always flagged, never
/// judged beyond reach, and its sub-points are tested exactly.
pub const CURVED_REACH: f64 = 5.0;

/// Why a point is not in the workspace. A voxel is given the first failing check, limb by limb, in
/// the order reach, stroke, cone axis 1, cone axis 2; the numeric value is the code the GPU writes
/// (0 means feasible).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailReason {
    /// The IK discriminant is negative: the limb cannot reach the point at any slider position.
    NoIk = 1,
    /// The slider would have to go below -Δd/2.
    StrokeLow = 2,
    /// The slider would have to go above +Δd/2.
    StrokeHigh = 3,
    /// The U-joint angle about the first axis exceeds η.
    ConeAxis1 = 4,
    /// The U-joint angle about the second axis exceeds η.
    ConeAxis2 = 5,
}

impl FailReason {
    pub const ALL: [FailReason; 5] = [
        FailReason::NoIk,
        FailReason::StrokeLow,
        FailReason::StrokeHigh,
        FailReason::ConeAxis1,
        FailReason::ConeAxis2,
    ];

    /// Snake-case name used in JSON keys and legends.
    pub fn key(self) -> &'static str {
        match self {
            FailReason::NoIk => "no_ik",
            FailReason::StrokeLow => "stroke_low",
            FailReason::StrokeHigh => "stroke_high",
            FailReason::ConeAxis1 => "cone_axis1",
            FailReason::ConeAxis2 => "cone_axis2",
        }
    }

    /// The reason for a GPU code (1..=5); 0 and other codes give None.
    pub fn from_code(code: u32) -> Option<FailReason> {
        FailReason::ALL
            .get((code as usize).wrapping_sub(1))
            .copied()
    }

    /// Index into per-reason count arrays.
    pub fn index(self) -> usize {
        self as usize - 1
    }
}

/// One limb's fixed geometry, with everything that does not depend on the platform position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limb {
    /// a_i - b_i: the sphere centre e_i at mid-stroke, so that L_i = p - rail_offset.
    pub rail_offset: Vec3,
    /// d_i0: unit vector along the rail, pointing down/inward.
    pub rail_dir: Vec3,
    /// σ_i = ±1, the IK root the home pose lies on (docs/model.md §2): d_i = d_i0·L_i − σ_i √disc.
    /// It is sign(h_i·d_i0), +1 where that is 0: +1 for the paper's grid but where l = a − b at α > 90°.
    pub branch: f64,
    /// t_i: the tangential unit vector of the limb.
    pub tangent: Vec3,
    /// h_i: unit link direction at the home pose.
    pub home_dir: Vec3,
    /// n_i1: unit normal of cone plane 1 (the vertical plane through h_i).
    pub cone_normal1: Vec3,
    /// n_i2 = n_i1 × h_i: unit normal of cone plane 2.
    pub cone_normal2: Vec3,
    /// |n_i1·d_i0| and |n_i2·d_i0|, for the cheap bound on the cone tests' distances (see
    /// [`NearTest`]).
    pub cone_rail: [f64; 2],
}

/// A design turned into the vectors of docs/model.md §1 and the cone planes of §5.
#[derive(Debug, Clone, PartialEq)]
pub struct Puu3 {
    pub limbs: [Limb; 3],
    /// Link length l.
    pub link: f64,
    /// 1/l, so that the hot loop multiplies instead of dividing.
    pub inv_link: f64,
    /// Δd / 2.
    pub half_stroke: f64,
    /// sin η: the cone test compares |n·l_i0| with it instead of taking asin.
    pub sin_cone: f64,
    /// The home pose (platform on the z-axis, every slider at d = 0, lower FK solution), or None
    /// when it cannot be assembled; such a design has an empty workspace.
    pub home: Option<Vec3>,
    /// Whether the model is mirror symmetric under y → −y (θ = 0: limbs 2 and 3 trade places).
    pub mirror_y: bool,
}

/// The solution of one limb's inverse kinematics at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimbPose {
    /// Slider displacement d_i.
    pub d: f64,
    /// l_i0: unit link direction from C_i to B_i.
    pub link_dir: Vec3,
}

/// A 3-PUU design's parameters, typed: absolute lengths, angles in degrees (docs/model.md §1).
/// `Puu3Params::of` reads them from a `Design` (in `crate::mechanism`, which knows designs, so
/// that the model here depends on no design table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Puu3Params {
    /// Base radius a, platform radius b, link length l.
    pub a: f64,
    pub b: f64,
    pub l: f64,
    /// Actuator layout angle α and twist θ, degrees.
    pub alpha: f64,
    pub theta: f64,
    /// Stroke Δd and cone-angle limit η (degrees).
    pub stroke: f64,
    pub cone: f64,
}

impl Puu3Params {
    /// The parameters from a design's values by key (absolute lengths).
    pub fn from_values(value: crate::mechanism::tables::Values) -> Puu3Params {
        Puu3Params {
            a: value("a"),
            b: value("b"),
            l: value("l"),
            alpha: value("alpha"),
            theta: value("theta"),
            stroke: value("stroke"),
            cone: value("cone"),
        }
    }
}

impl Puu3 {
    /// The model of a design's parameters (`Puu3::new` takes a `Design`).
    pub fn from_params(p: &Puu3Params) -> Puu3 {
        let alpha = p.alpha.to_radians();
        let theta = p.theta.to_radians();
        let mut limbs = [Limb {
            rail_offset: Vec3::zeros(),
            rail_dir: Vec3::zeros(),
            branch: 1.0,
            tangent: Vec3::zeros(),
            home_dir: Vec3::zeros(),
            cone_normal1: Vec3::zeros(),
            cone_normal2: Vec3::zeros(),
            cone_rail: [0.0; 2],
        }; 3];
        for (i, limb) in limbs.iter_mut().enumerate() {
            let phi = (i as f64 * 120.0).to_radians();
            let beta = theta + phi;
            let radial = Vec3::new(phi.cos(), phi.sin(), 0.0);
            // With θ = 0, a_i - b_i = (a - b)·radial, written so that designs with the same a - b
            // get bit-identical mechanisms (the sweep evaluates such a class once).
            limb.rail_offset = if p.theta == 0.0 {
                (p.a - p.b) * radial
            } else {
                p.a * radial - p.b * Vec3::new(beta.cos(), beta.sin(), 0.0)
            };
            limb.rail_dir = Vec3::new(
                -alpha.cos() * phi.cos(),
                -alpha.cos() * phi.sin(),
                -alpha.sin(),
            );
            limb.tangent = Vec3::new(-phi.sin(), phi.cos(), 0.0);
        }
        // At d = 0 the three sphere centres a_i - b_i are a 120°-symmetric triangle in z = 0 (for
        // any θ), so the lower FK solution lies on the z-axis: p = (0, 0, -sqrt(l² - |a_1 - b_1|²)).
        // This closed form also covers a = b, θ = 0, where the spheres coincide and FK is degenerate.
        let r2 = limbs[0].rail_offset.norm_squared();
        let home_z2 = p.l * p.l - r2;
        let home = (home_z2 >= 0.0).then(|| Vec3::new(0.0, 0.0, -home_z2.sqrt()));
        for limb in &mut limbs {
            let h = match home {
                Some(home) => (home - limb.rail_offset) / p.l,
                None => -Vec3::z(),
            };
            let n1 = Vec3::z().cross(&h);
            let n1 = if n1.norm() < 1e-12 {
                limb.tangent
            } else {
                n1.normalize()
            };
            limb.home_dir = h;
            limb.cone_normal1 = n1;
            limb.cone_normal2 = n1.cross(&h);
            limb.cone_rail = [
                limb.cone_normal1.dot(&limb.rail_dir).abs(),
                limb.cone_normal2.dot(&limb.rail_dir).abs(),
            ];
            // At home d_i = 0 and disc = (d_i0·L_i)², so the home pose is on the root with
            // σ_i = sign(d_i0·L_i) = sign(h_i·d_i0): the branch the mechanism is assembled on.
            limb.branch = if h.dot(&limb.rail_dir) < 0.0 {
                -1.0
            } else {
                1.0
            };
        }
        Puu3 {
            limbs,
            link: p.l,
            inv_link: 1.0 / p.l,
            half_stroke: p.stroke / 2.0,
            sin_cone: p.cone.to_radians().sin(),
            home,
            mirror_y: p.theta == 0.0,
        }
    }
}

/// The 3-PUU's exact class of a design: with θ = 0, `Puu3::from_params` gives bit-identical models to
/// the designs with the same (a − b, l, α, Δd, η).
pub fn class_key(p: &Puu3Params) -> Option<[u64; 5]> {
    (p.theta == 0.0).then(|| [p.a - p.b, p.l, p.alpha, p.stroke, p.cone].map(f64::to_bits))
}

/// IK of one limb (docs/model.md §2): the root d = d_i0·L_i − σ_i √disc of
/// d² - 2d(d_i0·L_i) + L_i·L_i - l² = 0 on the limb's working branch σ_i (the negative root for the
/// paper's designs), or None when the discriminant is negative.
pub fn inverse_kinematics(m: &Puu3, limb: &Limb, p: &Vec3) -> Option<LimbPose> {
    let (leg, along, disc) = leg_terms(m, limb, p);
    // A NaN (a point so far out that |L|² overflows) is refused too.
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let d = along - limb.branch * disc.sqrt();
    Some(LimbPose {
        d,
        link_dir: (leg - d * limb.rail_dir) * m.inv_link,
    })
}

/// IK of all three limbs.
pub fn inverse_kinematics_all(m: &Puu3, p: &Vec3) -> [Option<LimbPose>; 3] {
    m.limbs.map(|limb| inverse_kinematics(m, &limb, p))
}

// The shared FK maths, at the paths they have always had (the rotary delta uses them too).
pub use crate::mechanism::common::{trilaterate, ForwardSolutions};

/// Forward kinematics in the robust form of docs/model.md §3.2: the line where the two radical planes
/// meet, p = e_1 + x0 + s n with n = (e_2 - e_1) × (e_3 - e_1), intersected with the first sphere.
pub fn forward_kinematics(m: &Puu3, d: [f64; 3]) -> ForwardSolutions {
    let e: [Vec3; 3] = std::array::from_fn(|i| m.limbs[i].rail_offset + d[i] * m.limbs[i].rail_dir);
    trilaterate(&e, m.link)
}

/// The Jacobian J = J_q⁻¹ J_x of docs/model.md §4 (q̇ = J ẋ); None where some l_i0·d_i0 = 0.
pub fn jacobian(m: &Puu3, poses: &[LimbPose; 3]) -> Option<Matrix3<f64>> {
    let mut j = Matrix3::zeros();
    for (i, (pose, limb)) in poses.iter().zip(&m.limbs).enumerate() {
        let c = pose.link_dir.dot(&limb.rail_dir);
        if c == 0.0 {
            return None;
        }
        j.set_row(i, &(pose.link_dir / c).transpose());
    }
    Some(j)
}

/// Rows of c1·c2·c3·J, where c_i = l_i0·d_i0: the same condition number as J (κ is scale free) but
/// no division, so that c_i → 0 gives rank loss (1/κ → 0) instead of an infinity.
pub fn scaled_jacobian_rows(m: &Puu3, link_dirs: &[Vec3; 3]) -> [Vec3; 3] {
    let c0 = link_dirs[0].dot(&m.limbs[0].rail_dir);
    let c1 = link_dirs[1].dot(&m.limbs[1].rail_dir);
    let c2 = link_dirs[2].dot(&m.limbs[2].rail_dir);
    [
        link_dirs[0] * (c1 * c2),
        link_dirs[1] * (c0 * c2),
        link_dirs[2] * (c0 * c1),
    ]
}

/// The two cone angles (radians) of one limb at a link direction (docs/model.md §5).
pub fn cone_angles(limb: &Limb, link_dir: &Vec3) -> [f64; 2] {
    [
        limb.cone_normal1.dot(link_dir).clamp(-1.0, 1.0).asin(),
        limb.cone_normal2.dot(link_dir).clamp(-1.0, 1.0).asin(),
    ]
}

/// The tests of one limb (reach, stroke low, stroke high, cone 1, cone 2) from its IK quantities:
/// the leg vector L_i = p - (a_i - b_i), `along` = d_i0·L_i, the discriminant, and `root` =
/// sqrt(max(disc, 0)). Returns l_i0 when the limb passes. Split out of [`evaluate_point`] so that
/// the CPU's row kernel can take the square roots of many voxels at once (see `cpu::reduce`).
#[inline(always)]
pub fn limb_check(
    m: &Puu3,
    limb: &Limb,
    leg: &Vec3,
    along: f64,
    disc: f64,
    root: f64,
) -> Result<Vec3, FailReason> {
    limb_check_near::<false>(m, limb, leg, along, disc, root, &NearTest::NONE, 0, &mut 0)
        .map(|(dir, _)| dir)
}

/// What a limb that passed keeps for its near flags ([`pass_flags`]), taken later, and only
/// where they count: when the whole voxel passes, or when a later limb fails within reach.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PassTerms {
    pub disc: f64,
    pub d: f64,
    /// |l_i0·d_i0| = √disc/l.
    pub c: f64,
    /// |n_ij·l_i0|.
    pub n: [f64; 2],
}

/// The near flags (bits 0..5, in the order of [`limb_check_near`]) of a limb that passed at
/// p, with link direction `dir`: all five close to the reach cylinder, else those the
/// [`NearTest`] flags.
#[inline(always)]
pub fn pass_flags(m: &Puu3, limb: &Limb, t: &NearTest, terms: &PassTerms, dir: &Vec3) -> u32 {
    if terms.disc < t.curved {
        return 0b11111;
    }
    let slacks = limb_slacks(m, limb, terms.disc, terms.d, terms.c, dir, terms.n, t);
    slacks
        .iter()
        .enumerate()
        .fold(0, |bits, (k, &(_, hit))| bits | u32::from(hit) << k)
}

// The near-test mask's "failing constraint beyond reach" bit, shared by every mechanism.
pub use crate::kernel::FAR_FAILURE;

/// The cheap test, made alongside the feasibility test, for the voxels whose sub-points
/// (`mechanism::puu3::subvoxel`) may not all share the centre's feasibility: those with some constraint's
/// surface within the sub-points' reach. The distance to a surface is, to first order, the
/// constraint's slack g over |∇g|; each test uses a bound of it that needs no square root or
/// division, so that it costs a few multiplications per constraint. For a failing voxel only the
/// failing constraint is tested: when it alone is out of reach, so are the sub-points, whatever
/// the rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearTest {
    /// The voxel edge h.
    pub h: f64,
    /// The sub-points' farthest reach, r = [`crate::subpoints::SUB_POINT_REACH`]·h.
    pub reach: f64,
    /// The reach constraint is a cylinder of radius l about the rail (|L_⊥|² = l² − disc), so
    /// its distance l − |L_⊥| is below r when disc < this (r·(2l − r), or always when r ≥ l) ...
    pub reach_inside: f64,
    /// ... and above −r when −disc < this (r·(2l + r)).
    pub reach_outside: f64,
    /// Below this disc ([`CURVED_REACH`]·h·l) a limb's stroke and cone surfaces
    /// bend too much for first-order distances: they are always flagged.
    pub curved: f64,
    /// The sub-points' offsets for this voxel edge, found once.
    pub offsets: crate::subpoints::SubOffsets,
}

impl NearTest {
    /// No voxel is near (for the callers that do not estimate errors).
    pub const NONE: NearTest = NearTest {
        h: 0.0,
        reach: 0.0,
        reach_inside: f64::NEG_INFINITY,
        reach_outside: f64::NEG_INFINITY,
        curved: f64::NEG_INFINITY,
        offsets: crate::subpoints::SubOffsets::ZERO,
    };

    pub fn new(m: &Puu3, h: f64) -> NearTest {
        let r = crate::subpoints::SUB_POINT_REACH * h;
        NearTest {
            h,
            reach: r,
            reach_inside: if r < m.link {
                r * (2.0 * m.link - r)
            } else {
                f64::INFINITY
            },
            reach_outside: r * (2.0 * m.link + r),
            curved: CURVED_REACH * h * m.link,
            offsets: crate::subpoints::SubOffsets::new(h),
        }
    }

    /// How far the sub-points reach along a unit normal (with the margin).
    #[inline(always)]
    pub fn along(&self, n: &Vec3) -> f64 {
        self.h * crate::subpoints::reach_along(n)
    }

    /// Whether the reach cylinder may be within reach, from the discriminant.
    #[inline(always)]
    pub fn reach_near(&self, disc: f64) -> bool {
        if disc < 0.0 {
            -disc < self.reach_outside
        } else {
            disc < self.reach_inside
        }
    }

    /// Whether a stroke limit with slack `slack` may be within reach (c = |l_i0·d_i0|, the
    /// surface's normal ±l_i0 = ±`dir`): first against the farthest reach, which settles almost
    /// every voxel with one comparison, then along the normal.
    #[inline(always)]
    pub fn stroke_near(&self, slack: f64, c: f64, dir: impl FnOnce() -> Vec3) -> bool {
        let distance = slack.abs() * c;
        distance < self.reach && distance < self.along(&dir())
    }

    /// Whether a cone test with slack g (sin η − |n·l_i0|) may be within reach.
    #[inline(always)]
    pub fn cone_near(&self, m: &Puu3, g: f64, c: f64, cone_rail: f64) -> bool {
        g.abs() * m.link * c < self.reach * (c + cone_rail)
    }
}

/// [`limb_check`], and with `NEAR` the [`NearTest`] of the failing constraint: the bit
/// `5·limb + c` of `near` is set for the constraint c (0 reach, 1 stroke low, 2 stroke high,
/// 3 cone 1, 4 cone 2) that fails if its surface may lie within reach of a sub-point, else
/// [`FAR_FAILURE`] (every sub-point fails it too). A limb that passes gives its link direction
/// and the terms of its own flags ([`pass_flags`], the same bits for each constraint).
///
/// The bounds: the stroke limits have ∇d_i = l_i0/(l_i0·d_i0), so a stroke slack times
/// |l_i0·d_i0| = √disc/l is its distance, and the surface's normal is ±l_i0, along which the
/// sub-points reach at most [`crate::subpoints::reach_along`]; a cone test g = sin η − |n·l_i0|
/// has |∇(n·l_i0)| = |n − k l_i0|/l ≤ (1 + |k|)/l with k = (n·d_i0)/(l_i0·d_i0), so its distance
/// is at least |g|·l/(1 + |k|), compared with the sub-points' farthest reach.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn limb_check_near<const NEAR: bool>(
    m: &Puu3,
    limb: &Limb,
    leg: &Vec3,
    along: f64,
    disc: f64,
    root: f64,
    t: &NearTest,
    bit: u32,
    near: &mut u32,
) -> Result<(Vec3, PassTerms), FailReason> {
    // A failing constraint beyond reach: every sub-point fails it too, whatever else is near.
    let fail =
        |near: &mut u32, c: u32, hit: bool| *near |= if hit { 1 << (bit + c) } else { FAR_FAILURE };
    // A NaN (a point so far out that |L|² overflows) is refused too.
    if disc.is_nan() || disc < 0.0 {
        if NEAR {
            fail(near, 0, t.reach_near(disc));
        }
        return Err(FailReason::NoIk);
    }
    let d = along - limb.branch * root;
    let c = root * m.inv_link;
    let dir_at = || (leg - d * limb.rail_dir) * m.inv_link;
    // Close to the reach cylinder the other surfaces bend too much to judge: flag them all.
    let curved = NEAR && disc < t.curved;
    if d < -m.half_stroke {
        if NEAR {
            fail(
                near,
                1,
                curved || t.stroke_near(d + m.half_stroke, c, dir_at),
            );
        }
        return Err(FailReason::StrokeLow);
    }
    if d > m.half_stroke {
        if NEAR {
            fail(
                near,
                2,
                curved || t.stroke_near(m.half_stroke - d, c, dir_at),
            );
        }
        return Err(FailReason::StrokeHigh);
    }
    let dir = dir_at();
    // |n·l_i0| <= sin η is |γ| <= η without the asin.
    let normals = [&limb.cone_normal1, &limb.cone_normal2];
    let reasons = [FailReason::ConeAxis1, FailReason::ConeAxis2];
    let mut n = [0.0; 2];
    for j in 0..2 {
        n[j] = normals[j].dot(&dir).abs();
        if n[j] > m.sin_cone {
            if NEAR {
                let g = m.sin_cone - n[j];
                fail(
                    near,
                    3 + j as u32,
                    curved || t.cone_near(m, g, c, limb.cone_rail[j]),
                );
            }
            return Err(reasons[j]);
        }
    }
    Ok((dir, PassTerms { disc, d, c, n }))
}

/// The slack of each constraint of a limb that reaches p (reach, stroke low, stroke high, cone 1,
/// cone 2: the bit order of [`limb_check_near`]) and whether the [`NearTest`] flags it, from the
/// limb's IK terms: d, c = |l_i0·d_i0|, the link direction and |n_ij·l_i0|.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn limb_slacks(
    m: &Puu3,
    limb: &Limb,
    disc: f64,
    d: f64,
    c: f64,
    dir: &Vec3,
    n: [f64; 2],
    t: &NearTest,
) -> [(f64, bool); 5] {
    let low = d + m.half_stroke;
    let high = m.half_stroke - d;
    let cone = |j: usize| {
        let g = m.sin_cone - n[j];
        (g, t.cone_near(m, g, c, limb.cone_rail[j]))
    };
    [
        (disc, t.reach_near(disc)),
        (low, t.stroke_near(low, c, || *dir)),
        (high, t.stroke_near(high, c, || *dir)),
        cone(0),
        cone(1),
    ]
}

/// The [`NearTest`] of every constraint of one limb at p, without stopping at a failure: the
/// bits (as in [`limb_check_near`], from bit 0) of the constraints that may be within reach, or
/// None when one is violated beyond reach (then so is every sub-point). A limb that cannot reach
/// p has only its reach bit: its other constraints are undefined there.
pub fn limb_near_all(m: &Puu3, limb: &Limb, p: &Vec3, t: &NearTest) -> Option<u32> {
    let (leg, along, disc) = leg_terms(m, limb, p);
    if disc.is_nan() {
        return None;
    }
    let reach = t.reach_near(disc);
    if disc < 0.0 {
        return reach.then_some(1);
    }
    if disc < t.curved {
        return Some(0b11111);
    }
    let root = disc.sqrt();
    let d = along - limb.branch * root;
    let c = root * m.inv_link;
    let dir = (leg - d * limb.rail_dir) * m.inv_link;
    let n = [
        limb.cone_normal1.dot(&dir).abs(),
        limb.cone_normal2.dot(&dir).abs(),
    ];
    let mut bits = 0;
    for (k, (slack, hit)) in limb_slacks(m, limb, disc, d, c, &dir, n, t)
        .into_iter()
        .enumerate()
    {
        if hit {
            bits |= 1 << k;
        } else if slack < 0.0 {
            return None;
        }
    }
    Some(bits)
}

/// The IK quantities of one limb at p: (L_i, d_i0·L_i, discriminant).
#[inline(always)]
pub fn leg_terms(m: &Puu3, limb: &Limb, p: &Vec3) -> (Vec3, f64, f64) {
    let leg = p - limb.rail_offset;
    let along = limb.rail_dir.dot(&leg);
    (leg, along, along * along - leg.dot(&leg) + m.link * m.link)
}

/// The scaled rows at four points in lanes, for `VoxelKernel::feasible_inverse_conditions` at
/// points where every limb passes its tests (without the tests): with [`inverse_condition`], bit
/// for bit what [`feasible_link_dirs`] and [`scaled_jacobian_rows`] give there (the same
/// operations in the same order: [`leg_terms`], the link direction of [`limb_check_near`]),
/// meaningless elsewhere.
impl crate::condition::RowsInLanes for Puu3 {
    #[inline(always)]
    fn rows_in_lanes(&self, p: [crate::lanes::F64x4; 3]) -> [[crate::lanes::F64x4; 3]; 3] {
        use crate::condition::dot_lanes as dot;
        use crate::lanes::{F64x4, Real};
        let m = self;
        let s = F64x4::splat;
        let mut dirs = [[s(0.0); 3]; 3];
        let mut c = [s(0.0); 3];
        for (k, limb) in m.limbs.iter().enumerate() {
            let rail = [s(limb.rail_dir.x), s(limb.rail_dir.y), s(limb.rail_dir.z)];
            let o = &limb.rail_offset;
            let leg = [p[0] - s(o.x), p[1] - s(o.y), p[2] - s(o.z)];
            let along = dot(rail, leg);
            let disc = along * along - dot(leg, leg) + s(m.link * m.link);
            let root = F64x4::select(disc.lt(s(0.0)), s(0.0), disc).sqrt();
            let d = along - s(limb.branch) * root;
            for a in 0..3 {
                dirs[k][a] = (leg[a] - d * rail[a]) * s(m.inv_link);
            }
            c[k] = dot(dirs[k], rail);
        }
        let scale = [c[1] * c[2], c[0] * c[2], c[0] * c[1]];
        let mut rows = dirs;
        for (row, scale) in rows.iter_mut().zip(scale) {
            for x in row.iter_mut() {
                *x = *x * scale;
            }
        }
        rows
    }
}

/// The link directions l_i0 at p when every limb passes its tests, else the first failing reason.
/// Limbs are tested in turn, each for reach, stroke, cone axis 1 and cone axis 2, and the first
/// failure ends the test: most voxels of a box fail on the first limb, after one IK.
#[inline(always)]
pub fn feasible_link_dirs(m: &Puu3, p: &Vec3) -> Result<[Vec3; 3], FailReason> {
    let (leg, along, disc) = leg_terms(m, &m.limbs[0], p);
    feasible_link_dirs_after_first(m, p, (leg, along, disc, disc.max(0.0).sqrt()))
}

/// [`feasible_link_dirs`] with the first limb's IK terms (L, d·L, disc, sqrt(max(disc, 0)))
/// already computed, as the CPU's row kernel computes them for many voxels at once.
#[inline(always)]
pub fn feasible_link_dirs_after_first(
    m: &Puu3,
    p: &Vec3,
    first: (Vec3, f64, f64, f64),
) -> Result<[Vec3; 3], FailReason> {
    feasible_link_dirs_near::<false>(m, p, first, &NearTest::NONE, &mut 0)
}

/// [`feasible_link_dirs_after_first`] with the [`NearTest`] of every constraint it evaluates
/// (the bits of `near` as in [`limb_check_near`]), where they count: a voxel whose failing
/// constraint is beyond reach ([`FAR_FAILURE`]) has a share of 0 whatever the limbs before it,
/// so their flags are taken only for a voxel that passes or fails within reach.
#[inline(always)]
pub fn feasible_link_dirs_near<const NEAR: bool>(
    m: &Puu3,
    p: &Vec3,
    first: (Vec3, f64, f64, f64),
    t: &NearTest,
    near: &mut u32,
) -> Result<[Vec3; 3], FailReason> {
    feasible_link_dirs_failing_limb::<NEAR>(m, p, first, t, near).map_err(|(reason, _)| reason)
}

/// [`feasible_link_dirs_near`] with the failing limb's index beside the reason.
#[inline(always)]
pub fn feasible_link_dirs_failing_limb<const NEAR: bool>(
    m: &Puu3,
    p: &Vec3,
    first: (Vec3, f64, f64, f64),
    t: &NearTest,
    near: &mut u32,
) -> Result<[Vec3; 3], (FailReason, usize)> {
    let mut link_dirs = [Vec3::zeros(); 3];
    let mut terms = [PassTerms::default(); 3];
    // The flags of the limbs before `upto`, which passed.
    let flags_before = |near: &mut u32, upto: usize, dirs: &[Vec3; 3], terms: &[PassTerms; 3]| {
        for k in 0..upto {
            *near |= pass_flags(m, &m.limbs[k], t, &terms[k], &dirs[k]) << (5 * k);
        }
    };
    for (k, limb) in m.limbs.iter().enumerate() {
        let (leg, along, disc, root) = if k == 0 {
            first
        } else {
            let (leg, along, disc) = leg_terms(m, limb, p);
            (leg, along, disc, disc.max(0.0).sqrt())
        };
        let bit = 5 * k as u32;
        match limb_check_near::<NEAR>(m, limb, &leg, along, disc, root, t, bit, near) {
            Ok((dir, passed)) => {
                link_dirs[k] = dir;
                terms[k] = passed;
            }
            Err(reason) => {
                if NEAR && *near & FAR_FAILURE == 0 {
                    flags_before(near, k, &link_dirs, &terms);
                }
                return Err((reason, k));
            }
        }
    }
    if NEAR {
        flags_before(near, 3, &link_dirs, &terms);
    }
    Ok(link_dirs)
}

/// The feasibility test of docs/model.md §5 and 1/κ at one point: Ok(1/κ) or the first failing reason.
pub fn evaluate_point(m: &Puu3, p: &Vec3) -> Result<f64, FailReason> {
    let link_dirs = feasible_link_dirs(m, p)?;
    Ok(inverse_condition(&scaled_jacobian_rows(m, &link_dirs)))
}

/// 1/κ at p wherever every limb has an IK solution (the constraints aside), else 0: the value a
/// voxel cut by the boundary carries in the sub-voxel estimate of GDI. At the reach boundary
/// l_i0·d_i0 → 0 and so does 1/κ, so 0 is its limit there.
pub fn inverse_condition_unconstrained(m: &Puu3, p: &Vec3) -> f64 {
    let mut dirs = [Vec3::zeros(); 3];
    for (limb, dir) in m.limbs.iter().zip(&mut dirs) {
        match inverse_kinematics(m, limb, p) {
            Some(pose) => *dir = pose.link_dir,
            None => return 0.0,
        }
    }
    inverse_condition(&scaled_jacobian_rows(m, &dirs))
}

/// Signed margins of every constraint at a point, each normalised to a dimensionless scale so that
/// "within rounding of its limit" can be checked: positive is satisfied. Order: for each limb,
/// reach (disc / l²), stroke low ((d + Δd/2)/l), stroke high ((Δd/2 - d)/l), cone 1, cone 2
/// (sin η - |n·l_i0|). A limb that cannot be reached has only its reach margin (the rest NaN-free 0).
pub fn constraint_margins(m: &Puu3, p: &Vec3) -> [[f64; 5]; 3] {
    std::array::from_fn(|i| {
        let limb = &m.limbs[i];
        let leg = p - limb.rail_offset;
        let along = limb.rail_dir.dot(&leg);
        let disc = along * along - leg.dot(&leg) + m.link * m.link;
        let l2 = m.link * m.link;
        match inverse_kinematics(m, limb, p) {
            None => [disc / l2, 0.0, 0.0, 0.0, 0.0],
            Some(pose) => [
                disc / l2,
                (pose.d + m.half_stroke) / m.link,
                (m.half_stroke - pose.d) / m.link,
                m.sin_cone - limb.cone_normal1.dot(&pose.link_dir).abs(),
                m.sin_cone - limb.cone_normal2.dot(&pose.link_dir).abs(),
            ],
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{preset, Design};
    use approx::assert_relative_eq;

    #[test]
    fn home_pose_matches_fk_lower_solution() {
        let m = Puu3::new(&preset("paper-max-volume").unwrap());
        let home = m.home.unwrap();
        let fk = forward_kinematics(&m, [0.0; 3]).working().unwrap();
        assert_relative_eq!(home, fk, epsilon = 1e-12);
        assert_relative_eq!(home.z, -(60f64).sqrt(), epsilon = 1e-12);
    }

    #[test]
    fn cone_normals_are_orthonormal_to_home_dir() {
        let d = Design::from_ratios("t", 2.0, 0.7, 3.0, 40.0, 25.0, 2.0, 20.0).unwrap();
        let m = Puu3::new(&d);
        for limb in &m.limbs {
            assert_relative_eq!(limb.cone_normal1.norm(), 1.0, epsilon = 1e-12);
            assert_relative_eq!(limb.cone_normal2.norm(), 1.0, epsilon = 1e-12);
            assert_relative_eq!(limb.cone_normal1.dot(&limb.home_dir), 0.0, epsilon = 1e-12);
            assert_relative_eq!(limb.cone_normal2.dot(&limb.home_dir), 0.0, epsilon = 1e-12);
            assert_relative_eq!(limb.cone_normal1.z, 0.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn fail_reason_codes_round_trip() {
        for r in FailReason::ALL {
            assert_eq!(FailReason::from_code(r as u32), Some(r));
        }
        assert_eq!(FailReason::from_code(0), None);
        assert_eq!(FailReason::from_code(6), None);
    }
}
