// Reduce mode: every voxel of every design in the batch, summed per workgroup. Prepended with
// common.wgsl. Twin of cpu::reduce in src/cpu.rs.
//
// The dispatch is a flat list of workgroups; each belongs to exactly one design, found by a binary
// search over the segments (runs of one design's workgroups). A design's voxels are numbered x
// fastest; workgroup w of a design covers voxels [w·2048, (w+1)·2048), thread t taking
// w·2048 + r·256 + t for r = 0..8, so a design's partials do not depend on the rest of the batch.
//
// Alongside the sums it fills each design's usable-region profile (twin of the LayerProfile
// calls in cpu::reduce; layout in src/regions.rs and below), with integer atomics only, so that
// the result does not depend on the order threads run in.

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
// Every design's profile, from word des.profile.x on, nz = dims.z layers and nb = des.profile.y
// bins: [0, nz) nearest bad cylinder bin per layer, [nz, 2nz) nearest bad box bin, then nz·nb
// words each of cylinder Σ1/κ, cylinder min 1/κ, box Σ1/κ, box min 1/κ (layer-major). Minima are
// stored as their bitwise complement and combined with atomicMax, so that the zeroed buffer
// means "none yet" (1/κ >= 0, whose f32 bits order like the values). Sums are fixed point.
@group(0) @binding(4) var<storage, read_write> profile: array<atomic<u32>>;

const SUM_SCALE: f32 = 1048576.0;   // regions::GPU_SUM_SCALE
// Layers a workgroup keeps its nearest bad bins for in workgroup memory (more go straight to
// the profile). WGSL zero-initialises workgroup memory, which is "none" in this encoding.
const BAD_SLOTS: u32 = 64u;
var<workgroup> wg_bad_cyl: array<atomic<u32>, 64>;
var<workgroup> wg_bad_box: array<atomic<u32>, 64>;

var<workgroup> wg_feasible: array<u32, 256>;
var<workgroup> wg_boundary: array<u32, 256>;
var<workgroup> wg_sum: array<f32, 256>;
var<workgroup> wg_max_z: array<f32, 256>;
var<workgroup> wg_fails: array<array<u32, 5>, 256>;

// The cylinder and box bins of a centre: floor(r/Δ + 1/2) and floor(max(|x|, |y|)/Δ + 1/2)
// (regions::bins_of: no lattice centre lies on an edge).
fn bins_of(p: vec3<f32>, inv_delta: f32) -> vec2<u32> {
    let r = sqrt(p.x * p.x + p.y * p.y);
    let c = max(abs(p.x), abs(p.y));
    return vec2<u32>(u32(r * inv_delta + 0.5), u32(c * inv_delta + 0.5));
}

// A good voxel's 1/κ into its layer's bins.
fn profile_good(des: Design, k: u32, p: vec3<f32>, inv_cond: f32) {
    let nb = des.profile.y;
    let b = bins_of(p, des.region.y);
    let layer = des.profile.x + 2u * des.dims.z + k * nb;
    let plane = des.dims.z * nb;
    let fixed = u32(inv_cond * SUM_SCALE + 0.5);
    let enc = ~bitcast<u32>(inv_cond);
    if (b.x < nb) {
        atomicAdd(&profile[layer + b.x], fixed);
        atomicMax(&profile[layer + plane + b.x], enc);
    }
    if (b.y < nb) {
        atomicAdd(&profile[layer + 2u * plane + b.y], fixed);
        atomicMax(&profile[layer + 3u * plane + b.y], enc);
    }
}

// A thread's nearest bad bins of one layer, to its workgroup's slot or, past the slots, to the
// profile itself.
fn flush_bad(des: Design, first_layer: u32, k: u32, cyl: u32, cuboid: u32) {
    let slot = k - first_layer;
    if (slot < BAD_SLOTS) {
        atomicMax(&wg_bad_cyl[slot], ~cyl);
        atomicMax(&wg_bad_box[slot], ~cuboid);
    } else {
        atomicMax(&profile[des.profile.x + k], ~cyl);
        atomicMax(&profile[des.profile.x + des.dims.z + k], ~cuboid);
    }
}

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
    // The first layer this workgroup touches, and this thread's nearest bad bins in the layer it
    // is in (a thread's voxels go up in z, so each layer is flushed once).
    let first_layer = (wg_in_design * (WORKGROUP_SIZE * VOXELS_PER_THREAD)) / nxy;
    var bad_layer = 0xffffffffu;
    var bad_cyl = 0xffffffffu;
    var bad_box = 0xffffffffu;
    for (var r = 0u; r < VOXELS_PER_THREAD; r++) {
        let v = wg_in_design * (WORKGROUP_SIZE * VOXELS_PER_THREAD) + r * WORKGROUP_SIZE + t;
        if (in_range && v < total) {
            let i = v % nx;
            let j = (v % nxy) / nx;
            let k = v / nxy;
            let p = des.first_centre.xyz + vec3<f32>(f32(i), f32(j), f32(k)) * des.first_centre.w;
            let res = evaluate_point(des, p);
            var good = false;
            if (res.reason == FEASIBLE) {
                feasible += 1u;
                sum += res.inv_cond;
                max_z = max(max_z, abs(p.z));
                if (on_boundary(i, j, k, des.dims)) {
                    boundary += 1u;
                }
                good = res.inv_cond >= des.region.x;
            } else {
                fails[res.reason - 1u] += 1u;
            }
            if (good) {
                profile_good(des, k, p, res.inv_cond);
            } else {
                let b = bins_of(p, des.region.y);
                if (k != bad_layer) {
                    if (bad_layer != 0xffffffffu) {
                        flush_bad(des, first_layer, bad_layer, bad_cyl, bad_box);
                    }
                    bad_layer = k;
                    bad_cyl = b.x;
                    bad_box = b.y;
                } else {
                    bad_cyl = min(bad_cyl, b.x);
                    bad_box = min(bad_box, b.y);
                }
            }
        }
    }
    if (bad_layer != 0xffffffffu) {
        flush_bad(des, first_layer, bad_layer, bad_cyl, bad_box);
    }
    wg_feasible[t] = feasible;
    wg_boundary[t] = boundary;
    wg_sum[t] = sum;
    wg_max_z[t] = max_z;
    wg_fails[t] = fails;
    workgroupBarrier();

    // The workgroup's nearest bad bins, one global atomic per layer and shape.
    if (t < BAD_SLOTS && first_layer + t < des.dims.z) {
        let cyl = atomicLoad(&wg_bad_cyl[t]);
        let cuboid = atomicLoad(&wg_bad_box[t]);
        if (cyl != 0u) {
            atomicMax(&profile[des.profile.x + first_layer + t], cyl);
        }
        if (cuboid != 0u) {
            atomicMax(&profile[des.profile.x + des.dims.z + first_layer + t], cuboid);
        }
    }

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
