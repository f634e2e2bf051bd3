//! The GPU evaluator: wgpu compute over the voxel grids of many designs in one dispatch (reduce
//! mode), and per-point results for renders (field mode). Same maths as `cpu.rs`, in f32.

pub mod adapter;
mod error;
mod pipelines;
pub mod record;
mod settings;
pub mod shaders;
pub mod types;

use crate::cpu::Field;
use crate::gpu::record::PartialTotal;
use crate::gpu::shaders::KernelShape;
use crate::mechanism::{Mechanism, MechanismKind};
use crate::regions::{
    find_regions, Profile, ProfileLayout, RegionSpec, Regions, ShapeProfile, GPU_SUM_SCALE,
};
use crate::sums::Sums;
use crate::workspace::Through;
use crate::workspace::{SampleGrid, VoxelGrid};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use types::*;
use wgpu::util::DeviceExt;

use error::scoped;
pub use error::GpuError;
pub use pipelines::compile_abandoned;
use pipelines::{compile_all, BufferPool};
pub use settings::{
    check_settings, gpu_timeout, has_subgroups, kernel_shape, subgroups_setting,
    voxels_per_thread_setting, MAX_VOXELS_PER_THREAD,
};
pub use shaders::{VOXELS_PER_THREAD, VOXELS_PER_THREAD_SOFTWARE, WORKGROUP_SIZE};

/// Upper bound on the workgroups of one reduce dispatch: keeps the partials buffer (72 bytes a
/// workgroup) at 18 MiB, so that memory stays flat however many designs a sweep has.
const MAX_WORKGROUPS_PER_DISPATCH: u64 = 1 << 18;
/// Upper bound on the designs of one dispatch.
const MAX_DESIGNS_PER_DISPATCH: usize = 1 << 14;
/// Upper bound on the usable-region profile words of one reduce dispatch (64 MiB).
pub const MAX_PROFILE_WORDS: u64 = 1 << 24;
/// Upper bound on the classification words of one reduce dispatch (64 MiB, 2²⁹ voxels, one bit
/// each): the bitmap the error estimates' second dispatch reads, after the profiles in their
/// buffer (so that profiles and classifications together stay within a binding).
pub const MAX_CLASS_WORDS: u64 = 1 << 24;
/// Upper bound on the points of one field dispatch.
const MAX_SAMPLES_PER_DISPATCH: u64 = 1 << 22;

/// What `reduce_subgroups.wgsl` writes in a partial's `refined_voxels` when its workgroup ran in
/// more subgroups than it keeps sums for (never a count: at most 2 · 256 · 64).
const TOO_MANY_SUBGROUPS: u32 = u32::MAX;

/// The compute pipelines of one mechanism.
struct MechanismPipelines {
    reduce: wgpu::ComputePipeline,
    /// The error estimates' second dispatch, over the classes `reduce` wrote.
    refine: wgpu::ComputePipeline,
    field: wgpu::ComputePipeline,
    field_max_z: wgpu::ComputePipeline,
    field_min_z: wgpu::ComputePipeline,
}

/// A device with its compute pipelines: the colorize kernel, and each mechanism's kernels,
/// compiled the first time a design of that mechanism comes.
pub struct GpuEvaluator {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    mechanisms: [std::sync::OnceLock<MechanismPipelines>; MechanismKind::ALL.len()],
    colorize_pipeline: wgpu::ComputePipeline,
    /// Set by the device-lost callback and by errors outside any error scope.
    fault: Arc<Mutex<Option<String>>>,
    timeout: Duration,
    /// Set when a submission did not finish in time: the device is then not waited for on drop.
    timed_out: std::sync::atomic::AtomicBool,
    /// The reduce dispatches' buffers, kept from one batch to the next.
    reduce_buffers: Mutex<BufferPool>,
    /// The reduce kernel's shape on this adapter ([`shaders::voxels_per_thread`] and subgroup
    /// sums where the adapter has them, unless `DEXMAP_VOXELS_PER_THREAD` or
    /// `DEXMAP_SUBGROUPS` set them).
    shape: KernelShape,
    /// Whether the adapter offers the subgroup sums ([`has_subgroups`]), used or not.
    subgroups_offered: bool,
}

impl GpuEvaluator {
    /// Opens the adapter chosen by [`adapter::choose`].
    pub fn new() -> Result<GpuEvaluator, GpuError> {
        let instance = adapter::instance();
        let chosen = adapter::choose(adapter::all_adapters(&instance))?;
        Self::on(chosen)
    }

