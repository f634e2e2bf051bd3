//! The rotary delta's GPU record: the mirror of `DeltaLimb` and `Design` in
//! `shaders/rotary_delta.wgsl`, with its size checked at compile time.

use crate::gpu::types::{vec4, GpuGrid, GpuModel};
use crate::mechanism::rotary_delta::kinematics::{DeltaLimb, RotaryDelta};
use bytemuck::{Pod, Zeroable};

/// Mirrors `DeltaLimb` in `rotary_delta.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuDeltaLimb {
    pub radial: [f32; 4],
    pub tangent: [f32; 4],
    pub offset: [f32; 4],
    pub limit_low: [f32; 4],
    pub limit_high: [f32; 4],
}

/// Mirrors `Design` in `rotary_delta.wgsl`: one rotary-delta design and its voxel grid.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuDeltaDesign {
    pub grid: GpuGrid,
    pub limbs: [GpuDeltaLimb; 3],
    pub arm: f32,
    pub forearm: f32,
    pub arm2_minus_forearm2: f32,
    pub inv_two_arm: f32,
    pub angle_min: f32,
    pub angle_max: f32,
    pub pseudo_min: f32,
    pub pseudo_max: f32,
    pub ball_reach: f32,
    pub _pad: [f32; 3],
}

const _: () = assert!(std::mem::size_of::<GpuDeltaLimb>() == 80);
const _: () = assert!(std::mem::size_of::<GpuDeltaDesign>() == 352);

impl GpuDeltaLimb {
    fn new(limb: &DeltaLimb) -> Self {
        GpuDeltaLimb {
            radial: vec4(&limb.radial),
            tangent: vec4(&limb.tangent),
            offset: vec4(&limb.offset),
            limit_low: vec4(&limb.limit_centres[0]),
            limit_high: vec4(&limb.limit_centres[1]),
        }
    }
}

impl GpuModel for RotaryDelta {
    type Record = GpuDeltaDesign;
    fn gpu_record(&self, grid: GpuGrid) -> GpuDeltaDesign {
        GpuDeltaDesign {
            grid,
            limbs: self.limbs.each_ref().map(GpuDeltaLimb::new),
            arm: self.arm as f32,
            forearm: self.forearm as f32,
            arm2_minus_forearm2: self.arm2_minus_forearm2 as f32,
            inv_two_arm: self.inv_two_arm as f32,
            angle_min: self.angle_min as f32,
            angle_max: self.angle_max as f32,
            pseudo_min: self.pseudo_min as f32,
            pseudo_max: self.pseudo_max as f32,
            ball_reach: self.ball_reach as f32,
            _pad: [0.0; 3],
        }
    }
}
