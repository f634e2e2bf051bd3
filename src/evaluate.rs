//! From designs to metrics: the workspace box, the voxel grid, a backend's sums, the check that
//! the grid's outer layer is empty (growing the grid when it is not), and the indices.

use crate::backend::Backend;
use crate::design::Design;
use crate::gpu::GpuError;
use crate::mechanism::Mechanism;
use crate::metrics::{Metrics, Trust};
use crate::regions::{RegionSpec, Regions, RequiredFit};
use crate::sums::Sums;
use crate::workspace::{Aabb, SampleGrid, VoxelGrid};
use std::time::Instant;

/// How often a grid may grow before dexmap gives up on an outer layer that stays non-empty.
const MAX_GROWTHS: u32 = 4;

/// The voxel grid of a design at a resolution, or None when its workspace is empty for certain.
pub fn design_grid(m: &Mechanism, resolution: u32) -> Option<VoxelGrid> {
    m.workspace_box()
        .map(|b| VoxelGrid::covering(&b, resolution))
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
    /// Whether the grid was fitted to a thin workspace (see [`evaluate_mechanisms`]) ...
    pub fitted: bool,
    /// ... around the home pose only, because no probe of the whole box saw the workspace: a
    /// part elsewhere may be missed, so the design counts as under-resolved.
    pub fitted_locally: bool,
    /// The resolution of the grid: the one asked for, or more where a workspace thinner than a
    /// voxel needed it.
    pub resolution: u32,
    pub seconds: f64,
}

