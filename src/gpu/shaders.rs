//! The WGSL modules, each made of a generated prelude, `shaders/common.wgsl` and its own file.
//!
//! The prelude holds every constant that Rust and WGSL share, written from the Rust values, so
//! that there is one place for each: the workgroup size and voxels per thread of `reduce.wgsl`,
//! the fail codes of [`FailReason`], the sub-points of the error estimates
//! ([`crate::subvoxel`]) and the far-failure bit of the near test, and the fixed-point scale of
//! the usable-region sums. `tests/shaders.rs` parses and validates every module with naga (the
//! validator wgpu uses) and checks the struct layouts against the host mirrors, so a machine
//! with no adapter still catches a shader error.

use crate::kinematics::{FailReason, FAR_FAILURE};
use crate::subvoxel::{CURVED_REACH, SUB_POINT_MARGIN, SUB_POINT_REACH, SUB_POINT_SHIFT};

/// Threads per workgroup of the reduce and field kernels, and voxels per thread of `reduce.wgsl`.
pub const WORKGROUP_SIZE: u32 = 256;
pub const VOXELS_PER_THREAD: u32 = 8;

const COMMON_WGSL: &str = include_str!("../../shaders/common.wgsl");
const REDUCE_WGSL: &str = include_str!("../../shaders/reduce.wgsl");
const FIELD_WGSL: &str = include_str!("../../shaders/field.wgsl");
const COLORIZE_WGSL: &str = include_str!("../../shaders/colorize.wgsl");

/// An f32 literal that WGSL reads back to the same f32.
fn f32_literal(v: f64) -> String {
    format!("{:?}", v as f32)
}

/// The generated constants, in WGSL.
pub fn prelude() -> String {
    let mut s = String::from("// Generated from the Rust constants by src/gpu/shaders.rs.\n");
    s.push_str(&format!("const WORKGROUP_SIZE: u32 = {WORKGROUP_SIZE}u;\n"));
    s.push_str(&format!(
        "const VOXELS_PER_THREAD: u32 = {VOXELS_PER_THREAD}u;\n"
    ));
    s.push_str("const FEASIBLE: u32 = 0u;\n");
    for r in FailReason::ALL {
        s.push_str(&format!(
            "const {}: u32 = {}u;\n",
            r.key().to_uppercase(),
            r as u32
        ));
    }
    s.push_str(&format!(
        "const FAIL_REASONS: u32 = {}u;\n",
        FailReason::ALL.len()
    ));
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

/// The source of one module: the prelude, `common.wgsl`, then the entry file.
fn combined(entry: &str) -> String {
    format!("{}\n{COMMON_WGSL}\n{entry}", prelude())
}

/// Every module the GPU path compiles: (name, source). `reduce` holds the kernel of that name,
/// `field` the kernels `field`, `field_max_z` and `field_min_z`, `colorize` the image kernel.
pub fn modules() -> Vec<(&'static str, String)> {
    vec![
        ("reduce", combined(REDUCE_WGSL)),
        ("field", combined(FIELD_WGSL)),
        ("colorize", combined(COLORIZE_WGSL)),
    ]
}

/// The source of the module named `name` (one of [`modules`]).
pub fn module(name: &str) -> String {
    modules()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| s)
        .unwrap_or_else(|| panic!("no shader module {name}"))
}
