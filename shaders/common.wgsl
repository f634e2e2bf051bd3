// Shared structs and functions of dexmap's compute shaders, for every mechanism. A module is the
// generated prelude (src/gpu/shaders.rs), this file, the mechanism's file (puu3.wgsl,
// rotary_delta.wgsl) and the entry file (reduce.wgsl, field.wgsl, colorize.wgsl). The structs
// mirror src/gpu/types.rs (the mechanisms' records: src/mechanism/<name>/gpu.rs).

// The prelude defines the constants shared with Rust: WORKGROUP_SIZE, VOXELS_PER_THREAD,
// FEASIBLE and the mechanism's fail codes, FAIL_SLOTS (the slots of the per-reason counts),
// FAR_FAILURE, SUB_POINT_SHIFT, SUB_POINT_MARGIN, SUB_POINT_REACH (src/subpoints.rs),
// SUM_SCALE, and the mechanism's own constants (`wgsl_constants` in its spec.rs: the 3-PUU's
// CURVED_REACH, the rotary delta's MODE_BIT).

// Mirrors GpuGrid: the voxel grid and usable-region settings of a design, the first member of
// every mechanism's Design.
struct Grid {
    // xyz: centre of voxel (0, 0, 0); w: voxel edge length.
    first_centre: vec4<f32>,
    // x, y, z: voxels along each axis; w: 1 when evaluated by halves (src/symmetry.rs).
    dims: vec4<u32>,
    // x: min_inv_cond k (a good voxel has 1/κ >= k); y: 1/Δ, the inverse bin width of the
    // usable-region profile; zw: padding.
    region: vec4<f32>,
    // x: first word of this design's profile; y: bins per layer; z: first word of its
    // classification bitmap (reduce.wgsl); w: the voxel in bit 0 of that word.
    profile: vec4<u32>,
}

// Mirrors GpuSample: one point of a field.
struct Sample {
    inv_cond: f32,
    reason: u32,
}

// What a mechanism's evaluate_point returns: the fail code (FEASIBLE or the first failing
// reason), 1/κ where feasible, and the near test's flags (FAR_FAILURE when the failing constraint
// is beyond the sub-points' reach).
struct PointResult {
    reason: u32,
    inv_cond: f32,
    near: u32,
    // The limb a failing point failed on (0, 1, 2; 3 for a test of the whole point), for the
    // mirror twin's reason (twin_code in src/cpu.rs).
    limb: u32,
}

// 1/κ = sqrt(λ_min / λ_max) of the Gram matrix of the rows r0, r1, r2. λ_max from the trigonometric
// solution of the cubic; λ_min from the invariants s2 = Σ|r_i × r_j|², s3 = (r0·(r1 × r2))², which
// keep it accurate near a singularity (see inverse_condition in src/kinematics.rs).
// cos(acos(r)/3) for r in [-1, 1] (cos_third_acos in src/condition.rs, there of degree 17 for
// f64): the degree-8 Chebyshev interpolant in t = sqrt(2 + 2r) - 1, within 3.3e-9 of the exact
// value before f32 rounding; no acos, no cos.
fn cos_third_acos(r: f32) -> f32 {
    let t = sqrt(2.0 + 2.0 * r) - 1.0;
    var s = -2.4973217577439756e-06;
    s = s * t + 8.987726620332537e-06;
    s = s * t - 2.8496733960606257e-05;
    s = s * t + 0.00011529351318465759;
    s = s * t - 0.0005042794366072023;
    s = s * t + 0.002466673992894926;
    s = s * t - 0.015509168816357407;
    s = s * t + 0.2474090419236814;
    return s * t + 0.7660444427228165;
}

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
    let lambda_max = q + 2.0 * p * cos_third_acos(r);

    let inv_max = 1.0 / lambda_max;
    let prod = s3 * inv_max;
    let sum = (s2 - prod) * inv_max;
    let disc = max(sum * sum - 4.0 * prod, 0.0);
    let lambda_mid = 0.5 * (sum + sqrt(disc));
    var ratio = 0.0;
    if (lambda_mid > 0.0) {
        // At most λ_mid/λ_max, as λ_min ≤ λ_mid: near rank 1, prod and λ_mid are both rounding
        // and their quotient is not (see inverse_condition_of in condition.rs).
        ratio = min(prod * inv_max / lambda_mid, lambda_mid * inv_max);
    }
    return sqrt(clamp(ratio, 0.0, 1.0));
}

// The sub-points of the error estimates (sub_offset in src/subpoints.rs; SUB_POINT_SHIFT,
// SUB_POINT_MARGIN and SUB_POINT_REACH come from the prelude).

fn sub_offset(c: u32) -> vec3<f32> {
    let parity = select(-1.0, 1.0, ((c ^ (c >> 1u) ^ (c >> 2u)) & 1u) == 0u);
    let quarter = select(vec3<f32>(-0.25), vec3<f32>(0.25), vec3<bool>((c & 1u) != 0u, (c & 2u) != 0u, (c & 4u) != 0u));
    return quarter + vec3<f32>(parity, 1.0, parity) * SUB_POINT_SHIFT;
}

// The offset of sub-point c, or with mirror that of the mirror twin's sub-point c brought back
// by y → −y (sub_offset_mirrored in src/subvoxel.rs).
fn sub_offset_mirrored(c: u32, mirror: bool) -> vec3<f32> {
    return sub_offset(c) * vec3<f32>(1.0, select(1.0, -1.0, mirror), 1.0);
}

// How far the sub-points reach along a unit normal, with the margin (reach_along in
// src/subvoxel.rs).
fn reach_along(n: vec3<f32>) -> f32 {
    let a = abs(n);
    return 0.25 * (a.x + a.y + a.z) + dot(SUB_POINT_SHIFT, a) + SUB_POINT_MARGIN;
}

// The linear index of a workgroup in a 2-D dispatch (more than 65535 workgroups need two dimensions).
fn linear_workgroup(wg: vec3<u32>, count: vec3<u32>) -> u32 {
    return wg.x + wg.y * count.x;
}