/// Evaluates mechanisms in one batch on a backend, growing any grid whose outer layer was not
/// empty, and fitting a new grid to any workspace that fills less than 1/64 of its provable box
/// (a thin workspace the box's grid would resolve with a few voxels or miss). Each mechanism's
/// `seconds` is its share (by voxels) of the batch's wall time.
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
            fitted: false,
            fitted_locally: false,
            resolution,
            seconds: 0.0,
        })
        .collect();
    let pending: Vec<usize> = (0..out.len()).filter(|&i| out[i].grid.is_some()).collect();
    settle(backend, mechanisms, &mut out, pending, spec)?;
    // Thin workspaces: where the workspace fills little of the provable box, fit the grid to the
    // workspace found and evaluate again, so that the resolution is spent on it.
    let mut refit = Vec::new();
    let mut unfitted = Vec::new();
    for (i, (m, e)) in mechanisms.iter().zip(out.iter_mut()).enumerate() {
        let Some(g) = e.grid else { continue };
        if m.home().is_none() || e.sums.feasible * THIN_FRACTION >= g.total() {
            continue;
        }
        let seen = e.sums.feasible_cells.map(|c| c.bounds(&g));
        if let Some((fitted, local)) = fitted_grid(backend, m, &g, seen, resolution)? {
            unfitted.push(*e);
            e.grid = Some(fitted);
            e.growths = 0;
            e.fitted = true;
            e.fitted_locally = local;
            refit.push(i);
        }
    }
    settle(backend, mechanisms, &mut out, refit.clone(), spec)?;
    // A grid fitted around a coarse probe's lone hit (a compact workspace in a box a thousand
    // times its size, which the box's own grid missed) can still be too coarse to show the
    // workspace at all: fit again inside it, each time over at most half the box, until it shows.
    // (Only then: where the fitted grid shows a few voxels, a new fit of the same resolution
    // was seen to give worse estimates of thin workspaces, not better.)
    for _ in 0..REFITS {
        let mut again = Vec::new();
        for (&i, before) in refit.iter().zip(&unfitted) {
            if before.sums.feasible > 0 {
                continue;
            }
            let e = &mut out[i];
            let Some(g) = e.grid else { continue };
            if e.sums.feasible > 0 {
                continue;
            }
            let seen = e.sums.feasible_cells.map(|c| c.bounds(&g));
            if let Some((fitted, local)) =
                fitted_grid(backend, &mechanisms[i], &g, seen, resolution)?
            {
                // A grid that grew past the resolution can be finer than a new fit to it.
                if fitted.voxel_size >= g.voxel_size {
                    continue;
                }
                e.grid = Some(fitted);
                e.growths = 0;
                e.fitted_locally |= local;
                again.push(i);
            }
        }
        if again.is_empty() {
            break;
        }
        settle(backend, mechanisms, &mut out, again, spec)?;
    }
    // A fitted grid whose outer layer still holds feasible voxels after every growth cuts the
    // workspace (the probe saw only part of it). Where the provable box's grid saw the workspace,
    // that grid, whose outer layer is empty by construction, is the one to keep. Where it saw
    // nothing (a workspace small against its box: a huge stroke or link with a compact
    // workspace near home), going back to it would report an empty workspace for a design whose
    // home pose is feasible; fit again instead, to what the fitted grid saw, widened.
    let mut cut: Vec<(usize, Evaluated)> = refit.into_iter().zip(unfitted).collect();
    for round in 0..=REFITS {
        let mut again = Vec::new();
        for (i, before) in std::mem::take(&mut cut) {
            if out[i].sums.boundary_feasible == 0 {
                continue;
            }
            let widened = (before.sums.feasible == 0 && round < REFITS)
                .then(|| widened_grid(mechanisms[i].home(), &out[i], &before, resolution))
                .flatten();
            match widened {
                Some(g) => {
                    out[i].grid = Some(g);
                    out[i].growths = 0;
                    again.push(i);
                    cut.push((i, before));
                }
                None if before.sums.feasible > 0 => out[i] = before,
                // Still cut after every refit: keep the fitted grid's voxels, which are at least
                // part of the workspace, and flag the design as under-resolved.
                None => out[i].fitted_locally = true,
            }
        }
        if again.is_empty() {
            break;
        }
        settle(backend, mechanisms, &mut out, again, spec)?;
    }
    // An assembled design always has its home pose in its workspace, so a grid that still sees
    // no feasible voxel is too coarse for a workspace thinner than a voxel (a sheet): double the
    // resolution over the same box until it shows, up to 8 times the resolution asked for (and
    // res 256): a design whose home pose is degenerate (links in the base plane, l = |a - b|)
    // can have a workspace of no volume, which no resolution shows.
    let finest = (resolution * 8).min(256).max(resolution);
    loop {
        let mut finer = Vec::new();
        for (i, (m, e)) in mechanisms.iter().zip(out.iter_mut()).enumerate() {
            let Some(g) = e.grid else { continue };
            if m.home().is_none() || e.sums.feasible > 0 || e.resolution * 2 > finest {
                continue;
            }
            e.resolution *= 2;
            e.grid = Some(VoxelGrid::covering(&g.bounds(), e.resolution));
            e.growths = 0;
            finer.push(i);
        }
        if finer.is_empty() {
            break;
        }
        settle(backend, mechanisms, &mut out, finer, spec)?;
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

/// How often a fitted grid that cuts the workspace is fitted again, wider, before the design is
/// flagged as under-resolved.
const REFITS: u32 = 6;

/// A grid of `resolution` over three times the extent (in every direction) of the feasible
/// voxels a fitted grid saw, or of the fitted grid itself where it saw none, inside the provable
/// box `before` was laid over; None when that box is reached (nothing wider to fit).
fn widened_grid(
    home: Option<crate::geometry::Vec3>,
    fitted: &Evaluated,
    before: &Evaluated,
    resolution: u32,
) -> Option<VoxelGrid> {
    let (grid, whole) = (fitted.grid?, before.grid?.bounds());
    let seen = fitted
        .sums
        .feasible_cells
        .map_or(grid.bounds(), |c| c.bounds(&grid));
    let ext = seen.extent();
    let mut wide = Aabb {
        min: std::array::from_fn(|k| (seen.min[k] - ext[k]).max(whole.min[k])),
        max: std::array::from_fn(|k| (seen.max[k] + ext[k]).min(whole.max[k])),
    };
    if let Some(h) = home {
        for k in 0..3 {
            wide.min[k] = wide.min[k].min(h[k]);
            wide.max[k] = wide.max[k].max(h[k]);
        }
    }
    let covers = |a: &Aabb, b: &Aabb| (0..3).all(|k| a.min[k] <= b.min[k] && a.max[k] >= b.max[k]);
    (!covers(&wide, &whole)).then(|| VoxelGrid::covering(&wide, resolution))
}

/// A workspace filling less than 1/THIN_FRACTION of its grid gets a grid fitted to it.
const THIN_FRACTION: u64 = 64;
/// Points along the longest edge of the coarse probe that finds a thin workspace's extent.
const PROBE_POINTS: u32 = 32;
/// How often the probe zooms in on the home pose (by 8 each time) when it finds nothing.
const PROBE_ZOOMS: u32 = 5;

/// A grid of `resolution` over the extent of the workspace that a coarse probe finds (padded by
/// one probe step, inside the current grid), or None when the probe finds no smaller extent.
/// The probe starts over the whole grid and, where it finds no feasible point, zooms in on the
/// home pose, which an assembled design always has in its workspace. The fitted grid is then
/// evaluated like any other: its outer layer must come out empty, or it grows.
fn fitted_grid(
    backend: &Backend,
    m: &Mechanism,
    grid: &VoxelGrid,
    seen: Option<Aabb>,
    resolution: u32,
) -> Result<Option<(VoxelGrid, bool)>, GpuError> {
    let whole = grid.bounds();
    let home = m
        .home()
        .expect("only designs with a feasible home pose are fitted");
    let mut probe_box = whole;
    // Over the whole box at 32 and then (where that finds nothing) 64 points per edge, then
    // zooming in on the home pose. Where the grid's own pass saw feasible voxels, their box is
    // already in and the first probe only adds what it finds besides.
    let probes = [(0, PROBE_POINTS), (0, 2 * PROBE_POINTS)]
        .into_iter()
        .chain((1..=PROBE_ZOOMS).map(|zoom| (zoom, PROBE_POINTS)));
    for (zoom, points) in probes {
        if zoom > 0 {
            let scale = 0.5 / 8f64.powi(zoom as i32);
            let ext = whole.extent();
            probe_box = Aabb {
                min: std::array::from_fn(|k| (home[k] - scale * ext[k]).max(whole.min[k])),
                max: std::array::from_fn(|k| (home[k] + scale * ext[k]).min(whole.max[k])),
            };
        }
        let ext = probe_box.extent();
        let step = ext.iter().cloned().fold(0.0, f64::max) / f64::from(points);
        if step.is_nan() || step <= 0.0 {
            return Ok(None);
        }
        let dims: [u32; 3] = std::array::from_fn(|k| (ext[k] / step).ceil() as u32 + 1);
        let lattice = SampleGrid {
            origin: probe_box.min,
            steps: [[step, 0.0, 0.0], [0.0, step, 0.0], [0.0, 0.0, step]],
            dims,
        };
        let field = backend.field(m, &lattice)?;
        // Every voxel the grid's own pass found feasible (padded by a voxel) is in, so that no
        // part of the workspace that pass saw is left out of the fitted grid.
        let pad = grid.voxel_size;
        let mut found = match seen {
            Some(b) => Aabb {
                min: b.min.map(|v| v - pad),
                max: b.max.map(|v| v + pad),
            },
            None => Aabb {
                min: [f64::INFINITY; 3],
                max: [f64::NEG_INFINITY; 3],
            },
        };
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    if field.reason[field.index(i, j, k)] == 0 {
                        let p = lattice.point(i, j, k);
                        for a in 0..3 {
                            found.min[a] = found.min[a].min(p[a] - step);
                            found.max[a] = found.max[a].max(p[a] + step);
                        }
                    }
                }
            }
        }
        if found.is_empty() {
            continue;
        }
        let fit = Aabb {
            min: std::array::from_fn(|k| found.min[k].max(whole.min[k])),
            max: std::array::from_fn(|k| found.max[k].min(whole.max[k])),
        };
        let volume = |b: &Aabb| b.extent().iter().product::<f64>();
        return Ok((volume(&fit) < 0.5 * volume(&whole))
            .then(|| (VoxelGrid::covering(&fit, resolution), zoom > 0)));
    }
    Ok(None)
}