    /// [`Self::new`] with the reduce kernel's voxels per thread and sums set where given (else
    /// the adapter's defaults), whatever the adapter: for tests, so that a software adapter
    /// runs the kernel shapes a GPU gets too. Subgroup sums on an adapter without them are an
    /// error.
    pub fn with_shape(
        voxels_per_thread: Option<u32>,
        subgroups: Option<bool>,
    ) -> Result<GpuEvaluator, GpuError> {
        let instance = adapter::instance();
        let chosen = adapter::choose(adapter::all_adapters(&instance))?;
        Self::open(chosen, voxels_per_thread, subgroups)
    }

    /// Opens a given adapter (with the kernel shape `DEXMAP_VOXELS_PER_THREAD` and
    /// `DEXMAP_SUBGROUPS` set, where they do).
    pub fn on(adapter: wgpu::Adapter) -> Result<GpuEvaluator, GpuError> {
        Self::open(adapter, voxels_per_thread_setting()?, subgroups_setting()?)
    }

    /// Voxels per thread of the reduce kernel on this evaluator.
    pub fn voxels_per_thread(&self) -> u32 {
        self.shape.voxels_per_thread
    }

    /// The reduce kernel's shape on this evaluator.
    pub fn kernel_shape(&self) -> KernelShape {
        self.shape
    }

    /// Whether the adapter offers the subgroup sums, whether this evaluator uses them or not.
    pub fn subgroups_offered(&self) -> bool {
        self.subgroups_offered
    }

    /// The adapter's type (a software adapter is `Cpu`).
    pub fn device_type(&self) -> wgpu::DeviceType {
        self.info.device_type
    }

    /// The adapter's backend (Vulkan, GL, Metal, DX12).
    pub fn adapter_backend(&self) -> wgpu::Backend {
        self.info.backend
    }

