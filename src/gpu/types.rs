//! Host structs that cross to the GPU, each the mirror of one WGSL struct (`shaders/*.wgsl`).
//! WGSL lays a `vec4<f32>` on 16 bytes; every padding field is explicit and every size is checked
//! at compile time.

use crate::geometry::Vec3;
use crate::mechanism::Mechanism;
use crate::regions::ProfileLayout;
use crate::workspace::{SampleGrid, VoxelGrid};
use bytemuck::{Pod, Zeroable};

/// A vector as a WGSL `vec4<f32>` (w = 0).
pub fn vec4(v: &Vec3) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, 0.0]
}

/// What the GPU evaluator needs of a mechanism's model (each implements it in its folder's
/// `gpu.rs`): its record, the mirror of the `Design` struct of its WGSL.
pub trait GpuModel {
    /// The `#[repr(C)]` record; its first member is the generic [`GpuGrid`].
    type Record: Pod;
    /// The model's record with its grid.
    fn gpu_record(&self, grid: GpuGrid) -> Self::Record;
}

/// The bytes of a design's record (the `Design` struct of its mechanism's WGSL) with its grid.
pub fn design_record(m: &Mechanism, grid: GpuGrid) -> Vec<u8> {
    crate::each_mechanism!(m, m => bytemuck::bytes_of(&m.gpu_record(grid)).to_vec())
}

/// The size of a mechanism's record.
pub fn record_size(m: &Mechanism) -> usize {
    fn size<M: GpuModel>(_: &M) -> usize {
        std::mem::size_of::<M::Record>()
    }
    crate::each_mechanism!(m, m => size(m))
}

/// Mirrors `Grid` in `common.wgsl`: a design's voxel grid and usable-region settings, the
/// first member of every mechanism's record.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct GpuGrid {
    /// xyz: centre of voxel (0, 0, 0); w: voxel edge.
    pub first_centre: [f32; 4],
    /// Voxels along x, y, z; w: 1 when the grid is evaluated by halves (`crate::symmetry`).
    pub dims: [u32; 4],
    /// x: min_inv_cond k; y: 1/Δ of the usable-region bins; zw: padding (0).
    pub region: [f32; 4],
    /// x: first word of the design's profile; y: bins per layer; z: first word of its
    /// classification bitmap; w: the voxel in bit 0 of that word (a multiple of 32).
    pub profile: [u32; 4],
}

/// Mirrors `Segment` in `reduce.wgsl`: a run of one design's workgroups in a dispatch.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuSegment {
    pub design: u32,
    pub first_workgroup: u32,
    pub workgroup_offset: u32,
    /// 1: halo workgroups, which classify their voxels for the neighbours of a split design's
    /// run and add nothing.
    pub halo: u32,
}

/// A `#[repr(C)]` struct with `FIELDS`: its fields' (name, byte offset) in order, for checks
/// against a table.
macro_rules! with_fields {
    ($(#[$meta:meta])* pub struct $name:ident {
        $($(#[$field_meta:meta])* pub $field:ident: $ty:ty,)*
    }) => {
        $(#[$meta])*
        pub struct $name {
            $($(#[$field_meta])* pub $field: $ty,)*
        }
        impl $name {
            /// Its fields, (name, byte offset) in order.
            pub const FIELDS: &'static [(&'static str, usize)] =
                &[$((stringify!($field), std::mem::offset_of!($name, $field))),*];
        }
    };
}

with_fields! {
    /// Mirrors `Partial` (WGSL generated from the record table, `src/gpu/record.rs`): one
    /// workgroup's sums. Its size is checked against the table when the crate compiles, its
    /// fields' names and offsets (`FIELDS`) by `record::check_mirror` in a test.
    #[repr(C)]
    #[derive(Debug, Clone, Copy, Pod, Zeroable)]
    pub struct GpuPartial {
        pub feasible: u32,
        pub boundary_feasible: u32,
        pub sum_inv_cond: f32,
        pub max_abs_z: f32,
        pub fails: [u32; crate::mechanism::FAIL_SLOTS],
        pub refined_voxels: u32,
        pub fraction_excess: f32,
        pub fraction_excess_inv_cond: f32,
        /// The box of the feasible voxels' indices (lo = u32::MAX when none).
        pub cells_lo: [u32; 3],
        pub cells_hi: [u32; 3],
    }
}

/// Mirrors `ReduceParams` in `reduce.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuReduceParams {
    pub segment_count: u32,
    pub workgroup_count: u32,
    /// The first word of the classifications in the profile buffer (`reduce.wgsl`).
    pub class_offset: u32,
    pub _pad: u32,
}

/// Mirrors `SampleGrid` in `field.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuSampleGrid {
    pub origin: [f32; 4],
    pub step_x: [f32; 4],
    pub step_y: [f32; 4],
    pub step_z: [f32; 4],
    /// Points along each lattice axis; w: index of the first point of this dispatch.
    pub dims: [u32; 4],
    /// x: points in this dispatch.
    pub count: [u32; 4],
}

/// Mirrors `Sample` in `common.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuSample {
    pub inv_cond: f32,
    pub reason: u32,
}

