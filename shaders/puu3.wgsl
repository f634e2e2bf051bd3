// The 3-PUU's kinematics and per-point test, combined with common.wgsl and an entry file (see
// src/gpu/shaders.rs). Twin of src/kinematics.rs and src/subvoxel.rs (f64): the functions below
// have the same names and do the same operations in the same order, in f32. The structs mirror
// src/gpu/types.rs.
//
// What every mechanism's file defines for the generic kernels: struct Design (its first member
// `grid: Grid`), evaluate_point, check_limbs (the point's tests without 1/κ; their near flags
// take 5 bits a limb, bits 0..14, and MODE_BIT, bit 15, for a constraint of the whole point
// such as the rotary delta's assembly mode, besides FAR_FAILURE: `refine` packs them in 16),
// sub_point_plan,
// sub_point_passes and inverse_condition_unconstrained. The prelude adds this mechanism's fail
// codes: NO_IK, STROKE_LOW, STROKE_HIGH, CONE_AXIS1, CONE_AXIS2 (FailReason in
// src/kinematics.rs).

// Mirrors GpuLimb. Every vec4 uses xyz; w is padding.
struct Limb {
    rail_offset: vec4<f32>,   // a_i - b_i
    rail_dir: vec4<f32>,      // xyz: d_i0; w: σ_i, the IK branch of the home pose (±1)
    cone_normal1: vec4<f32>,  // xyz: n_i1; w: |n_i1·d_i0|
    cone_normal2: vec4<f32>,  // xyz: n_i2; w: |n_i2·d_i0|
}

// Mirrors GpuPuu3Design: one design and its voxel grid.
struct Design {
    grid: Grid,
    limbs: array<Limb, 3>,
    link: f32,
    inv_link: f32,
    half_stroke: f32,
    sin_cone: f32,
}

struct LimbPose {
    d: f32,
    link_dir: vec3<f32>,
    reached: bool,
}

// IK of one limb: the root d = d_i0·L_i - σ_i sqrt(disc) of d² - 2d(d_i0·L_i) + L_i·L_i - l² = 0 on
// the limb's working branch σ_i (see inverse_kinematics in src/kinematics.rs).
fn inverse_kinematics(des: Design, limb: Limb, p: vec3<f32>) -> LimbPose {
    let leg = p - limb.rail_offset.xyz;
    let along = dot(limb.rail_dir.xyz, leg);
    let disc = along * along - dot(leg, leg) + des.link * des.link;
    if (!(disc >= 0.0)) {
        return LimbPose(0.0, vec3<f32>(0.0), false);
    }
    let d = along - limb.rail_dir.w * sqrt(disc);
    return LimbPose(d, (leg - d * limb.rail_dir.xyz) * des.inv_link, true);
}

// Rows of c1·c2·c3·J with c_i = l_i0·d_i0: the condition number of J without dividing by c_i.
fn scaled_jacobian_rows(des: Design, link_dirs: array<vec3<f32>, 3>) -> array<vec3<f32>, 3> {
    let c0 = dot(link_dirs[0], des.limbs[0].rail_dir.xyz);
    let c1 = dot(link_dirs[1], des.limbs[1].rail_dir.xyz);
    let c2 = dot(link_dirs[2], des.limbs[2].rail_dir.xyz);
    return array<vec3<f32>, 3>(link_dirs[0] * (c1 * c2), link_dirs[1] * (c0 * c2), link_dirs[2] * (c0 * c1));
}

// The near test's reach (NearTest in src/kinematics.rs) at voxel edge h.
struct NearTest {
    h: f32,
    reach: f32,
    reach_inside: f32,
    reach_outside: f32,
    curved: f32,
}

fn near_test(des: Design, h: f32) -> NearTest {
    let reach = SUB_POINT_REACH * h;
    var reach_inside = 3.0e38;
    if (reach < des.link) {
        reach_inside = reach * (2.0 * des.link - reach);
    }
    return NearTest(h, reach, reach_inside, reach * (2.0 * des.link + reach), CURVED_REACH * h * des.link);
}

