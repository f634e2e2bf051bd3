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

/// Threads per workgroup of the reduce and field kernels.
pub const WORKGROUP_SIZE: u32 = 256;
/// Voxels per thread of `reduce.wgsl` on a GPU: enough workgroups for a large card from one
/// design at res 64.
pub const VOXELS_PER_THREAD: u32 = 8;
/// Voxels per thread on a software adapter (lavapipe, llvmpipe), which runs a workgroup's
/// threads on one core and pays dearly for each barrier of the reduction: more voxels share
/// each reduction (measured on lavapipe, paper-max-volume at res 128: 6.9 M voxels/s at 8,
/// 7.5–8.9 M at 32, 9.9–10.3 M at 64).
pub const VOXELS_PER_THREAD_SOFTWARE: u32 = 64;

/// The voxels per thread of `reduce.wgsl` for an adapter of this type.
pub fn voxels_per_thread(device: wgpu::DeviceType) -> u32 {
    match device {
        wgpu::DeviceType::Cpu => VOXELS_PER_THREAD_SOFTWARE,
        _ => VOXELS_PER_THREAD,
    }
}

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

/// The generated constants of a mechanism's modules, in WGSL, for `voxels_per_thread` (see
/// [`voxels_per_thread`]).
pub fn prelude(kind: MechanismKind, voxels_per_thread: u32) -> String {
    let mut s = String::from("// Generated from the Rust constants by src/gpu/shaders.rs.\n");
    s.push_str(&format!("const WORKGROUP_SIZE: u32 = {WORKGROUP_SIZE}u;\n"));
    s.push_str(&format!(
        "const VOXELS_PER_THREAD: u32 = {voxels_per_thread}u;\n"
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
fn combined(kind: MechanismKind, entry: &str, voxels_per_thread: u32) -> String {
    format!(
        "{}\n{COMMON_WGSL}\n{}\n{entry}",
        prelude(kind, voxels_per_thread),
        mechanism_source(kind)
    )
}

/// The kernels' modules: `reduce` holds the kernel of that name, `field` the kernels `field`,
/// `field_max_z` and `field_min_z`, `colorize` the image kernel (the same for every mechanism).
pub const MODULE_NAMES: [&str; 3] = ["reduce", "field", "colorize"];

/// Every module the GPU path compiles, for GPUs and for software adapters: (mechanism, name,
/// voxels per thread, source).
pub fn modules() -> Vec<(MechanismKind, &'static str, u32, String)> {
    let mut out = Vec::new();
    for kind in MechanismKind::ALL {
        for name in MODULE_NAMES {
            for vpt in [VOXELS_PER_THREAD, VOXELS_PER_THREAD_SOFTWARE] {
                out.push((kind, name, vpt, module(kind, name, vpt)));
            }
        }
    }
    out
}

/// The source of the module named `name` (one of [`MODULE_NAMES`]) for a mechanism, with
/// `voxels_per_thread` (see [`voxels_per_thread`]).
pub fn module(kind: MechanismKind, name: &str, voxels_per_thread: u32) -> String {
    let entry = match name {
        "reduce" => REDUCE_WGSL,
        "field" => FIELD_WGSL,
        "colorize" => COLORIZE_WGSL,
        _ => panic!("no shader module {name}"),
    };
    combined(kind, entry, voxels_per_thread)
}
