//! The WGSL modules, each made of a generated prelude, `shaders/common.wgsl`, the mechanism's
//! file and its own (for the reduce module, the reduction record's structs and combines generated
//! from its table in `src/gpu/record.rs`, `reduce.wgsl` and the entry point of the kernel shape's
//! sums: `reduce_subgroups.wgsl` or `reduce_tree.wgsl`).
//!
//! The prelude holds every constant that Rust and WGSL share, written from the Rust values, so
//! that there is one place for each: the workgroup size and voxels per thread of `reduce.wgsl`,
//! the fail codes of the mechanism (`crate::mechanism::ReasonSpec`), the sub-points of the error estimates
//! ([`crate::mechanism::puu3::subvoxel`]) and the far-failure bit of the near test, and the fixed-point scale of
//! the usable-region sums. `tests/shaders.rs` parses and validates every module with naga (the
//! validator wgpu uses) and checks the struct layouts against the host mirrors, so a machine
//! with no adapter still catches a shader error.

use crate::gpu::record;
use crate::kernel::FAR_FAILURE;
use crate::mechanism::{MechanismKind, WgslConstant, FAIL_SLOTS};
use crate::subpoints::{SUB_POINT_MARGIN, SUB_POINT_REACH, SUB_POINT_SHIFT};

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

/// The smallest subgroup `reduce_subgroups.wgsl` is written for: its workgroup array holds
/// WORKGROUP_SIZE / 4 subgroups' sums.
pub const MIN_SUBGROUP_SIZE: u32 = 4;

/// The shape of the reduce kernel on an adapter: voxels per thread, and how a workgroup adds
/// its threads' sums up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KernelShape {
    pub voxels_per_thread: u32,
    /// Subgroup operations (`reduce_subgroups.wgsl`) rather than the tree in workgroup memory
    /// (`reduce_tree.wgsl`).
    pub subgroups: bool,
}

impl KernelShape {
    /// Every shape [`modules`] compiles: both voxels per thread, each with either sum.
    pub const ALL: [KernelShape; 4] = [
        KernelShape::new(VOXELS_PER_THREAD, false),
        KernelShape::new(VOXELS_PER_THREAD, true),
        KernelShape::new(VOXELS_PER_THREAD_SOFTWARE, false),
        KernelShape::new(VOXELS_PER_THREAD_SOFTWARE, true),
    ];

    pub const fn new(voxels_per_thread: u32, subgroups: bool) -> KernelShape {
        KernelShape {
            voxels_per_thread,
            subgroups,
        }
    }

    /// How the workgroup's sums are added: "subgroups" or "tree".
    pub fn sums(&self) -> &'static str {
        if self.subgroups {
            "subgroups"
        } else {
            "tree"
        }
    }
}

impl std::fmt::Display for KernelShape {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "{} voxels a thread, sums by {}",
            self.voxels_per_thread,
            self.sums()
        )
    }
}

const COMMON_WGSL: &str = include_str!("../../shaders/common.wgsl");
const REDUCE_WGSL: &str = include_str!("../../shaders/reduce.wgsl");
const REDUCE_TREE_WGSL: &str = include_str!("../../shaders/reduce_tree.wgsl");
const REDUCE_SUBGROUPS_WGSL: &str = include_str!("../../shaders/reduce_subgroups.wgsl");
const FIELD_WGSL: &str = include_str!("../../shaders/field.wgsl");
const COLORIZE_WGSL: &str = include_str!("../../shaders/colorize.wgsl");

/// An f32 literal that WGSL reads back to the same f32.
fn f32_literal(v: f64) -> String {
    format!("{:?}", v as f32)
}

/// The WGSL file of a mechanism: its `Design` struct and per-point test.
pub fn mechanism_source(kind: MechanismKind) -> &'static str {
    kind.spec().wgsl
}

/// The generated constants of a mechanism's modules, in WGSL, for `voxels_per_thread` (see
/// [`voxels_per_thread`]).
pub fn prelude(kind: MechanismKind, voxels_per_thread: u32) -> String {
    let mut s = String::from("// Generated from the Rust constants by src/gpu/shaders.rs.\n");
    s.push_str(&format!("const WORKGROUP_SIZE: u32 = {WORKGROUP_SIZE}u;\n"));
    s.push_str(&format!(
        "const VOXELS_PER_THREAD: u32 = {voxels_per_thread}u;\n"
    ));
    s.push_str(&format!(
        "const MIN_SUBGROUP_SIZE: u32 = {MIN_SUBGROUP_SIZE}u;\n"
    ));
    s.push_str("const FEASIBLE: u32 = 0u;\n");
    for (i, r) in kind.reasons().iter().enumerate() {
        s.push_str(&format!(
            "const {}: u32 = {}u;\n",
            r.key.to_uppercase(),
            i + 1
        ));
    }
    s.push_str(&format!("const FAIL_SLOTS: u32 = {FAIL_SLOTS}u;\n"));
    s.push_str(&format!("const FAR_FAILURE: u32 = {FAR_FAILURE:#x}u;\n"));
    for (name, value) in kind.spec().wgsl_constants {
        s.push_str(&match *value {
            WgslConstant::U32(v) => format!("const {name}: u32 = {v:#x}u;\n"),
            WgslConstant::F32(v) => format!("const {name}: f32 = {};\n", f32_literal(v)),
        });
    }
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

/// Every module the GPU path compiles, for every kernel shape: (mechanism, name, shape,
/// source). Only the reduce module depends on `subgroups`; the others come once per voxels
/// per thread.
pub fn modules() -> Vec<(MechanismKind, &'static str, KernelShape, String)> {
    let mut out = Vec::new();
    for kind in MechanismKind::ALL {
        for name in MODULE_NAMES {
            for shape in KernelShape::ALL {
                if shape.subgroups && name != "reduce" {
                    continue;
                }
                out.push((kind, name, shape, module(kind, name, shape)));
            }
        }
    }
    out
}

/// The source of the module named `name` (one of [`MODULE_NAMES`]) for a mechanism and a
/// kernel shape. The reduce module is the record's generated WGSL ([`record::wgsl_record`]),
/// `reduce.wgsl`, and the entry point of its sums with its generated combine:
/// [`record::wgsl_subgroups`] and `reduce_subgroups.wgsl`, or [`record::wgsl_tree`] and
/// `reduce_tree.wgsl`. (WGSL's `enable subgroups;` is not needed:
/// naga 30 rejects it as unimplemented, and gates the subgroup operations by the device's
/// `Features::SUBGROUP` instead.)
pub fn module(kind: MechanismKind, name: &str, shape: KernelShape) -> String {
    let vpt = shape.voxels_per_thread;
    match name {
        "reduce" => {
            // The record's structs and combines (src/gpu/record.rs) before the files that use
            // them.
            let (sums, entry) = if shape.subgroups {
                (record::wgsl_subgroups(), REDUCE_SUBGROUPS_WGSL)
            } else {
                (record::wgsl_tree(), REDUCE_TREE_WGSL)
            };
            let record = record::wgsl_record();
            combined(
                kind,
                &format!("{record}\n{REDUCE_WGSL}\n{sums}\n{entry}"),
                vpt,
            )
        }
        "field" => combined(kind, FIELD_WGSL, vpt),
        "colorize" => combined(kind, COLORIZE_WGSL, vpt),
        _ => panic!("no shader module {name}"),
    }
}
