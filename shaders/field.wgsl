// Field mode: 1/κ and the fail code at every point of a sample lattice, for one design. Combined
// with common.wgsl and a mechanism file. Twin of cpu::field in src/cpu.rs.

// Mirrors GpuSampleGrid: point (i, j, k) = origin + i·step_x + j·step_y + k·step_z.
struct SampleGrid {
    origin: vec4<f32>,
    step_x: vec4<f32>,
    step_y: vec4<f32>,
    step_z: vec4<f32>,
    // x, y, z: points along each lattice axis; w: index of the first point of this dispatch.
    dims: vec4<u32>,
    // x: points in this dispatch.
    count: vec4<u32>,
}

@group(0) @binding(0) var<storage, read> designs: array<Design>;
@group(0) @binding(1) var<uniform> grid: SampleGrid;
@group(0) @binding(2) var<storage, read_write> samples: array<Sample>;

fn lattice_point(i: u32, j: u32, k: u32) -> vec3<f32> {
    return grid.origin.xyz + f32(i) * grid.step_x.xyz + f32(j) * grid.step_y.xyz + f32(k) * grid.step_z.xyz;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn field(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let n = linear_workgroup(wg, wg_count) * WORKGROUP_SIZE + t;
    if (n >= grid.count.x) {
        return;
    }
    let v = grid.dims.w + n;
    let nxy = grid.dims.x * grid.dims.y;
    let i = v % grid.dims.x;
    let j = (v % nxy) / grid.dims.x;
    let k = v / nxy;
    let res = evaluate_point(designs[0], lattice_point(i, j, k), false);
    samples[n] = Sample(res.inv_cond, res.reason);
}

// The top view: for each (i, j) of the lattice, the best 1/κ over its nz points along step_z
// (reason 0 when some point is feasible, else the reason of the last point). One dispatch covers
// every (i, j); grid.count.x = nx·ny. Twin of cpu::field_max_z.
@compute @workgroup_size(WORKGROUP_SIZE)
fn field_max_z(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let n = linear_workgroup(wg, wg_count) * WORKGROUP_SIZE + t;
    if (n >= grid.count.x) {
        return;
    }
    let i = n % grid.dims.x;
    let j = n / grid.dims.x;
    var best = Sample(0.0, NO_IK);
    for (var k = 0u; k < grid.dims.z; k++) {
        let res = evaluate_point(designs[0], lattice_point(i, j, k), false);
        if (res.reason == FEASIBLE) {
            if (best.reason != FEASIBLE || res.inv_cond > best.inv_cond) {
                best = Sample(res.inv_cond, FEASIBLE);
            }
        } else if (best.reason != FEASIBLE) {
            best.reason = res.reason;
        }
    }
    samples[n] = best;
}

// The build view: for each (i, j), whether every one of its nz points along step_z is feasible,
// with the worst 1/κ among them (else 0 and the reason of the first point that fails). One
// dispatch covers every (i, j). Twin of cpu::field_min_z.
@compute @workgroup_size(WORKGROUP_SIZE)
fn field_min_z(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let n = linear_workgroup(wg, wg_count) * WORKGROUP_SIZE + t;
    if (n >= grid.count.x) {
        return;
    }
    let i = n % grid.dims.x;
    let j = n / grid.dims.x;
    var worst = Sample(1.0, FEASIBLE);
    for (var k = 0u; k < grid.dims.z; k++) {
        let res = evaluate_point(designs[0], lattice_point(i, j, k), false);
        if (res.reason != FEASIBLE) {
            worst = Sample(0.0, res.reason);
            break;
        }
        worst.inv_cond = min(worst.inv_cond, res.inv_cond);
    }
    samples[n] = worst;
}
