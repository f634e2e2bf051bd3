// The rotary delta's kinematics and per-point test, combined with common.wgsl and an entry file
// (see src/gpu/shaders.rs). Twin of src/mechanism/rotary_delta.rs (f64): the functions below have
// the same names and do the same operations in the same order, in f32. The structs mirror
// src/gpu/types.rs. The prelude adds this mechanism's fail codes: NO_IK, ANGLE_LOW, ANGLE_HIGH,
// BALL_JOINT, UPPER_MODE.

// Mirrors GpuDeltaLimb. Every vec4 uses xyz; w is padding.
struct DeltaLimb {
    radial: vec4<f32>,       // u_i
    tangent: vec4<f32>,      // t_i, the shoulder axis
    offset: vec4<f32>,       // (r − R) u_i: w_i = p + offset
    limit_low: vec4<f32>,    // Q_i(θ_min): the angle limit is met where |p − Q_i| = ℓ
    limit_high: vec4<f32>,   // Q_i(θ_max)
}

// Mirrors GpuDeltaDesign: one design and its voxel grid.
struct Design {
    grid: Grid,
    limbs: array<DeltaLimb, 3>,
    arm: f32,
    forearm: f32,
    arm2_minus_forearm2: f32,
    inv_two_arm: f32,
    angle_min: f32,
    angle_max: f32,
    pseudo_min: f32,         // pseudo_angle of θ_min and θ_max: what the limit tests compare
    pseudo_max: f32,
    ball_reach: f32,         // ℓ sin η: the ball joints hold while |p·t_i| <= this
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

// A cos θ + B sin θ = C with w_i = p + offset, A = w·u, B = −w_z, C = (|w|² + L² − ℓ²)/(2L);
// disc = A² + B² − C² (loop_terms in rotary_delta.rs).
struct LoopTerms {
    w: vec3<f32>,
    a: f32,
    b: f32,
    c: f32,
    disc: f32,
}

fn loop_terms(des: Design, limb: DeltaLimb, p: vec3<f32>) -> LoopTerms {
    let w = p + limb.offset.xyz;
    let a = dot(w, limb.radial.xyz);
    let b = -w.z;
    let c = (dot(w, w) + des.arm2_minus_forearm2) * des.inv_two_arm;
    return LoopTerms(w, a, b, c, a * a + b * b - c * c);
}

struct DeltaPose {
    pseudo: f32,
    forearm_dir: vec3<f32>,
    c: f32,
}

// The working branch (elbow out, the larger cos θ): cos θ = (AC + |B|s)/ρ²,
// sin θ = (BC − sgn(B)·As)/ρ², s = √disc (limb_pose in rotary_delta.rs).
fn limb_pose(des: Design, limb: DeltaLimb, t: LoopTerms) -> DeltaPose {
    let s = sqrt(t.disc);
    let inv_rho2 = 1.0 / (t.a * t.a + t.b * t.b);
    let sign = select(-1.0, 1.0, t.b >= 0.0);
    let cs = (t.a * t.c + abs(t.b) * s) * inv_rho2;
    let sn = (t.b * t.c - sign * t.a * s) * inv_rho2;
    let up = vec3<f32>(0.0, 0.0, 1.0);
    let arm_dir = cs * limb.radial.xyz - sn * up;
    let forearm_dir = (t.w - des.arm * arm_dir) / des.forearm;
    // Without L: the scaled rows f_i·c_j·c_k stay free of units (and within f32) at any scale.
    let c = dot(forearm_dir, -sn * limb.radial.xyz - cs * up);
    return DeltaPose(pseudo_angle(cs, sn), forearm_dir, c);
}

// A strictly increasing function of θ from (cos θ, sin θ), in (−2, 2], without atan2 (the
// diamond angle; pseudo_angle in rotary_delta.rs).
fn pseudo_angle(cs: f32, sn: f32) -> f32 {
    let d = abs(cs) + abs(sn);
    if (d == 0.0) {
        return 0.0;
    }
    let x = cs / d;
    return select(x - 1.0, 1.0 - x, sn / d >= 0.0);
}

// The near test (DeltaNear in rotary_delta.rs): a surface within r = SUB_POINT_REACH·h of the
// centre, with the squared bounds (ℓ − r)², (ℓ + r)² of a distance within r of ℓ.
struct DeltaNear {
    h: f32,
    reach: f32,
    inner2: f32,
    outer2: f32,
}

fn delta_near(des: Design, h: f32) -> DeltaNear {
    let r = SUB_POINT_REACH * h;
    var inner2 = -1.0;
    if (r < des.forearm) {
        inner2 = (des.forearm - r) * (des.forearm - r);
    }
    return DeltaNear(h, r, inner2, (des.forearm + r) * (des.forearm + r));
}

fn shell(n: DeltaNear, d2: f32) -> bool {
    return d2 > n.inner2 && d2 < n.outer2;
}

// x < 2Lρ and x > 2Lρ, given (2Lρ)² (reach_near in rotary_delta.rs).
fn below(x: f32, two_l_rho2: f32) -> bool {
    return x < 0.0 || x * x < two_l_rho2;
}

fn above(x: f32, two_l_rho2: f32) -> bool {
    return x > 0.0 && x * x > two_l_rho2;
}

// Whether an angle (or it ± 2π) lies within the limits widened by margin.
fn merge_within(des: Design, merge: f32, margin: f32) -> bool {
    let tau = 6.2831855;
    var within = false;
    for (var k = -1; k <= 1; k++) {
        let v = merge + f32(k) * tau;
        within = within || (v >= des.angle_min - margin && v <= des.angle_max + margin);
    }
    return within;
}

// Whether the sphere |p − q| = ℓ passes within the sub-points' reach along its normal
// (sphere_near in rotary_delta.rs).
fn sphere_near(des: Design, p: vec3<f32>, q: vec3<f32>, n: DeltaNear) -> bool {
    let d2 = dot(p - q, p - q);
    if (!shell(n, d2)) {
        return false;
    }
    let d = sqrt(d2);
    return d == 0.0 || abs(d - des.forearm) < n.h * reach_along((p - q) / d);
}

// Whether the branch plane is within reach and the mirrored root could change the verdict
// (branch_near in rotary_delta.rs).
fn branch_near(des: Design, b: f32, pseudo: f32, c: f32, n: DeltaNear) -> bool {
    if (abs(b) >= n.reach) {
        return false;
    }
    let margin = 2.0 * n.reach / (des.arm * abs(c));
    let mirror = -pseudo;
    let inside_mirror = mirror >= des.pseudo_min && mirror <= des.pseudo_max;
    let inside = pseudo >= des.pseudo_min && pseudo <= des.pseudo_max;
    return inside_mirror != inside || abs(mirror - des.pseudo_min) < margin || abs(mirror - des.pseudo_max) < margin;
}

// Bit c for constraint c (0 reach, 1 angle low, 2 angle high, 3 ball joint, 4 branch plane)
// whose surface passes within reach, among the wanted bits (limb_near_bits in rotary_delta.rs).
fn limb_near_bits(des: Design, limb: DeltaLimb, p: vec3<f32>, t: LoopTerms, reached: bool, pose: DeltaPose, n: DeltaNear, wanted: u32) -> u32 {
    var bits = 0u;
    if ((wanted & 1u) != 0u) {
        // d_min² = |w|² + L² − 2Lρ, d_max² = |w|² + L² + 2Lρ, each within the shell when 2Lρ
        // lies between two bounds, compared squared (reach_near in rotary_delta.rs).
        let rho2 = t.a * t.a + t.b * t.b;
        let base2 = dot(t.w, t.w) + des.arm * des.arm;
        let two_l_rho2 = 4.0 * des.arm * des.arm * rho2;
        let inner2 = max(n.inner2, 0.0);
        let outer = below(base2 - n.outer2, two_l_rho2) && above(base2 - inner2, two_l_rho2);
        let inner = below(inner2 - base2, two_l_rho2) && above(n.outer2 - base2, two_l_rho2);
        var reach = outer || inner;
        if (!reached && reach) {
            let rho = sqrt(rho2);
            // Sub-points across a reach surface reach with the arm near the merge angle.
            let margin = sqrt(4.0 * des.forearm * n.reach / (des.arm * rho)) + 2.0 * n.reach / rho;
            reach = (outer && merge_within(des, atan2(t.b, t.a), margin))
                || (inner && merge_within(des, atan2(-t.b, -t.a), margin));
        }
        bits |= select(0u, 1u, reach);
    }
    if ((wanted & 16u) != 0u && reached && branch_near(des, t.b, pose.pseudo, pose.c, n)) {
        bits |= 16u;
    }
    // A limit the working angle is far from (first order, with a factor 2) is met by the other
    // root on its sphere, not by this one.
    let far_low = reached && abs(pose.pseudo - des.pseudo_min) * des.arm * abs(pose.c) > 2.0 * n.reach;
    let far_high = reached && abs(pose.pseudo - des.pseudo_max) * des.arm * abs(pose.c) > 2.0 * n.reach;
    if ((wanted & 2u) != 0u && !far_low && sphere_near(des, p, limb.limit_low.xyz, n)) {
        bits |= 2u;
    }
    if ((wanted & 4u) != 0u && !far_high && sphere_near(des, p, limb.limit_high.xyz, n)) {
        bits |= 4u;
    }
    if ((wanted & 8u) != 0u && abs(des.ball_reach - abs(dot(p, limb.tangent.xyz))) < n.h * reach_along(limb.tangent.xyz)) {
        bits |= 8u;
    }
    return bits;
}

struct LimbsResult {
    reason: u32,
    // The failing limb, 3 for the assembly mode (feasible_forearms_failing in rotary_delta.rs).
    limb: u32,
    near: u32,
    forearm_dirs: array<vec3<f32>, 3>,
    c: vec3<f32>,
}

// Every limb's constraints in order, the first failure ending the test, with the near flags of
// those evaluated (feasible_forearms_near in rotary_delta.rs).
// One limb's constraints in order at p: the first failing one's code (FEASIBLE if none), with
// the loop terms and the pose the near test needs (limb_check_near in rotary_delta.rs).
struct LimbTest {
    fail: u32,
    reached: bool,
    t: LoopTerms,
    pose: DeltaPose,
}

fn limb_test(des: Design, limb: DeltaLimb, p: vec3<f32>) -> LimbTest {
    let t = loop_terms(des, limb, p);
    var out = LimbTest(FEASIBLE, t.disc >= 0.0 && t.a * t.a + t.b * t.b != 0.0, t, DeltaPose(0.0, vec3<f32>(0.0), 0.0));
    if (!out.reached) {
        out.fail = NO_IK;
        return out;
    }
    out.pose = limb_pose(des, limb, t);
    if (out.pose.pseudo < des.pseudo_min) {
        out.fail = ANGLE_LOW;
    } else if (out.pose.pseudo > des.pseudo_max) {
        out.fail = ANGLE_HIGH;
    } else if (abs(dot(p, limb.tangent.xyz)) > des.ball_reach) {
        out.fail = BALL_JOINT;
    }
    return out;
}

// With `with_near` false (a constant at every call) no flag is taken.
fn check_limbs(des: Design, p: vec3<f32>, with_near: bool) -> LimbsResult {
    var out: LimbsResult;
    out.reason = FEASIBLE;
    out.near = 0u;
    let n = delta_near(des, des.grid.first_centre.w);
    for (var i = 0u; i < 3u; i++) {
        let limb = des.limbs[i];
        let test = limb_test(des, limb, p);
        let t = test.t;
        let pose = test.pose;
        let reached = test.reached;
        let fail = test.fail;
        if (fail != FEASIBLE) {
            // The failing constraint's own flags (the branch plane goes with the angles).
            var own = 8u;
            if (fail == NO_IK) {
                own = 1u;
            } else if (fail == ANGLE_LOW) {
                own = 18u;
            } else if (fail == ANGLE_HIGH) {
                own = 20u;
            }
            if (with_near) {
                let flags = limb_near_bits(des, limb, p, t, reached, pose, n, own);
                out.near |= select(FAR_FAILURE, flags << (5u * i), flags != 0u);
            }
            out.reason = fail;
            out.limb = i;
            return out;
        }
        if (with_near) {
            out.near |= limb_near_bits(des, limb, p, t, reached, pose, n, 31u) << (5u * i);
        }
        out.forearm_dirs[i] = pose.forearm_dir;
        out.c[i] = pose.c;
    }
    // Every limb passes: the assembly mode (feasible_forearms_near in rotary_delta.rs). NaN
    // (a degenerate pose) fails too.
    let mode = working_mode(out.forearm_dirs);
    let working = mode.x < 0.0;
    if (with_near) {
        if (mode_near(des, out.forearm_dirs, out.c, mode, p.z, n.reach)) {
            out.near |= MODE_BIT;
        } else if (!working) {
            out.near = FAR_FAILURE;
        }
    }
    if (!working) {
        out.reason = UPPER_MODE;
        out.limb = 3u;
    }
    return out;
}

// Which FK solution p is, from its forearm directions (working_mode in rotary_delta.rs): x < 0
// where it is the lower one, the working mode; y = det[f_1, f_2, f_3], z the tilt
// ((f_1 − f_2) × (f_1 − f_3))_z, x their product.
fn working_mode(f: array<vec3<f32>, 3>) -> vec3<f32> {
    let det = dot(f[0], cross(f[1], f[2]));
    let tilt = cross(f[0] - f[1], f[0] - f[2]).z;
    return vec3<f32>(det * tilt, det, tilt);
}

// Whether the assembly mode may change within the sub-points' reach r of p (mode_near in
// rotary_delta.rs, which derives the bounds): always near the branch seam p_z = 0, where every
// root jumps at once, and where some c_i = 0 (tested, not left to an infinity).
fn mode_near(des: Design, f: array<vec3<f32>, 3>, c: vec3<f32>, mode: vec3<f32>, p_z: f32, reach: f32) -> bool {
    if (abs(p_z) < reach || c.x == 0.0 || c.y == 0.0 || c.z == 0.0) {
        return true;
    }
    let normal = cross(f[0] - f[1], f[0] - f[2]);
    let size2 = dot(normal, normal);
    let r = reach / des.forearm;
    let lever = abs(dot(cross(f[1], f[2]), normal) / c.x)
        + abs(dot(cross(f[2], f[0]), normal) / c.y)
        + abs(dot(cross(f[0], f[1]), normal) / c.z);
    let plane = !(abs(mode.y) * sqrt(size2) > 2.0 * r * (size2 + lever));
    let moved = r * (vec3<f32>(1.0) + vec3<f32>(1.0) / abs(c));
    let a = length(f[0] - f[1]);
    let b = length(f[0] - f[2]);
    let tilted = !(abs(mode.z) > 2.0 * ((moved.x + moved.y) * b + a * (moved.x + moved.z)));
    return plane || tilted;
}

// One limb's constraints at p alone: FEASIBLE where they hold, else the first failing code
// (limb_code in rotary_delta.rs).
fn limb_code(des: Design, i: u32, p: vec3<f32>) -> u32 {
    return limb_test(des, des.limbs[i], p).fail;
}

// Rows f_i·Π_{j≠i} c_j: κ of J without dividing by c_i.
fn scaled_jacobian_rows(dirs: array<vec3<f32>, 3>, c: vec3<f32>) -> array<vec3<f32>, 3> {
    return array<vec3<f32>, 3>(dirs[0] * (c.y * c.z), dirs[1] * (c.x * c.z), dirs[2] * (c.x * c.y));
}

// The feasibility test and 1/κ at one point (evaluate_point in rotary_delta.rs), with the near
// flags or without (near = 0).
fn evaluate_point(des: Design, p: vec3<f32>, with_near: bool) -> PointResult {
    let limbs = check_limbs(des, p, with_near);
    if (limbs.reason != FEASIBLE) {
        return PointResult(limbs.reason, 0.0, limbs.near, limbs.limb);
    }
    let rows = scaled_jacobian_rows(limbs.forearm_dirs, limbs.c);
    return PointResult(FEASIBLE, inverse_condition(rows[0], rows[1], rows[2]), limbs.near, 0u);
}

// The limbs (bit i for limb i) with a constraint whose surface may be within the sub-points'
// reach of p, or FAR_FAILURE when some constraint is violated beyond reach, in any limb
// (flagged_limbs in rotary_delta.rs).
fn flagged_limbs(des: Design, p: vec3<f32>, n: DeltaNear) -> u32 {
    var limbs = 0u;
    var f: array<vec3<f32>, 3>;
    var c = vec3<f32>(0.0);
    // Where some limb cannot reach p its mode is unknown there: tested at the sub-points.
    var all_reached = true;
    for (var i = 0u; i < 3u; i++) {
        let limb = des.limbs[i];
        let t = loop_terms(des, limb, p);
        let reached = t.disc >= 0.0 && t.a * t.a + t.b * t.b != 0.0;
        if (!reached) {
            if (limb_near_bits(des, limb, p, t, false, DeltaPose(0.0, vec3<f32>(0.0), 0.0), n, 1u) == 0u) {
                return FAR_FAILURE;
            }
            limbs |= 1u << i;
            all_reached = false;
            continue;
        }
        let pose = limb_pose(des, limb, t);
        f[i] = pose.forearm_dir;
        c[i] = pose.c;
        let bits = limb_near_bits(des, limb, p, t, true, pose, n, 31u);
        if ((pose.pseudo < des.pseudo_min && (bits & 18u) == 0u)
            || (pose.pseudo > des.pseudo_max && (bits & 20u) == 0u)
            || (abs(dot(p, limb.tangent.xyz)) > des.ball_reach && (bits & 8u) == 0u)) {
            return FAR_FAILURE;
        }
        limbs |= select(0u, 1u << i, bits != 0u);
    }
    if (!all_reached) {
        return limbs | MODE_LIMBS;
    }
    let mode = working_mode(f);
    if (mode_near(des, f, c, mode, p.z, n.reach)) {
        return limbs | MODE_LIMBS;
    }
    return select(FAR_FAILURE, limbs, mode.x < 0.0);
}

// The bit of flagged_limbs and of sub_point_plan's limbs that asks for the assembly mode to be
// tested at the sub-points (MODE_LIMBS in rotary_delta.rs).
const MODE_LIMBS: u32 = 8u;

// What is known of a flagged voxel's sub-points and, with `twin`, of its mirror twin's (see
// sub_point_plan in puu3.wgsl): every sub-point is tested here, the surfaces not being planes,
// after the quick test of an infeasible centre, made once for both (sub_voxel_fractions in
// rotary_delta.rs); x holds the bits of those that pass (c for own sub-point c, 8 + c for the
// twin's), and none is left to sub_point_passes.
fn sub_point_plan(des: Design, p: vec3<f32>, near_mask: u32, centre_feasible: bool, twin: bool) -> vec2<u32> {
    let h = des.grid.first_centre.w;
    // The limbs to test (tested_limbs in rotary_delta.rs): a feasible centre's flagged ones, a
    // failing centre's found anew (FAR_FAILURE when a constraint is violated beyond reach).
    var limbs = select(0u, MODE_LIMBS, (near_mask & MODE_BIT) != 0u);
    if (centre_feasible) {
        for (var i = 0u; i < 3u; i++) {
            limbs |= select(0u, 1u << i, ((near_mask >> (5u * i)) & 31u) != 0u);
        }
    } else {
        limbs = flagged_limbs(des, p, delta_near(des, h));
        if (limbs == FAR_FAILURE) {
            return vec2<u32>(0u);
        }
    }
    var passed = reachable_passes(des, p, near_mask, centre_feasible, limbs, false);
    if (twin) {
        passed |= reachable_passes(des, p, near_mask, centre_feasible, limbs, true) << 8u;
    }
    return vec2<u32>(passed, 0u);
}

// Whether sub-point b of the voxel at p passes the point test, every limb and the mode (b ≥ 8:
// the mirror twin's, brought back by y → −y). sub_point_plan decides every sub-point itself, so
// the refinement calls this only for the 3-PUU; it is here for the generic kernel and means the
// same.
fn sub_point_passes(des: Design, p: vec3<f32>, b: u32) -> bool {
    let q = p + sub_offset_mirrored(b & 7u, b >= 8u) * des.grid.first_centre.w;
    return check_limbs(des, q, false).reason == FEASIBLE;
}

// The bits of the sub-points that pass (with `mirror`, the twin's, in bits 0..7) once a failing
// centre's constraints are known to be within reach (sub_voxel_fraction_reachable in
// rotary_delta.rs, which counts them).
fn reachable_passes(des: Design, p: vec3<f32>, near_mask: u32, centre_feasible: bool, limbs: u32, mirror: bool) -> u32 {
    let h = des.grid.first_centre.w;
    // Near the ball joints' planes only: exact planes decide every sub-point.
    let ball_bits = 8u | (8u << 5u) | (8u << 10u);
    if (centre_feasible && (near_mask & ~ball_bits) == 0u) {
        var inside = 0u;
        for (var c = 0u; c < 8u; c++) {
            let q = p + sub_offset_mirrored(c, mirror) * h;
            var ok = true;
            for (var i = 0u; i < 3u; i++) {
                ok = ok && abs(dot(q, des.limbs[i].tangent.xyz)) <= des.ball_reach;
            }
            inside |= select(0u, 1u << c, ok);
        }
        return inside;
    }
    // A limb left out of `limbs` satisfies its constraints at every sub-point. Where the mode is
    // to be tested, the whole point test (every limb's IK serves the mode's test too).
    var feasible = 0u;
    let whole = (limbs & MODE_LIMBS) != 0u;
    for (var c = 0u; c < 8u; c++) {
        let q = p + sub_offset_mirrored(c, mirror) * h;
        var ok = true;
        if (whole) {
            ok = check_limbs(des, q, false).reason == FEASIBLE;
        } else {
            for (var i = 0u; i < 3u; i++) {
                if (((limbs >> i) & 1u) != 0u) {
                    ok = ok && limb_test(des, des.limbs[i], q).fail == FEASIBLE;
                }
            }
        }
        feasible |= select(0u, 1u << c, ok);
    }
    return feasible;
}

// 1/κ where every limb has an IK solution, else 0 (inverse_condition_unconstrained).
fn inverse_condition_unconstrained(des: Design, p: vec3<f32>) -> f32 {
    var dirs: array<vec3<f32>, 3>;
    var c: vec3<f32>;
    for (var i = 0u; i < 3u; i++) {
        let t = loop_terms(des, des.limbs[i], p);
        if (!(t.disc >= 0.0) || t.a * t.a + t.b * t.b == 0.0) {
            return 0.0;
        }
        let pose = limb_pose(des, des.limbs[i], t);
        dirs[i] = pose.forearm_dir;
        c[i] = pose.c;
    }
    let rows = scaled_jacobian_rows(dirs, c);
    return inverse_condition(rows[0], rows[1], rows[2]);
}
