//! 3-D export of a design's voxels: PLY point clouds (MeshLab, CloudCompare) and VTK ImageData
//! `.vti` (ParaView), each with 1/κ and the fail reason per voxel. Files are written through a
//! temporary name.

use super::io::{write_atomic, FileLock};
use super::render::RenderError;
use crate::backend::Backend;
use crate::design::Design;
use crate::evaluate::design_grid;
use crate::mechanism::{Mechanism, MechanismKind};
use crate::workspace::{SampleGrid, VoxelGrid};
use std::fmt::Write as _;
use std::path::Path;

/// Accepted voxel resolutions of an export (the field is held in memory: 5 bytes a voxel).
pub const EXPORT_RESOLUTION: std::ops::RangeInclusive<u32> = 8..=256;

/// File formats of `dexmap export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// Binary little-endian PLY: per point (voxel centre) x, y, z, quality (1/κ, float), red,
    /// green, blue (the render's colours), inv_condition (float), fail_reason (uchar).
    Ply,
    /// VTK XML ImageData: the whole grid, cell data (one value a voxel) inv_condition (Float32)
    /// and fail_reason (UInt8).
    Vti,
}

/// What an export wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportSummary {
    pub points: u64,
    pub feasible: u64,
    pub dims: [u32; 3],
    pub voxel_size: f64,
}

/// Evaluates the design's voxel grid at `res` in field mode and writes it to `path`. A PLY holds
/// the feasible voxels, or every voxel with `all`; a VTI always holds the whole grid.
/// A design's name as a file stem: letters, digits, '-', '_' and '.' kept, anything else
/// (path separators included) made '_', no leading dot, and "design" for an empty name, so
/// that a name never writes outside the folder or a hidden file.
pub fn file_stem_of(name: &str) -> String {
    let cleaned: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let trimmed = cleaned.trim_start_matches('.');
    if trimmed.is_empty() {
        "design".to_string()
    } else {
        trimmed.to_string()
    }
}

pub fn export(
    backend: &Backend,
    design: &Design,
    res: u32,
    format: ExportFormat,
    all: bool,
    path: &Path,
) -> Result<ExportSummary, RenderError> {
    // The file itself is locked for the write (its lock removed after); see FileLock.
    let _lock = FileLock::acquire(path)?;
    let m = Mechanism::new(design);
    let grid = design_grid(&m, res).ok_or_else(|| {
        RenderError::Empty(format!(
            "{}: the workspace is empty; nothing to export",
            design.name
        ))
    })?;
    let field = backend.field(&m, &SampleGrid::from_voxels(&grid))?;
    let feasible = field.reason.iter().filter(|&&r| r == 0).count() as u64;
    let bytes = match format {
        ExportFormat::Ply => ply(&grid, &field, design.mechanism, all),
        ExportFormat::Vti => vti(&grid, &field),
    };
    write_atomic(path, &bytes).map_err(|e| RenderError::Draw(e.to_string()))?;
    Ok(ExportSummary {
        points: match format {
            ExportFormat::Ply if !all => feasible,
            _ => grid.total(),
        },
        feasible,
        dims: grid.dims,
        voxel_size: grid.voxel_size,
    })
}

/// The colour of a voxel in the renders' palette: viridis by 1/κ where feasible, the reason's
/// colour where not.
fn voxel_colour(kind: MechanismKind, inv_cond: f32, reason: u8) -> [u8; 3] {
    match reason {
        0 => crate::colormap::viridis(f64::from(inv_cond)),
        code => crate::colormap::reason_color(kind, code),
    }
}

/// Binary little-endian PLY: per point x, y, z, the standard `quality` (1/κ) and `red`, `green`,
/// `blue` (the renders' palette) that MeshLab and VTK's reader keep, and the named
/// `inv_condition` and `fail_reason` for readers that take custom properties.
fn ply(grid: &VoxelGrid, field: &crate::cpu::Field, kind: MechanismKind, all: bool) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims;
    let mut body = Vec::new();
    let mut count = 0u64;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let s = field.index(i, j, k);
                if !all && field.reason[s] != 0 {
                    continue;
                }
                let p = grid.centre(i, j, k);
                let v = field.inv_cond[s];
                for x in [p.x as f32, p.y as f32, p.z as f32, v] {
                    body.extend_from_slice(&x.to_le_bytes());
                }
                body.extend_from_slice(&voxel_colour(kind, v, field.reason[s]));
                body.extend_from_slice(&v.to_le_bytes());
                body.push(field.reason[s]);
                count += 1;
            }
        }
    }
    let reasons: Vec<String> = kind
        .reasons()
        .iter()
        .enumerate()
        .map(|(i, r)| format!("{} {}", i + 1, r.key))
        .collect();
    let reasons = reasons.join(", ");
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment dexmap {kind} workspace voxels; quality = inv_condition = 1/kappa; fail_reason 0 = feasible, {reasons}\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty float quality\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty float inv_condition\nproperty uchar fail_reason\nend_header\n"
    );
    let mut out = header.into_bytes();
    out.extend(body);
    out
}

/// VTK XML ImageData with the voxels as **cells**: dims + 1 points per axis from the grid's
/// corner, so that ParaView's Threshold on fail_reason = 0 and Integrate Variables give exactly
/// V. The two cell arrays are raw binary in an appended section (each a UInt64 byte count, then
/// the values), which reads several times faster than ASCII and is a fraction of its size.
fn vti(grid: &VoxelGrid, field: &crate::cpu::Field) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims;
    let h = grid.voxel_size;
    let o = grid.origin;
    let extent = format!("0 {nx} 0 {ny} 0 {nz}");
    let inv_bytes = 4 * field.inv_cond.len() as u64;
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    );
    let _ = writeln!(
        s,
        "  <ImageData WholeExtent=\"{extent}\" Origin=\"{:?} {:?} {:?}\" Spacing=\"{h:?} {h:?} {h:?}\">",
        o[0], o[1], o[2]
    );
    let _ = writeln!(s, "    <Piece Extent=\"{extent}\">");
    let _ = writeln!(s, "      <CellData Scalars=\"inv_condition\">");
    let _ = writeln!(
        s,
        "        <DataArray type=\"Float32\" Name=\"inv_condition\" format=\"appended\" offset=\"0\"/>"
    );
    let _ = writeln!(
        s,
        "        <DataArray type=\"UInt8\" Name=\"fail_reason\" format=\"appended\" offset=\"{}\"/>",
        8 + inv_bytes
    );
    let _ = writeln!(s, "      </CellData>");
    let _ = writeln!(s, "    </Piece>");
    let _ = writeln!(s, "  </ImageData>");
    let _ = write!(s, "  <AppendedData encoding=\"raw\">\n   _");
    let mut out = s.into_bytes();
    out.extend_from_slice(&inv_bytes.to_le_bytes());
    for v in &field.inv_cond {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&(field.reason.len() as u64).to_le_bytes());
    out.extend_from_slice(&field.reason);
    out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    out
}
