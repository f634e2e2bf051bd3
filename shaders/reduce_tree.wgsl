// The reduce kernel's entry point where the adapter has no subgroup operations: the threads'
// sums (reduce.wgsl) added up by a fixed tree in workgroup memory, so that the result is the
// same on every run. Appended after reduce.wgsl (src/gpu/shaders.rs).

// The tree's arrays, one ThreadSums in pieces (a whole one per thread would pass the 16 KiB of
// workgroup memory every adapter offers); `reduce` uses 12 KiB of them, `refine` 4 KiB.
var<workgroup> wg_bad_r2: array<vec2<f32>, WORKGROUP_SIZE>;
var<workgroup> wg_bad_c: array<vec2<f32>, WORKGROUP_SIZE>;
var<workgroup> wg_feasible: array<u32, WORKGROUP_SIZE>;
// (The error sums of `refine`, below; `reduce` does not use them.)
var<workgroup> wg_refined: array<vec3<f32>, WORKGROUP_SIZE>;
var<workgroup> wg_sum: array<f32, WORKGROUP_SIZE>;
var<workgroup> wg_max_z: array<f32, WORKGROUP_SIZE>;
var<workgroup> wg_fails: array<array<u32, FAIL_REASONS>, WORKGROUP_SIZE>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn reduce(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let job = workgroup_job(wg, wg_count);
    let s = thread_sums(job, t);
    wg_feasible[t] = s.feasible;
    wg_sum[t] = s.sum;
    wg_max_z[t] = s.max_z;
    wg_fails[t] = s.fails;
    wg_bad_r2[t] = s.bad_r2;
    wg_bad_c[t] = s.bad_c;
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            wg_feasible[t] += wg_feasible[t + stride];
            wg_sum[t] += wg_sum[t + stride];
            wg_max_z[t] = max(wg_max_z[t], wg_max_z[t + stride]);
            wg_bad_r2[t] = min(wg_bad_r2[t], wg_bad_r2[t + stride]);
            wg_bad_c[t] = min(wg_bad_c[t], wg_bad_c[t + stride]);
            for (var f = 0u; f < FAIL_REASONS; f++) {
                wg_fails[t][f] += wg_fails[t + stride][f];
            }
        }
        workgroupBarrier();
    }
    var total = s;
    if (t == 0u) {
        total = ThreadSums(wg_feasible[0], wg_sum[0], wg_max_z[0], wg_fails[0],
                           wg_bad_r2[0], wg_bad_c[0], vec3<u32>(0u), vec3<u32>(0u));
    }
    workgroupBarrier();
    // A second tree, for the box of the feasible cells, in the integer arrays of the first.
    wg_feasible[t] = s.cells_lo.x;
    // (The five words of the box fill a thread's FAIL_REASONS fail counts, five today.)
    wg_fails[t] = array<u32, FAIL_REASONS>(s.cells_lo.y, s.cells_lo.z, s.cells_hi.x, s.cells_hi.y, s.cells_hi.z);
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            wg_feasible[t] = min(wg_feasible[t], wg_feasible[t + stride]);
            wg_fails[t][0] = min(wg_fails[t][0], wg_fails[t + stride][0]);
            wg_fails[t][1] = min(wg_fails[t][1], wg_fails[t + stride][1]);
            wg_fails[t][2] = max(wg_fails[t][2], wg_fails[t + stride][2]);
            wg_fails[t][3] = max(wg_fails[t][3], wg_fails[t + stride][3]);
            wg_fails[t][4] = max(wg_fails[t][4], wg_fails[t + stride][4]);
        }
        workgroupBarrier();
    }
    if (t == 0u && job.in_range) {
        total.cells_lo = vec3<u32>(wg_feasible[0], wg_fails[0][0], wg_fails[0][1]);
        total.cells_hi = vec3<u32>(wg_fails[0][2], wg_fails[0][3], wg_fails[0][4]);
        write_partial(job, total, false);
    }
}

// The error sums of the second dispatch (thread_refined in reduce.wgsl), by the same tree.
@compute @workgroup_size(WORKGROUP_SIZE)
fn refine(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let job = workgroup_job(wg, wg_count);
    wg_refined[t] = thread_refined(job, t);
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            wg_refined[t] += wg_refined[t + stride];
        }
        workgroupBarrier();
    }
    if (t == 0u && job.in_range && !job.halo) {
        write_refined(job, wg_refined[0], false);
    }
}