    fn open(
        adapter: wgpu::Adapter,
        voxels_per_thread: Option<u32>,
        subgroups: Option<bool>,
    ) -> Result<GpuEvaluator, GpuError> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let offered = has_subgroups(&adapter);
        let shape = kernel_shape(&adapter, voxels_per_thread, subgroups)?;
        let required_features = if shape.subgroups {
            wgpu::Features::SUBGROUP
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("dexmap"),
            required_features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::RequestDevice {
            adapter: info.name.clone(),
            message: e.to_string(),
        })?;
        let fault = Arc::new(Mutex::new(None));
        {
            let fault = fault.clone();
            device.set_device_lost_callback(move |reason, message| {
                *fault.lock().unwrap() = Some(format!("{reason:?}: {message}"));
            });
        }
        {
            let fault = fault.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                fault.lock().unwrap().get_or_insert(e.to_string());
            }));
        }
        let timeout = gpu_timeout()?;
        let colorize_pipeline = compile_all(
            &device,
            MechanismKind::default(),
            &[("colorize", "colorize")],
            shape,
            timeout,
        )?
        .remove(0);
        Ok(GpuEvaluator {
            device,
            queue,
            info,
            limits,
            mechanisms: Default::default(),
            colorize_pipeline,
            fault,
            timeout,
            timed_out: std::sync::atomic::AtomicBool::new(false),
            reduce_buffers: Mutex::new(BufferPool::default()),
            shape,
            subgroups_offered: offered,
        })
    }

    /// Sets how long to wait for the GPU (compiles and submissions alike) in code, instead of by
    /// `DEXMAP_GPU_TIMEOUT` when the evaluator is made.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// Voxels per workgroup of the reduce kernel on this adapter.
    pub fn voxels_per_workgroup(&self) -> u64 {
        u64::from(WORKGROUP_SIZE) * u64::from(self.shape.voxels_per_thread)
    }

    /// Compiles every mechanism's kernels now rather than on first use. For a process that
    /// shares one evaluator between threads: a GL adapter holds one context lock through a
    /// compile (one was seen to take minutes), and wgpu's GL backend panics when another thread
    /// waits more than a second for that lock (seen in the tests, run in parallel, on a machine
    /// with Mesa's GL and no Vulkan).
    pub fn compile_every_mechanism(&self) -> Result<(), GpuError> {
        for kind in MechanismKind::ALL {
            self.pipelines(kind)?;
        }
        Ok(())
    }

    /// The pipelines of a mechanism, compiled on first use.
    fn pipelines(&self, kind: MechanismKind) -> Result<&MechanismPipelines, GpuError> {
        let slot = &self.mechanisms[kind as usize];
        if let Some(p) = slot.get() {
            return Ok(p);
        }
        let entries = [
            ("reduce", "reduce"),
            ("reduce", "refine"),
            ("field", "field"),
            ("field", "field_max_z"),
            ("field", "field_min_z"),
        ];
        let [reduce, refine, field, field_max_z, field_min_z]: [wgpu::ComputePipeline; 5] =
            compile_all(&self.device, kind, &entries, self.shape, self.timeout)?
                .try_into()
                .expect("one pipeline per entry");
        let compiled = MechanismPipelines {
            reduce,
            refine,
            field,
            field_max_z,
            field_min_z,
        };
        // Another thread may have compiled them meanwhile: either copy serves.
        Ok(slot.get_or_init(|| compiled))
    }

    /// Whether some submission ran past the timeout (its work may still be running).
    pub fn timed_out(&self) -> bool {
        self.timed_out.load(std::sync::atomic::Ordering::SeqCst)
    }

    /// "gpu: <adapter name> (<backend>)", as reported in the JSON `backend` key.
    pub fn name(&self) -> String {
        format!("gpu: {} ({:?})", self.info.name, self.info.backend)
    }

    fn check_fault(&self) -> Result<(), GpuError> {
        match self.fault.lock().unwrap().take() {
            Some(m) => Err(GpuError::DeviceLost(m)),
            None => Ok(()),
        }
    }

    /// Largest number of workgroups one reduce dispatch may have on this device.
    pub fn max_workgroups_per_dispatch(&self) -> u64 {
        let by_binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
            / std::mem::size_of::<GpuPartial>() as u64;
        let dim = u64::from(self.limits.max_compute_workgroups_per_dimension);
        MAX_WORKGROUPS_PER_DISPATCH.min(by_binding).min(dim * dim)
    }

    /// Sums over every voxel of every (mechanism, grid) job, and each job's usable regions. Jobs
    /// are packed into dispatches of at most [`Self::max_workgroups_per_dispatch`] workgroups
    /// (profiles of at most [`MAX_PROFILE_WORDS`], classifications of at most
    /// [`MAX_CLASS_WORDS`]); a job larger than that is split, each run with a layer's worth of
    /// halo workgroups on either side (`reduce.wgsl`). Each job's partials are added in f64 in
    /// the order of its own workgroups, so the result does not depend on how the batch was
    /// packed.
    pub fn reduce(
        &self,
        jobs: &[(&Mechanism, VoxelGrid)],
        spec: &RegionSpec,
    ) -> Result<Vec<(Sums, Regions)>, GpuError> {
        let symmetry = crate::symmetry::enabled();
        self.reduce_with(jobs, spec, self.max_workgroups_per_dispatch(), symmetry)
    }

    /// [`Self::reduce`] with a smaller dispatch size, so that tests can force the splitting.
    pub fn reduce_with_limit(
        &self,
        jobs: &[(&Mechanism, VoxelGrid)],
        spec: &RegionSpec,
        max_workgroups: u64,
    ) -> Result<Vec<(Sums, Regions)>, GpuError> {
        self.reduce_with(jobs, spec, max_workgroups, crate::symmetry::enabled())
    }

    /// [`Self::reduce`] with a dispatch size and with symmetry on or off (`crate::symmetry`),
    /// so that tests can compare the halves with every voxel.
    pub fn reduce_with(
        &self,
        jobs: &[(&Mechanism, VoxelGrid)],
        spec: &RegionSpec,
        max_workgroups: u64,
        symmetry: bool,
    ) -> Result<Vec<(Sums, Regions)>, GpuError> {
        let max_designs = |m: &Mechanism| {
            let record_size = types::record_size(m) as u64;
            MAX_DESIGNS_PER_DISPATCH
                .min((self.limits.max_storage_buffer_binding_size / record_size) as usize)
        };
        // Profiles and classifications share a buffer: half a binding each at most.
        let half_binding = self.limits.max_storage_buffer_binding_size / 8;
        let max_words = MAX_PROFILE_WORDS.min(half_binding);
        let max_class_words = MAX_CLASS_WORDS.min(half_binding);
        let n = self.voxels_per_workgroup();
        // A workgroup's voxels fill whole words of the classification (n is a multiple of 32).
        let words_per_workgroup = n / 32;
        let mut out = Output {
            totals: vec![PartialTotal::new(); jobs.len()],
            mirrored_rows: vec![None; jobs.len()],
            regions: vec![Regions::default(); jobs.len()],
            open: None,
        };
        let mut batch = Batch::default();
        for (index, (m, grid)) in jobs.iter().enumerate() {
            let layout = ProfileLayout::of(grid);
            let words = layout.gpu_words();
            if words > max_words {
                return Err(GpuError::Validation(format!(
                    "a usable-region profile of {words} words exceeds this adapter's {max_words}"
                )));
            }
            // By halves where the design and its grid are mirror symmetric (src/symmetry.rs).
            let half = symmetry && crate::symmetry::mirrored(m, grid);
            out.mirrored_rows[index] = half.then_some(grid.dims[1]);
            let [nx, ny, nz] = grid.dims.map(u64::from);
            let rows = if half { ny.div_ceil(2) } else { ny };
            let total_wg = (nx * rows * nz).div_ceil(n);
            // The workgroups a voxel's z neighbours may be in, either side of it.
            let halo = (nx * rows).div_ceil(n);
            let mut done = 0u64;
            while done < total_wg {
                // One mechanism per dispatch: its kernel is compiled for its Design struct. A
                // run that did not finish the job ends its dispatch.
                let full = !batch.headers.is_empty()
                    && (batch.job_of.last() == Some(&index)
                        || batch.kind.is_some_and(|k| k != m.kind())
                        || batch.headers.len() == max_designs(m)
                        || batch.profile_words + words > max_words);
                if full {
                    self.run_batch(&batch, jobs, spec, &mut out)?;
                    batch = Batch::default();
                }
                // The run [done, done + take) and its halos, within both budgets.
                let room = max_workgroups
                    .saturating_sub(batch.workgroups)
                    .min(max_class_words.saturating_sub(batch.class_words) / words_per_workgroup);
                let before = halo.min(done);
                let rest = total_wg - done;
                let mut take = if before + rest <= room {
                    rest
                } else {
                    room.saturating_sub(before + halo).min(rest)
                };
                if take == 0 {
                    if !batch.headers.is_empty() {
                        self.run_batch(&batch, jobs, spec, &mut out)?;
                        batch = Batch::default();
                        continue;
                    }
                    // A limit smaller than a run and its halos (tests force tiny ones): the
                    // halos go beyond it.
                    take = 1;
                }
                let after = halo.min(total_wg - done - take);
                let mut header = GpuGrid::new(grid).with_profile(
                    &layout,
                    spec.min_inv_cond,
                    batch.profile_words as u32,
                );
                header.dims[3] = u32::from(half);
                header.profile[2] = batch.class_words as u32;
                header.profile[3] = ((done - before) * n) as u32;
                batch.records.extend(design_record(m, header));
                batch.headers.push(header);
                batch.kind = Some(m.kind());
                batch.job_of.push(index);
                batch.profile_words += words;
                let design = (batch.headers.len() - 1) as u32;
                for (first, count, halo) in [
                    (done - before, before, 1),
                    (done, take, 0),
                    (done + take, after, 1),
                ] {
                    if count > 0 {
                        batch.segments.push(GpuSegment {
                            design,
                            first_workgroup: batch.workgroups as u32,
                            workgroup_offset: first as u32,
                            halo,
                        });
                        batch.workgroups += count;
                    }
                }
                batch.class_words += (before + take + after) * words_per_workgroup;
                done += take;
                batch.completes.push(done == total_wg);
            }
        }
        if batch.workgroups > 0 {
            self.run_batch(&batch, jobs, spec, &mut out)?;
        }
        let sums = out.totals.iter().zip(&out.mirrored_rows);
        Ok(sums
            .map(|(total, &rows)| total.sums(rows))
            .zip(out.regions)
            .collect())
    }

    fn dispatch_size(&self, workgroups: u64) -> (u32, u32) {
        let max = u64::from(self.limits.max_compute_workgroups_per_dimension);
        let x = workgroups.min(max);
        (x as u32, workgroups.div_ceil(x.max(1)) as u32)
    }

    fn run_batch(
        &self,
        batch: &Batch,
        jobs: &[(&Mechanism, VoxelGrid)],
        spec: &RegionSpec,
        out: &mut Output,
    ) -> Result<(), GpuError> {
        let pipelines = self.pipelines(batch.kind.unwrap_or_default())?;
        let partial_bytes = batch.workgroups * std::mem::size_of::<GpuPartial>() as u64;
        // At least one word: wgpu refuses empty bindings.
        let profile_bytes = 4 * batch.profile_words.max(1);
        // The classifications follow the profiles in the same buffer (`reduce.wgsl`).
        let buffer_bytes = 4 * (batch.profile_words + batch.class_words).max(1);
        // One batch at a time holds the kept buffers, from the upload to the read-back.
        let mut pool = self
            .reduce_buffers
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let (staging, profile_staging, submission) = scoped(&self.device, || {
            let copy_dst = wgpu::BufferUsages::COPY_DST;
            let mut upload = |label: &'static str, usage: wgpu::BufferUsages, data: &[u8]| {
                let b = pool.get(&self.device, label, data.len() as u64, usage | copy_dst);
                self.queue.write_buffer(&b, 0, data);
                b
            };
            let designs = upload("designs", wgpu::BufferUsages::STORAGE, &batch.records);
            let segments = upload(
                "segments",
                wgpu::BufferUsages::STORAGE,
                bytemuck::cast_slice(&batch.segments),
            );
            let params = upload(
                "reduce params",
                wgpu::BufferUsages::UNIFORM,
                bytemuck::bytes_of(&GpuReduceParams {
                    segment_count: batch.segments.len() as u32,
                    workgroup_count: batch.workgroups as u32,
                    class_offset: batch.profile_words as u32,
                    _pad: 0,
                }),
            );
            let partials = pool.get(
                &self.device,
                "partials",
                partial_bytes,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            );
            let profile = pool.get(
                &self.device,
                "profile",
                buffer_bytes,
                wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            );
            let reduce_bind = self.bind_group(
                &pipelines.reduce,
                &[&designs, &segments, &partials, &params, &profile],
            );
            // `refine` reads the classifications as plain words (binding 5), not the profile.
            let refine_bind = self.bind_group_at(
                &pipelines.refine,
                &[
                    (0, &designs),
                    (1, &segments),
                    (2, &partials),
                    (3, &params),
                    (5, &profile),
                ],
            );
            let staging = pool.get(
                &self.device,
                "staging",
                partial_bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            );
            let profile_staging = pool.get(
                &self.device,
                "profile staging",
                profile_bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            );
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
            // Zero is "nothing yet" in every word of the profile encoding and of the
            // classifications (only the batch's words are read, so only they are cleared).
            encoder.clear_buffer(&profile, 0, Some(buffer_bytes));
            // The sums and the classes, then the error sums from the classes: two passes, so
            // that the second sees every bit of the first.
            let (x, y) = self.dispatch_size(batch.workgroups);
            for (pipeline, bind) in [
                (&pipelines.reduce, &reduce_bind),
                (&pipelines.refine, &refine_bind),
            ] {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, bind, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
            encoder.copy_buffer_to_buffer(&partials, 0, &staging, 0, partial_bytes);
            encoder.copy_buffer_to_buffer(&profile, 0, &profile_staging, 0, profile_bytes);
            let submission = self.queue.submit([encoder.finish()]);
            (staging, profile_staging, submission)
        })?;
        let bytes = self.read_range(&staging, partial_bytes, submission.clone())?;
        let profile_bytes = self.read_range(&profile_staging, profile_bytes, submission)?;
        drop(pool);
        let partials: &[GpuPartial] = bytemuck::cast_slice(&bytes);
        let words: &[u32] = bytemuck::cast_slice(&profile_bytes);
        // reduce_subgroups.wgsl's mark of a workgroup that ran in more subgroups than it has
        // room for (smaller than the adapter said): its sums are incomplete.
        if partials
            .iter()
            .any(|p| p.refined_voxels == TOO_MANY_SUBGROUPS)
        {
            return Err(GpuError::Internal(format!(
                "{} ran a workgroup of {WORKGROUP_SIZE} in more than {} subgroups; set \
                 DEXMAP_SUBGROUPS=0 to sum by the tree",
                self.info.name,
                WORKGROUP_SIZE / shaders::MIN_SUBGROUP_SIZE
            )));
        }
        for (s, seg) in batch.segments.iter().enumerate() {
            // A halo's sums belong to the run of another dispatch (they are zero here).
            if seg.halo == 1 {
                continue;
            }
            let end = batch
                .segments
                .get(s + 1)
                .map_or(batch.workgroups as usize, |n| n.first_workgroup as usize);
            // Each partial into its job's total by the record table's rules (src/gpu/record.rs).
            let total = &mut out.totals[batch.job_of[seg.design as usize]];
            for p in &partials[seg.first_workgroup as usize..end] {
                total.add(bytemuck::cast_ref(p));
            }
        }
        for (d, des) in batch.headers.iter().enumerate() {
            let job = batch.job_of[d];
            let grid = &jobs[job].1;
            let layout = ProfileLayout::of(grid);
            let mut profile = decode_profile(&words[des.profile[0] as usize..], layout);
            // A job split across dispatches: add the parts before it.
            if let Some((open_job, part)) = out.open.take() {
                if open_job == job {
                    profile.merge(&part);
                } else {
                    out.open = Some((open_job, part));
                }
            }
            if batch.completes[d] {
                out.regions[job] = find_regions(&profile, grid, spec);
            } else {
                out.open = Some((job, profile));
            }
        }
        Ok(())
    }

    /// 1/κ and the fail code at every point of `grid`, for one design.
    pub fn field(&self, m: &Mechanism, grid: &SampleGrid) -> Result<Field, GpuError> {
        let pipelines = self.pipelines(m.kind())?;
        let total = grid.total();
        let mut field = Field {
            dims: grid.dims,
            inv_cond: Vec::with_capacity(total as usize),
            reason: Vec::with_capacity(total as usize),
        };
        let max = MAX_SAMPLES_PER_DISPATCH.min(
            self.limits.max_storage_buffer_binding_size / std::mem::size_of::<GpuSample>() as u64,
        );
        let mut first = 0u64;
        while first < total {
            let count = (total - first).min(max);
            let bytes = count * std::mem::size_of::<GpuSample>() as u64;
            let (staging, submission) = scoped(&self.device, || {
                let (designs, uniform) = self.field_inputs(m, grid, first as u32, count as u32);
                let samples = self.buffer(
                    "samples",
                    bytes,
                    wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                );
                let bind = self.bind_group(&pipelines.field, &[&designs, &uniform, &samples]);
                let (x, y) = self.dispatch_size(count.div_ceil(u64::from(WORKGROUP_SIZE)));
                self.submit(&pipelines.field, &bind, (x, y), &samples, bytes)
            })?;
            let data = self.read(&staging, submission)?;
            for s in bytemuck::cast_slice::<u8, GpuSample>(&data) {
                field.inv_cond.push(s.inv_cond);
                field.reason.push(s.reason as u8);
            }
            first += count;
        }
        Ok(field)
    }

    /// Largest image side `render` accepts: one field dispatch, one texture.
    pub fn max_image_side(&self) -> u32 {
        let by_binding = (self.limits.max_storage_buffer_binding_size
            / std::mem::size_of::<GpuSample>() as u64) as f64;
        (by_binding.sqrt() as u32).min(self.limits.max_texture_dimension_2d)
    }

    /// An image of a 2-D lattice, made off-screen: the field (or its best or all-feasible
    /// combination along the lattice's third axis, see [`Through`]) goes to a storage buffer, `colorize.wgsl` colours it into an
    /// rgba8 texture, and the texture is copied out with rows padded to 256 bytes. Returns RGB
    /// rows from +y (top) down.
    pub fn render(
        &self,
        m: &Mechanism,
        grid: &SampleGrid,
        through: Through,
        by_reason: bool,
        range: crate::colormap::ColorRange,
    ) -> Result<Vec<u8>, GpuError> {
        let pipelines = self.pipelines(m.kind())?;
        let (nx, ny) = (grid.dims[0], grid.dims[1]);
        if nx.max(ny) > self.max_image_side() {
            return Err(GpuError::Validation(format!(
                "an image of {nx} x {ny} exceeds this adapter's limit of {} pixels a side",
                self.max_image_side()
            )));
        }
        let count = u64::from(nx) * u64::from(ny);
        let padded_row = (nx * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let bytes = u64::from(padded_row) * u64::from(ny);
        let (staging, submission) = scoped(&self.device, || {
            let (designs, uniform) = self.field_inputs(m, grid, 0, count as u32);
            let samples = self.buffer(
                "samples",
                count * std::mem::size_of::<GpuSample>() as u64,
                wgpu::BufferUsages::STORAGE,
            );
            let palette = self.storage(
                "palette",
                bytemuck::cast_slice(&crate::colormap::palette(m.kind())),
            );
            let params = self.uniform(
                "colorize params",
                bytemuck::bytes_of(&GpuColorizeParams {
                    dims: [nx, ny, u32::from(by_reason), 0],
                    range: [range.lo, range.scale(), range.floor, 0.0],
                }),
            );
            let texture = self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("image"),
                size: wgpu::Extent3d {
                    width: nx,
                    height: ny,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8Unorm,
                usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let view = texture.create_view(&Default::default());
            let field_pipeline = match through {
                Through::Slice => &pipelines.field,
                Through::Best => &pipelines.field_max_z,
                Through::AllFeasible => &pipelines.field_min_z,
            };
            let field_bind = self.bind_group(field_pipeline, &[&designs, &uniform, &samples]);
            let colorize_bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("colorize"),
                layout: &self.colorize_pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: samples.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: palette.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: params.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: wgpu::BindingResource::TextureView(&view),
                    },
                ],
            });
            let staging = self.buffer(
                "image staging",
                bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            );
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(field_pipeline);
                pass.set_bind_group(0, &field_bind, &[]);
                let (x, y) = self.dispatch_size(count.div_ceil(u64::from(WORKGROUP_SIZE)));
                pass.dispatch_workgroups(x, y, 1);
                pass.set_pipeline(&self.colorize_pipeline);
                pass.set_bind_group(0, &colorize_bind, &[]);
                pass.dispatch_workgroups(nx.div_ceil(16), ny.div_ceil(16), 1);
            }
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &staging,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(padded_row),
                        rows_per_image: Some(ny),
                    },
                },
                wgpu::Extent3d {
                    width: nx,
                    height: ny,
                    depth_or_array_layers: 1,
                },
            );
            let submission = self.queue.submit([encoder.finish()]);
            (staging, submission)
        })?;
        let data = self.read(&staging, submission)?;
        let mut rgb = Vec::with_capacity((nx * ny * 3) as usize);
        for row in data.chunks_exact(padded_row as usize) {
            for px in row[..(nx * 4) as usize].chunks_exact(4) {
                rgb.extend_from_slice(&px[..3]);
            }
        }
        Ok(rgb)
    }

    fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    fn uniform(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::UNIFORM,
            })
    }

    /// The design and sample-grid buffers of a field dispatch over points [first, first + count).
    fn field_inputs(
        &self,
        m: &Mechanism,
        grid: &SampleGrid,
        first: u32,
        count: u32,
    ) -> (wgpu::Buffer, wgpu::Buffer) {
        (
            self.storage("field design", &design_record(m, GpuGrid::default())),
            self.uniform(
                "sample grid",
                bytemuck::bytes_of(&GpuSampleGrid::new(grid, first, count)),
            ),
        )
    }

    fn storage(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            })
    }

    /// The bind group of `buffers` at bindings 0, 1, 2, ...
    fn bind_group(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let at: Vec<(u32, &wgpu::Buffer)> = (0..).zip(buffers.iter().copied()).collect();
        self.bind_group_at(pipeline, &at)
    }

    /// The bind group of buffers at the bindings given (a pipeline's layout has only those its
    /// entry point uses).
    fn bind_group_at(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .map(|&(binding, b)| wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// Records one dispatch and the copy of `output` into a fresh staging buffer, and submits.
    fn submit(
        &self,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        (x, y): (u32, u32),
        output: &wgpu::Buffer,
        bytes: u64,
    ) -> (wgpu::Buffer, wgpu::SubmissionIndex) {
        let staging = self.buffer(
            "staging",
            bytes,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        encoder.copy_buffer_to_buffer(output, 0, &staging, 0, bytes);
        let submission = self.queue.submit([encoder.finish()]);
        (staging, submission)
    }

    /// Waits for a submission (with a timeout) and copies the staging buffer out.
    fn read(
        &self,
        staging: &wgpu::Buffer,
        submission: wgpu::SubmissionIndex,
    ) -> Result<Vec<u8>, GpuError> {
        self.read_range(staging, staging.size(), submission)
    }

    /// Waits for `submission` up to the timeout, in slices of at most [`WAIT_SLICE`]: wgpu's GL
    /// backend cuts any one wait to 2³² ns (4.3 s) and then reports a timeout, which ended GL
    /// work long before `DEXMAP_GPU_TIMEOUT`; and it holds the GL context's lock through a wait.
    fn wait(&self, submission: wgpu::SubmissionIndex) -> Result<(), GpuError> {
        let start = std::time::Instant::now();
        loop {
            let left = self.timeout.saturating_sub(start.elapsed());
            let slice = left.min(WAIT_SLICE);
            match self.device.poll(wgpu::PollType::Wait {
                submission_index: Some(submission.clone()),
                timeout: Some(slice),
            }) {
                Ok(_) => return Ok(()),
                Err(wgpu::PollError::Timeout) if left > slice => continue,
                Err(wgpu::PollError::Timeout) => {
                    self.timed_out
                        .store(true, std::sync::atomic::Ordering::SeqCst);
                    return Err(GpuError::Timeout(self.timeout.as_secs_f64()));
                }
                Err(other) => return Err(GpuError::Readback(other.to_string())),
            }
        }
    }

    /// The first `size` bytes of a staging buffer once `submission` is done.
    fn read_range(
        &self,
        staging: &wgpu::Buffer,
        size: u64,
        submission: wgpu::SubmissionIndex,
    ) -> Result<Vec<u8>, GpuError> {
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, ..size, move |r| {
            let _ = tx.send(r);
        });
        self.wait(submission)?;
        self.check_fault()?;
        match rx.recv_timeout(Duration::from_secs(5)) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(GpuError::Readback(e.to_string())),
            Err(_) => return Err(GpuError::Readback("the buffer was never mapped".into())),
        }
        let data = staging
            .get_mapped_range(..size)
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .to_vec();
        staging.unmap();
        Ok(data)
    }
}

