//! The mechanisms dexmap maps, one folder each. A mechanism's folder holds
//! - `spec.rs`: what it declares as data ([`tables::MechanismSpec`]: its parameter table and
//!   fail reasons, texts, robot size V*, default grid and presets, its WGSL file in `shaders/`);
//! - its model with its reference pose, IK and FK, provable box and per-point test, which
//!   implements [`crate::kernel::Model`] (`model.rs`) and [`crate::kernel::VoxelKernel`] (with
//!   its near test and sub-voxel share);
//! - `gpu.rs`: its GPU record ([`crate::gpu::types::GpuModel`]);
//! - `report.rs`: what `ik` and `fk` say of it ([`report`]).
//!
//! The rest of dexmap (design files and flags, CSV columns, the evaluators, the usable regions
//! and error estimates, sweeps, renders and exports) is driven by those and by the [`Mechanism`]
//! enum here.
//!
//! - [`MechanismKind::Puu3`]: the general 3-PUU ([`puu3`]; WGSL `shaders/puu3.wgsl`);
//! - [`MechanismKind::RotaryDelta`]: the rotary delta ([`rotary_delta`]; WGSL
//!   `shaders/rotary_delta.wgsl`);
//! - [`common`]: the maths both share (three-sphere FK).
//!
//! Adding a mechanism: its folder, then a variant in [`MechanismKind`] (`params.rs`: `ALL` and
//! `spec`) and in [`Mechanism`] here (`new`, `kind` and [`each_mechanism!`]); see
//! `docs/architecture.md` ("Adding a mechanism") for the checklist and the WGSL interface.

pub mod common;
pub mod params;
pub mod puu3;
pub mod report;
pub mod rotary_delta;
pub mod tables;

// The parameter and reason tables, at the paths they have always had.
pub use params::*;

use crate::geometry::Vec3;
use crate::kernel::Model;
use crate::workspace::Aabb;
use puu3::kinematics::{Puu3, Puu3Params};
use rotary_delta::RotaryDelta;

/// The robot size V* of SUR, the volume that holds the machine down to the workspace's lowest
/// point (`max_abs_z` = max|p_z|): each mechanism's `MechanismSpec::robot_size`.
pub fn robot_size(design: &crate::design::Design, max_abs_z: f64) -> f64 {
    (design.mechanism.spec().robot_size)(&|key| design.value(key), max_abs_z)
}

/// The key of a design's exact class (`MechanismSpec::class_key`): designs with the same key
/// have bit-identical models, so a sweep evaluates one of them for all (their V*, SUR and mixed
/// index still differ).
pub fn class_key(design: &crate::design::Design) -> Option<ClassKey> {
    (design.mechanism.spec().class_key)(&|key| design.value(key))
}

impl Puu3Params {
    /// A 3-PUU design's parameters (absolute lengths: a design's ratios are multiplied out).
    pub fn of(design: &crate::design::Design) -> Puu3Params {
        Puu3Params::from_values(&|key| design.value(key))
    }
}

impl rotary_delta::DeltaParams {
    /// A rotary-delta design's parameters (absolute lengths).
    pub fn of(design: &crate::design::Design) -> rotary_delta::DeltaParams {
        rotary_delta::DeltaParams::from_values(&|key| design.value(key))
    }
}

// The model's constructor from a design lives here, beside `Puu3Params::of`, so that
// `mechanism::puu3::kinematics` does not depend on `crate::design` (which depends on this module's
// parameter tables).
impl Puu3 {
    /// The model of a 3-PUU design.
    pub fn new(design: &crate::design::Design) -> Puu3 {
        Puu3::from_params(&Puu3Params::of(design))
    }
}

/// A design turned into its mechanism's kinematic model: what every evaluator takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Mechanism {
    Puu3(Puu3),
    RotaryDelta(RotaryDelta),
}

/// `$body` with `$m` bound to the model inside a [`Mechanism`], for every mechanism: static
/// dispatch to the generic code that takes a model's traits (`Model`, `VoxelKernel`,
/// `GpuModel`), one match that lists every variant.
#[macro_export]
macro_rules! each_mechanism {
    ($mechanism:expr, $m:ident => $body:expr) => {
        match $mechanism {
            $crate::mechanism::Mechanism::Puu3($m) => $body,
            $crate::mechanism::Mechanism::RotaryDelta($m) => $body,
        }
    };
}

impl Mechanism {
    pub fn new(design: &crate::design::Design) -> Mechanism {
        match design.mechanism {
            MechanismKind::Puu3 => Mechanism::Puu3(Puu3::new(design)),
            MechanismKind::RotaryDelta => {
                Mechanism::RotaryDelta(RotaryDelta::new(&rotary_delta::DeltaParams::of(design)))
            }
        }
    }

    pub fn kind(&self) -> MechanismKind {
        match self {
            Mechanism::Puu3(_) => MechanismKind::Puu3,
            Mechanism::RotaryDelta(_) => MechanismKind::RotaryDelta,
        }
    }

    /// The model, for what does not need static dispatch.
    pub fn model(&self) -> &dyn Model {
        each_mechanism!(self, m => m)
    }

    /// Whether the reference pose can be assembled (see [`Model::assembled`]).
    pub fn assembled(&self) -> bool {
        self.model().assembled()
    }

    /// Whether the constraints of a point are defined; when not (a 3-PUU that cannot be
    /// assembled), the workspace is empty (see [`Model::defined`]).
    pub fn defined(&self) -> bool {
        self.model().defined()
    }

    /// A pose known to be feasible (the home pose), where there is one.
    pub fn home(&self) -> Option<Vec3> {
        self.model().home()
    }

    /// Whether the workspace is mirror symmetric under y → −y, limb 1 lying in the plane y = 0
    /// and limbs 2 and 3 trading places: the 3-PUU with θ = 0, the rotary delta always.
    pub fn mirror_y(&self) -> bool {
        self.model().mirror_y()
    }

    /// The provable box of the workspace, or None when it is empty for certain.
    pub fn workspace_box(&self) -> Option<Aabb> {
        self.model().workspace_box()
    }

    /// The feasibility test and 1/κ at one point: Ok(1/κ) or the failing reason's code.
    pub fn evaluate_point(&self, p: &Vec3) -> Result<f64, u8> {
        self.model().evaluate_point(p)
    }

    /// Signed, dimensionless margins of every constraint at p (every limb's, and the rotary
    /// delta's assembly mode; positive is satisfied), for telling a voxel within rounding of a
    /// limit.
    pub fn constraint_margins(&self, p: &Vec3) -> Vec<f64> {
        self.model().constraint_margins(p)
    }

    /// The 3-PUU model, for the code that only it has (its own tests and reports).
    pub fn as_puu3(&self) -> Option<&Puu3> {
        match self {
            Mechanism::Puu3(m) => Some(m),
            _ => None,
        }
    }
}