/// Mirrors `ColorizeParams` in `colorize.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuColorizeParams {
    /// Field width and height; z: 1 to colour by reason; w: padding.
    pub dims: [u32; 4],
    /// x: the 1/κ of the first palette entry; y: 255 / (hi − lo); z: the 1/κ floor (0 for
    /// none); w: padding.
    pub range: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<GpuColorizeParams>() == 32);
const _: () = assert!(std::mem::size_of::<GpuGrid>() == 64);
const _: () = assert!(std::mem::size_of::<GpuSegment>() == 16);
const _: () = assert!(
    std::mem::size_of::<GpuPartial>() == 4 * crate::gpu::record::PARTIAL_WORDS,
    "GpuPartial and the record table (src/gpu/record.rs) differ in size: a field in one only"
);
const _: () = assert!(std::mem::size_of::<GpuReduceParams>() == 16);
const _: () = assert!(std::mem::size_of::<GpuSampleGrid>() == 96);
const _: () = assert!(std::mem::size_of::<GpuSample>() == 8);

impl GpuGrid {
    /// The header of a design evaluated on `grid`; for field mode the grid fields are unused
    /// (use the default). The region fields are set by [`Self::with_profile`].
    pub fn new(grid: &VoxelGrid) -> Self {
        let h = grid.voxel_size;
        GpuGrid {
            first_centre: [
                (grid.origin[0] + 0.5 * h) as f32,
                (grid.origin[1] + 0.5 * h) as f32,
                (grid.origin[2] + 0.5 * h) as f32,
                h as f32,
            ],
            dims: [grid.dims[0], grid.dims[1], grid.dims[2], 0],
            region: [0.0; 4],
            profile: [0; 4],
        }
    }

    /// The header with the usable-region profile at word `offset`.
    pub fn with_profile(mut self, layout: &ProfileLayout, min_inv_cond: f64, offset: u32) -> Self {
        self.region = [min_inv_cond as f32, layout.inv_delta as f32, 0.0, 0.0];
        self.profile = [offset, layout.nbins, 0, 0];
        self
    }
}

impl GpuSampleGrid {
    pub fn new(g: &SampleGrid, first: u32, count: u32) -> Self {
        let v = |a: [f64; 3]| [a[0] as f32, a[1] as f32, a[2] as f32, 0.0];
        GpuSampleGrid {
            origin: v(g.origin),
            step_x: v(g.steps[0]),
            step_y: v(g.steps[1]),
            step_z: v(g.steps[2]),
            dims: [g.dims[0], g.dims[1], g.dims[2], first],
            count: [count, 0, 0, 0],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gpu_partial_has_the_record_tables_fields_at_its_offsets() {
        let size = std::mem::size_of::<GpuPartial>();
        if let Err(e) = crate::gpu::record::check_mirror(GpuPartial::FIELDS, size) {
            panic!("GpuPartial: {e}");
        }
    }
}