/// Evaluates the `pending` designs until their grids' outer layers are empty (growing each grid
/// that has a feasible voxel there, at most [`MAX_GROWTHS`] times).
fn settle(
    backend: &Backend,
    mechanisms: &[Mechanism],
    out: &mut [Evaluated],
    mut pending: Vec<usize>,
    spec: &RegionSpec,
) -> Result<(), GpuError> {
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
    Ok(())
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
    // The report says where the CPU took the hierarchical evaluation (`crate::hierarchy`).
    let backend = match e.grid {
        Some(g)
            if backend.starts_with("cpu")
                && crate::hierarchy::used_for(&g, e.regions.min_inv_cond) =>
        {
            format!("{backend}, hierarchical")
        }
        _ => backend.to_string(),
    };
    let mut metrics = Metrics::from_sums(
        design,
        mechanism.assembled(),
        e.grid.as_ref(),
        resolution,
        &e.sums,
        &e.regions,
        e.growths,
        weights,
        &backend,
        e.seconds,
    );
    metrics.fitted_grid = e.fitted;
    metrics.fitted_locally = e.fitted_locally;
    metrics.home_feasible = mechanism.home().is_some();
    metrics.judge(&Trust::default());
    metrics
}

/// One mechanism evaluated as `eval` does at `resolution` (no usable-region floor), with the
/// grid it lays: the box's, grown where its outer layer was not empty, or fitted to a thin
/// workspace that the box's grid would miss. What a per-voxel output (an export, a field) takes,
/// so that it holds the voxels eval counts; its `grid` is None where the workspace is empty for
/// certain.
pub fn evaluate_one(
    backend: &Backend,
    m: &Mechanism,
    resolution: u32,
) -> Result<Evaluated, GpuError> {
    let mut e = evaluate_mechanisms(
        backend,
        std::slice::from_ref(m),
        resolution,
        &RegionSpec::default(),
    )?;
    Ok(e.pop().expect("one evaluation per mechanism"))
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
        .map(|((d, m), e)| metrics_of(d, m, e, e.resolution, weights, &name))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::sums::CellRange;

    fn evaluated(grid: VoxelGrid, seen: Option<CellRange>) -> Evaluated {
        Evaluated {
            grid: Some(grid),
            sums: Sums {
                feasible_cells: seen,
                ..Sums::default()
            },
            regions: Regions::default(),
            growths: 0,
            fitted: true,
            fitted_locally: false,
            resolution: 32,
            seconds: 0.0,
        }
    }

    fn cube(lo: f64, hi: f64) -> Aabb {
        Aabb {
            min: [lo; 3],
            max: [hi; 3],
        }
    }

    /// Whether `outer` holds `inner`, to rounding of the grids' arithmetic.
    fn holds(outer: &Aabb, inner: &Aabb) -> bool {
        (0..3).all(|k| outer.min[k] <= inner.min[k] + 1e-9 && outer.max[k] >= inner.max[k] - 1e-9)
    }

    /// The provable box's grid, over [-10, 10]³.
    fn provable() -> Evaluated {
        evaluated(VoxelGrid::covering(&cube(-10.0, 10.0), 32), None)
    }

    #[test]
    fn widened_grid_spans_three_times_what_the_fitted_grid_saw() {
        let fitted_grid = VoxelGrid::covering(&cube(0.0, 2.0), 32);
        let seen = CellRange {
            lo: [10; 3],
            hi: [19; 3],
        };
        let fitted = evaluated(fitted_grid, Some(seen));
        let seen = seen.bounds(&fitted_grid);
        let ext = seen.extent();
        let wide = widened_grid(None, &fitted, &provable(), 32).expect("the box is not reached");
        let want = Aabb {
            min: std::array::from_fn(|k| seen.min[k] - ext[k]),
            max: std::array::from_fn(|k| seen.max[k] + ext[k]),
        };
        assert!(
            holds(&wide.bounds(), &want),
            "{:?} ⊉ {want:?}",
            wide.bounds()
        );
        // Fitted to that extent: its voxels are a third of the seen extent's over 30, not the
        // provable box's.
        assert!(
            wide.voxel_size < 1.01 * 3.0 * ext[0] / 30.0,
            "{}",
            wide.voxel_size
        );
    }

    #[test]
    fn widened_grid_of_a_fitted_grid_that_saw_nothing_widens_the_grid_itself() {
        let fitted_grid = VoxelGrid::covering(&cube(1.0, 2.0), 32);
        let fitted = evaluated(fitted_grid, None);
        let own = fitted_grid.bounds();
        let ext = own.extent();
        let wide = widened_grid(None, &fitted, &provable(), 32).expect("the box is not reached");
        let want = Aabb {
            min: std::array::from_fn(|k| own.min[k] - ext[k]),
            max: std::array::from_fn(|k| own.max[k] + ext[k]),
        };
        assert!(
            holds(&wide.bounds(), &want),
            "{:?} ⊉ {want:?}",
            wide.bounds()
        );
    }

    #[test]
    fn widened_grid_takes_in_the_home_pose() {
        let fitted = evaluated(VoxelGrid::covering(&cube(1.0, 2.0), 32), None);
        let home = Vec3::new(-6.0, 0.0, 5.0);
        let wide = widened_grid(Some(home), &fitted, &provable(), 32).unwrap();
        let point = Aabb {
            min: [home.x, home.y, home.z],
            max: [home.x, home.y, home.z],
        };
        assert!(holds(&wide.bounds(), &point), "{:?}", wide.bounds());
    }

    #[test]
    fn widened_grid_stays_inside_the_provable_box_and_ends_there() {
        // Seen near the corner of the provable box's grid: the widened box is clipped to that
        // grid's bounds there (its outer layer included).
        let limit = provable().grid.unwrap().bounds();
        let fitted_grid = VoxelGrid::covering(&cube(7.0, 9.0), 32);
        let fitted = evaluated(fitted_grid, None);
        let wide = widened_grid(None, &fitted, &provable(), 32).unwrap();
        let own = fitted_grid.bounds();
        let clipped = Aabb {
            min: [own.min[0] - own.extent()[0]; 3],
            max: limit.max,
        };
        assert!(holds(&wide.bounds(), &clipped), "{:?}", wide.bounds());
        // The grid's own outer layer is all it adds past the limit.
        assert!(
            wide.bounds().max[0] < limit.max[0] + 1.01 * wide.voxel_size,
            "{:?} {}",
            wide.bounds(),
            wide.voxel_size
        );
        // A fitted grid as wide as the box: nothing wider to fit.
        let whole = evaluated(VoxelGrid::covering(&cube(-10.0, 10.0), 32), None);
        assert!(widened_grid(None, &whole, &provable(), 32).is_none());
        // Nor one whose widening reaches the box on every side.
        let small = evaluated(VoxelGrid::covering(&cube(-9.0, 9.0), 32), None);
        assert!(widened_grid(None, &small, &provable(), 32).is_none());
    }
}
