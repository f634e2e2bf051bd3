//! GPU against the f64 CPU reference, through the same `Backend` seam the commands use.
//!
//! In CI (`CI=true`) a missing adapter fails these tests; elsewhere they print one line and pass
//! without checking anything, since the CPU path is then the one users get.

use dexmap::backend::Backend;
use dexmap::cpu;
use dexmap::design::{preset, Design};
use dexmap::evaluate::{design_grid, evaluate};
use dexmap::gpu::GpuEvaluator;
use dexmap::mechanism::Mechanism;
use dexmap::regions::RegionSpec;
use dexmap::sums::Sums;
use dexmap::workspace::SampleGrid;
use std::sync::OnceLock;

/// A constraint whose normalised margin is below this is "within f32 rounding of its limit".
const ROUNDING_MARGIN: f64 = 2e-5;

fn gpu() -> Option<&'static Backend> {
    static GPU: OnceLock<Option<Backend>> = OnceLock::new();
    GPU.get_or_init(|| match GpuEvaluator::new() {
        Ok(g) => Some(Backend::Gpu(Box::new(g))),
        Err(e) if dexmap::backend::in_ci() => panic!("CI=true but no GPU adapter: {e}"),
        Err(e) => {
            eprintln!("no GPU adapter ({e}): GPU tests not run on this machine");
            None
        }
    })
    .as_ref()
}

mod common;
use common::Rng;

/// 64 designs over docs/model.md §7's ranges (b < a), 12 with θ ≠ 0, 4 that cannot be assembled.
fn test_designs() -> Vec<Design> {
    let mut rng = Rng(20061);
    let mut out = Vec::new();
    for i in 0..64 {
        let a = rng.range(0.5, 4.0);
        let b = rng.range(0.5, a.max(0.51));
        let l = rng.range(1.0, 4.0);
        let alpha = rng.range(0.0, 105.0);
        let theta = if i % 5 == 0 {
            rng.range(-45.0, 45.0)
        } else {
            0.0
        };
        let stroke = rng.range(0.5, 4.0);
        out.push(
            Design::from_ratios(&format!("r{i}"), a, b, l, alpha, theta, stroke, 20.0).unwrap(),
        );
    }
    for (i, (a, b, l)) in [
        (4.0, 0.5, 1.0),
        (3.5, 0.5, 2.0),
        (4.0, 1.0, 2.5),
        (3.0, 0.5, 1.5),
    ]
    .into_iter()
    .enumerate()
    {
        out.push(Design::from_ratios(&format!("empty{i}"), a, b, l, 45.0, 0.0, 2.0, 20.0).unwrap());
    }
    out.push(preset("paper-max-volume").unwrap());
    out.push(preset("paper-max-sur").unwrap());
    out
}

/// Voxels of a design's grid where some constraint is within rounding of its limit, on the CPU.
fn near_limit(m: &Mechanism, grid: &SampleGrid, index: usize) -> bool {
    let [nx, ny, _] = grid.dims;
    let (i, j, k) = (
        index as u32 % nx,
        (index as u32 / nx) % ny,
        index as u32 / (nx * ny),
    );
    m.constraint_margins(&grid.point(i, j, k))
        .iter()
        .any(|v| v.abs() < ROUNDING_MARGIN)
}

#[test]
fn gpu_matches_cpu_over_random_designs() {
    let Some(gpu) = gpu() else { return };
    let checked = gpu_matches_cpu(gpu, &test_designs(), 40);
    assert!(checked >= 50, "only {checked} designs had a workspace");
}

/// The rotary delta on both backends, to the 3-PUU's tolerances: random designs over wide
/// ranges and the preset.
#[test]
fn gpu_matches_cpu_for_the_rotary_delta() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(0xd31a);
    let mut designs: Vec<Design> = (0..24).map(|_| common::random_delta(&mut rng)).collect();
    designs.push(preset("rotary-delta").unwrap());
    let checked = gpu_matches_cpu(gpu, &designs, 40);
    assert!(checked >= 18, "only {checked} designs had a workspace");
}

