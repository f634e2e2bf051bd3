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
    cone_normal1: vec4<f32>,  // n_i1
    cone_normal2: vec4<f32>,  // n_i2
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

struct PointResult {
    reason: u32,
    inv_cond: f32,
}

// The feasibility test and 1/κ at one point: limb by limb, reach, stroke, cone 1, cone 2; the
// first failure ends it (see evaluate_point in src/kinematics.rs).
fn evaluate_point(des: Design, p: vec3<f32>) -> PointResult {
    var link_dirs: array<vec3<f32>, 3>;
    for (var i = 0u; i < 3u; i++) {
        let limb = des.limbs[i];
        let pose = inverse_kinematics(des, limb, p);
        if (!pose.reached) {
            return PointResult(NO_IK, 0.0);
        }
        if (pose.d < -des.half_stroke) {
            return PointResult(STROKE_LOW, 0.0);
        }
        if (pose.d > des.half_stroke) {
            return PointResult(STROKE_HIGH, 0.0);
        }
        if (abs(dot(limb.cone_normal1.xyz, pose.link_dir)) > des.sin_cone) {
            return PointResult(CONE_AXIS1, 0.0);
        }
        if (abs(dot(limb.cone_normal2.xyz, pose.link_dir)) > des.sin_cone) {
            return PointResult(CONE_AXIS2, 0.0);
        }
        link_dirs[i] = pose.link_dir;
    }
    let rows = scaled_jacobian_rows(des, link_dirs);
    return PointResult(FEASIBLE, inverse_condition(rows[0], rows[1], rows[2]));
}

// The linear index of a workgroup in a 2-D dispatch (more than 65535 workgroups need two dimensions).
fn linear_workgroup(wg: vec3<u32>, count: vec3<u32>) -> u32 {
    return wg.x + wg.y * count.x;
}
