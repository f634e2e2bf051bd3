//! `dexmap export`: a design's voxels as PLY or VTK PolyData points or VTK ImageData, or its
//! workspace's surface and usable regions as STL or OBJ meshes.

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
    let files = crate::output::export::files_of(format, &path);
    for file in &files {
        super::check_out_file(file)?;
    }
    let backend = Backend::select(backend)?;
    if let Some(existing) = files.iter().find(|f| f.exists()).filter(|_| !force) {
        return Err(InputError(format!(
            "{} exists: pass --force to replace it, or choose another --out",
            existing.display()
        ))
        .into());
    }
    let s = crate::output::export::export(&backend, &design, res, format, all, range, &path)?;
    if let Some(surface) = &s.surface {
        let unit = &design.unit;
        let regions = if surface.regions.is_empty() {
            "no usable region fits".to_string()
        } else {
            surface.regions.join(" and ")
        };
        outln!(
            "wrote {}: the workspace's closed surface ({} triangles, enclosing {} {unit}^3; V = {} {unit}^3 at res {}) and {regions}, from a {} x {} x {} grid, voxel {:.5} {unit}",
            s.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "),
            surface.triangles,
            significant(surface.enclosed_volume),
            significant(surface.volume),
            s.resolution,
            s.dims[0],
            s.dims[1],
            s.dims[2],
            s.voxel_size,
        );
        return Ok(());
    }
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

/// A volume to six significant digits, whatever its magnitude ("30.4893", "2.31532e8" reads
/// worse than "231532000").
fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = 5 - x.abs().log10().floor() as i32;
    if digits >= 0 {
        format!("{x:.*}", digits as usize)
    } else {
        let scale = 10f64.powi(-digits);
        format!("{:.0}", (x / scale).round() * scale)
    }
}
