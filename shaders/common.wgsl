// Shared structs and kinematics of dexmap's compute shaders, prepended to every entry-point file.
//
// Twin of src/kinematics.rs (f64): the functions below have the same names and do the same
// operations in the same order, in f32. The structs mirror src/gpu/types.rs.

// Fail codes; the same numbers as FailReason in src/kinematics.rs.
const FEASIBLE: u32 = 0u;
const NO_IK: u32 = 1u;
const STROKE_LOW: u32 = 2u;
const STROKE_HIGH: u32 = 3u;
const CONE_AXIS1: u32 = 4u;
const CONE_AXIS2: u32 = 5u;

// Mirrors GpuLimb. Every vec4 uses xyz; w is padding.
struct Limb {
    rail_offset: vec4<f32>,   // a_i - b_i
    rail_dir: vec4<f32>,      // xyz: d_i0; w: σ_i, the IK branch of the home pose (±1)
    cone_normal1: vec4<f32>,  // xyz: n_i1; w: |n_i1·d_i0|
    cone_normal2: vec4<f32>,  // xyz: n_i2; w: |n_i2·d_i0|
}

// Mirrors GpuDesign: one design and its voxel grid.
struct Design {
    limbs: array<Limb, 3>,
    // xyz: centre of voxel (0, 0, 0); w: voxel edge length.
    first_centre: vec4<f32>,
    // x, y, z: voxels along each axis; w: padding.
    dims: vec4<u32>,
    link: f32,
    inv_link: f32,
    half_stroke: f32,
    sin_cone: f32,
    // x: min_inv_cond k (a good voxel has 1/κ >= k); y: 1/Δ, the inverse bin width of the
    // usable-region profile; zw: padding.
    region: vec4<f32>,
    // x: first word of this design's profile; y: bins per layer; zw: padding.
    profile: vec4<u32>,
}

