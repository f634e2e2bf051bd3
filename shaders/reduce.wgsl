// Reduce mode: every voxel of every design in the batch, summed per workgroup. Combined with
// common.wgsl and a mechanism file. Twin of cpu::reduce in src/cpu.rs.
//
// The dispatch is a flat list of workgroups; each belongs to exactly one design, found by a binary
// search over the segments (runs of one design's workgroups). A design's voxels are numbered x
// fastest; with n = WORKGROUP_SIZE · VOXELS_PER_THREAD, workgroup w of a design covers voxels
// [w·n, (w+1)·n), thread t taking w·n + r·WORKGROUP_SIZE + t for r = 0..VOXELS_PER_THREAD, so a
// design's partials do not depend on the rest of the batch.
//
// This file computes each thread's sums (thread_sums) and writes a workgroup's (write_partial);
// the entry point, which adds the threads' sums up, is in reduce_tree.wgsl (a fixed tree in
// workgroup memory) or reduce_subgroups.wgsl (subgroup operations, where the adapter has them),
// appended after this file (src/gpu/shaders.rs).
//
// The reduction record is generated from one table, src/gpu/record.rs (a row a field: its type
// and combine rule), and put before this file: the structs Partial (one workgroup's sums, which
// GpuPartial mirrors) and ThreadSums (one thread's, then the workgroup's), partial_of (one as the
// other) and combine_thread_sums; the tree's and the subgroups' combines before their entry
// points. A new sum is a row of that table and its accumulation in thread_sums, below.
//
// The error estimates come from a second dispatch over the same workgroups (entry point
// `refine`, twin of cpu::refine_layer): the first (`reduce`) keeps each voxel's class in a
// bitmap, one bit a voxel, and the second refines the voxels on the boundary of the
// classification: those with a 6-neighbour classed otherwise get the near test and their
// sub-points (README, "How far to trust the numbers"). A design split across dispatches gets
// halo workgroups on either side of its run in each (Segment.halo), which classify their voxels
// but add nothing, so that every voxel the run refines finds its neighbours' classes.
//
// Alongside the sums it fills each design's usable-region profile (twin of the LayerProfile
// calls in cpu::reduce; layout in src/regions.rs and below), with integer atomics only, so that
// the result does not depend on the order threads run in.

// Mirrors GpuSegment.
struct Segment {
    design: u32,
    first_workgroup: u32,     // of this dispatch
    workgroup_offset: u32,    // within the design (a design larger than a dispatch is split)
    halo: u32,                // 1: the workgroups only classify (their sums belong elsewhere)
}

// Mirrors GpuReduceParams.
struct ReduceParams {
    segment_count: u32,
    workgroup_count: u32,
    // The first word of the classifications in the profile buffer (after every profile).
    class_offset: u32,
    _pad0: u32,
}

// WORKGROUP_SIZE and VOXELS_PER_THREAD come from the prelude (src/gpu/shaders.rs).

@group(0) @binding(0) var<storage, read> designs: array<Design>;
@group(0) @binding(1) var<storage, read> segments: array<Segment>;
@group(0) @binding(2) var<storage, read_write> partials: array<Partial>;
@group(0) @binding(3) var<uniform> params: ReduceParams;
// Every design's profile, from word des.grid.profile.x on, nz = dims.z layers and nb = des.grid.profile.y
// bins: [0, nz) nearest bad cylinder bin per layer, [nz, 2nz) nearest bad box bin, then nz·nb
// words each of cylinder Σ1/κ, cylinder min 1/κ, box Σ1/κ, box min 1/κ (layer-major). Minima are
// stored as their bitwise complement and combined with atomicMax, so that the zeroed buffer
// means "none yet" (1/κ >= 0, whose f32 bits order like the values). Sums are fixed point.
@group(0) @binding(4) var<storage, read_write> profile: array<atomic<u32>>;
// After the profiles, from word params.class_offset, every design's classification, one bit a
// voxel (set: feasible), from word des.grid.profile.z on, voxel des.grid.profile.w (a multiple
// of 32, the first voxel of the design's workgroups in this dispatch) in bit 0 of it: in the
// same buffer, so that a kernel binds no more than the four storage buffers every adapter
// offers. Set with atomicOr by `reduce`; `refine` reads the buffer bound again as plain words
// (binding 5): an atomic load costs a software adapter a loop over its lanes.
@group(0) @binding(5) var<storage, read> class_words: array<u32>;

// SUM_SCALE (prelude): regions::GPU_SUM_SCALE, 2^18.
// "No bad voxel yet" for the nearest bad voxels' r² and max(|x|, |y|).
const FAR: f32 = 3.0e38;

