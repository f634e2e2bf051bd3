//! The shaders checked without a GPU: every WGSL module the GPU path compiles (generated prelude,
//! common.wgsl, the mechanism's file and its own), for every mechanism, parses and validates
//! with naga, the validator wgpu itself uses,
//! and every struct that crosses to the GPU has the size and member offsets of its host mirror
//! (`src/gpu/types.rs`). A machine with no adapter, CI's included, catches a shader error here.

use dexmap::gpu::record::{self, Scalar, RECORD};
use dexmap::gpu::shaders::{
    module, modules, prelude, KernelShape, VOXELS_PER_THREAD, VOXELS_PER_THREAD_SOFTWARE,
    WORKGROUP_SIZE,
};
use dexmap::gpu::types::*;
use dexmap::mechanism::puu3::gpu::{GpuLimb, GpuPuu3Design};
use dexmap::mechanism::rotary_delta::gpu::{GpuDeltaDesign, GpuDeltaLimb};
use dexmap::mechanism::MechanismKind;
use std::mem::{offset_of, size_of};

/// The module parsed and validated, with subgroup operations allowed in compute shaders where
/// `subgroups` (what a device with `Features::SUBGROUP` allows), else with naga's defaults.
fn parsed_with(name: &str, source: &str, subgroups: bool) -> naga::Module {
    validated(name, source, subgroups).0
}

/// [`parsed_with`], with the validator's analysis of the module.
fn validated(name: &str, source: &str, subgroups: bool) -> (naga::Module, naga::valid::ModuleInfo) {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    let capabilities = if subgroups {
        naga::valid::Capabilities::default() | naga::valid::Capabilities::SUBGROUP
    } else {
        naga::valid::Capabilities::default()
    };
    let mut validator =
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), capabilities);
    if subgroups {
        validator
            .subgroup_stages(naga::valid::ShaderStages::COMPUTE)
            .subgroup_operations(naga::valid::SubgroupOperationSet::all());
    }
    let info = validator
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    (module, info)
}

/// Every entry point of every module binds at most four storage buffers, the least an adapter
/// may offer per stage (`Limits::downlevel_defaults`): `reduce.wgsl` keeps the classification
/// bitmap in the profile's buffer for this.
#[test]
fn every_kernel_binds_at_most_four_storage_buffers() {
    for (kind, name, shape, source) in &modules() {
        let label = format!("{kind}/{name} ({shape})");
        let (module, info) = validated(&label, source, shape.subgroups);
        for (index, entry) in module.entry_points.iter().enumerate() {
            let uses = info.get_entry_point(index);
            let storage = module
                .global_variables
                .iter()
                .filter(|&(handle, var)| {
                    matches!(var.space, naga::AddressSpace::Storage { .. })
                        && !uses[handle].is_empty()
                })
                .count();
            assert!(
                storage <= 4,
                "{label} {}: {storage} storage buffers",
                entry.name
            );
        }
    }
}

fn parsed(name: &str, source: &str) -> naga::Module {
    parsed_with(name, source, false)
}

#[test]
fn every_module_parses_and_validates() {
    let all = modules();
    // Every module for GPUs and for software adapters, the reduce module with either sums.
    assert_eq!(all.len(), (4 + 2 + 2) * MechanismKind::ALL.len());
    for (kind, name, shape, source) in &all {
        let module = parsed_with(&format!("{kind}/{name} ({shape})"), source, shape.subgroups);
        // The tree's module needs no subgroup operation, so any adapter can run it.
        if !shape.subgroups {
            assert!(!source.contains("subgroup_id"), "{kind}/{name} ({shape})");
        }
        let entries: Vec<&str> = module
            .entry_points
            .iter()
            .map(|e| e.name.as_str())
            .collect();
        let expected: &[&str] = match *name {
            "reduce" => &["reduce", "refine"],
            "field" => &["field", "field_max_z", "field_min_z"],
            "colorize" => &["colorize"],
            other => panic!("unexpected module {other}"),
        };
        assert_eq!(entries, expected, "{name}");
        // The reduce and field kernels run WORKGROUP_SIZE threads.
        for e in &module.entry_points {
            if *name != "colorize" {
                assert_eq!(
                    e.workgroup_size,
                    [WORKGROUP_SIZE, 1, 1],
                    "{name}::{}",
                    e.name
                );
            }
        }
    }
}

