//! The general 3-PUU translational parallel manipulator (docs/model.md): its model and
//! per-point test ([`kinematics`]), its sub-voxel test and CPU kernel ([`subvoxel`]), its cell
//! test for the hierarchical evaluator ([`cell`]), and its provable workspace box
//! ([`bounds`]). WGSL: `shaders/puu3.wgsl`; its GPU record lives with the other records in
//! `crate::gpu::types`; its parameter table in `crate::mechanism::params`.

pub mod bounds;
pub mod cell;
pub mod kinematics;
pub mod subvoxel;
