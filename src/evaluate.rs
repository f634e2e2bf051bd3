//! From designs to metrics: the workspace box, the voxel grid, a backend's sums, the check that
//! the grid's outer layer is empty (growing the grid when it is not), and the indices.

use crate::backend::Backend;
use crate::design::Design;
use crate::gpu::GpuError;
use crate::kinematics::Mechanism;
use crate::metrics::{Metrics, Sums};
use crate::workspace::{workspace_box, VoxelGrid};
use std::time::Instant;

/// How often a grid may grow before dexmap gives up on an outer layer that stays non-empty.
const MAX_GROWTHS: u32 = 4;

/// The voxel grid of a design at a resolution, or None when its workspace is empty for certain.
pub fn design_grid(m: &Mechanism, resolution: u32) -> Option<VoxelGrid> {
    workspace_box(m).map(|b| VoxelGrid::covering(&b, resolution))
}

/// Evaluates designs in one batch on a backend. `seconds` of each design is its share (by voxels)
/// of the batch's wall time.
pub fn evaluate(
    backend: &Backend,
    designs: &[Design],
    resolution: u32,
    weights: &[f64],
) -> Result<Vec<Metrics>, GpuError> {
    let start = Instant::now();
    let mechanisms: Vec<Mechanism> = designs.iter().map(Mechanism::new).collect();
    let mut grids: Vec<Option<VoxelGrid>> = mechanisms
        .iter()
        .map(|m| design_grid(m, resolution))
        .collect();
    let mut sums = vec![Sums::default(); designs.len()];
    let mut growths = vec![0u32; designs.len()];
    let mut pending: Vec<usize> = (0..designs.len()).filter(|&i| grids[i].is_some()).collect();
    while !pending.is_empty() {
        let jobs: Vec<(&Mechanism, VoxelGrid)> = pending
            .iter()
            .map(|&i| (&mechanisms[i], grids[i].unwrap()))
            .collect();
        let results = backend.reduce(&jobs)?;
        let mut again = Vec::new();
        for (&i, s) in pending.iter().zip(results) {
            sums[i] = s;
            if s.boundary_feasible > 0 && growths[i] < MAX_GROWTHS {
                // The box was too small: add an eighth of the grid on every side and redo.
                let g = grids[i].unwrap();
                let layers = (g.dims.iter().max().unwrap() / 8).max(1);
                grids[i] = Some(g.grown(layers));
                growths[i] += 1;
                again.push(i);
            }
        }
        pending = again;
    }
    let seconds = start.elapsed().as_secs_f64();
    let voxels: u64 = grids.iter().flatten().map(|g| g.total()).sum();
    let name = backend.name();
    Ok(designs
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let share = match (&grids[i], voxels) {
                (Some(g), v) if v > 0 => seconds * g.total() as f64 / v as f64,
                _ => 0.0,
            };
            Metrics::from_sums(
                d,
                mechanisms[i].home.is_some(),
                grids[i].as_ref(),
                resolution,
                &sums[i],
                growths[i],
                weights,
                &name,
                share,
            )
        })
        .collect())
}
