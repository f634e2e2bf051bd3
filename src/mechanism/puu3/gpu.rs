//! The 3-PUU's GPU record: the mirror of `Limb` and `Design` in `shaders/puu3.wgsl`, with its
//! size checked at compile time.

use crate::gpu::types::{vec4, GpuGrid, GpuModel};
use crate::mechanism::puu3::kinematics::{Limb, Puu3};
use bytemuck::{Pod, Zeroable};

/// Mirrors `Limb` in `puu3.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuLimb {
    pub rail_offset: [f32; 4],
    pub rail_dir: [f32; 4],
    pub cone_normal1: [f32; 4],
    pub cone_normal2: [f32; 4],
}

/// Mirrors `Design` in `puu3.wgsl`: one 3-PUU design and its voxel grid.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuPuu3Design {
    pub grid: GpuGrid,
    pub limbs: [GpuLimb; 3],
    pub link: f32,
    pub inv_link: f32,
    pub half_stroke: f32,
    pub sin_cone: f32,
}

const _: () = assert!(std::mem::size_of::<GpuLimb>() == 64);
const _: () = assert!(std::mem::size_of::<GpuPuu3Design>() == 272);

impl GpuLimb {
    fn new(limb: &Limb) -> Self {
        GpuLimb {
            rail_offset: vec4(&limb.rail_offset),
            // w carries the IK branch σ_i.
            rail_dir: {
                let mut v = vec4(&limb.rail_dir);
                v[3] = limb.branch as f32;
                v
            },
            // w carries |n_ij·d_i0| (Limb::cone_rail).
            cone_normal1: {
                let mut v = vec4(&limb.cone_normal1);
                v[3] = limb.cone_rail[0] as f32;
                v
            },
            cone_normal2: {
                let mut v = vec4(&limb.cone_normal2);
                v[3] = limb.cone_rail[1] as f32;
                v
            },
        }
    }
}

impl GpuModel for Puu3 {
    type Record = GpuPuu3Design;
    fn gpu_record(&self, grid: GpuGrid) -> GpuPuu3Design {
        GpuPuu3Design {
            grid,
            limbs: self.limbs.each_ref().map(GpuLimb::new),
            link: self.link as f32,
            inv_link: self.inv_link as f32,
            half_stroke: self.half_stroke as f32,
            sin_cone: self.sin_cone as f32,
        }
    }
}