fn reach_near(t: NearTest, disc: f32) -> bool {
    return select(disc < t.reach_inside, -disc < t.reach_outside, disc < 0.0);
}

fn stroke_near(t: NearTest, slack: f32, c: f32, dir: vec3<f32>) -> bool {
    let distance = abs(slack) * c;
    return distance < t.reach && distance < t.h * reach_along(dir);
}

fn cone_near(des: Design, t: NearTest, g: f32, c: f32, cone_rail: f32) -> bool {
    return abs(g) * des.link * c < t.reach * (c + cone_rail);
}

// Bit 31 of a near mask, FAR_FAILURE (prelude): the failing constraint is beyond reach.

// Each constraint's slack (reach, stroke low, stroke high, cone 1, cone 2) of a limb that reaches
// the point, and whether the near test flags it (limb_slacks in src/kinematics.rs).
struct LimbSlacks {
    slack: array<f32, 5>,
    near: array<bool, 5>,
}

fn limb_slacks(des: Design, t: NearTest, limb: Limb, disc: f32, d: f32, c: f32, dir: vec3<f32>, n1: f32, n2: f32) -> LimbSlacks {
    let slack = array<f32, 5>(disc, d + des.half_stroke, des.half_stroke - d, des.sin_cone - n1, des.sin_cone - n2);
    return LimbSlacks(slack, array<bool, 5>(reach_near(t, disc), stroke_near(t, slack[1], c, dir),
        stroke_near(t, slack[2], c, dir), cone_near(des, t, slack[3], c, limb.cone_normal1.w),
        cone_near(des, t, slack[4], c, limb.cone_normal2.w)));
}

// The bits (from bit 0) of the flagged constraints.
fn flagged_bits(s: LimbSlacks) -> u32 {
    var bits = 0u;
    for (var k = 0u; k < 5u; k++) {
        bits |= select(0u, 1u << k, s.near[k]);
    }
    return bits;
}

struct LimbsResult {
    reason: u32,
    // The failing limb (feasible_link_dirs_failing_limb in src/kinematics.rs).
    limb: u32,
    link_dirs: array<vec3<f32>, 3>,
    // The near test's mask (limb_check_near in src/kinematics.rs): bit 5·limb + c for each
    // constraint c (0 reach, 1 stroke low, 2 stroke high, 3 cone 1, 4 cone 2) whose surface may
    // lie within a sub-point's reach, FAR_FAILURE when the failing one is beyond reach; 0
    // where check_limbs is asked for no flags (field mode, and reduce's first dispatch).
    near: u32,
}

fn fail_flag(hit: bool, bit: u32) -> u32 {
    return select(FAR_FAILURE, 1u << bit, hit);
}