/// Every shape of the reduce kernel (8 voxels a thread, what a GPU gets, and 64, what a software
/// adapter gets; sums by the tree and by subgroup operations) agrees with the CPU, whichever this
/// adapter would pick. The subgroup sums need an adapter that has them: lavapipe, CI's, does.
#[test]
fn every_kernel_shape_matches_cpu() {
    let Some(Backend::Gpu(default)) = gpu() else {
        return;
    };
    let offered = default.subgroups_offered();
    if !offered {
        // CI's lavapipe has them; a card without them (.ci/gpu-check sets CI too) tests the tree.
        assert!(
            !(dexmap::backend::in_ci() && default.device_type() == wgpu::DeviceType::Cpu),
            "CI's software adapter should offer subgroup operations"
        );
        eprintln!("this adapter has no subgroup operations: only the tree's sums are tested");
    }
    let designs: Vec<Design> = test_designs().into_iter().step_by(3).collect();
    for shape in dexmap::gpu::shaders::KernelShape::ALL {
        if shape.subgroups && !offered {
            continue;
        }
        let g = GpuEvaluator::with_shape(Some(shape.voxels_per_thread), Some(shape.subgroups));
        let g = Backend::Gpu(Box::new(g.unwrap()));
        let checked = gpu_matches_cpu(&g, &designs, 32);
        assert!(
            checked >= 15,
            "{shape}: only {checked} designs had a workspace"
        );
    }
}

/// Compares every design's metrics and field on the GPU with the CPU's; returns how many had
/// a workspace.
fn gpu_matches_cpu(gpu: &Backend, designs: &[Design], res: u32) -> usize {
    let weights = [0.0, 0.5, 1.0];
    let on_gpu = evaluate(gpu, designs, res, &weights, &RegionSpec::default()).unwrap();
    let on_cpu = evaluate(
        &Backend::Cpu,
        designs,
        res,
        &weights,
        &RegionSpec::default(),
    )
    .unwrap();
    let mut checked = 0;
    for (g, c) in on_gpu.iter().zip(&on_cpu) {
        let name = &c.design.name;
        assert_eq!(g.total_voxels, c.total_voxels, "{name}");
        if c.feasible_voxels == 0 {
            assert_eq!(g.feasible_voxels, 0, "{name}");
            assert_eq!((g.volume, g.gdi, g.sur), (0.0, 0.0, 0.0), "{name}");
            continue;
        }
        checked += 1;
        // Voxel by voxel (field mode over the same centres): every disagreement is a voxel where
        // some constraint is within rounding of its limit.
        let m = Mechanism::new(&c.design);
        let grid = SampleGrid::from_voxels(&design_grid(&m, res).unwrap());
        let fg = gpu.field(&m, &grid).unwrap();
        let fc = cpu::field(&m, &grid);
        let mut ambiguous = 0u64;
        for idx in 0..fc.reason.len() {
            let near = near_limit(&m, &grid, idx);
            ambiguous += u64::from(near);
            if (fg.reason[idx] == 0) != (fc.reason[idx] == 0) {
                assert!(near, "{name}: voxel {idx} differs (gpu {}, cpu {}) but no constraint is near its limit", fg.reason[idx], fc.reason[idx]);
            }
            if fc.reason[idx] == 0 && fg.reason[idx] == 0 {
                let diff = (fg.inv_cond[idx] - fc.inv_cond[idx]).abs();
                assert!(
                    diff < 1e-3,
                    "{name}: voxel {idx} 1/κ gpu {} cpu {}",
                    fg.inv_cond[idx],
                    fc.inv_cond[idx]
                );
            }
        }
        // Reduce mode: counts differ by no more than the ambiguous voxels.
        let dv = g.feasible_voxels.abs_diff(c.feasible_voxels);
        assert!(
            dv <= ambiguous,
            "{name}: feasible gpu {} cpu {} (ambiguous {ambiguous})",
            g.feasible_voxels,
            c.feasible_voxels
        );
        // V within 0.2 % where the workspace has enough voxels for that to be meaningful; GDI
        // within 1e-4, plus at most 1/feasible for each voxel the two sides classify differently.
        if c.feasible_voxels >= 2000 {
            let rel_v = (g.volume - c.volume).abs() / c.volume;
            assert!(rel_v <= 2e-3, "{name}: V gpu {} cpu {}", g.volume, c.volume);
        }
        let gdi_bound = 1e-4 + dv as f64 / c.feasible_voxels as f64;
        assert!(
            (g.gdi - c.gdi).abs() <= gdi_bound,
            "{name}: GDI gpu {} cpu {}",
            g.gdi,
            c.gdi
        );
        assert!(g.gdi.is_finite() && g.sur.is_finite(), "{name}");
        // The error estimates: the same boundary voxels, sub-points and planes on both sides,
        // but in f32 on the GPU. Each sub-point judged otherwise moves Σ(f − χ) by 1/8, so E_V
        // by h³/8 and E_G by at most 1/(8N): the estimates agree within 10 % and the effect of
        // four such sub-points.
        if c.feasible_voxels >= 2000 {
            let n = c.feasible_voxels as f64;
            let h3 = c.voxel_size.powi(3);
            for (what, ge, ce, few) in [
                ("V", g.errors.volume, c.errors.volume, 4.0 * 1.5 * h3 / 8.0),
                ("GDI", g.errors.gdi, c.errors.gdi, 4.0 * 2.0 / (8.0 * n)),
                (
                    "SUR",
                    g.errors.sur,
                    c.errors.sur,
                    4.0 * 1.5 * h3 / 8.0 * c.sur / c.volume,
                ),
            ] {
                assert!(
                    (ge - ce).abs() <= 0.1 * ce + few,
                    "{name}: {what} error gpu {ge} cpu {ce}"
                );
            }
            assert_eq!(g.under_resolved, c.under_resolved, "{name}");
        }
    }
    checked
}