/// The longest single wait for a submission ([`GpuEvaluator::wait`]): well under the 4.3 s that
/// wgpu's GL backend allows one, and under the 1 s for which it lets another thread wait for the
/// GL context's lock before it panics.
pub const WAIT_SLICE: Duration = Duration::from_millis(250);

/// One dispatch's worth of designs and segments.
#[derive(Default)]
struct Batch {
    /// The mechanism of every design of the batch.
    kind: Option<MechanismKind>,
    /// The designs' records, back to back, and their grid headers.
    records: Vec<u8>,
    headers: Vec<GpuGrid>,
    /// The job each design of the batch belongs to.
    job_of: Vec<usize>,
    /// Whether the design's last workgroup is in this dispatch.
    completes: Vec<bool>,
    segments: Vec<GpuSegment>,
    workgroups: u64,
    profile_words: u64,
    /// The classification's words (`reduce.wgsl`), a window of each design's voxels.
    class_words: u64,
}

/// What `reduce` collects across dispatches.
struct Output {
    /// Each job's workgroup partials so far.
    totals: Vec<PartialTotal>,
    /// Each job's rows where its grid is evaluated by halves (`crate::symmetry`).
    mirrored_rows: Vec<Option<u32>>,
    regions: Vec<Regions>,
    /// The profile of a job that continues into the next dispatch.
    open: Option<(usize, Profile)>,
}

