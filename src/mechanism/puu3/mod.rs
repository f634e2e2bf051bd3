//! The general 3-PUU translational parallel manipulator (docs/model.md): its declarations
//! ([`spec`]), its model and per-point test ([`kinematics`]), its sub-voxel test and CPU kernel
//! ([`subvoxel`]), its cell test for the hierarchical evaluator ([`cell`]), its provable
//! workspace box ([`bounds`]), the [`crate::kernel::Model`] they make ([`model`]), its GPU record
//! ([`gpu`], the mirror of `shaders/puu3.wgsl`'s `Design`) and its `ik`/`fk` reports
//! ([`report`]).

pub mod bounds;
pub mod cell;
pub mod gpu;
pub mod kinematics;
pub mod model;
pub mod report;
pub mod spec;
pub mod subvoxel;
