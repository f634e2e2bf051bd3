//! The GPU as the in-process tests use it, and their comparison of its results with the f64 CPU
//! reference.
//!
//! In CI (`CI=true`) a missing adapter fails every test that asks for it; elsewhere the first
//! such test prints one line, and they pass without checking anything, since the CPU path is
//! then the one users get.

use dexmap::backend::Backend;
use dexmap::cpu;
use dexmap::design::Design;
use dexmap::evaluate::{design_grid, evaluate};
use dexmap::gpu::GpuEvaluator;
use dexmap::mechanism::Mechanism;
use dexmap::regions::RegionSpec;
use dexmap::workspace::SampleGrid;
use std::sync::OnceLock;

/// The GPU backend of this test binary (one evaluator, shared by its tests), or None where this
/// machine has no adapter and this is not CI. Under `CI=true` a missing adapter panics, in every
/// test that asks.
pub fn gpu() -> Option<&'static Backend> {
    static GPU: OnceLock<Option<Backend>> = OnceLock::new();
    // Every kernel compiled before any test uses the evaluator: see `compile_every_mechanism`.
    GPU.get_or_init(|| {
        match GpuEvaluator::new().and_then(|g| {
            g.compile_every_mechanism()?;
            Ok(g)
        }) {
            Ok(g) => Some(Backend::Gpu(Box::new(g))),
            Err(e) if dexmap::backend::in_ci() => panic!("CI=true but no GPU adapter: {e}"),
            Err(e) => {
                eprintln!("no GPU adapter ({e}): GPU tests not run on this machine");
                None
            }
        }
    })
    .as_ref()
}

/// A constraint whose normalised margin is below this is "within f32 rounding of its limit".
pub const ROUNDING_MARGIN: f64 = 2e-5;

/// Whether, at the point `index` of a grid, some constraint is within rounding of its limit (on
/// the CPU).
pub fn near_limit(m: &Mechanism, grid: &SampleGrid, index: usize) -> bool {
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

/// Compares every design's metrics and field on `gpu` with the CPU's at `res`; returns how many
/// had a workspace.
pub fn gpu_matches_cpu(gpu: &Backend, designs: &[Design], res: u32) -> usize {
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
