//! GPU against the f64 CPU reference, through the same `Backend` seam the commands use: the
//! 3-PUU over a wide spread of designs, the kernel's shapes, batches and dispatches. (GPU = CPU
//! for every mechanism is in tests/conformance.rs.)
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

mod common;
use common::gpu::{gpu, gpu_matches_cpu, near_limit};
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

#[test]
fn gpu_matches_cpu_over_random_designs() {
    let Some(gpu) = gpu() else { return };
    let checked = gpu_matches_cpu(gpu, &test_designs(), 40);
    assert!(checked >= 50, "only {checked} designs had a workspace");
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
#[ignore = "slow: run with --include-ignored"]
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

/// The timeout still bounds a submission once the shaders are compiled (the compile now has its
/// own wait): an evaluator that compiled under the default timeout, then set to 0, reports a
/// timeout for work no adapter finishes between submit and poll.
#[test]
fn submission_past_the_timeout_is_an_error_after_compiling() {
    if gpu().is_none() {
        return;
    }
    let mut backend = Backend::Gpu(Box::new(GpuEvaluator::new().unwrap()));
    let d = preset("paper-max-volume").unwrap();
    evaluate(
        &backend,
        std::slice::from_ref(&d),
        16,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap();
    let Backend::Gpu(g) = &mut backend else {
        unreachable!()
    };
    g.set_timeout(std::time::Duration::ZERO);
    let res = if g.device_type() == wgpu::DeviceType::Cpu {
        256
    } else {
        1024
    };
    // llvmpipe's GL runs a dispatch inside the submit: no work is left for the wait to cut.
    let inside_submit =
        g.adapter_backend() == wgpu::Backend::Gl && g.device_type() == wgpu::DeviceType::Cpu;
    let run = |backend: &Backend| {
        evaluate(
            backend,
            std::slice::from_ref(&d),
            res,
            &[0.5],
            &RegionSpec::default(),
        )
    };
    match (run(&backend), inside_submit) {
        (Err(dexmap::gpu::GpuError::Timeout(t)), false) => assert_eq!(t, 0.0),
        (Ok(m), true) => {
            let Backend::Gpu(g) = &mut backend else {
                unreachable!()
            };
            g.set_timeout(std::time::Duration::from_secs(600));
            assert_eq!(m[0].volume, run(&backend).unwrap()[0].volume);
        }
        (other, _) => panic!("expected a timeout, got {:?}", other.map(|m| m[0].volume)),
    }
}

/// A submission that outlasts one wait ([`dexmap::gpu::WAIT_SLICE`]) is waited for to the
/// timeout. Seen: on a GL adapter every wait is cut to 4.3 s by wgpu, and work longer than that
/// was reported as past a `DEXMAP_GPU_TIMEOUT` of 600 s.
#[test]
fn a_submission_longer_than_one_wait_is_no_timeout() {
    let Some(Backend::Gpu(gpu)) = gpu() else {
        return;
    };
    let d = preset("paper-max-volume").unwrap();
    let backend = Backend::Gpu(Box::new(GpuEvaluator::new().unwrap()));
    let mut longest = std::time::Duration::ZERO;
    for res in [64, 128, 256, 384] {
        let start = std::time::Instant::now();
        let m = evaluate(
            &backend,
            std::slice::from_ref(&d),
            res,
            &[0.5],
            &RegionSpec::default(),
        )
        .unwrap_or_else(|e| panic!("res {res}: {e}"));
        assert!(m[0].volume > 0.0);
        longest = start.elapsed();
        // Two submissions (the classification, then its refinement): one of them took more
        // than two waits.
        if longest > 4 * dexmap::gpu::WAIT_SLICE {
            break;
        }
    }
    // A software adapter (CI's) is slow enough to need several waits; a card may not be.
    if gpu.device_type() == wgpu::DeviceType::Cpu {
        assert!(
            longest > 4 * dexmap::gpu::WAIT_SLICE,
            "no evaluation outlasted four waits: {longest:?}"
        );
    }
}

/// A 3-PUU whose three links are parallel everywhere (a = b, θ = 0, vertical rails: the
/// Jacobian's rows have rank 1) has no dexterity anywhere, on both backends. Seen: 1/κ up to
/// 0.056 at its points and GDI 0.0044 on the CPU, from rounding over rounding.
#[test]
fn parallel_links_have_no_dexterity_on_either_backend() {
    let d = Design::from_ratios("parallel", 2.0, 2.0, 3.0, 90.0, 0.0, 1.0, 25.0).unwrap();
    let m = Mechanism::new(&d);
    let p =
        dexmap::geometry::Vec3::new(0.264858671869394, 0.10009177325491991, -2.7369641257138437);
    let v = m.model().evaluate_point(&p).expect("the point is feasible");
    assert!(v <= 1e-7, "1/κ = {v}");
    let cpu = one(&Backend::Cpu, &d, 24);
    assert!(
        cpu.feasible_voxels > 0 && cpu.gdi <= 1e-7,
        "CPU GDI {}",
        cpu.gdi
    );
    let Some(gpu) = gpu() else { return };
    let on_gpu = one(gpu, &d, 24);
    // f32 rows of rank 1: 1/κ is f32 rounding at most.
    assert_eq!(on_gpu.feasible_voxels, cpu.feasible_voxels);
    assert!(on_gpu.gdi <= 1e-3, "GPU GDI {}", on_gpu.gdi);
}