// The cylinder and box bins of a centre: floor(r/Δ + 1/2) and floor(max(|x|, |y|)/Δ + 1/2)
// (regions::bins_of: no lattice centre lies on an edge).
fn bins_of(p: vec3<f32>, inv_delta: f32) -> vec2<u32> {
    let r = sqrt(p.x * p.x + p.y * p.y);
    let c = max(abs(p.x), abs(p.y));
    return vec2<u32>(u32(r * inv_delta + 0.5), u32(c * inv_delta + 0.5));
}

// A good voxel's 1/κ into its layer's bins, w times (2 for a voxel that stands for its mirror
// twin too).
fn profile_good(des: Design, k: u32, p: vec3<f32>, inv_cond: f32, w: u32) {
    let nb = des.grid.profile.y;
    let b = bins_of(p, des.grid.region.y);
    let layer = des.grid.profile.x + 2u * des.grid.dims.z + k * nb;
    let plane = des.grid.dims.z * nb;
    let fixed = u32(inv_cond * SUM_SCALE + 0.5) * w;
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

// The bins of a bad voxel (as in bins_of) into layer k's nearest bad bins of the profile.
fn bad_to_profile(des: Design, k: u32, r2: f32, c: f32) {
    atomicMax(&profile[des.grid.profile.x + k], ~u32(sqrt(r2) * des.grid.region.y + 0.5));
    atomicMax(&profile[des.grid.profile.x + des.grid.dims.z + k], ~u32(c * des.grid.region.y + 0.5));
}

fn on_boundary(i: u32, j: u32, k: u32, dims: vec4<u32>) -> bool {
    return i == 0u || j == 0u || k == 0u || i + 1u == dims.x || j + 1u == dims.y || k + 1u == dims.z;
}

// Where a workgroup's voxels are: its index in the dispatch, whether it has voxels (the last
// dispatch may be padded), its design and its index within the design's workgroups.
struct Job {
    w: u32,
    in_range: bool,
    design: u32,
    wg_in_design: u32,
    // A halo workgroup classifies its voxels and adds nothing.
    halo: bool,
}

fn workgroup_job(wg: vec3<u32>, wg_count: vec3<u32>) -> Job {
    let w = linear_workgroup(wg, wg_count);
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
    return Job(w, w < params.workgroup_count, seg.design, w - seg.first_workgroup + seg.workgroup_offset,
               seg.halo == 1u);
}

// The first z layer a workgroup's voxels touch.
fn first_layer_of(job: Job, des: Design) -> u32 {
    let rows = select(des.grid.dims.y, (des.grid.dims.y + 1u) / 2u, des.grid.dims.w == 1u);
    return (job.wg_in_design * (WORKGROUP_SIZE * VOXELS_PER_THREAD)) / (des.grid.dims.x * rows);
}

// Thread t's voxels of a job: voxel v of the design, at (i, j, k) of the rows evaluated; from
// the thread's first, then stepped by WORKGROUP_SIZE voxels with one carry per axis (di < nx,
// dj < rows), so that the loop divides nothing.
struct VoxelWalk {
    v: u32,
    i: u32,
    j: u32,
    k: u32,
    di: u32,
    dj: u32,
    dk: u32,
    nx: u32,
    rows: u32,
}

fn walk_start(job: Job, des: Design, t: u32) -> VoxelWalk {
    let nx = des.grid.dims.x;
    let rows = select(des.grid.dims.y, (des.grid.dims.y + 1u) / 2u, des.grid.dims.w == 1u);
    let nxy = nx * rows;
    let v0 = job.wg_in_design * (WORKGROUP_SIZE * VOXELS_PER_THREAD) + t;
    return VoxelWalk(v0, v0 % nx, (v0 / nx) % rows, v0 / nxy,
                     WORKGROUP_SIZE % nx, (WORKGROUP_SIZE / nx) % rows, WORKGROUP_SIZE / nxy, nx, rows);
}

fn walk_step(w: ptr<function, VoxelWalk>) {
    (*w).v += WORKGROUP_SIZE;
    (*w).i += (*w).di;
    (*w).j += (*w).dj;
    (*w).k += (*w).dk;
    if ((*w).i >= (*w).nx) {
        (*w).i -= (*w).nx;
        (*w).j += 1u;
    }
    if ((*w).j >= (*w).rows) {
        (*w).j -= (*w).rows;
        (*w).k += 1u;
    }
}

// Thread t's voxels of the job: the sums, the profile's atomics and the classes' bits as it
// goes.
fn thread_sums(job: Job, t: u32) -> ThreadSums {
    let in_range = job.in_range;
    let des = designs[job.design];
    let nx = des.grid.dims.x;
    // With symmetry (dims.w = 1: see src/symmetry.rs) only the rows j <= (ny - 1)/2 are
    // evaluated, each but the middle one standing for its mirror row ny - 1 - j too.
    let half = des.grid.dims.w == 1u;
    let rows = select(des.grid.dims.y, (des.grid.dims.y + 1u) / 2u, half);
    let nxy = nx * rows;
    let total = nxy * des.grid.dims.z;

    // Every sum at 0 (WGSL's zero value of a var), but the minima: no feasible cell's box yet,
    // and no bad voxel in the first layer this workgroup touches and the next. The nearest bad
    // voxels are kept as r² and max(|x|, |y|), which order like their bins: a bad voxel costs
    // no square root and no branch; those of later layers (small grids, or the many voxels a
    // workgroup takes on a software adapter) go straight to the profile.
    var s: ThreadSums;
    s.cells_lo = vec3<u32>(0xffffffffu);
    s.bad_r2 = vec2<f32>(FAR, FAR);
    s.bad_c = vec2<f32>(FAR, FAR);
    let first_layer = first_layer_of(job, des);
    var walk = walk_start(job, des, t);
    for (var r = 0u; r < VOXELS_PER_THREAD; r++) {
        if (r > 0u) {
            walk_step(&walk);
        }
        let v = walk.v;
        let i = walk.i;
        let j = walk.j;
        let k = walk.k;
        if (in_range && v < total) {
            let p = des.grid.first_centre.xyz + vec3<f32>(f32(i), f32(j), f32(k)) * des.grid.first_centre.w;
            let w = select(1u, 2u, half && 2u * j + 1u != des.grid.dims.y);
            let res = evaluate_point(des, p, false);
            if (res.reason == FEASIBLE) {
                let b = v - des.grid.profile.w;
                atomicOr(&profile[params.class_offset + des.grid.profile.z + b / 32u], 1u << (b % 32u));
            }
            if (job.halo) {
                continue;
            }
            var good = false;
            if (res.reason == FEASIBLE) {
                s.feasible += w;
                s.sum_inv_cond += f32(w) * res.inv_cond;
                s.max_abs_z = max(s.max_abs_z, abs(p.z));
                s.cells_lo = min(s.cells_lo, vec3<u32>(i, j, k));
                s.cells_hi = max(s.cells_hi, vec3<u32>(i, j, k));
                if (on_boundary(i, j, k, des.grid.dims)) {
                    s.boundary_feasible += w;
                }
                good = res.inv_cond >= des.grid.region.x;
            } else if (w == 2u) {
                // The mirror twin's own reason (twin_code in src/cpu.rs): its limbs in the
                // order 1, 3, 2.
                s.fails[res.reason - 1u] += 1u;
                var twin = res.reason;
                if (res.limb == 1u) {
                    let third = limb_code(des, 2u, p);
                    twin = select(res.reason, third, third != FEASIBLE);
                }
                s.fails[twin - 1u] += 1u;
            } else {
                s.fails[res.reason - 1u] += w;
            }
            if (good) {
                profile_good(des, k, p, res.inv_cond, w);
            } else {
                let r2 = p.x * p.x + p.y * p.y;
                let c = max(abs(p.x), abs(p.y));
                let slot = k - first_layer;
                let here = vec2<bool>(slot == 0u, slot == 1u);
                s.bad_r2 = select(s.bad_r2, min(s.bad_r2, vec2<f32>(r2)), here);
                s.bad_c = select(s.bad_c, min(s.bad_c, vec2<f32>(c)), here);
                if (slot > 1u) {
                    bad_to_profile(des, k, r2, c);
                }
            }
        }
    }
    return s;
}

// Voxel v's class (1: feasible) from the bitmap `reduce` wrote.
fn class_of(des: Design, v: u32) -> u32 {
    let b = v - des.grid.profile.w;
    return (class_words[params.class_offset + des.grid.profile.z + b / 32u] >> (b % 32u)) & 1u;
}

// Whether the neighbour n of a voxel of class c is classed otherwise; outside the grid
// (`inside` false, n not read) counts as infeasible.
fn differs(des: Design, c: u32, inside: bool, n: u32) -> bool {
    if (inside) {
        return class_of(des, n) != c;
    }
    return c == 1u;
}

// The boundary voxels are refined in stages, each a loop over the voxels the one before left
// (a voxel's index q in the thread's list of boundary voxels and what it found, packed in a
// u32), so that the lanes of a SIMD group run each stage as often as the busiest lane needs
// it, not every stage for every boundary voxel of the busiest lane: the limb tests with the
// near flags, the planes' plan of the sub-points where a surface is within reach, the exact
// sub-point tests, the shares, and 1/κ at the centre where a share differs from the centre's
// class (Sums::add_refined in src/sums.rs; refine_voxel in src/cpu.rs, in the same order,
// so that the sums are added alike).

// A boundary voxel's centre from its index v in the design's grid.
struct BoundaryVoxel {
    p: vec3<f32>,
    // Whether it stands for its mirror twin too (a row of the half but the middle one).
    twin: bool,
}

fn boundary_voxel(des: Design, v: u32) -> BoundaryVoxel {
    let nx = des.grid.dims.x;
    let ny = des.grid.dims.y;
    let half = des.grid.dims.w == 1u;
    let rows = select(ny, (ny + 1u) / 2u, half);
    let nxy = nx * rows;
    let j = (v % nxy) / nx;
    let p = des.grid.first_centre.xyz + vec3<f32>(f32(v % nx), f32(j), f32(v / nxy)) * des.grid.first_centre.w;
    return BoundaryVoxel(p, half && 2u * j + 1u != ny);
}

// Thread t's part of the error sums of the job (`refine`): its voxels, as thread_sums takes
// them, that have a 6-neighbour classed otherwise (outside the grid counts as infeasible; with
// halves, the row after the last evaluated one is the mirror of the row before it).
fn thread_refined(job: Job, t: u32) -> vec3<f32> {
    var refined = vec3<f32>(0.0);
    if (!job.in_range || job.halo) {
        return refined;
    }
    let des = designs[job.design];
    let nx = des.grid.dims.x;
    let ny = des.grid.dims.y;
    let nz = des.grid.dims.z;
    let half = des.grid.dims.w == 1u;
    let rows = select(ny, (ny + 1u) / 2u, half);
    let nxy = nx * rows;
    let total = nxy * nz;
    // The boundary voxels, refined after the scan: lanes of a SIMD group then refine one each
    // at a time rather than wait for the one lane whose voxel it is (three times the cost on
    // a software adapter).
    var edges: array<u32, VOXELS_PER_THREAD>;
    var edge_count = 0u;
    var walk = walk_start(job, des, t);
    for (var r = 0u; r < VOXELS_PER_THREAD; r++) {
        if (r > 0u) {
            walk_step(&walk);
        }
        let v = walk.v;
        let i = walk.i;
        let j = walk.j;
        let k = walk.k;
        if (v >= total) {
            break;
        }
        let c = class_of(des, v);
        // Row j + 1, or past the evaluated half its mirror, row ny − 2 − j: j itself or the
        // row before it.
        let next_row = select(v - (2u * j + 2u - ny) * nx, v + nx, j + 1u < rows);
        if (differs(des, c, i > 0u, v - 1u) || differs(des, c, i + 1u < nx, v + 1u)
            || differs(des, c, j > 0u, v - nx) || differs(des, c, j + 1u < ny, next_row)
            || differs(des, c, k > 0u, v - nxy) || differs(des, c, k + 1u < nz, v + nxy)) {
            edges[edge_count] = v;
            edge_count += 1u;
        }
    }
    // The limb tests with their near flags: a voxel whose failing constraint is beyond reach
    // has share 0, as its count says, and so does every sub-point of one with no surface
    // within reach. Kept: q (bits 0..5), the near flags (16 bits: 5 a limb and MODE_BIT;
    // FAR_FAILURE, bit 31, is not among them), the centre's class (bit 22) and whether the
    // voxel stands for its twin (bit 23).
    var stage: array<u32, VOXELS_PER_THREAD>;
    var near_count = 0u;
    for (var q = 0u; q < edge_count; q++) {
        let at = boundary_voxel(des, edges[q]);
        let limbs = check_limbs(des, at.p, true);
        if (limbs.near != 0u && (limbs.near & FAR_FAILURE) == 0u) {
            let feasible = select(0u, 1u << 22u, limbs.reason == FEASIBLE);
            stage[near_count] = q | ((limbs.near & 0xffffu) << 6u) | feasible | select(0u, 1u << 23u, at.twin);
            near_count += 1u;
        }
    }
    // What the planes (the mechanism's sub_point_plan) decide of each voxel's sub-points: the
    // bits of those that pass (bits 0..15) and of those to test exactly (16..31).
    var plans: array<u32, VOXELS_PER_THREAD>;
    for (var n = 0u; n < near_count; n++) {
        let packed = stage[n];
        let p = boundary_voxel(des, edges[packed & 63u]).p;
        let plan = sub_point_plan(des, p, (packed >> 6u) & 0xffffu, ((packed >> 22u) & 1u) != 0u, (packed >> 23u) != 0u);
        plans[n] = plan.x | (plan.y << 16u);
    }
    // The exact tests of all the thread's voxels in one loop, a test an iteration, so that the
    // lanes of a SIMD group run as many as the busiest lane has in all, not, voxel after voxel,
    // as many as the busiest lane has for that voxel.
    var n = 0u;
    var left = 0u;
    var centre = vec3<f32>(0.0);
    loop {
        if (left == 0u) {
            while (n < near_count && (plans[n] >> 16u) == 0u) {
                n++;
            }
            if (n >= near_count) {
                break;
            }
            left = plans[n] >> 16u;
            centre = boundary_voxel(des, edges[stage[n] & 63u]).p;
        }
        let b = firstTrailingBit(left);
        left &= left - 1u;
        if (sub_point_passes(des, centre, b)) {
            plans[n] |= 1u << b;
        }
        if (left == 0u) {
            n++;
        }
    }
    // The shares, own and twin's (a row counted once has no twin: its "twin" is the centre's
    // class, which adds nothing). Kept where either differs from the centre's class: q, the
    // two shares in eighths (bits 6..9 and 10..13) and the centre's class (bit 14).
    var moved_count = 0u;
    for (var n = 0u; n < near_count; n++) {
        let packed = stage[n];
        let q = packed & 63u;
        let passed = plans[n] & 0xffffu;
        let centre_feasible = ((packed >> 22u) & 1u) != 0u;
        let chi = select(0u, 8u, centre_feasible);
        let own = countOneBits(passed & 0xffu);
        let other = select(chi, countOneBits(passed >> 8u), (packed >> 23u) != 0u);
        if (own != chi || other != chi) {
            stage[moved_count] = q | (own << 6u) | (other << 10u) | select(0u, 1u << 14u, centre_feasible);
            moved_count += 1u;
        }
    }
    // 1/κ at the centre (the twin's is the same, by the symmetry), weighting the shares.
    for (var n = 0u; n < moved_count; n++) {
        let packed = stage[n];
        let chi = select(0.0, 1.0, (packed >> 14u) != 0u);
        let f = f32((packed >> 6u) & 15u) / 8.0;
        let other = f32((packed >> 10u) & 15u) / 8.0;
        let w = inverse_condition_unconstrained(des, boundary_voxel(des, edges[packed & 63u]).p);
        // The voxel's terms are summed first, then added: the order of refine_voxel.
        var terms = vec3<f32>(0.0);
        if (f != chi) {
            terms += vec3<f32>(f - chi, (f - chi) * w, 1.0);
        }
        if (other != chi) {
            terms += vec3<f32>(other - chi, (other - chi) * w, 1.0);
        }
        refined += terms;
    }
    return refined;
}

// The workgroup's error sums into its Partial (written by `reduce`), by one thread.
// `incomplete` marks sums that miss some threads, as in write_partial; a mark `reduce` left
// stays.
fn write_refined(job: Job, refined: vec3<f32>, incomplete: bool) {
    let marked = incomplete || partials[job.w].refined_voxels == 0xffffffffu;
    partials[job.w].refined_voxels = select(u32(refined.z), 0xffffffffu, marked);
    partials[job.w].fraction_excess = refined.x;
    partials[job.w].fraction_excess_inv_cond = refined.y;
}

// The workgroup's sums into its Partial, by one thread, with its nearest bad voxels of the
// first two layers into the profile (one atomic per layer and shape). `incomplete` marks sums
// that miss some threads (refined_voxels = 0xffffffff, which the host reports as an error).
// The error sums are 0 until `refine` writes them (write_refined).
fn write_partial(job: Job, s: ThreadSums, incomplete: bool) {
    let des = designs[job.design];
    let first_layer = first_layer_of(job, des);
    for (var q = 0u; q < 2u; q++) {
        if (s.bad_r2[q] < FAR && first_layer + q < des.grid.dims.z) {
            bad_to_profile(des, first_layer + q, s.bad_r2[q], s.bad_c[q]);
        }
    }
    var p = partial_of(s);
    p.refined_voxels = select(0u, 0xffffffffu, incomplete);
    partials[job.w] = p;
}