// The limb tests at one point: limb by limb, reach, stroke, cone 1, cone 2; the first failure
// ends them (see limb_check_near and feasible_link_dirs_near in src/kinematics.rs). With
// `with_near` false (a constant at every call, so that the compiler drops it) no flag is taken.
fn check_limbs(des: Design, p: vec3<f32>, with_near: bool) -> LimbsResult {
    let t = near_test(des, des.grid.first_centre.w);
    var out: LimbsResult;
    out.reason = FEASIBLE;
    out.near = 0u;
    for (var i = 0u; i < 3u; i++) {
        let limb = des.limbs[i];
        let bit = 5u * i;
        out.limb = i;
        let leg = p - limb.rail_offset.xyz;
        let along = dot(limb.rail_dir.xyz, leg);
        let disc = along * along - dot(leg, leg) + des.link * des.link;
        if (!(disc >= 0.0)) {
            out.reason = NO_IK;
            if (with_near) {
                out.near |= fail_flag(reach_near(t, disc), bit);
            }
            return out;
        }
        let root = sqrt(disc);
        let d = along - limb.rail_dir.w * root;
        let c = root * des.inv_link;
        let dir = (leg - d * limb.rail_dir.xyz) * des.inv_link;
        // Close to the reach cylinder the other surfaces bend too much to judge: flag them all.
        let curved = disc < t.curved;
        if (d < -des.half_stroke) {
            out.reason = STROKE_LOW;
            if (with_near) {
                out.near |= fail_flag(curved || stroke_near(t, d + des.half_stroke, c, dir), bit + 1u);
            }
            return out;
        }
        if (d > des.half_stroke) {
            out.reason = STROKE_HIGH;
            if (with_near) {
                out.near |= fail_flag(curved || stroke_near(t, des.half_stroke - d, c, dir), bit + 2u);
            }
            return out;
        }
        let n1 = abs(dot(limb.cone_normal1.xyz, dir));
        if (n1 > des.sin_cone) {
            out.reason = CONE_AXIS1;
            if (with_near) {
                out.near |= fail_flag(curved || cone_near(des, t, des.sin_cone - n1, c, limb.cone_normal1.w), bit + 3u);
            }
            return out;
        }
        let n2 = abs(dot(limb.cone_normal2.xyz, dir));
        if (n2 > des.sin_cone) {
            out.reason = CONE_AXIS2;
            if (with_near) {
                out.near |= fail_flag(curved || cone_near(des, t, des.sin_cone - n2, c, limb.cone_normal2.w), bit + 4u);
            }
            return out;
        }
        if (with_near) {
            out.near |= select(flagged_bits(limb_slacks(des, t, limb, disc, d, c, dir, n1, n2)), 31u, curved) << bit;
        }
        out.link_dirs[i] = dir;
    }
    return out;
}

// The feasibility test and 1/κ at one point (see evaluate_point in src/kinematics.rs), with the
// near flags or without (near = 0).
fn evaluate_point(des: Design, p: vec3<f32>, with_near: bool) -> PointResult {
    let limbs = check_limbs(des, p, with_near);
    if (limbs.reason != FEASIBLE) {
        return PointResult(limbs.reason, 0.0, limbs.near, limbs.limb);
    }
    let rows = scaled_jacobian_rows(des, limbs.link_dirs);
    return PointResult(FEASIBLE, inverse_condition(rows[0], rows[1], rows[2]), limbs.near, 0u);
}

// The near test of every constraint of one limb, without stopping at a failure (limb_near_all in
// src/kinematics.rs): the bits from bit 0, or FAR_FAILURE when one is violated beyond reach.
fn limb_near_all(des: Design, limb: Limb, p: vec3<f32>, t: NearTest) -> u32 {
    let leg = p - limb.rail_offset.xyz;
    let along = dot(limb.rail_dir.xyz, leg);
    let disc = along * along - dot(leg, leg) + des.link * des.link;
    let reach = reach_near(t, disc);
    // A NaN is refused (reach_near(NaN) is false).
    if (!(disc >= 0.0)) {
        return select(FAR_FAILURE, 1u, reach);
    }
    if (disc < t.curved) {
        return 31u;
    }
    let root = sqrt(disc);
    let d = along - limb.rail_dir.w * root;
    let c = root * des.inv_link;
    let dir = (leg - d * limb.rail_dir.xyz) * des.inv_link;
    let s = limb_slacks(des, t, limb, disc, d, c, dir,
                        abs(dot(limb.cone_normal1.xyz, dir)), abs(dot(limb.cone_normal2.xyz, dir)));
    for (var k = 0u; k < 5u; k++) {
        if (!s.near[k] && s.slack[k] < 0.0) {
            return FAR_FAILURE;
        }
    }
    return flagged_bits(s);
}

// What the flagged constraints' planes say of a voxel's sub-points (flagged_surfaces and
// planes_share in src/subvoxel.rs): bit c for its own sub-point c, bit 8 + c for its mirror
// twin's. Each plane is applied to the sixteen as it is found, so that no array of planes is
// kept (an array indexed by a count lives in memory on a software adapter, which made the
// planes cost half the kernel there).
struct PlaneVerdicts {
    // Beyond some plane by more than the margin: infeasible.
    beyond: u32,
    // Within the margin of some plane: tested exactly.
    unclear: u32,
    // False when some surface cannot be taken as a plane (an unreachable limb's, or one of zero
    // gradient): every sub-point not beyond a plane is then tested.
    complete: bool,
}

