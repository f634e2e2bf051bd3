//! The WGSL modules, each made of a generated prelude, `shaders/common.wgsl`, the mechanism's
//! file and its own.
//!
//! The prelude holds every constant that Rust and WGSL share, written from the Rust values, so
//! that there is one place for each: the workgroup size and voxels per thread of `reduce.wgsl`,
//! the fail codes of the mechanism (`crate::mechanism::ReasonSpec`), the sub-points of the error estimates
//! ([`crate::subvoxel`]) and the far-failure bit of the near test, and the fixed-point scale of
//! the usable-region sums. `tests/shaders.rs` parses and validates every module with naga (the
//! validator wgpu uses) and checks the struct layouts against the host mirrors, so a machine
//! with no adapter still catches a shader error.

use crate::kinematics::FAR_FAILURE;
use crate::mechanism::{MechanismKind, FAIL_SLOTS};
use crate::subvoxel::{CURVED_REACH, SUB_POINT_MARGIN, SUB_POINT_REACH, SUB_POINT_SHIFT};

/// Threads per workgroup of the reduce and field kernels, and voxels per thread of `reduce.wgsl`.
pub const WORKGROUP_SIZE: u32 = 256;
pub const VOXELS_PER_THREAD: u32 = 8;

const COMMON_WGSL: &str = include_str!("../../shaders/common.wgsl");
const PUU3_WGSL: &str = include_str!("../../shaders/puu3.wgsl");
const ROTARY_DELTA_WGSL: &str = include_str!("../../shaders/rotary_delta.wgsl");
const REDUCE_WGSL: &str = include_str!("../../shaders/reduce.wgsl");
const FIELD_WGSL: &str = include_str!("../../shaders/field.wgsl");
const COLORIZE_WGSL: &str = include_str!("../../shaders/colorize.wgsl");

/// An f32 literal that WGSL reads back to the same f32.
fn f32_literal(v: f64) -> String {
    format!("{:?}", v as f32)
}

/// The WGSL file of a mechanism: its `Design` struct and per-point test.
pub fn mechanism_source(kind: MechanismKind) -> &'static str {
    match kind {
        MechanismKind::Puu3 => PUU3_WGSL,
        MechanismKind::RotaryDelta => ROTARY_DELTA_WGSL,
    }
}

/// The generated constants of a mechanism's modules, in WGSL.
pub fn prelude(kind: MechanismKind) -> String {
    let mut s = String::from("// Generated from the Rust constants by src/gpu/shaders.rs.\n");
    s.push_str(&format!("const WORKGROUP_SIZE: u32 = {WORKGROUP_SIZE}u;\n"));
    s.push_str(&format!(
        "const VOXELS_PER_THREAD: u32 = {VOXELS_PER_THREAD}u;\n"
    ));
    s.push_str("const FEASIBLE: u32 = 0u;\n");
    for (i, r) in kind.reasons().iter().enumerate() {
        s.push_str(&format!(
            "const {}: u32 = {}u;\n",
            r.key.to_uppercase(),
            i + 1
        ));
    }
    s.push_str(&format!("const FAIL_REASONS: u32 = {FAIL_SLOTS}u;\n"));
    s.push_str(&format!("const FAR_FAILURE: u32 = {FAR_FAILURE:#x}u;\n"));
    let [x, y, z] = SUB_POINT_SHIFT.map(f32_literal);
    s.push_str(&format!(
        "const SUB_POINT_SHIFT: vec3<f32> = vec3<f32>({x}, {y}, {z});\n"
    ));
    s.push_str(&format!(
        "const SUB_POINT_MARGIN: f32 = {};\n",
        f32_literal(SUB_POINT_MARGIN)
    ));
    s.push_str(&format!(
        "const SUB_POINT_REACH: f32 = {};\n",
        f32_literal(SUB_POINT_REACH)
    ));
    s.push_str(&format!(
        "const CURVED_REACH: f32 = {};\n",
        f32_literal(CURVED_REACH)
    ));
    s.push_str(&format!(
        "const SUM_SCALE: f32 = {};\n",
        f32_literal(crate::regions::GPU_SUM_SCALE)
    ));
    s
}

/// The source of one module: the prelude, `common.wgsl`, the mechanism's file, then the entry
/// file.
fn combined(kind: MechanismKind, entry: &str) -> String {
    format!(
        "{}\n{COMMON_WGSL}\n{}\n{entry}",
        prelude(kind),
        mechanism_source(kind)
    )
}

/// The kernels' modules: `reduce` holds the kernel of that name, `field` the kernels `field`,
/// `field_max_z` and `field_min_z`, `colorize` the image kernel (the same for every mechanism).
pub const MODULE_NAMES: [&str; 3] = ["reduce", "field", "colorize"];

/// Every module the GPU path compiles: (mechanism, name, source).
pub fn modules() -> Vec<(MechanismKind, &'static str, String)> {
    MechanismKind::ALL
        .into_iter()
        .flat_map(|kind| MODULE_NAMES.map(|name| (kind, name, module(kind, name))))
        .collect()
}

/// The source of the module named `name` (one of [`MODULE_NAMES`]) for a mechanism.
pub fn module(kind: MechanismKind, name: &str) -> String {
    let entry = match name {
        "reduce" => REDUCE_WGSL,
        "field" => FIELD_WGSL,
        "colorize" => COLORIZE_WGSL,
        _ => panic!("no shader module {name}"),
    };
    combined(kind, entry)
}