/// One design's metrics at `res` (w_d = 0.5, default regions).
fn one(backend: &Backend, d: &Design, res: u32) -> dexmap::metrics::Metrics {
    evaluate(
        backend,
        std::slice::from_ref(d),
        res,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()
    .remove(0)
}

#[test]
fn paper_designs_agree_closely() {
    let Some(gpu) = gpu() else { return };
    for name in ["paper-max-volume", "paper-max-sur"] {
        let d = preset(name).unwrap();
        let (g, c) = (&one(gpu, &d, 64), &one(&Backend::Cpu, &d, 64));
        assert!(
            (g.volume - c.volume).abs() <= 2e-3 * c.volume,
            "{name}: V {} vs {}",
            g.volume,
            c.volume
        );
        assert!(
            (g.gdi - c.gdi).abs() <= 1e-4,
            "{name}: GDI {} vs {}",
            g.gdi,
            c.gdi
        );
        assert!(
            (g.max_abs_z - c.max_abs_z).abs() <= 1e-5 * c.max_abs_z,
            "{name}"
        );
        assert!(g.backend.starts_with("gpu: "), "{}", g.backend);
        for (what, ge, ce) in [
            ("V", g.errors.volume, c.errors.volume),
            ("GDI", g.errors.gdi, c.errors.gdi),
            ("SUR", g.errors.sur, c.errors.sur),
        ] {
            assert!(
                (ge - ce).abs() <= 0.05 * ce,
                "{name}: {what} error gpu {ge} cpu {ce}"
            );
        }
    }
}

/// The mechanisms and grids of the designs that have a workspace box.
fn jobs(designs: &[Design], res: u32) -> (Vec<Mechanism>, Vec<dexmap::workspace::VoxelGrid>) {
    designs
        .iter()
        .map(Mechanism::new)
        .filter_map(|m| design_grid(&m, res).map(|g| (m, g)))
        .unzip()
}

#[test]
fn batch_equals_single_runs_bit_for_bit() {
    let Some(Backend::Gpu(gpu)) = gpu() else {
        return;
    };
    let designs: Vec<Design> = test_designs()
        .into_iter()
        .filter(|d| !d.name.starts_with("empty"))
        .take(24)
        .collect();
    let (ms, grids) = jobs(&designs, 32);
    assert!(ms.len() >= 16);
    let batch: Vec<_> = ms.iter().zip(&grids).map(|(m, g)| (m, *g)).collect();
    // With a dexterity floor and a requirement, so that every part of the profile is exercised.
    let spec = RegionSpec {
        min_inv_cond: 0.1,
        fix: None,
        require: Some(dexmap::regions::Requirement::parse("cylinder=1,0.5", "").unwrap()),
    };
    let together = gpu.reduce(&batch, &spec).unwrap();
    for (i, job) in batch.iter().enumerate() {
        let alone = gpu.reduce(std::slice::from_ref(job), &spec).unwrap();
        assert_eq!(alone[0], together[i], "design {i}");
    }
    // And the same again: no run-to-run differences.
    assert_eq!(gpu.reduce(&batch, &spec).unwrap(), together);
    assert!(together.iter().any(|(_, r)| r.cylinder.voxels > 0));
}

#[test]
fn chunked_dispatches_equal_one_dispatch() {
    let Some(Backend::Gpu(gpu)) = gpu() else {
        return;
    };
    let designs = [
        preset("paper-max-volume").unwrap(),
        preset("paper-max-sur").unwrap(),
        preset("linear-delta").unwrap(),
    ];
    let (ms, grids) = jobs(&designs, 48);
    let batch: Vec<_> = ms.iter().zip(&grids).map(|(m, g)| (m, *g)).collect();
    let spec = RegionSpec::default();
    let whole = gpu.reduce(&batch, &spec).unwrap();
    // 7 workgroups a dispatch: on a card (8 voxels a thread) every design is split over many
    // dispatches, and dispatches mix the tail of one design with the head of the next (their
    // profiles merged on the host). A software adapter's 64 voxels a thread fit these designs
    // in 6 workgroups: the test below splits them there too.
    let split = gpu.reduce_with_limit(&batch, &spec, 7).unwrap();
    assert_eq!(whole, split);
    assert!(whole
        .iter()
        .all(|(s, r): &(Sums, _)| s.feasible > 0 && r.cylinder.voxels > 0));
}

/// A design split across dispatches gives what it gives in one, on any adapter: with one voxel
/// a thread (256 a workgroup) a res-64 or res-65 design takes many workgroups, so that limits of
/// 1 and 3 force the halos (a layer's worth of workgroups either side of a run, which classify
/// and add nothing) past the limit, and limits of 17 and 40 split each run where the halos fit.
/// Both mechanisms, by halves (odd and even ny) and with every voxel.
#[test]
fn split_designs_with_halos_equal_one_dispatch() {
    if gpu().is_none() {
        return;
    }
    let gpu = GpuEvaluator::with_shape(Some(1), None).unwrap();
    let designs = [
        preset("paper-max-volume").unwrap(),
        preset("linear-delta").unwrap(),
        preset("rotary-delta").unwrap(),
    ];
    let spec = RegionSpec::default();
    let mut refined = 0;
    for (res, limits) in [(64, [3, 40]), (65, [1, 17])] {
        let (ms, grids) = jobs(&designs, res);
        let batch: Vec<_> = ms.iter().zip(&grids).map(|(m, g)| (m, *g)).collect();
        for symmetry in [true, false] {
            let whole = gpu
                .reduce_with(&batch, &spec, gpu.max_workgroups_per_dispatch(), symmetry)
                .unwrap();
            for limit in limits {
                let split = gpu.reduce_with(&batch, &spec, limit, symmetry).unwrap();
                assert_eq!(whole, split, "res {res} symmetry {symmetry} limit {limit}");
            }
            refined += whole.iter().map(|(s, _)| s.refined_voxels).sum::<u64>();
        }
    }
    assert!(refined > 1000, "only {refined} voxels refined");
}

#[test]
fn field_mode_matches_cpu_on_a_slice() {
    let Some(gpu) = gpu() else { return };
    let d = Design::from_ratios("twisted", 2.0, 1.0, 3.0, 50.0, 20.0, 2.0, 20.0).unwrap();
    let m = Mechanism::new(&d);
    let home = m.home().unwrap();
    let px = 200;
    let h = 4.0 / f64::from(px);
    let grid = SampleGrid {
        origin: [-2.0, -2.0, home.z],
        steps: [[h, 0.0, 0.0], [0.0, h, 0.0], [0.0, 0.0, 0.0]],
        dims: [px, px, 1],
    };
    let fg = gpu.field(&m, &grid).unwrap();
    let fc = cpu::field(&m, &grid);
    assert_eq!(fg.dims, fc.dims);
    let feasible = fc.reason.iter().filter(|&&r| r == 0).count();
    assert!(
        feasible > 1000,
        "slice through the home pose has a workspace: {feasible}"
    );
    for idx in 0..fc.reason.len() {
        if fg.reason[idx] != fc.reason[idx] {
            assert!(
                near_limit(&m, &grid, idx),
                "point {idx}: gpu {} cpu {}",
                fg.reason[idx],
                fc.reason[idx]
            );
        } else if fc.reason[idx] == 0 {
            assert!((fg.inv_cond[idx] - fc.inv_cond[idx]).abs() < 1e-3);
        }
    }
}

/// A batch that mixes mechanisms is split into one dispatch per mechanism, and gives each
/// design what it gets alone.
#[test]
fn a_batch_of_both_mechanisms_equals_single_runs() {
    let Some(gpu) = gpu() else { return };
    let designs = [
        preset("paper-max-volume").unwrap(),
        preset("rotary-delta").unwrap(),
        preset("linear-delta").unwrap(),
        preset("rotary-delta").unwrap(),
    ];
    let together = evaluate(gpu, &designs, 32, &[0.5], &RegionSpec::default()).unwrap();
    for (d, t) in designs.iter().zip(&together) {
        let alone = &evaluate(
            gpu,
            std::slice::from_ref(d),
            32,
            &[0.5],
            &RegionSpec::default(),
        )
        .unwrap()[0];
        assert_eq!(
            (alone.feasible_voxels, alone.gdi, alone.fail_counts.clone()),
            (t.feasible_voxels, t.gdi, t.fail_counts.clone()),
            "{}",
            d.name
        );
    }
}

/// The rotary delta at any scale: its scaled Jacobian rows carry no unit, so 1/κ stays within
/// f32 on the GPU for a preset in micrometres (L = 3·10⁵) and in metres (L = 0.3).
#[test]
fn the_rotary_delta_agrees_at_any_scale() {
    let Some(gpu) = gpu() else { return };
    for scale in [1e3, 1e-3] {
        let mut d = preset("rotary-delta").unwrap();
        for key in ["base", "platform", "arm", "forearm"] {
            d.set(key, d.value(key) * scale);
        }
        let (g, c) = (&one(gpu, &d, 48), &one(&Backend::Cpu, &d, 48));
        assert!(
            g.gdi.is_finite() && (g.gdi - c.gdi).abs() <= 1e-4,
            "×{scale}: GDI {} vs {}",
            g.gdi,
            c.gdi
        );
        assert!((g.volume - c.volume).abs() <= 2e-3 * c.volume, "×{scale}");
    }
}

/// Both backends refine the same voxels for the error estimates (the boundary of the
/// classification, `cpu::refine_layer` and `refine` in `reduce.wgsl`): over the presets of both
/// mechanisms and random designs, by halves and with every voxel, Σ(f − χ) and the count of
/// refined voxels agree within what the voxels classified otherwise in f32 can move (each moves
/// its own and its six neighbours' membership of the boundary, each worth at most 1, twice by
/// halves), plus 2 for a plane judged otherwise in f32.
#[test]
fn both_backends_refine_the_same_boundary() {
    let Some(Backend::Gpu(gpu)) = gpu() else {
        return;
    };
    let mut designs: Vec<Design> = ["paper-max-volume", "paper-max-sur", "linear-delta"]
        .iter()
        .map(|n| preset(n).unwrap())
        .collect();
    designs.extend(test_designs().into_iter().step_by(8));
    designs.push(preset("rotary-delta").unwrap());
    let (ms, grids) = jobs(&designs, 40);
    let batch: Vec<_> = ms.iter().zip(&grids).map(|(m, g)| (m, *g)).collect();
    let spec = RegionSpec::default();
    let mut refined = 0;
    for symmetry in [true, false] {
        let on_gpu = gpu
            .reduce_with(&batch, &spec, gpu.max_workgroups_per_dispatch(), symmetry)
            .unwrap();
        for ((m, grid), (g, _)) in batch.iter().zip(&on_gpu) {
            let c = cpu::reduce_with_symmetry(m, grid, spec.min_inv_cond, symmetry).0;
            let flipped = c.feasible.abs_diff(g.feasible) as f64;
            let slack = 14.0 * flipped + 2.0;
            let name = format!("{:?} {:?} symmetry {symmetry}", m.kind(), grid.dims);
            assert!(
                (g.fraction_excess - c.fraction_excess).abs() <= slack,
                "{name}: Σ(f − χ) gpu {} cpu {} ({flipped} voxels classified otherwise)",
                g.fraction_excess,
                c.fraction_excess
            );
            assert!(
                (g.refined_voxels.abs_diff(c.refined_voxels) as f64) <= 8.0 * slack,
                "{name}: refined gpu {} cpu {}",
                g.refined_voxels,
                c.refined_voxels
            );
            refined += c.refined_voxels;
        }
    }
    assert!(refined > 1000, "only {refined} voxels refined");
}