// One plane (unit normal n toward the feasible side, the centre's signed distance) applied to
// the sub-points, the twin's too with `twin`.
fn apply_plane(v: ptr<function, PlaneVerdicts>, n: vec3<f32>, distance: f32, h: f32, twin: bool) {
    let margin = SUB_POINT_MARGIN * h;
    for (var c = 0u; c < 8u; c++) {
        let own = distance + dot(n, sub_offset_mirrored(c, false) * h);
        (*v).beyond |= select(0u, 1u << c, own < -margin);
        (*v).unclear |= select(1u << c, 0u, own > margin);
        if (twin) {
            let other = distance + dot(n, sub_offset_mirrored(c, true) * h);
            (*v).beyond |= select(0u, 256u << c, other < -margin);
            (*v).unclear |= select(256u << c, 0u, other > margin);
        }
    }
}

// The flagged constraints' surfaces as planes, from the gradients in closed form, applied to the
// sub-points (see flagged_surfaces in src/subvoxel.rs). A limb's constraints are taken by a loop
// over the set bits, with one apply_plane, so that a SIMD group runs as many planes as its
// busiest lane has, not one for every constraint that some lane flagged.
fn plane_verdicts(des: Design, p: vec3<f32>, near: u32, twin: bool) -> PlaneVerdicts {
    let h = des.grid.first_centre.w;
    var out = PlaneVerdicts(0u, 0u, true);
    let curved = CURVED_REACH * h * des.link;
    for (var i = 0u; i < 3u; i++) {
        let bits = (near >> (5u * i)) & 31u;
        if (bits == 0u) {
            continue;
        }
        let limb = des.limbs[i];
        let e = limb.rail_dir.xyz;
        let leg = p - limb.rail_offset.xyz;
        let along = dot(e, leg);
        let disc = along * along - dot(leg, leg) + des.link * des.link;
        // Where the surfaces bend too much for their planes, every sub-point is tested.
        if (disc < curved) {
            return PlaneVerdicts(0u, 0xffffu, false);
        }
        // Unreachable, on the reach surface, or NaN: only the reach surface is known.
        let reached = disc > 0.0;
        if (!reached) {
            out.complete = false;
        }
        let root = sqrt(max(disc, 0.0));
        let d = along - limb.rail_dir.w * root;
        let c = root * des.inv_link;
        let dir = (leg - d * e) * des.inv_link;
        let c_signed = limb.rail_dir.w * c;
        let toward_d = dir * limb.rail_dir.w;
        var constraints = select(bits & 1u, bits, reached);
        while (constraints != 0u) {
            let q = firstTrailingBit(constraints);
            constraints &= constraints - 1u;
            var normal = vec3<f32>(0.0);
            var distance = 0.0;
            if (q == 0u) {
                let perp = leg - along * e;
                let norm = length(perp);
                if (!(norm > 0.0)) {
                    continue;
                }
                normal = -perp / norm;
                distance = des.link - norm;
            } else if (q == 1u) {
                normal = toward_d;
                distance = (d + des.half_stroke) * c;
            } else if (q == 2u) {
                normal = -toward_d;
                distance = (des.half_stroke - d) * c;
            } else {
                let n = select(limb.cone_normal1.xyz, limb.cone_normal2.xyz, q == 4u);
                let nd = dot(n, dir);
                let k = dot(n, e) / c_signed;
                let grad = n - k * dir;
                let norm = length(grad);
                if (!(norm > 0.0)) {
                    out.complete = false;
                    continue;
                }
                normal = -sign(nd) * grad / norm;
                distance = (des.sin_cone - abs(nd)) * des.link / norm;
            }
            apply_plane(&out, normal, distance, h, twin);
        }
    }
    return out;
}