// Mirrors GpuSample: one point of a field.
struct Sample {
    inv_cond: f32,
    reason: u32,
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

// 1/κ = sqrt(λ_min / λ_max) of the Gram matrix of the rows r0, r1, r2. λ_max from the trigonometric
// solution of the cubic; λ_min from the invariants s2 = Σ|r_i × r_j|², s3 = (r0·(r1 × r2))², which
// keep it accurate near a singularity (see inverse_condition in src/kinematics.rs).
fn inverse_condition(r0: vec3<f32>, r1: vec3<f32>, r2: vec3<f32>) -> f32 {
    let m00 = dot(r0, r0);
    let m11 = dot(r1, r1);
    let m22 = dot(r2, r2);
    let m01 = dot(r0, r1);
    let m02 = dot(r0, r2);
    let m12 = dot(r1, r2);
    let x01 = cross(r0, r1);
    let x02 = cross(r0, r2);
    let x12 = cross(r1, r2);
    let s2 = dot(x01, x01) + dot(x02, x02) + dot(x12, x12);
    let det = dot(r0, x12);
    let s3 = det * det;

    let q = (m00 + m11 + m22) / 3.0;
    let b00 = m00 - q;
    let b11 = m11 - q;
    let b22 = m22 - q;
    let p1 = m01 * m01 + m02 * m02 + m12 * m12;
    let p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1;
    if (q <= 0.0) {
        return 0.0;
    }
    if (p2 <= 1e-30 * q * q) {
        return 1.0;
    }
    let p = sqrt(p2 * (1.0 / 6.0));
    let det_b = b00 * (b11 * b22 - m12 * m12) - m01 * (m01 * b22 - m12 * m02) + m02 * (m01 * m12 - b11 * m02);
    let r = clamp(3.0 * det_b / (p * p2), -1.0, 1.0);
    let phi = acos(r) * (1.0 / 3.0);
    let lambda_max = q + 2.0 * p * cos(phi);

    let inv_max = 1.0 / lambda_max;
    let prod = s3 * inv_max;
    let sum = (s2 - prod) * inv_max;
    let disc = max(sum * sum - 4.0 * prod, 0.0);
    let lambda_mid = 0.5 * (sum + sqrt(disc));
    var ratio = 0.0;
    if (lambda_mid > 0.0) {
        ratio = prod * inv_max / lambda_mid;
    }
    return sqrt(clamp(ratio, 0.0, 1.0));
}

// Rows of c1·c2·c3·J with c_i = l_i0·d_i0: the condition number of J without dividing by c_i.
fn scaled_jacobian_rows(des: Design, link_dirs: array<vec3<f32>, 3>) -> array<vec3<f32>, 3> {
    let c0 = dot(link_dirs[0], des.limbs[0].rail_dir.xyz);
    let c1 = dot(link_dirs[1], des.limbs[1].rail_dir.xyz);
    let c2 = dot(link_dirs[2], des.limbs[2].rail_dir.xyz);
    return array<vec3<f32>, 3>(link_dirs[0] * (c1 * c2), link_dirs[1] * (c0 * c2), link_dirs[2] * (c0 * c1));
}

struct LimbsResult {
    reason: u32,
    link_dirs: array<vec3<f32>, 3>,
    // Whether the point passed the near test (NearTest in src/kinematics.rs): some constraint it
    // evaluated may have its surface within SUB_POINT_REACH·h (h = des.first_centre.w; 0 in
    // field mode, where nothing is near).
    near: bool,
}

// The limb tests at one point: limb by limb, reach, stroke, cone 1, cone 2; the first failure
// ends them (see limb_check_near and feasible_link_dirs_near in src/kinematics.rs).
fn check_limbs(des: Design, p: vec3<f32>) -> LimbsResult {
    let reach = SUB_POINT_REACH * des.first_centre.w;
    var reach_inside = 3.0e38;
    if (reach < des.link) {
        reach_inside = reach * (2.0 * des.link - reach);
    }
    let reach_outside = reach * (2.0 * des.link + reach);
    var out: LimbsResult;
    out.reason = FEASIBLE;
    out.near = false;
    for (var i = 0u; i < 3u; i++) {
        let limb = des.limbs[i];
        let leg = p - limb.rail_offset.xyz;
        let along = dot(limb.rail_dir.xyz, leg);
        let disc = along * along - dot(leg, leg) + des.link * des.link;
        if (!(disc >= 0.0)) {
            out.reason = NO_IK;
            out.near = out.near || -disc < reach_outside;
            return out;
        }
        let root = sqrt(disc);
        let d = along - limb.rail_dir.w * root;
        let c = root * des.inv_link;
        if (d < -des.half_stroke) {
            out.reason = STROKE_LOW;
            out.near = out.near || -(d + des.half_stroke) * c < reach;
            return out;
        }
        if (d > des.half_stroke) {
            out.reason = STROKE_HIGH;
            out.near = out.near || (d - des.half_stroke) * c < reach;
            return out;
        }
        let dir = (leg - d * limb.rail_dir.xyz) * des.inv_link;
        let n1 = abs(dot(limb.cone_normal1.xyz, dir));
        if (n1 > des.sin_cone) {
            out.reason = CONE_AXIS1;
            out.near = out.near || (n1 - des.sin_cone) * des.link * c < reach * (c + limb.cone_normal1.w);
            return out;
        }
        let n2 = abs(dot(limb.cone_normal2.xyz, dir));
        if (n2 > des.sin_cone) {
            out.reason = CONE_AXIS2;
            out.near = out.near || (n2 - des.sin_cone) * des.link * c < reach * (c + limb.cone_normal2.w);
            return out;
        }
        out.near = out.near || disc < reach_inside
            || min(d + des.half_stroke, des.half_stroke - d) * c < reach
            || (des.sin_cone - n1) * des.link * c < reach * (c + limb.cone_normal1.w)
            || (des.sin_cone - n2) * des.link * c < reach * (c + limb.cone_normal2.w);
        out.link_dirs[i] = dir;
    }
    return out;
}

struct PointResult {
    reason: u32,
    inv_cond: f32,
    near: bool,
}

// The feasibility test and 1/κ at one point (see evaluate_point in src/kinematics.rs).
fn evaluate_point(des: Design, p: vec3<f32>) -> PointResult {
    let limbs = check_limbs(des, p);
    if (limbs.reason != FEASIBLE) {
        return PointResult(limbs.reason, 0.0, limbs.near);
    }
    let rows = scaled_jacobian_rows(des, limbs.link_dirs);
    return PointResult(FEASIBLE, inverse_condition(rows[0], rows[1], rows[2]), limbs.near);
}

// The sub-points of the error estimates (SUB_POINT_SHIFT, SUB_POINT_REACH and sub_point in
// src/kinematics.rs).
const SUB_POINT_SHIFT: vec3<f32> = vec3<f32>(0.071, 0.125, 0.029);
const SUB_POINT_REACH: f32 = 0.65;

fn sub_point(p: vec3<f32>, h: f32, c: u32) -> vec3<f32> {
    let parity = select(-1.0, 1.0, ((c ^ (c >> 1u) ^ (c >> 2u)) & 1u) == 0u);
    let quarter = select(vec3<f32>(-0.25), vec3<f32>(0.25), vec3<bool>((c & 1u) != 0u, (c & 2u) != 0u, (c & 4u) != 0u));
    return p + (quarter + vec3<f32>(parity, 1.0, parity) * SUB_POINT_SHIFT) * h;
}

// The share of feasible sub-points of the voxel of edge h at p (see sub_voxel_fraction).
fn sub_voxel_fraction(des: Design, p: vec3<f32>, h: f32) -> f32 {
    var feasible = 0u;
    for (var c = 0u; c < 8u; c++) {
        if (check_limbs(des, sub_point(p, h, c)).reason == FEASIBLE) {
            feasible += 1u;
        }
    }
    return f32(feasible) / 8.0;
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

// The linear index of a workgroup in a 2-D dispatch (more than 65535 workgroups need two dimensions).
fn linear_workgroup(wg: vec3<u32>, count: vec3<u32>) -> u32 {
    return wg.x + wg.y * count.x;
}