/// (member name in WGSL, offset in the host struct) for each member, in order.
type Members = Vec<(&'static str, usize)>;

fn check_struct(module: &naga::Module, name: &str, size: usize, members: Members) {
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the module"));
    let naga::TypeInner::Struct {
        members: wgsl,
        span,
    } = &ty.inner
    else {
        panic!("{name} is not a struct");
    };
    assert_eq!(*span as usize, size, "{name}: WGSL size vs host size");
    let got: Vec<(&str, usize)> = wgsl
        .iter()
        .map(|m| (m.name.as_deref().unwrap_or(""), m.offset as usize))
        .collect();
    assert_eq!(got, members, "{name}: members and offsets");
}

macro_rules! members {
    ($host:ty; $($wgsl:literal => $field:ident),* $(,)?) => {
        vec![$(($wgsl, offset_of!($host, $field))),*]
    };
}

#[test]
fn structs_match_their_host_mirrors() {
    let shape = KernelShape::new(VOXELS_PER_THREAD, false);
    let module = |kind: MechanismKind, n: &str| parsed(n, &module(kind, n, shape));
    let reduce = module(MechanismKind::Puu3, "reduce");
    let grid = members!(GpuGrid; "first_centre" => first_centre, "dims" => dims,
        "region" => region, "profile" => profile);
    check_struct(&reduce, "Grid", size_of::<GpuGrid>(), grid.clone());
    check_struct(
        &reduce,
        "Limb",
        size_of::<GpuLimb>(),
        members!(GpuLimb; "rail_offset" => rail_offset, "rail_dir" => rail_dir,
            "cone_normal1" => cone_normal1, "cone_normal2" => cone_normal2),
    );
    check_struct(
        &reduce,
        "Design",
        size_of::<GpuPuu3Design>(),
        members!(GpuPuu3Design; "grid" => grid, "limbs" => limbs, "link" => link,
            "inv_link" => inv_link, "half_stroke" => half_stroke, "sin_cone" => sin_cone),
    );
    let delta = module(MechanismKind::RotaryDelta, "reduce");
    check_struct(&delta, "Grid", size_of::<GpuGrid>(), grid);
    check_struct(
        &delta,
        "DeltaLimb",
        size_of::<GpuDeltaLimb>(),
        members!(GpuDeltaLimb; "radial" => radial, "tangent" => tangent, "offset" => offset,
            "limit_low" => limit_low, "limit_high" => limit_high),
    );
    check_struct(
        &delta,
        "Design",
        size_of::<GpuDeltaDesign>(),
        members!(GpuDeltaDesign; "grid" => grid, "limbs" => limbs, "arm" => arm,
            "forearm" => forearm, "arm2_minus_forearm2" => arm2_minus_forearm2,
            "inv_two_arm" => inv_two_arm, "angle_min" => angle_min, "angle_max" => angle_max,
            "pseudo_min" => pseudo_min, "pseudo_max" => pseudo_max, "ball_reach" => ball_reach)
        .into_iter()
        .chain((0..3).map(|k| {
            (
                ["_pad0", "_pad1", "_pad2"][k],
                offset_of!(GpuDeltaDesign, _pad) + 4 * k,
            )
        }))
        .collect(),
    );
    check_struct(
        &reduce,
        "Segment",
        size_of::<GpuSegment>(),
        members!(GpuSegment; "design" => design, "first_workgroup" => first_workgroup,
            "workgroup_offset" => workgroup_offset, "halo" => halo),
    );
    // Partial is generated from the record table: the WGSL struct has the mirror's fields,
    // which are the table's (the table's test in src/gpu/types.rs).
    check_struct(
        &reduce,
        "Partial",
        size_of::<GpuPartial>(),
        GpuPartial::FIELDS.to_vec(),
    );
    // GpuReduceParams keeps its two padding words as one array.
    check_struct(
        &reduce,
        "ReduceParams",
        size_of::<GpuReduceParams>(),
        vec![
            ("segment_count", offset_of!(GpuReduceParams, segment_count)),
            (
                "workgroup_count",
                offset_of!(GpuReduceParams, workgroup_count),
            ),
            ("class_offset", offset_of!(GpuReduceParams, class_offset)),
            ("_pad0", offset_of!(GpuReduceParams, _pad)),
        ],
    );
    let field = module(MechanismKind::Puu3, "field");
    check_struct(
        &field,
        "SampleGrid",
        size_of::<GpuSampleGrid>(),
        members!(GpuSampleGrid; "origin" => origin, "step_x" => step_x, "step_y" => step_y,
            "step_z" => step_z, "dims" => dims, "count" => count),
    );
    check_struct(
        &field,
        "Sample",
        size_of::<GpuSample>(),
        members!(GpuSample; "inv_cond" => inv_cond, "reason" => reason),
    );
    let colorize = module(MechanismKind::Puu3, "colorize");
    check_struct(
        &colorize,
        "ColorizeParams",
        size_of::<GpuColorizeParams>(),
        members!(GpuColorizeParams; "dims" => dims, "range" => range),
    );
}

/// The constants shared with Rust come from the prelude only: no shader file defines them again.
#[test]
fn shared_constants_come_from_the_prelude_alone() {
    let files = [
        include_str!("../shaders/common.wgsl"),
        include_str!("../shaders/puu3.wgsl"),
        include_str!("../shaders/rotary_delta.wgsl"),
        include_str!("../shaders/reduce.wgsl"),
        include_str!("../shaders/reduce_tree.wgsl"),
        include_str!("../shaders/reduce_subgroups.wgsl"),
        include_str!("../shaders/field.wgsl"),
        include_str!("../shaders/colorize.wgsl"),
    ];
    for kind in MechanismKind::ALL {
        check_prelude(kind, &files);
    }
}

fn check_prelude(kind: MechanismKind, files: &[&str]) {
    let pre = prelude(kind, VOXELS_PER_THREAD);
    let names: Vec<&str> = pre
        .lines()
        .filter_map(|l| l.strip_prefix("const ")?.split(':').next())
        .collect();
    assert!(names.len() >= 14, "{names:?}");
    for name in &names {
        for f in files {
            assert!(
                !f.contains(&format!("const {name}:")),
                "{name} is defined in a shader file as well as in the prelude"
            );
        }
    }
    assert!(pre.contains(&format!(
        "const VOXELS_PER_THREAD: u32 = {VOXELS_PER_THREAD}u;"
    )));
    assert!(prelude(kind, VOXELS_PER_THREAD_SOFTWARE).contains(&format!(
        "const VOXELS_PER_THREAD: u32 = {VOXELS_PER_THREAD_SOFTWARE}u;"
    )));
    for (i, r) in kind.reasons().iter().enumerate() {
        assert!(pre.contains(&format!(
            "const {}: u32 = {}u;",
            r.key.to_uppercase(),
            i + 1
        )));
    }
    // The 3-PUU's reason table is its FailReason enum, code for code.
    if kind == MechanismKind::Puu3 {
        for r in dexmap::kinematics::FailReason::ALL {
            assert_eq!(kind.reasons()[r.index()].key, r.key());
        }
    }
}

/// The WGSL type of a naga type: its scalar (u32 or f32) and its values (1 for a scalar), and
/// whether it is a vector.
fn shape_of(module: &naga::Module, ty: naga::Handle<naga::Type>) -> (Scalar, u32, bool) {
    let scalar = |s: naga::Scalar| match (s.kind, s.width) {
        (naga::ScalarKind::Uint, 4) => Scalar::U32,
        (naga::ScalarKind::Float, 4) => Scalar::F32,
        other => panic!("a record field of type {other:?}"),
    };
    match &module.types[ty].inner {
        naga::TypeInner::Scalar(s) => (scalar(*s), 1, false),
        naga::TypeInner::Vector { size, scalar: s } => (scalar(*s), *size as u32, true),
        naga::TypeInner::Array {
            base,
            size: naga::ArraySize::Constant(n),
            ..
        } => {
            let (s, one, vector) = shape_of(module, *base);
            assert!(
                one == 1 && !vector,
                "an array of arrays or vectors in the record"
            );
            (s, n.get(), false)
        }
        other => panic!("a record field of type {other:?}"),
    }
}

/// The members of a struct of the module: (name, scalar, values, vector).
fn members_of(module: &naga::Module, name: &str) -> Vec<(String, Scalar, u32, bool)> {
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the module"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    members
        .iter()
        .map(|m| {
            let (scalar, count, vector) = shape_of(module, m.ty);
            (m.name.clone().unwrap_or_default(), scalar, count, vector)
        })
        .collect()
}

/// The structs of the reduction record, in every reduce module, are the table's rows: Partial
/// its Partial fields (names, types, offsets: the mirror's), ThreadSums those it holds.
#[test]
fn the_record_structs_are_the_record_table() {
    let partial: Vec<_> = RECORD
        .iter()
        .filter(|f| f.in_partial())
        .map(|f| (f.name.to_string(), f.scalar, f.count as u32, false))
        .collect();
    let thread: Vec<_> = RECORD
        .iter()
        .filter(|f| f.in_thread_sums())
        .map(|f| (f.name.to_string(), f.scalar, f.count as u32, f.vector))
        .collect();
    let offsets: Vec<(&str, usize)> = record::partial_layout()
        .into_iter()
        .map(|(f, word)| (f.name, 4 * word))
        .collect();
    for (kind, name, shape, source) in modules() {
        if name != "reduce" {
            continue;
        }
        let label = format!("{kind}/{name} ({shape})");
        let module = parsed_with(&label, &source, shape.subgroups);
        assert_eq!(members_of(&module, "Partial"), partial, "{label}: Partial");
        check_struct(
            &module,
            "Partial",
            4 * record::PARTIAL_WORDS,
            offsets.clone(),
        );
        assert_eq!(
            members_of(&module, "ThreadSums"),
            thread,
            "{label}: ThreadSums"
        );
    }
}

/// No entry point uses more workgroup memory than every adapter offers
/// (`Limits::downlevel_defaults`, 16 KiB): a field added to the record table costs the tree
/// 4 · WORKGROUP_SIZE bytes a word.
#[test]
fn every_kernel_fits_the_least_workgroup_memory() {
    let limit = wgpu::Limits::downlevel_defaults().max_compute_workgroup_storage_size;
    for (kind, name, shape, source) in &modules() {
        let label = format!("{kind}/{name} ({shape})");
        let (module, info) = validated(&label, source, shape.subgroups);
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        for (index, entry) in module.entry_points.iter().enumerate() {
            let uses = info.get_entry_point(index);
            let bytes: u32 = module
                .global_variables
                .iter()
                .filter(|&(handle, var)| {
                    var.space == naga::AddressSpace::WorkGroup && !uses[handle].is_empty()
                })
                .map(|(_, var)| layouter[var.ty].size)
                .sum();
            assert!(
                bytes <= limit,
                "{label} {}: {bytes} bytes of workgroup memory, more than {limit}",
                entry.name
            );
        }
    }
}