// What the flagged constraints decide of the sub-points of the voxel of edge h at p and, with
// `twin`, of its mirror twin's (sub_voxel_fractions in src/subvoxel.rs): x, the bits (c for own
// sub-point c, 8 + c for the twin's) of those that pass, clear of every flagged plane on its
// feasible side; y, the bits of those to test exactly (sub_point_passes), within the margin of a
// plane or where the planes are not complete; those clearly beyond a plane fail. The other
// constraints' near test and the planes depend only on the centre: found once for both. The
// shares are the counts of passing bits over 8 (planes_share in src/subvoxel.rs); the caller
// runs the exact tests of all its voxels in one loop (thread_refined in reduce.wgsl).
fn sub_point_plan(des: Design, p: vec3<f32>, near_mask: u32, centre_feasible: bool, twin: bool) -> vec2<u32> {
    let h = des.grid.first_centre.w;
    var near = near_mask;
    if (!centre_feasible) {
        // The limbs before the failing one passed: their flags are already in the mask (the
        // failing constraint's bit is its highest).
        let t = near_test(des, h);
        let failing_limb = (31u - countLeadingZeros(near_mask)) / 5u;
        near &= (1u << (5u * failing_limb)) - 1u;
        for (var i = failing_limb; i < 3u; i++) {
            let bits = limb_near_all(des, des.limbs[i], p, t);
            if (bits == FAR_FAILURE) {
                return vec2<u32>(0u);
            }
            near |= bits << (5u * i);
        }
    }
    let v = plane_verdicts(des, p, near, twin);
    let open = ~v.beyond & select(0xffu, 0xffffu, twin);
    let tested = select(open, open & v.unclear, v.complete);
    return vec2<u32>(open & ~tested, tested);
}

// Whether sub-point b of the voxel at p passes (b ≥ 8: the mirror twin's, brought back by
// y → −y), tested exactly.
fn sub_point_passes(des: Design, p: vec3<f32>, b: u32) -> bool {
    return limbs_pass(des, p + sub_offset_mirrored(b & 7u, b >= 8u) * des.grid.first_centre.w);
}

// One limb's constraints at p alone: FEASIBLE where they hold, else the first failing code
// (limb_code in src/kinematics.rs), check_limbs's tests operation for operation.
fn limb_code(des: Design, i: u32, p: vec3<f32>) -> u32 {
    let limb = des.limbs[i];
    let leg = p - limb.rail_offset.xyz;
    let along = dot(limb.rail_dir.xyz, leg);
    let disc = along * along - dot(leg, leg) + des.link * des.link;
    if (!(disc >= 0.0)) {
        return NO_IK;
    }
    let root = sqrt(disc);
    let d = along - limb.rail_dir.w * root;
    let dir = (leg - d * limb.rail_dir.xyz) * des.inv_link;
    if (d < -des.half_stroke) {
        return STROKE_LOW;
    }
    if (d > des.half_stroke) {
        return STROKE_HIGH;
    }
    if (abs(dot(limb.cone_normal1.xyz, dir)) > des.sin_cone) {
        return CONE_AXIS1;
    }
    if (abs(dot(limb.cone_normal2.xyz, dir)) > des.sin_cone) {
        return CONE_AXIS2;
    }
    return FEASIBLE;
}

// Whether every limb passes its constraints at p (feasible_link_dirs in src/kinematics.rs).
fn limbs_pass(des: Design, p: vec3<f32>) -> bool {
    for (var i = 0u; i < 3u; i++) {
        if (limb_code(des, i, p) != FEASIBLE) {
            return false;
        }
    }
    return true;
}

// 1/κ where every limb has an IK solution, else 0 (see inverse_condition_unconstrained).
fn inverse_condition_unconstrained(des: Design, p: vec3<f32>) -> f32 {
    var link_dirs: array<vec3<f32>, 3>;
    for (var i = 0u; i < 3u; i++) {
        let pose = inverse_kinematics(des, des.limbs[i], p);
        if (!pose.reached) {
            return 0.0;
        }
        link_dirs[i] = pose.link_dir;
    }
    let rows = scaled_jacobian_rows(des, link_dirs);
    return inverse_condition(rows[0], rows[1], rows[2]);
}

