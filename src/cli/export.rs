//! `dexmap export`: a design's voxels as a PLY point cloud or VTK ImageData.

use super::args::ExportArgs;
use super::settings::ExportSettings;
use super::InputError;
use crate::backend::Backend;
use anyhow::Result;

pub(super) fn export(args: ExportArgs) -> Result<()> {
    let ExportSettings {
        design,
        format,
        path,
        res,
        all,
        range,
        force,
        backend,
    } = ExportSettings::from_args(args)?;
    super::check_out_file(&path)?;
    let backend = Backend::select(backend)?;
    if path.exists() && !force {
        return Err(InputError(format!(
            "{} exists: pass --force to replace it, or choose another --out",
            path.display()
        ))
        .into());
    }
    let s = crate::output::export::export(&backend, &design, res, format, all, range, &path)?;
    outln!(
        "wrote {}: {} points ({} feasible) of a {} x {} x {} grid, voxel {:.5} {}",
        path.display(),
        s.points,
        s.feasible,
        s.dims[0],
        s.dims[1],
        s.dims[2],
        s.voxel_size,
        design.unit
    );
    Ok(())
}
