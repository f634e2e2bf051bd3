//! The mechanisms dexmap maps, one folder each: its model and per-point test (f64), its
//! provable box, its sub-voxel test and CPU kernel ([`crate::kernel::VoxelKernel`]); with its
//! parameter and reason tables in [`params`], its GPU record in `crate::gpu::types` and its WGSL
//! file in `shaders/`. The rest of dexmap (design files and flags, CSV columns, the evaluators,
//! the usable regions and error estimates, renders and exports) is driven by those tables and by
//! the [`Mechanism`] enum here.
//!
//! - [`MechanismKind::Puu3`]: the general 3-PUU ([`puu3`]; WGSL `shaders/puu3.wgsl`);
//! - [`MechanismKind::RotaryDelta`]: the rotary delta ([`rotary_delta`]; WGSL
//!   `shaders/rotary_delta.wgsl`);
//! - [`common`]: the maths both share (three-sphere FK).
//!
//! Adding a mechanism: see `docs/architecture.md` ("Adding a mechanism"), which lists every
//! registration, and the WGSL interface a mechanism's shader provides.

pub mod common;
pub mod params;
pub mod puu3;
pub mod rotary_delta;

// The parameter and reason tables, at the paths they have always had.
pub use params::*;

use crate::geometry::Vec3;
use crate::workspace::Aabb;
use puu3::kinematics::{Puu3, Puu3Params};
use rotary_delta::RotaryDelta;

/// The robot size V* of SUR, the volume that holds the machine down to the workspace's lowest
/// point (`max_abs_z` = max|p_z|). For the 3-PUU the prism over the base's actuator triangle,
/// (3√3/4) a² max|p_z|; for the rotary delta the cylinder its arms sweep, π (R + L)² max|p_z|
/// (R the shoulders' radius, L the arm: an arm reaches R + L from the axis when horizontal, and
/// the shoulders' prism, (3√3/4) R² max|p_z|, made SUR > 1 the rule).
pub fn robot_size(design: &crate::design::Design, max_abs_z: f64) -> f64 {
    match design.mechanism {
        MechanismKind::Puu3 => {
            let a = design.value("a");
            3.0 * 3f64.sqrt() / 4.0 * a * a * max_abs_z
        }
        MechanismKind::RotaryDelta => {
            let reach = design.value("base") + design.value("arm");
            std::f64::consts::PI * reach * reach * max_abs_z
        }
    }
}

/// An exact class's key (see [`class_key`]): the bits of the values that fix the model.
pub type ClassKey = [u64; 5];

/// The key of a design's exact class: designs with the same key have bit-identical models, so
/// a sweep evaluates one of them for all (their V*, SUR and mixed index still differ). The
/// 3-PUU's θ = 0 designs with the same (a − b, l, α, Δd, η) share one (see `Puu3::new`); the
/// rotary delta has none.
pub fn class_key(design: &crate::design::Design) -> Option<ClassKey> {
    match design.mechanism {
        MechanismKind::Puu3 => puu3::kinematics::class_key(&Puu3Params::of(design)),
        MechanismKind::RotaryDelta => None,
    }
}

impl Puu3Params {
    /// A 3-PUU design's parameters (absolute lengths: a design's ratios are multiplied out).
    pub fn of(design: &crate::design::Design) -> Puu3Params {
        let v = |key: &str| design.value(key);
        Puu3Params {
            a: v("a"),
            b: v("b"),
            l: v("l"),
            alpha: v("alpha"),
            theta: v("theta"),
            stroke: v("stroke"),
            cone: v("cone"),
        }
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

    /// Whether the reference pose can be assembled; when not, the workspace is empty.
    pub fn assembled(&self) -> bool {
        match self {
            Mechanism::Puu3(m) => m.home.is_some(),
            Mechanism::RotaryDelta(m) => m.reference.is_some(),
        }
    }

    /// A pose known to be feasible (the home pose), where there is one.
    pub fn home(&self) -> Option<Vec3> {
        match self {
            Mechanism::Puu3(m) => m.home,
            Mechanism::RotaryDelta(m) => m.home,
        }
    }

    /// Whether the workspace is mirror symmetric under y → −y, limb 1 lying in the plane y = 0
    /// and limbs 2 and 3 trading places: the 3-PUU with θ = 0, the rotary delta always.
    pub fn mirror_y(&self) -> bool {
        match self {
            Mechanism::Puu3(m) => m.mirror_y,
            Mechanism::RotaryDelta(_) => true,
        }
    }

    /// The provable box of the workspace, or None when it is empty for certain.
    pub fn workspace_box(&self) -> Option<Aabb> {
        match self {
            Mechanism::Puu3(m) => puu3::bounds::workspace_box(m),
            Mechanism::RotaryDelta(m) => rotary_delta::workspace_box(m),
        }
    }

    /// The feasibility test and 1/κ at one point: Ok(1/κ) or the failing reason's code.
    pub fn evaluate_point(&self, p: &Vec3) -> Result<f64, u8> {
        match self {
            Mechanism::Puu3(m) => puu3::kinematics::evaluate_point(m, p).map_err(|r| r as u8),
            Mechanism::RotaryDelta(m) => rotary_delta::evaluate_point(m, p),
        }
    }

    /// Signed, dimensionless margins of every constraint at p (every limb's, and the rotary
    /// delta's assembly mode; positive is satisfied), for telling a voxel within rounding of a
    /// limit.
    pub fn constraint_margins(&self, p: &Vec3) -> Vec<f64> {
        match self {
            Mechanism::Puu3(m) => puu3::kinematics::constraint_margins(m, p)
                .into_iter()
                .flatten()
                .collect(),
            Mechanism::RotaryDelta(m) => rotary_delta::all_margins(m, p),
        }
    }

    /// The 3-PUU model, for the code that only it has (sweep class sharing).
    pub fn as_puu3(&self) -> Option<&Puu3> {
        match self {
            Mechanism::Puu3(m) => Some(m),
            Mechanism::RotaryDelta(_) => None,
        }
    }
}
