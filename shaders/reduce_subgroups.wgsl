// The reduce kernel's entry point where the adapter has subgroup operations (the device has
// Features::SUBGROUP): each subgroup adds its threads' sums (reduce.wgsl) with one
// operation per field, and one thread adds the subgroups' in subgroup order, with a single
// barrier in all. Appended after reduce.wgsl (src/gpu/shaders.rs), after subgroup_sums, which
// is generated from the record table (src/gpu/record.rs) like combine_thread_sums.

// One ThreadSums per subgroup. A subgroup has at least MIN_SUBGROUP_SIZE invocations (the host
// uses this file only where the adapter says so), so a workgroup makes at most SUBGROUP_SLOTS;
// should it make more, its partial is marked (refined_voxels = 0xffffffff) and the host reports
// an error rather than sums that miss some threads.
const SUBGROUP_SLOTS: u32 = WORKGROUP_SIZE / MIN_SUBGROUP_SIZE;
var<workgroup> sg_sums: array<ThreadSums, SUBGROUP_SLOTS>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn reduce(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
    @builtin(subgroup_id) subgroup: u32,
    @builtin(num_subgroups) subgroups: u32,
    @builtin(subgroup_invocation_id) lane: u32,
) {
    let job = workgroup_job(wg, wg_count);
    let sums = subgroup_sums(thread_sums(job, t));
    if (lane == 0u && subgroup < SUBGROUP_SLOTS) {
        sg_sums[subgroup] = sums;
    }
    workgroupBarrier();
    if (t == 0u && job.in_range) {
        var total = sg_sums[0];
        for (var q = 1u; q < min(subgroups, SUBGROUP_SLOTS); q++) {
            total = combine_thread_sums(total, sg_sums[q]);
        }
        write_partial(job, total, subgroups > SUBGROUP_SLOTS);
    }
}

// The error sums of the second dispatch (thread_refined in reduce.wgsl): one subgroupAdd, then
// the subgroups' in subgroup order, as `reduce` does.
var<workgroup> sg_refined: array<vec3<f32>, SUBGROUP_SLOTS>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn refine(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
    @builtin(subgroup_id) subgroup: u32,
    @builtin(num_subgroups) subgroups: u32,
    @builtin(subgroup_invocation_id) lane: u32,
) {
    let job = workgroup_job(wg, wg_count);
    let refined = subgroupAdd(thread_refined(job, t));
    if (lane == 0u && subgroup < SUBGROUP_SLOTS) {
        sg_refined[subgroup] = refined;
    }
    workgroupBarrier();
    if (t == 0u && job.in_range && !job.halo) {
        var total = sg_refined[0];
        for (var q = 1u; q < min(subgroups, SUBGROUP_SLOTS); q++) {
            total += sg_refined[q];
        }
        write_refined(job, total, subgroups > SUBGROUP_SLOTS);
    }
}
