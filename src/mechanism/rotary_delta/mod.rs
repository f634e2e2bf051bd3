//! The rotary delta (Clavel's Delta): three revolute actuators on the base, each driving an upper
//! arm, and parallelogram forearms with ball joints to the platform. Its f64 reference: inverse
//! and forward kinematics, the Jacobian rows, the constraints in order and their near test
//! ([`kinematics`]), the sub-voxel share of the error estimates and its CPU kernel
//! ([`subvoxel`]), its cell test for the hierarchical evaluator ([`cell`]), its provable box
//! ([`bounds`]), the [`crate::kernel::Model`] they make ([`model`]), its declarations
//! ([`spec`]), its GPU record ([`gpu`]) and its `ik`/`fk` reports ([`report`]). The model is in
//! docs/model-rotary-delta.md.
//!
//! Read it beside `shaders/rotary_delta.wgsl`: the functions there have the same names and do
//! the same operations in the same order, in f32.
//!
//! Frames: O at the centre of the base, z up, the platform below (p_z < 0). Limb i at
//! φ_i = (i − 1)·120° has u_i (radial), t_i (tangential, the shoulder axis) and its shoulder at
//! R u_i. The actuated angle θ_i is measured from the base plane, positive downward; the arm is
//! a_i(θ) = cos θ u_i − sin θ ẑ, the elbow E_i = R u_i + L a_i, and the forearm closes the loop
//! |p + r u_i − E_i| = ℓ.

pub mod bounds;
pub mod cell;
pub mod gpu;
pub mod kinematics;
pub mod model;
pub mod report;
pub mod spec;
pub mod subvoxel;

// The model's items at the paths they had before the folder was split (the library's users and
// tests import them from here).
pub use bounds::workspace_box;
pub use cell::{settle_cell, settle_limb, CELL_ROOT_FLOOR, CELL_TOLERANCE};
pub use kinematics::*;
pub use subvoxel::{sub_voxel_fraction, violated_beyond_reach};
