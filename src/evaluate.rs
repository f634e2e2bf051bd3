//! From designs to metrics: the workspace box, the voxel grid, a backend's sums, the check that
//! the grid's outer layer is empty (growing the grid when it is not), and the indices.

use crate::backend::Backend;
use crate::design::Design;
use crate::gpu::GpuError;
use crate::kinematics::Mechanism;
use crate::metrics::{Metrics, Sums};
use crate::regions::{RegionSpec, Regions, RequiredFit};
use crate::workspace::{workspace_box, VoxelGrid};
use std::time::Instant;

/// How often a grid may grow before dexmap gives up on an outer layer that stays non-empty.
const MAX_GROWTHS: u32 = 4;

/// The voxel grid of a design at a resolution, or None when its workspace is empty for certain.
pub fn design_grid(m: &Mechanism, resolution: u32) -> Option<VoxelGrid> {
    workspace_box(m).map(|b| VoxelGrid::covering(&b, resolution))
}

/// What evaluating one mechanism gives: its grid (None when the workspace is empty for certain),
/// the sums over it, how often the grid grew, and its share of the batch's wall time.
#[derive(Debug, Clone, Copy)]
pub struct Evaluated {
    pub grid: Option<VoxelGrid>,
    pub sums: Sums,
    /// The usable regions (all empty when the workspace is).
    pub regions: Regions,
    pub growths: u32,
    pub seconds: f64,
}

/// Evaluates mechanisms in one batch on a backend, growing any grid whose outer layer was not
/// empty. Each mechanism's `seconds` is its share (by voxels) of the batch's wall time.
pub fn evaluate_mechanisms(
    backend: &Backend,
    mechanisms: &[Mechanism],
    resolution: u32,
    spec: &RegionSpec,
) -> Result<Vec<Evaluated>, GpuError> {
    let start = Instant::now();
    let mut out: Vec<Evaluated> = mechanisms
        .iter()
        .map(|m| Evaluated {
            grid: design_grid(m, resolution),
            sums: Sums::default(),
            regions: Regions {
                min_inv_cond: spec.min_inv_cond,
                required: spec.require.map(RequiredFit::missing),
                ..Regions::default()
            },
            growths: 0,
            seconds: 0.0,
        })
        .collect();
    let mut pending: Vec<usize> = (0..out.len()).filter(|&i| out[i].grid.is_some()).collect();
    while !pending.is_empty() {
        let jobs: Vec<(&Mechanism, VoxelGrid)> = pending
            .iter()
            .filter_map(|&i| Some((&mechanisms[i], out[i].grid?)))
            .collect();
        let results = backend.reduce(&jobs, spec)?;
        let mut again = Vec::new();
        for (&i, (s, regions)) in pending.iter().zip(results) {
            let e = &mut out[i];
            e.sums = s;
            e.regions = regions;
            if let (true, Some(g)) = (s.boundary_feasible > 0 && e.growths < MAX_GROWTHS, e.grid) {
                // The box was too small: add an eighth of the grid on every side and redo.
                let layers = (g.dims.iter().max().unwrap_or(&8) / 8).max(1);
                e.grid = Some(g.grown(layers));
                e.growths += 1;
                again.push(i);
            }
        }
        pending = again;
    }
    let seconds = start.elapsed().as_secs_f64();
    let voxels: u64 = out.iter().filter_map(|e| e.grid).map(|g| g.total()).sum();
    for e in &mut out {
        if let (Some(g), true) = (e.grid, voxels > 0) {
            e.seconds = seconds * g.total() as f64 / voxels as f64;
        }
    }
    Ok(out)
}

/// The metrics of a design from its evaluation.
pub fn metrics_of(
    design: &Design,
    mechanism: &Mechanism,
    e: &Evaluated,
    resolution: u32,
    weights: &[f64],
    backend: &str,
) -> Metrics {
    Metrics::from_sums(
        design,
        mechanism.home.is_some(),
        e.grid.as_ref(),
        resolution,
        &e.sums,
        &e.regions,
        e.growths,
        weights,
        backend,
        e.seconds,
    )
}

/// Evaluates designs in one batch on a backend.
pub fn evaluate(
    backend: &Backend,
    designs: &[Design],
    resolution: u32,
    weights: &[f64],
    spec: &RegionSpec,
) -> Result<Vec<Metrics>, GpuError> {
    let mechanisms: Vec<Mechanism> = designs.iter().map(Mechanism::new).collect();
    let evaluated = evaluate_mechanisms(backend, &mechanisms, resolution, spec)?;
    let name = backend.name();
    Ok(designs
        .iter()
        .zip(&mechanisms)
        .zip(&evaluated)
        .map(|((d, m), e)| metrics_of(d, m, e, resolution, weights, &name))
        .collect())
}
