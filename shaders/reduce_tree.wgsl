// The reduce kernel's entry point where the adapter has no subgroup operations: the threads'
// sums (reduce.wgsl) added up by a fixed tree in workgroup memory, so that the result is the
// same on every run. Appended after reduce.wgsl (src/gpu/shaders.rs).

// The tree's workgroup memory and its steps are generated from the record table
// (src/gpu/record.rs) and put before this file: an array of WORKGROUP_SIZE for each ThreadSums
// field the tree adds in steps (a whole ThreadSums a thread would pass the 16 KiB of workgroup
// memory every adapter offers), workgroup atomics for the integer fields the table keeps there
// (the feasible cells' box: a minimum and a maximum, which no order changes); tree_put,
// tree_atomics, tree_step and tree_total use them.

// The error sums of `refine`, below; `reduce` does not use them.
var<workgroup> wg_refined: array<vec3<f32>, WORKGROUP_SIZE>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn reduce(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) wg_count: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let job = workgroup_job(wg, wg_count);
    let s = thread_sums(job, t);
    tree_put(t, s);
    workgroupBarrier();
    tree_atomics(s);
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            tree_step(t, stride);
        }
        workgroupBarrier();
    }
    if (t == 0u && job.in_range) {
        write_partial(job, tree_total(), false);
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