/// A design's profile from the GPU's words (layout in `reduce.wgsl`).
fn decode_profile(words: &[u32], layout: ProfileLayout) -> Profile {
    let nz = layout.nz as usize;
    let plane = nz * layout.nbins as usize;
    let bad = |w: &[u32]| -> Vec<u32> {
        w.iter()
            .map(|&e| if e == 0 { u32::MAX } else { !e })
            .collect()
    };
    let sum = |w: &[u32]| -> Vec<f64> { w.iter().map(|&e| f64::from(e) / GPU_SUM_SCALE).collect() };
    let min = |w: &[u32]| -> Vec<f64> {
        w.iter()
            .map(|&e| {
                if e == 0 {
                    f64::INFINITY
                } else {
                    f64::from(f32::from_bits(!e))
                }
            })
            .collect()
    };
    let at = |k: usize, n: usize| &words[k..k + n];
    let base = 2 * nz;
    Profile {
        layout,
        cylinder: ShapeProfile {
            bad: bad(at(0, nz)),
            sum: sum(at(base, plane)),
            min: min(at(base + plane, plane)),
        },
        cuboid: ShapeProfile {
            bad: bad(at(nz, nz)),
            sum: sum(at(base + 2 * plane, plane)),
            min: min(at(base + 3 * plane, plane)),
        },
    }
}
