// Reduce mode: every voxel of every design in the batch, summed per workgroup. Prepended with
// common.wgsl. Twin of cpu::reduce in src/cpu.rs.
//
// The dispatch is a flat list of workgroups; each belongs to exactly one design, found by a binary
// search over the segments (runs of one design's workgroups). A design's voxels are numbered x
// fastest; workgroup w of a design covers voxels [w·2048, (w+1)·2048), thread t taking
// w·2048 + r·256 + t for r = 0..8, so a design's partials do not depend on the rest of the batch.

// Mirrors GpuSegment.
struct Segment {
    design: u32,
    first_workgroup: u32,     // of this dispatch
    workgroup_offset: u32,    // within the design (a design larger than a dispatch is split)
    _pad: u32,
}

// Mirrors GpuPartial: the sums of one workgroup.
struct Partial {
    feasible: u32,
    boundary_feasible: u32,
    sum_inv_cond: f32,
    max_abs_z: f32,
    fails: array<u32, 5>,
    _pad: u32,
}

// Mirrors GpuReduceParams.
struct ReduceParams {
    segment_count: u32,
    workgroup_count: u32,
    _pad0: u32,
    _pad1: u32,
}

const WORKGROUP_SIZE: u32 = 256u;
const VOXELS_PER_THREAD: u32 = 8u;

@group(0) @binding(0) var<storage, read> designs: array<Design>;
@group(0) @binding(1) var<storage, read> segments: array<Segment>;
@group(0) @binding(2) var<storage, read_write> partials: array<Partial>;
@group(0) @binding(3) var<uniform> params: ReduceParams;

var<workgroup> wg_feasible: array<u32, 256>;
var<workgroup> wg_boundary: array<u32, 256>;
var<workgroup> wg_sum: array<f32, 256>;
var<workgroup> wg_max_z: array<f32, 256>;
var<workgroup> wg_fails: array<array<u32, 5>, 256>;

fn on_boundary(i: u32, j: u32, k: u32, dims: vec4<u32>) -> bool {
    return i == 0u || j == 0u || k == 0u || i + 1u == dims.x || j + 1u == dims.y || k + 1u == dims.z;
}

@compute @workgroup_size(256)
fn reduce(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let w = linear_workgroup(wg, wg_count);
    let in_range = w < params.workgroup_count;

    // The last segment whose first workgroup is <= w.
    var lo = 0u;
    var hi = params.segment_count;
    while (hi - lo > 1u) {
        let mid = (lo + hi) / 2u;
        if (segments[mid].first_workgroup <= w) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let seg = segments[lo];
    let des = designs[seg.design];
    let wg_in_design = w - seg.first_workgroup + seg.workgroup_offset;
    let nx = des.dims.x;
    let nxy = des.dims.x * des.dims.y;
    let total = nxy * des.dims.z;

    var feasible = 0u;
    var boundary = 0u;
    var sum = 0.0;
    var max_z = 0.0;
    var fails = array<u32, 5>(0u, 0u, 0u, 0u, 0u);
    for (var r = 0u; r < VOXELS_PER_THREAD; r++) {
        let v = wg_in_design * (WORKGROUP_SIZE * VOXELS_PER_THREAD) + r * WORKGROUP_SIZE + t;
        if (in_range && v < total) {
            let i = v % nx;
            let j = (v % nxy) / nx;
            let k = v / nxy;
            let p = des.first_centre.xyz + vec3<f32>(f32(i), f32(j), f32(k)) * des.first_centre.w;
            let res = evaluate_point(des, p);
            if (res.reason == FEASIBLE) {
                feasible += 1u;
                sum += res.inv_cond;
                max_z = max(max_z, abs(p.z));
                if (on_boundary(i, j, k, des.dims)) {
                    boundary += 1u;
                }
            } else {
                fails[res.reason - 1u] += 1u;
            }
        }
    }
    wg_feasible[t] = feasible;
    wg_boundary[t] = boundary;
    wg_sum[t] = sum;
    wg_max_z[t] = max_z;
    wg_fails[t] = fails;
    workgroupBarrier();

    // A fixed tree, so that the result is the same on every run.
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            wg_feasible[t] += wg_feasible[t + stride];
            wg_boundary[t] += wg_boundary[t + stride];
            wg_sum[t] += wg_sum[t + stride];
            wg_max_z[t] = max(wg_max_z[t], wg_max_z[t + stride]);
            for (var f = 0u; f < 5u; f++) {
                wg_fails[t][f] += wg_fails[t + stride][f];
            }
        }
        workgroupBarrier();
    }
    if (t == 0u && in_range) {
        partials[w] = Partial(wg_feasible[0], wg_boundary[0], wg_sum[0], wg_max_z[0], wg_fails[0], 0u);
    }
}
